//! The Export menu: the current clip to any format `export` writes, through a save
//! dialog; `write` is what happens with the path picked, for the status line.

use crate::clip::Clip;
use crate::export::{self, ExportOptions, Format};
use eframe::egui;
use std::path::{Path, PathBuf};

/// The menu and its save dialog: the path the user picked (with the format's
/// extension added when the name has none), or `None`.
pub fn ui(ui: &mut egui::Ui) -> Option<PathBuf> {
    let mut chosen = None;
    ui.menu_button("Export", |ui| {
        for format in Format::ALL {
            if ui.button(format.label()).clicked() {
                chosen = Some(format);
                ui.close();
            }
        }
    });
    let ext = chosen?.extension();
    let path = rfd::FileDialog::new()
        .set_file_name(format!("clip.{ext}"))
        .add_filter(ext, &[ext])
        .save_file()?;
    Some(if path.extension().is_none() {
        path.with_extension(ext)
    } else {
        path
    })
}

/// Writes `clip` to `path` in the format its extension names, for the status line.
pub fn write(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<String, String> {
    export::write_clip(path, clip, options)
        .map(|()| format!("Exported {}", path.display()))
        .map_err(|e| format!("Export failed: {e}"))
}
