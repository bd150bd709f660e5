//! Headless pictures of a clip: an animated GIF and a PNG contact sheet, drawn on
//! the CPU (no display, no GPU), from a fixed camera.
//!
//! The camera (see `Camera`) looks level at the clip, 30 degrees off the side of its
//! travel, with one scale for the whole clip, panning with the figure. Bones are anti-aliased capsules drawn back to front;
//! the left side is blue, the right orange, the centre dark grey. A bar along the
//! bottom shows where in the clip a frame lies.
//!
//! Sizes: the GIF is 640 x 480; the contact sheet is 640 px wide, four 160 x 240
//! cells per row, showing every k-th frame (k chosen for 8 cells unless given).

use crate::clip::Clip;
use crate::render::palette;
use crate::skeleton::{Side, side_of};
use glam::{Vec2, Vec3};

pub const GIF_SIZE: (u32, u32) = (640, 480);
pub const CELL_SIZE: (u32, u32) = (160, 240);
pub const SHEET_COLUMNS: u32 = 4;

/// Colour classes; a pixel is a class plus a coverage level, which makes both an
/// RGBA image and a small fixed GIF palette.
const LEVELS: u8 = 16;
const COLOURS: [[u8; 3]; 6] = [
    [255, 255, 255], // background
    [190, 190, 190], // ground
    [60, 64, 72],    // centre
    palette::LEFT,
    palette::RIGHT,
    [148, 163, 184], // timeline
];
const BACKGROUND: u8 = 0;
const GROUND: u8 = 1;
const TIMELINE: u8 = 5;

fn class_of(side: Side) -> u8 {
    match side {
        Side::Centre => 2,
        Side::Left => 3,
        Side::Right => 4,
    }
}

/// An indexed picture: per pixel, a colour class and a coverage level 0..LEVELS-1.
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    class: Vec<u8>,
    level: Vec<u8>,
}

impl Canvas {
    fn new(width: u32, height: u32) -> Self {
        let n = (width * height) as usize;
        Self {
            width,
            height,
            class: vec![BACKGROUND; n],
            level: vec![LEVELS - 1; n],
        }
    }

    fn plot(&mut self, x: i64, y: i64, class: u8, coverage: f32) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 || coverage <= 0.0 {
            return;
        }
        let i = (y as u32 * self.width + x as u32) as usize;
        let level = ((coverage.min(1.0) * (LEVELS - 1) as f32).round()) as u8;
        if level == 0 {
            return;
        }
        // Nearer strokes are drawn later: a solid new pixel wins, a faint edge only
        // paints over background.
        if level >= LEVELS / 2 || self.class[i] == BACKGROUND {
            self.class[i] = class;
            self.level[i] = level;
        }
    }

    /// A capsule of radius `r` from `a` to `b`, anti-aliased over one pixel.
    fn capsule(&mut self, a: Vec2, b: Vec2, r: f32, class: u8) {
        let lo = a.min(b) - Vec2::splat(r + 1.0);
        let hi = a.max(b) + Vec2::splat(r + 1.0);
        let ab = b - a;
        let len2 = ab.length_squared().max(1e-12);
        for y in lo.y.floor() as i64..=hi.y.ceil() as i64 {
            for x in lo.x.floor() as i64..=hi.x.ceil() as i64 {
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
                let d = (p - (a + ab * t)).length();
                self.plot(x, y, class, r + 0.5 - d);
            }
        }
    }

    fn rgb(&self, i: usize) -> [u8; 3] {
        shade(self.class[i], self.level[i])
    }

    pub fn to_rgba(&self) -> Vec<u8> {
        (0..self.class.len())
            .flat_map(|i| {
                let [r, g, b] = self.rgb(i);
                [r, g, b, 255]
            })
            .collect()
    }

    /// Palette indices into `palette()`.
    pub fn to_indices(&self) -> Vec<u8> {
        self.class
            .iter()
            .zip(&self.level)
            .map(|(&c, &l)| if c == BACKGROUND { 0 } else { c * LEVELS + l })
            .collect()
    }
}

/// A colour class at a coverage level, blended over the background.
fn shade(class: u8, level: u8) -> [u8; 3] {
    let c = COLOURS[class as usize];
    let bg = COLOURS[BACKGROUND as usize];
    let a = level as f32 / (LEVELS - 1) as f32;
    [0, 1, 2].map(|k| (bg[k] as f32 * (1.0 - a) + c[k] as f32 * a).round() as u8)
}

