//! Screenshot mode (`studio --screenshot shot.png`): let a few frames render, ask
//! egui for a screenshot, save it as a PNG from the callback, then close the window.

use eframe::egui;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Frames rendered before the picture is taken, so fonts, the 3-D view and the plot
/// have settled.
const SETTLE_FRAMES: u32 = 10;

/// A screenshot to take.
pub struct Screenshot {
    path: PathBuf,
    frames: u32,
    done: Arc<AtomicBool>,
}

impl Screenshot {
    pub fn new(path: PathBuf) -> Self {
        Screenshot {
            path,
            frames: 0,
            done: Default::default(),
        }
    }

    /// Called once a frame: asks for the picture after [`SETTLE_FRAMES`], closes the
    /// window once it is saved.
    pub fn step(&mut self, ctx: &egui::Context) {
        self.frames += 1;
        ctx.request_repaint();
        if self.frames == SETTLE_FRAMES {
            let path = self.path.clone();
            let done = self.done.clone();
            let repaint = ctx.clone();
            let callback = egui::ScreenshotCallback::new(move |image| {
                match save_png(&path, &image) {
                    Ok(()) => eprintln!("saved {}", path.display()),
                    Err(e) => eprintln!("error: screenshot not saved: {e}"),
                }
                done.store(true, Ordering::SeqCst);
                repaint.request_repaint();
            });
            ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(callback));
        }
        if self.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}

fn save_png(path: &Path, image: &egui::ColorImage) -> Result<(), String> {
    let [w, h] = image.size;
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
    let img = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
        .ok_or("screenshot buffer has the wrong size")?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    crate::fs::write_atomic(path, png.get_ref()).map_err(|e| e.to_string())
}
