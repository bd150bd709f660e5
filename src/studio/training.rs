//! The Train tab: pick a data set folder and a config, start, pause, stop; live
//! charts of every loss (smoothed or not, on a log scale or not, stage 1's end
//! marked); a preview clip of each checkpoint (a fixed seed, the current mix) playing
//! beside them; progress and ETA; swap the player's model for the latest checkpoint
//! while training goes on. Training runs on the training API's own thread, each
//! preview on a short thread of its own; a failure shows here and the studio carries
//! on.

use super::engine;
use super::path_field::{NO_DIALOG_MESSAGE, PathEvent, PathKind, path_field};
use super::player::Player;
use crate::clip::Clip;
use crate::device::{DeviceName, DeviceSet};
use crate::train::session::{TrainEvent, TrainRequest, TrainingSession};
use eframe::egui;
use egui_plot::{Legend, Line, Plot, PlotPoints, VLine};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

/// The preview's seed and length (3 s at the studio's rate).
pub const PREVIEW_SEED: u64 = 1;
const PREVIEW_FRAMES: usize = 90;

/// The clip of one checkpoint, for the preview.
pub struct Preview {
    /// The step of the checkpoint it came from.
    pub step: usize,
    pub clip: Clip,
}

#[derive(Default)]
pub struct TrainingPanel {
    pub config: Option<PathBuf>,
    pub steps: usize,
    /// The device picked in the form; `None`: the config's (the CPU if it names none).
    pub device: Option<DeviceName>,
    /// The devices this machine offers, listed when the picker first opens.
    devices: Option<Vec<(DeviceName, String)>>,
    pub out_dir: Option<PathBuf>,
    session: Option<TrainingSession>,
    /// Loss name -> (step, value) points.
    pub history: BTreeMap<String, Vec<[f64; 2]>>,
    pub progress: Option<(usize, usize, f64)>,
    pub stage: String,
    pub latest_checkpoint: Option<PathBuf>,
    pub status: Option<Result<String, String>>,
    use_latest: bool,
    /// The path fields' text, and the folder the first shows (to follow a folder
    /// chosen elsewhere: dropped on the window, or the open model's).
    pub folder_text: String,
    shown_folder: Option<PathBuf>,
    pub config_text: String,
    /// The latest checkpoint's preview clip and its player; the one being made, and
    /// the checkpoint that came in meanwhile (made next).
    pub preview: Option<Preview>,
    pub preview_player: Player,
    making: Option<mpsc::Receiver<Result<Preview, String>>>,
    queued: Option<(PathBuf, usize)>,
    /// The mixture previews use (the Generate tab's).
    pub mix: Vec<f32>,
    /// Chart options: exponential smoothing (0: none) and a log10 scale.
    pub smoothing: f32,
    pub log_scale: bool,
}

/// What the Train tab's form did this frame.
#[derive(Debug, Default)]
pub struct FormEvents {
    /// A data set folder typed or picked.
    pub folder: Option<PathBuf>,
    /// A path that is not what its field wants, or no dialog: for the status line.
    pub error: Option<String>,
}

/// The device picker's choice that leaves the device to the config.
const CONFIG_DEVICE: &str = "as the config says (CPU if it says none)";

/// A config is a TOML file.
const CONFIG: PathKind = PathKind::File {
    label: "toml",
    extensions: &["toml"],
};

impl TrainingPanel {
    pub fn is_running(&self) -> bool {
        self.session.as_ref().is_some_and(|s| !s.is_finished())
    }

    /// Starts a run (also what the Start button does).
    pub fn start(&mut self, data: &Path) {
        let out = self.out_dir.clone().unwrap_or_else(fresh_run_dir);
        let request = TrainRequest {
            data: data.to_path_buf(),
            out,
            config: self.config.clone(),
            steps: (self.steps > 0).then_some(self.steps),
            seed: None,
            resume: false,
            device: self.device.map(DeviceSet::one),
        };
        let status = format!("Training into {}", request.out.display());
        self.attach(TrainingSession::start(request), status);
    }