/// The GIF palette: every colour class at every coverage level, flat RGB.
pub fn palette() -> Vec<u8> {
    (0..COLOURS.len() as u8)
        .flat_map(|c| (0..LEVELS).flat_map(move |l| shade(c, l)))
        .collect()
}

/// Which joints are drawn: all but a root that never leaves the origin, which some
/// BVH exporters add as a placeholder (Bandai's `joint_Root`) and which is no body
/// part: drawing it would add a bone from the floor's origin to the hips.
pub fn drawn_joints(clip: &Clip) -> Vec<bool> {
    let n = clip.joints.len();
    (0..n)
        .map(|j| {
            let placeholder =
                clip.parents[j] < 0 && (0..clip.frames()).all(|f| clip.frame(f)[j].length() < 1e-6);
            !placeholder
        })
        .collect()
}

/// An orthographic camera with a fixed view direction and scale, fitted once to the
/// whole clip. It pans along the ground with the figure, so a clip that walks ten
/// metres stays as large as one that stands; ground ticks every half metre show the
/// travel. The view is level, 30 degrees off the side of the clip's travel.
pub struct Camera {
    right: Vec3,
    /// Per frame, the followed joint's position along `right`.
    pan: Vec<f32>,
    centre_y: f32,
    ground_y: f32,
    scale: f32,
    width: f32,
    height: f32,
}

impl Camera {
    pub fn fit(clip: &Clip, width: u32, height: u32) -> Self {
        let drawn = drawn_joints(clip);
        let n = clip.joints.len().max(1);
        let follow = drawn.iter().position(|d| *d).unwrap_or(0);
        let frames = clip.frames();
        let root = |f: usize| {
            clip.positions
                .get(f * n + follow)
                .copied()
                .unwrap_or(Vec3::ZERO)
        };
        let travel = (root(frames.saturating_sub(1)) - root(0)).with_y(0.0);
        let side = if travel.length() > 0.5 {
            travel.normalize()
        } else {
            Vec3::X
        };
        let right = glam::Quat::from_rotation_y(30f32.to_radians()) * side;
        let pan: Vec<f32> = (0..frames).map(|f| root(f).dot(right)).collect();
        let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        let mut ground_y = 0.0f32;
        for (i, p) in clip.positions.iter().enumerate() {
            if !drawn[i % n] {
                continue;
            }
            let s = Vec2::new(p.dot(right) - pan[i / n], p.y);
            lo = lo.min(s);
            hi = hi.max(s);
            // The ground is the floor (y = 0) unless the clip goes below it.
            ground_y = ground_y.min(p.y);
        }
        if lo.x == f32::MAX {
            (lo, hi) = (Vec2::ZERO, Vec2::ONE);
        }
        lo.y = lo.y.min(ground_y);
        let extent = (hi - lo).max(Vec2::splat(0.2));
        let margin = 0.85;
        let scale = (width as f32 * margin / extent.x).min(height as f32 * margin / extent.y);
        Self {
            right,
            pan,
            centre_y: (lo.y + hi.y) * 0.5,
            ground_y,
            scale,
            width: width as f32,
            height: height as f32,
        }
    }

    fn project(&self, p: Vec3, frame: usize) -> Vec2 {
        let x = p.dot(self.right) - self.pan.get(frame).copied().unwrap_or(0.0);
        let y = p.y - self.centre_y;
        Vec2::new(
            self.width * 0.5 + x * self.scale,
            self.height * 0.5 - y * self.scale,
        )
    }

    /// Depth along the view direction, larger is farther.
    fn depth(&self, p: Vec3) -> f32 {
        let forward = Vec3::Y.cross(self.right);
        -p.dot(forward)
    }
}

