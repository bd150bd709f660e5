//! A file or folder chosen by typing its path or through the system's dialog: a text
//! field with a Choose... button beside it. Where no dialog can open (a plain X
//! server without a desktop portal or zenity), the button says so and the field
//! still takes the path.

use eframe::egui;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What the field chooses.
#[derive(Debug, Clone, Copy)]
pub enum PathKind {
    /// An existing folder.
    Folder,
    /// An existing file with one of these extensions (the dialog's filter).
    File {
        label: &'static str,
        extensions: &'static [&'static str],
    },
    /// A file to write, of this extension (the save dialog's filter).
    Save { extension: &'static str },
}

/// What happened in the field this frame.
#[derive(Debug, Clone, PartialEq)]
pub enum PathEvent {
    /// A path was typed (Enter) or picked in the dialog, and it is a `kind`.
    Chosen(PathBuf),
    /// A typed path is not a `kind`: the message says why.
    Invalid(String),
    /// No dialog opened.
    NoDialog,
}

/// A dialog that returns within this long never opened: no one cancels that fast.
const NO_DIALOG: Duration = Duration::from_millis(250);

/// The message for [`PathEvent::NoDialog`].
pub const NO_DIALOG_MESSAGE: &str = "No file dialog could open here (no desktop portal or \
     zenity): type the path in the field beside the button and press Enter";

/// Draws the field and its button on one row; `text` is the field's contents, kept by
/// the caller between frames, and `label` the label that names the field (for
/// screen readers and tests).
pub fn path_field(
    ui: &mut egui::Ui,
    label: &egui::Response,
    text: &mut String,
    kind: PathKind,
    width: f32,
) -> Option<PathEvent> {
    let mut event = None;
    ui.horizontal(|ui| {
        let hint = match kind {
            PathKind::Folder => "type a folder's path",
            PathKind::File { .. } | PathKind::Save { .. } => "type a file's path",
        };
        let field = ui
            .add(
                egui::TextEdit::singleline(text)
                    .hint_text(hint)
                    .desired_width(width),
            )
            .labelled_by(label.id);
        if field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) {
            event = Some(check(text.trim(), kind));
        }
        if ui.button("Choose...").clicked() {
            let started = Instant::now();
            let picked = match kind {
                PathKind::Folder => rfd::FileDialog::new().pick_folder(),
                PathKind::File { label, extensions } => rfd::FileDialog::new()
                    .add_filter(label, extensions)
                    .pick_file(),
                PathKind::Save { extension } => rfd::FileDialog::new()
                    .set_file_name(format!("clip.{extension}"))
                    .add_filter(extension, &[extension])
                    .save_file(),
            };
            event = match picked {
                Some(path) => {
                    *text = path.display().to_string();
                    Some(PathEvent::Chosen(path))
                }
                None if started.elapsed() < NO_DIALOG => Some(PathEvent::NoDialog),
                None => None,
            };
        }
    });
    event
}

/// Whether `text` names a `kind`: the path, or why not.
pub fn check(text: &str, kind: PathKind) -> PathEvent {
    if text.is_empty() {
        return PathEvent::Invalid("type a path first".into());
    }
    let path = PathBuf::from(text);
    let missing = |what: &str| match path.exists() {
        true => format!("is not a {what}"),
        false => format!("no such {what}"),
    };
    let problem = match kind {
        PathKind::Folder => (!path.is_dir()).then(|| missing("folder")),
        // Writing it says what is wrong with it, if anything.
        PathKind::Save { .. } => None,
        PathKind::File { .. } if !path.is_file() => Some(missing("file")),
        PathKind::File { extensions, .. } => {
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
            (!extensions.contains(&ext))
                .then(|| format!("expected a .{} file", extensions.join(" or .")))
        }
    };
    match problem {
        None => PathEvent::Chosen(path),
        Some(problem) => PathEvent::Invalid(format!("{text}: {problem}")),
    }
}