    /// Follows a session started elsewhere (`start`, or a test's stand-in run) in
    /// place of the last one.
    pub fn attach(&mut self, session: TrainingSession, status: String) {
        self.history.clear();
        self.progress = None;
        self.latest_checkpoint = None;
        self.preview = None;
        self.queued = None;
        self.status = Some(Ok(status));
        self.session = Some(session);
    }

    pub fn stop(&mut self) {
        if let Some(s) = &self.session {
            s.cancel();
        }
    }

    pub fn toggle_pause(&mut self) {
        if let Some(s) = &self.session {
            if s.is_paused() { s.resume() } else { s.pause() }
        }
    }

    /// Reads the run's events. Returns a checkpoint to open when the user asked for
    /// the latest one.
    pub fn poll(&mut self, ctx: &egui::Context) -> Option<PathBuf> {
        let session = self.session.as_ref()?;
        let mut any = false;
        for event in session.events() {
            any = true;
            match event {
                TrainEvent::Progress {
                    step,
                    total,
                    stage,
                    losses,
                    elapsed,
                } => {
                    for (name, value) in losses {
                        self.history
                            .entry(format!("{stage}/{name}"))
                            .or_default()
                            .push([step as f64, value as f64]);
                    }
                    self.stage = stage;
                    self.progress = Some((step, total, elapsed));
                }
                TrainEvent::Checkpoint { path, step } => {
                    self.status =
                        Some(Ok(format!("Checkpoint at step {step}: {}", path.display())));
                    self.queued = Some((path.clone(), step));
                    self.latest_checkpoint = Some(path);
                }
                TrainEvent::Finished { checkpoint } => {
                    self.status = Some(Ok(format!("Finished: {}", checkpoint.display())));
                    self.latest_checkpoint = Some(checkpoint);
                }
                TrainEvent::Cancelled => self.status = Some(Ok("Stopped.".into())),
                TrainEvent::Failed(e) => self.status = Some(Err(format!("Training failed: {e}"))),
                TrainEvent::Started { .. } => {}
            }
        }
        any |= self.refresh_preview();
        if any {
            ctx.request_repaint();
        }
        if self.use_latest {
            self.use_latest = false;
            return self.latest_checkpoint.clone();
        }
        None
    }

    /// Takes a finished preview, and starts the queued one when none is being made
    /// (previews of checkpoints that came in meanwhile are skipped for the latest).
    /// Whether anything changed.
    fn refresh_preview(&mut self) -> bool {
        let mut changed = false;
        if let Some(rx) = &self.making {
            match rx.try_recv() {
                Ok(Ok(preview)) => {
                    if self.preview.is_none() {
                        self.preview_player.playing = true;
                    }
                    self.preview = Some(preview);
                    self.making = None;
                    changed = true;
                }
                Ok(Err(e)) => {
                    self.status = Some(Err(format!("Preview: {e}")));
                    self.making = None;
                    changed = true;
                }
                Err(mpsc::TryRecvError::Empty) => {}
                Err(mpsc::TryRecvError::Disconnected) => self.making = None,
            }
        }
        if self.making.is_none()
            && let Some((path, step)) = self.queued.take()
        {
            let (tx, rx) = mpsc::channel();
            let mix = self.mix.clone();
            std::thread::spawn(move || {
                let clip = engine::preview(&path, &mix, PREVIEW_FRAMES, PREVIEW_SEED);
                let _ = tx.send(clip.map(|clip| Preview { step, clip }));
            });
            self.making = Some(rx);
        }
        changed
    }

