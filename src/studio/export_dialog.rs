//! The Export dialog: format, frame rate, time range, in place or not, a loop or not,
//! and file in one small window.
//! What happens with its request (regenerating at another rate, cutting the range,
//! writing) is the app's `export`; writing itself is `export_menu::write`'s.

use super::path_field::{NO_DIALOG_MESSAGE, PathEvent, PathKind, path_field};
use crate::clip::Clip;
use crate::export::Format;
use crate::kinematics::Motion;
use crate::skeleton::Skeleton;
use eframe::egui;
use std::path::PathBuf;

/// What the user asked to export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportRequest {
    pub path: PathBuf,
    pub fps: f32,
    /// Seconds into the clip, from and to (inclusive of the frame at `to`).
    pub from: f32,
    pub to: f32,
    /// The root's travel over the ground taken away (`Clip::in_place`).
    pub in_place: bool,
    /// The range's best loop (`Clip::looped`).
    pub looped: bool,
}

/// The dialog's state, kept while it is open.
#[derive(Debug, Clone)]
pub struct ExportDialog {
    pub open: bool,
    pub format: Format,
    pub fps: f32,
    pub from: f32,
    pub to: f32,
    pub in_place: bool,
    pub looped: bool,
    pub path_text: String,
}

impl Default for ExportDialog {
    fn default() -> Self {
        Self {
            open: false,
            format: Format::ALL[0],
            fps: crate::sample::CLIP_FPS,
            from: 0.0,
            to: 0.0,
            in_place: false,
            looped: false,
            path_text: format!("clip.{}", Format::ALL[0].extension()),
        }
    }
}

impl ExportDialog {
    /// Opens the dialog on the whole clip of `duration` seconds, in place when the
    /// player shows it so (`in_place`): the file starts as the clip looks.
    pub fn show_for(&mut self, duration: f32, in_place: bool) {
        self.open = true;
        self.from = 0.0;
        self.to = duration;
        self.in_place = in_place;
    }

    /// Draws the dialog when open; returns the request when Export is pressed (the
    /// path given its format's extension where it has none), or an error for the
    /// status line.
    pub fn ui(
        &mut self,
        ctx: &egui::Context,
        duration: f32,
    ) -> Option<Result<ExportRequest, String>> {
        let mut request = None;
        let mut open = self.open;
        egui::Window::new("Export")
            .open(&mut open)
            .collapsible(false)
            .resizable(false)
            .show(ctx, |ui| {
                egui::Grid::new("export_form")
                    .num_columns(2)
                    .show(ui, |ui| {
                        ui.label("Format");
                        let before = self.format;
                        egui::ComboBox::from_id_salt("export_format")
                            .selected_text(self.format.label())
                            .show_ui(ui, |ui| {
                                for f in Format::ALL {
                                    ui.selectable_value(&mut self.format, f, f.label());
                                }
                            });
                        if self.format != before {
                            let path = PathBuf::from(&self.path_text);
                            self.path_text = path
                                .with_extension(self.format.extension())
                                .display()
                                .to_string();
                        }
                        ui.end_row();
                        ui.label("Frames per second");
                        ui.add(egui::DragValue::new(&mut self.fps).range(crate::sample::FPS_RANGE));
                        ui.end_row();
                        ui.label("From (s)");
                        ui.add(
                            egui::DragValue::new(&mut self.from)
                                .range(0.0..=duration)
                                .speed(0.05),
                        );
                        ui.end_row();
                        ui.label("To (s)");
                        ui.add(
                            egui::DragValue::new(&mut self.to)
                                .range(0.0..=duration)
                                .speed(0.05),
                        );
                        ui.end_row();
                        ui.label("In place");
                        ui.checkbox(&mut self.in_place, "")
                            .on_hover_text("Take the root's travel over the ground away");
                        ui.end_row();
                        ui.label("Loop");
                        ui.checkbox(&mut self.looped, "").on_hover_text(
                            "The stretch of at least half the range whose end flows best \
                             into its start, its end blended into it (a model of joint rotations)",
                        );
                        ui.end_row();
                        let label = ui.label("File");
                        let kind = PathKind::Save {
                            extension: self.format.extension(),
                        };
                        match path_field(ui, &label, &mut self.path_text, kind, 260.0) {
                            Some(PathEvent::Chosen(p)) => self.path_text = p.display().to_string(),
                            Some(PathEvent::NoDialog) => {
                                request = Some(Err(NO_DIALOG_MESSAGE.into()))
                            }
                            Some(PathEvent::Invalid(e)) => request = Some(Err(e)),
                            None => {}
                        }
                        ui.end_row();
                    });
                let valid = self.from < self.to && !self.path_text.trim().is_empty();
                if ui.add_enabled(valid, egui::Button::new("Export")).clicked() {
                    let mut path = PathBuf::from(self.path_text.trim());
                    if path.extension().is_none() {
                        path.set_extension(self.format.extension());
                    }
                    request = Some(Ok(ExportRequest {
                        path,
                        fps: self.fps,
                        from: self.from,
                        to: self.to,
                        in_place: self.in_place,
                        looped: self.looped,
                    }));
                }
            });
        self.open = open && !matches!(request, Some(Ok(_)));
        request
    }
}

/// The frames of `clip` (and of its rig's motion) from `from` to `to` seconds, both
/// ends' frames included.
pub fn cut(
    clip: &Clip,
    rig: Option<&(Skeleton, Motion)>,
    from: f32,
    to: f32,
) -> (Clip, Option<(Skeleton, Motion)>) {
    let frame = |seconds: f32| (seconds * clip.fps).round() as usize;
    clip.cut(rig, frame(from), frame(to))
}

/// The file of the clip named `name` beside the one exported to `path`: the name,
/// made safe for a file name, after the stem.
pub fn named_beside(path: &std::path::Path, name: &str) -> PathBuf {
    let safe: String = (name.chars())
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect();
    let stem = path
        .file_stem()
        .map_or("clip".into(), |s| s.to_string_lossy());
    let file = match path.extension() {
        Some(ext) => format!("{stem}-{safe}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{safe}"),
    };
    path.with_file_name(file)
}