/// Draws frame `f` of `clip` with `camera`.
pub fn draw_frame(
    clip: &Clip,
    f: usize,
    camera: &Camera,
    drawn: &[bool],
    width: u32,
    height: u32,
) -> Canvas {
    let mut canvas = Canvas::new(width, height);
    let thickness = (width.min(height) as f32 / 160.0).max(1.0);
    // Ground line.
    let gy = camera.project(Vec3::new(0.0, camera.ground_y, 0.0), f).y;
    canvas.capsule(
        Vec2::new(0.0, gy),
        Vec2::new(width as f32, gy),
        thickness * 0.5,
        GROUND,
    );
    let pan = camera.pan.get(f).copied().unwrap_or(0.0);
    let half_width = width as f32 * 0.5 / camera.scale;
    let first_tick = ((pan - half_width) / 0.5).floor() as i64;
    let last_tick = ((pan + half_width) / 0.5).ceil() as i64;
    for k in first_tick..=last_tick {
        let x = width as f32 * 0.5 + (k as f32 * 0.5 - pan) * camera.scale;
        canvas.capsule(
            Vec2::new(x, gy),
            Vec2::new(x, gy + thickness * 4.0),
            thickness * 0.5,
            GROUND,
        );
    }
    // Bones, back to front.
    let frame = clip.frame(f);
    let mut bones: Vec<(f32, usize, usize)> = clip
        .parents
        .iter()
        .enumerate()
        .filter(|(j, p)| **p >= 0 && drawn[*j] && drawn[**p as usize])
        .map(|(j, &p)| {
            let p = p as usize;
            (camera.depth((frame[j] + frame[p]) * 0.5), j, p)
        })
        .collect();
    bones.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, j, p) in bones {
        let class = class_of(side_of(&clip.joints[j]));
        canvas.capsule(
            camera.project(frame[p], f),
            camera.project(frame[j], f),
            thickness * 1.6,
            class,
        );
    }
    for (j, p) in frame.iter().enumerate().filter(|(j, _)| drawn[*j]) {
        let q = camera.project(*p, f);
        canvas.capsule(q, q, thickness * 2.2, class_of(side_of(&clip.joints[j])));
    }
    // Where in the clip this frame lies.
    let t = if clip.frames() > 1 {
        f as f32 / (clip.frames() - 1) as f32
    } else {
        1.0
    };
    let y = height as f32 - thickness * 2.0;
    canvas.capsule(
        Vec2::new(thickness * 2.0, y),
        Vec2::new(thickness * 2.0 + t * (width as f32 - thickness * 4.0), y),
        thickness,
        TIMELINE,
    );
    canvas
}

/// An animated GIF of the clip, looping, at the clip's rate (GIF delays are in
/// hundredths of a second, so rates are rounded to what GIF can show).
pub fn gif(clip: &Clip) -> crate::Result<Vec<u8>> {
    let (w, h) = GIF_SIZE;
    let camera = Camera::fit(clip, w, h);
    let drawn = drawn_joints(clip);
    let palette = palette();
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w as u16, h as u16, &palette)
            .map_err(|e| crate::Error::Invalid(format!("GIF: {e}")))?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| crate::Error::Invalid(format!("GIF: {e}")))?;
        let delay = (100.0 / clip.fps).round().max(2.0) as u16;
        for f in 0..clip.frames() {
            let canvas = draw_frame(clip, f, &camera, &drawn, w, h);
            let mut frame =
                gif::Frame::from_indexed_pixels(w as u16, h as u16, canvas.to_indices(), None);
            frame.delay = delay;
            enc.write_frame(&frame)
                .map_err(|e| crate::Error::Invalid(format!("GIF: {e}")))?;
        }
    }
    Ok(out)
}

/// How many frames apart the contact sheet's cells are, for `cells` cells.
pub fn sheet_step(frames: usize, cells: usize) -> usize {
    frames.div_ceil(cells.max(1)).max(1)
}

/// A PNG contact sheet: every `every`-th frame, left to right, top to bottom.
pub fn contact_sheet(clip: &Clip, every: usize) -> crate::Result<Vec<u8>> {
    let shown: Vec<usize> = (0..clip.frames()).step_by(every.max(1)).collect();
    let (cw, ch) = CELL_SIZE;
    let rows = (shown.len() as u32).div_ceil(SHEET_COLUMNS).max(1);
    let (w, h) = (cw * SHEET_COLUMNS, ch * rows);
    let camera = Camera::fit(clip, cw, ch);
    let drawn = drawn_joints(clip);
    let mut rgba = vec![255u8; (w * h * 4) as usize];
    for (k, &f) in shown.iter().enumerate() {
        let canvas = draw_frame(clip, f, &camera, &drawn, cw, ch);
        let pixels = canvas.to_rgba();
        let (ox, oy) = (
            (k as u32 % SHEET_COLUMNS) * cw,
            (k as u32 / SHEET_COLUMNS) * ch,
        );
        for y in 0..ch {
            let src = (y * cw * 4) as usize;
            let dst = (((oy + y) * w + ox) * 4) as usize;
            rgba[dst..dst + (cw * 4) as usize]
                .copy_from_slice(&pixels[src..src + (cw * 4) as usize]);
        }
    }
    let img = image::RgbaImage::from_raw(w, h, rgba).expect("buffer matches size");
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| crate::Error::Invalid(format!("PNG: {e}")))?;
    Ok(out.into_inner())
}