    /// The device combo box. wgpu's adapters are listed when it first opens, not
    /// before: listing them starts the graphics driver.
    fn device_picker(&mut self, ui: &mut egui::Ui) {
        let shown = self
            .device
            .map_or(CONFIG_DEVICE.to_string(), |d| d.to_string());
        egui::ComboBox::from_id_salt("train_device")
            .selected_text(shown)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut self.device, None, CONFIG_DEVICE);
                let devices = self.devices.get_or_insert_with(crate::device::available);
                for (name, description) in devices.iter() {
                    ui.selectable_value(&mut self.device, Some(*name), name.to_string())
                        .on_hover_text(description.as_str());
                }
            });
    }

    /// Whether a preview is on its way (the studio keeps repainting to collect it).
    pub fn preview_pending(&self) -> bool {
        self.making.is_some() || self.queued.is_some()
    }

    /// Draws the tab: the data set folder and config fields, the run's buttons, its
    /// progress and loss charts.
    pub fn ui(&mut self, ui: &mut egui::Ui, folder: Option<&Path>) -> FormEvents {
        let mut events = FormEvents::default();
        if folder != self.shown_folder.as_deref() {
            self.shown_folder = folder.map(Path::to_path_buf);
            self.folder_text = folder.map_or(String::new(), |f| f.display().to_string());
        }
        ui.heading("Train a model");
        egui::Grid::new("train_form").num_columns(2).show(ui, |ui| {
            let label = ui.label("Data set folder");
            match path_field(ui, &label, &mut self.folder_text, PathKind::Folder, 360.0) {
                Some(PathEvent::Chosen(f)) => events.folder = Some(f),
                Some(PathEvent::Invalid(e)) => events.error = Some(format!("Data set folder: {e}")),
                Some(PathEvent::NoDialog) => events.error = Some(NO_DIALOG_MESSAGE.into()),
                None => {}
            }
            ui.end_row();
            let label = ui.label("Config (TOML)");
            ui.horizontal(|ui| {
                match path_field(ui, &label, &mut self.config_text, CONFIG, 360.0) {
                    Some(PathEvent::Chosen(f)) => self.config = Some(f),
                    Some(PathEvent::Invalid(e)) => events.error = Some(format!("Config: {e}")),
                    Some(PathEvent::NoDialog) => events.error = Some(NO_DIALOG_MESSAGE.into()),
                    None => {}
                }
                if self.config.is_none() {
                    ui.weak("defaults");
                } else if ui.small_button("clear").clicked() {
                    self.config = None;
                    self.config_text.clear();
                }
            });
            ui.end_row();
            ui.label("Steps (0: the config's)");
            ui.add(egui::DragValue::new(&mut self.steps).range(0..=1_000_000));
            ui.end_row();
            ui.label("Device");
            self.device_picker(ui);
            ui.end_row();
        });
        ui.horizontal(|ui| {
            let running = self.is_running();
            let data = events.folder.as_deref().or(folder);
            if ui
                .add_enabled(!running && data.is_some(), egui::Button::new("Start"))
                .clicked()
                && let Some(d) = data
            {
                self.start(d);
            }
            let paused = self.session.as_ref().is_some_and(|s| s.is_paused());
            if ui
                .add_enabled(
                    running,
                    egui::Button::new(if paused { "Resume" } else { "Pause" }),
                )
                .clicked()
            {
                self.toggle_pause();
            }
            if ui.add_enabled(running, egui::Button::new("Stop")).clicked() {
                self.stop();
            }
            if ui
                .add_enabled(
                    self.latest_checkpoint.is_some(),
                    egui::Button::new("Use latest checkpoint"),
                )
                .on_hover_text("Open it in the player; training goes on")
                .clicked()
            {
                self.use_latest = true;
            }
        });
        if let Some((step, total, elapsed)) = self.progress {
            let fraction = step as f32 / total.max(1) as f32;
            let eta = if step > 0 {
                elapsed / step as f64 * (total - step) as f64
            } else {
                0.0
            };
            ui.add(egui::ProgressBar::new(fraction).text(format!(
                "{} step {step}/{total}, {:.0} s elapsed, ETA {:.0} s",
                self.stage, elapsed, eta
            )));
        }
        match &self.status {
            Some(Ok(s)) => {
                ui.label(s);
            }
            Some(Err(e)) => {
                ui.colored_label(egui::Color32::from_rgb(248, 113, 113), e);
            }
            None => {}
        }
        ui.separator();
        ui.horizontal(|ui| {
            ui.label("Smoothing");
            ui.add(egui::Slider::new(&mut self.smoothing, 0.0..=0.99).fixed_decimals(2));
            ui.checkbox(&mut self.log_scale, "Log scale (log10 |value|)");
        });
        let height = ui.available_height().max(150.0);
        ui.horizontal_top(|ui| {
            let charts = match &self.preview {
                Some(_) => (ui.available_width() * 0.6).max(200.0),
                None => ui.available_width(),
            };
            ui.allocate_ui(egui::vec2(charts, height), |ui| self.charts(ui, height));
            if let Some(preview) = &self.preview {
                ui.vertical(|ui| {
                    ui.label(format!(
                        "Preview of step {} (seed {PREVIEW_SEED}, the Generate tab's mix)",
                        preview.step
                    ));
                    let dt = ui.input(|i| i.stable_dt).min(0.1);
                    self.preview_player.advance(&preview.clip, dt);
                    self.preview_player.view_ui(ui, &preview.clip, None, &[]);
                    ui.ctx().request_repaint();
                });
            }
        });
        events
    }

    /// The loss charts, as the options say, with a line where stage 1 ended.
    fn charts(&self, ui: &mut egui::Ui, height: f32) {
        let stage1_end = (self.history.iter())
            .filter(|(name, _)| name.starts_with("stage1/"))
            .filter_map(|(_, points)| points.last().map(|p| p[0]))
            .fold(None, |end: Option<f64>, s| {
                Some(end.map_or(s, |e| e.max(s)))
            });
        let stage2 = self.history.keys().any(|n| n.starts_with("stage2/"));
        Plot::new("losses")
            .legend(Legend::default())
            .height(height)
            .show(ui, |plot| {
                for (name, points) in &self.history {
                    let shown = chart_points(points, self.smoothing, self.log_scale);
                    plot.line(Line::new(name.clone(), PlotPoints::from(shown)));
                }
                if let (Some(end), true) = (stage1_end, stage2) {
                    plot.vline(VLine::new("stage 1 ends", end).color(egui::Color32::GRAY));
                }
            });
    }
}

