//! The Export menu: the current clip to any format `export` writes, through a save
//! dialog. Returns what happened, for the status line.

use crate::clip::Clip;
use crate::export::{self, ExportOptions};
use eframe::egui;

const FORMATS: [(&str, &str); 6] = [
    ("BVH (Blender, MotionBuilder)", "bvh"),
    ("Clip JSON", "json"),
    ("NumPy .npy", "npy"),
    ("CSV", "csv"),
    ("Animated GIF", "gif"),
    ("PNG contact sheet", "png"),
];

pub fn ui(
    ui: &mut egui::Ui,
    clip: &Clip,
    rest: Option<Vec<glam::Vec3>>,
) -> Option<Result<String, String>> {
    let mut chosen = None;
    ui.menu_button("Export", |ui| {
        for (label, ext) in FORMATS {
            if ui.button(label).clicked() {
                chosen = Some(ext);
                ui.close();
            }
        }
    });
    let ext = chosen?;
    let path = rfd::FileDialog::new()
        .set_file_name(format!("clip.{ext}"))
        .add_filter(ext, &[ext])
        .save_file()?;
    let path = if path.extension().is_none() {
        path.with_extension(ext)
    } else {
        path
    };
    let options = ExportOptions {
        rest,
        ..Default::default()
    };
    Some(
        export::write_clip(&path, clip, &options)
            .map(|()| format!("Exported {}", path.display()))
            .map_err(|e| format!("Export failed: {e}")),
    )
}
