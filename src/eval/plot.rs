//! Diversity over time (the paper's Fig. 5): per class, the mean and standard deviation
//! across clips of pose coordinates, frame by frame, for real test clips and for
//! generated ones.
//!
//! One panel per class, in class order, four to a row. In each panel the three
//! coordinates that vary most in the real clips of that class: the real mean as a
//! dark line over a grey band of +-1 std, the generated mean in colour over a tinted
//! band. The vertical range is -3..3 in the normalised space. No text is drawn (no font
//! ships); `report.md` names the panels.

use image::{ImageEncoder, Rgb, RgbImage};

/// One class's clips (`n * frames * dim` normalised values each).
pub struct Band {
    pub class: String,
    pub real: Vec<f32>,
    pub generated: Vec<f32>,
}

const PANEL_W: u32 = 320;
const PANEL_H: u32 = 200;
const COLUMNS: u32 = 4;
const COLOURS: [[u8; 3]; 3] = [[40, 100, 230], [230, 110, 20], [30, 160, 70]];

/// Mean and std over clips of coordinate `k` at every frame.
fn moments(clips: &[f32], frames: usize, dim: usize, k: usize) -> Vec<(f32, f32)> {
    let n = clips.len() / (frames * dim).max(1);
    (0..frames)
        .map(|t| {
            let values: Vec<f32> = (0..n).map(|i| clips[(i * frames + t) * dim + k]).collect();
            let mean = values.iter().sum::<f32>() / n.max(1) as f32;
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n.max(1) as f32;
            (mean, var.sqrt())
        })
        .collect()
}

/// The three coordinates of largest variance over all frames of `clips`.
fn busiest(clips: &[f32], dim: usize) -> Vec<usize> {
    let rows = clips.len() / dim.max(1);
    let mut var: Vec<(usize, f32)> = (0..dim)
        .map(|k| {
            let mean = (0..rows).map(|r| clips[r * dim + k]).sum::<f32>() / rows.max(1) as f32;
            let v = (0..rows)
                .map(|r| (clips[r * dim + k] - mean).powi(2))
                .sum::<f32>();
            (k, v)
        })
        .collect();
    var.sort_by(|a, b| b.1.total_cmp(&a.1));
    var.into_iter().take(3).map(|(k, _)| k).collect()
}

fn blend(img: &mut RgbImage, x: u32, y: u32, colour: [u8; 3], alpha: f32) {
    if x < img.width() && y < img.height() {
        let p = img.get_pixel_mut(x, y);
        for (channel, target) in p.0.iter_mut().zip(colour) {
            *channel = (*channel as f32 * (1.0 - alpha) + target as f32 * alpha) as u8;
        }
    }
}

/// Draws one panel at (ox, oy).
fn panel(img: &mut RgbImage, ox: u32, oy: u32, band: &Band, frames: usize, dim: usize) {
    let (w, h) = (PANEL_W - 10, PANEL_H - 10);
    let sx = |t: usize| ox + 5 + (t as u32 * (w - 1)) / (frames.max(2) as u32 - 1);
    let sy = |v: f32| {
        let v = v.clamp(-3.0, 3.0);
        oy + 5 + (((3.0 - v) / 6.0) * (h - 1) as f32) as u32
    };
    // Frame and zero line.
    for x in ox + 5..ox + 5 + w {
        blend(img, x, sy(0.0), [200, 200, 200], 1.0);
        blend(img, x, oy + 5, [160, 160, 160], 1.0);
        blend(img, x, oy + 4 + h, [160, 160, 160], 1.0);
    }
    for (series, k) in busiest(&band.real, dim).into_iter().enumerate() {
        let colour = COLOURS[series % COLOURS.len()];
        for (clips, line, tint, alpha) in [
            (&band.real, [60, 60, 60], [120, 120, 120], 0.18),
            (&band.generated, colour, colour, 0.22),
        ] {
            let m = moments(clips, frames, dim, k);
            for t in 0..frames {
                let (mean, std) = m[t];
                let x0 = sx(t);
                let x1 = if t + 1 < frames { sx(t + 1) } else { x0 + 1 };
                for x in x0..x1 {
                    for y in sy(mean + std)..=sy(mean - std) {
                        blend(img, x, y, tint, alpha);
                    }
                }
                if t + 1 < frames {
                    let (y0, y1) = (sy(mean) as f32, sy(m[t + 1].0) as f32);
                    for x in x0..=x1 {
                        let f = (x - x0) as f32 / (x1 - x0).max(1) as f32;
                        let y = (y0 + (y1 - y0) * f) as u32;
                        blend(img, x, y, line, 1.0);
                        blend(img, x, y + 1, line, 1.0);
                    }
                }
            }
        }
    }
}

/// The whole figure as PNG bytes.
pub fn diversity_over_time(
    bands: &[Band],
    frames: usize,
    dim: usize,
) -> Result<Vec<u8>, image::ImageError> {
    let rows = (bands.len() as u32).div_ceil(COLUMNS).max(1);
    let mut img = RgbImage::from_pixel(PANEL_W * COLUMNS, PANEL_H * rows, Rgb([255, 255, 255]));
    for (i, band) in bands.iter().enumerate() {
        let (col, row) = (i as u32 % COLUMNS, i as u32 / COLUMNS);
        panel(&mut img, col * PANEL_W, row * PANEL_H, band, frames, dim);
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png).write_image(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(png)
}