/// A loss curve as charted: exponentially smoothed with weight `smoothing` on the past
/// (0: as logged), then log10 of its magnitude if asked (losses may be negative, as
/// the critic's are).
pub fn chart_points(points: &[[f64; 2]], smoothing: f32, log: bool) -> Vec<[f64; 2]> {
    let a = smoothing.clamp(0.0, 0.999) as f64;
    let mut state: Option<f64> = None;
    points
        .iter()
        .map(|&[step, value]| {
            let smooth = state.map_or(value, |s| a * s + (1.0 - a) * value);
            state = Some(smooth);
            let shown = if log {
                smooth.abs().max(1e-12).log10()
            } else {
                smooth
            };
            [step, shown]
        })
        .collect()
}

/// A run folder no run has used: a run refuses a folder that holds a checkpoint, and
/// two runs can start within the same second.
fn fresh_run_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let runs = std::env::temp_dir().join("motion-studio-runs");
    (1..)
        .map(|k| match k {
            1 => runs.join(format!("run-{secs}")),
            k => runs.join(format!("run-{secs}-{k}")),
        })
        .find(|p| !p.exists())
        .expect("some name is free")
}

#[cfg(test)]
mod tests {
    use super::chart_points;
    #[test]
    fn loss_charts_smooth_and_take_logs_as_asked() {
        let points = [[1.0, 10.0], [2.0, -100.0], [3.0, 10.0]];
        assert_eq!(chart_points(&points, 0.0, false), points.to_vec());
        let smooth = chart_points(&points, 0.5, false);
        assert_eq!(smooth[1], [2.0, -45.0]);
        assert_eq!(smooth[2], [3.0, -17.5]);
        let log = chart_points(&points, 0.0, true);
        assert_eq!(log[1], [2.0, 2.0], "log10 of the magnitude");
    }
}
