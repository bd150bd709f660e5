//! The studio window: state, persistence, layout, keyboard, and the screenshot mode.

use super::engine::{Generated, Model};
use super::{export_menu, latent_plot, mixer, player::Player, training::TrainingPanel};
use crate::clip::Clip;
use eframe::egui;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What the studio remembers between runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default)]
pub struct UiState {
    pub model_path: Option<PathBuf>,
    pub mix: Vec<f32>,
    pub blend: mixer::BlendState,
    pub seed: u64,
    pub frames: usize,
    pub length_in_seconds: bool,
    pub player: Player,
    pub data_folder: Option<PathBuf>,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            model_path: None,
            mix: Vec::new(),
            blend: mixer::BlendState { a: 0, b: 1, t: 0.5 },
            seed: 7,
            frames: 90,
            length_in_seconds: false,
            player: Player::default(),
            data_folder: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    Generate,
    Train,
}

/// How the studio starts.
#[derive(Debug, Clone, Default)]
pub struct StudioOptions {
    /// Open this checkpoint instead of the remembered or shipped one.
    pub model: Option<PathBuf>,
    /// Render a few frames, save a PNG of the window here and quit.
    pub screenshot: Option<PathBuf>,
    /// Ignore remembered state (tests, screenshots).
    pub fresh: bool,
}

pub struct StudioApp {
    pub state: UiState,
    pub tab: Tab,
    pub shipped: Vec<PathBuf>,
    pub model: Option<Model>,
    pub current: Option<Generated>,
    pub others: Vec<Vec<[f64; 2]>>,
    pub real: Option<Clip>,
    real_source: Option<super::real_clips::RealClips>,
    real_class: String,
    pub error: Option<String>,
    pub notice: Option<String>,
    pub training: TrainingPanel,
    dirty: bool,
    /// The other-seed paths no longer match the clip.
    others_stale: bool,
    screenshot: Option<(PathBuf, u32)>,
    screenshot_done: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

/// Checkpoints shipped in `assets/`, the first the default.
pub fn shipped_models() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let mut found: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "ckpt"))
                .collect()
        })
        .unwrap_or_default();
    // hdm05 first: it is the default model.
    found.sort_by_key(|p| (!p.to_string_lossy().contains("hdm05"), p.clone()));
    found
}

impl StudioApp {
    pub fn new(cc: &eframe::CreationContext<'_>, options: StudioOptions) -> Self {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            crate::render::skeleton_pass::install(rs);
        }
        let state = if options.fresh {
            UiState::default()
        } else {
            cc.storage
                .and_then(|s| eframe::get_value::<UiState>(s, eframe::APP_KEY))
                .unwrap_or_default()
        };
        let mut app = Self::with_state(state, options.screenshot.map(|p| (p, 0)));
        let path = options
            .model
            .or_else(|| app.state.model_path.clone().filter(|p| p.is_file()))
            .or_else(|| app.shipped.first().cloned());
        if let Some(path) = path {
            app.open_model(&path);
        }
        app
    }

    /// A studio with no window behind it (tests drive it through egui_kittest).
    pub fn with_state(state: UiState, screenshot: Option<(PathBuf, u32)>) -> Self {
        Self {
            state,
            tab: Tab::Generate,
            shipped: shipped_models(),
            model: None,
            current: None,
            others: Vec::new(),
            real: None,
            real_source: None,
            real_class: String::new(),
            error: None,
            notice: None,
            training: TrainingPanel::default(),
            dirty: true,
            others_stale: true,
            screenshot,
            screenshot_done: Default::default(),
        }
    }

    /// Opens a checkpoint. On failure the studio keeps the model it had.
    pub fn open_model(&mut self, path: &Path) {
        match Model::open(path) {
            Ok(model) => {
                let n = model.classes().len();
                // A remembered mix is kept only when it is one on this model's simplex
                // (a NaN weight once passed the sum test and jammed every clip).
                let mix = &self.state.mix;
                let on_simplex = mix.len() == n
                    && mix.iter().all(|w| w.is_finite() && *w >= 0.0)
                    && (mix.iter().sum::<f32>() - 1.0).abs() <= 1e-3;
                if !on_simplex {
                    self.state.mix = vec![0.0; n];
                    self.state.mix[0] = 1.0;
                }
                self.state.blend.a = self.state.blend.a.min(n - 1);
                self.state.blend.b = self.state.blend.b.min(n - 1);
                self.state.model_path = Some(path.to_path_buf());
                self.model = Some(model);
                self.error = None;
                self.dirty = true;
                self.refresh_real_clip();
            }
            Err(e) => self.error = Some(format!("Could not open {}: {e}", path.display())),
        }
    }

    /// Writes the current clip to `path` (what Export does with the file its dialog
    /// picked): a notice when written, else a visible error; nothing else changes.
    pub fn export_current(&mut self, path: &Path) {
        let (Some(g), Some(model)) = (&self.current, &self.model) else {
            return;
        };
        match export_menu::write(path, &g.clip, model.rest_offsets()) {
            Ok(m) => {
                self.error = None;
                self.notice = Some(m);
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Takes `folder` as the data set folder (what the Train tab's Choose... does with
    /// the folder picked): its real clips stand beside the generated ones. A folder
    /// that does not load (no clips, mixed skeletons, unreadable files) is a visible
    /// error, and the folder and clips the studio had stay.
    pub fn choose_data_folder(&mut self, folder: &Path) {
        match super::real_clips::RealClips::load(folder) {
            Ok(source) => {
                self.state.data_folder = Some(folder.to_path_buf());
                self.real_source = Some(source);
                self.real_class.clear();
                self.refresh_real_clip();
            }
            Err(e) => self.error = Some(format!("Data set folder: {e}")),
        }
    }

    pub fn reseed(&mut self) {
        // A new seed that is easy to read and type back.
        self.state.seed = (self
            .state
            .seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407)
            >> 40)
            % 100_000;
        self.dirty = true;
    }

    pub fn mark_dirty(&mut self) {
        self.dirty = true;
    }

    /// Regenerates the clip when an input changed; the old clip stays on failure.
    ///
    /// While a slider is held (`pointer_down`), only the clip itself is regenerated;
    /// the faint other-seed paths of the latent plot follow when it is let go, so a
    /// drag costs one generation per frame instead of five.
    pub fn regenerate_if_needed(&mut self, pointer_down: bool) {
        let frames = self
            .state
            .frames
            .clamp(crate::sample::MIN_FRAMES, crate::sample::MAX_FRAMES);
        if self.others_stale
            && !pointer_down
            && let Some(model) = &self.model
        {
            let seeds: Vec<u64> = (1..=4)
                .map(|k| self.state.seed.wrapping_add(k * 7919))
                .collect();
            self.others = model.other_paths(&self.state.mix, frames, &seeds);
            self.others_stale = false;
        }
        if !self.dirty {
            return;
        }
        self.dirty = false;
        let Some(model) = &self.model else { return };
        match model.generate(&self.state.mix, frames, self.state.seed) {
            Ok(g) => {
                self.others_stale = true;
                if self.state.player.frame(&g.clip) + 1 >= g.clip.frames()
                    && !self.state.player.playing
                {
                    self.state.player.time = 0.0;
                }
                self.current = Some(g);
                self.refresh_real_clip();
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// A real test clip of the mix's main class, from the data folder, if one is set.
    fn refresh_real_clip(&mut self) {
        let (Some(model), Some(folder)) = (&self.model, &self.state.data_folder) else {
            self.real = None;
            return;
        };
        let main = self
            .state
            .mix
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let class = model.classes().get(main).cloned().unwrap_or_default();
        if self
            .real_source
            .as_ref()
            .is_none_or(|s| &s.folder != folder)
        {
            // Loading parses (or reads the cache of) the whole data set: only when
            // the folder changes, never on a slider move.
            match super::real_clips::RealClips::load(folder) {
                Ok(source) => self.real_source = Some(source),
                Err(e) => {
                    self.error = Some(format!("Real clips: {e}"));
                    self.state.data_folder = None;
                    self.real_source = None;
                    self.real = None;
                    return;
                }
            }
            self.real_class.clear();
        }
        if class != self.real_class {
            self.real = self.real_source.as_ref().and_then(|s| s.clip_for(&class));
            self.real_class = class;
        }
    }

    fn keyboard(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (space, r, left, right) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::Space),
                i.key_pressed(egui::Key::R),
                i.key_pressed(egui::Key::ArrowLeft),
                i.key_pressed(egui::Key::ArrowRight),
            )
        });
        if space {
            self.state.player.playing = !self.state.player.playing;
        }
        if r {
            self.reseed();
        }
        if let Some(g) = &self.current {
            if left {
                self.state.player.step(&g.clip, -1);
            }
            if right {
                self.state.player.step(&g.clip, 1);
            }
        }
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("motion-studio");
            ui.separator();
            ui.selectable_value(&mut self.tab, Tab::Generate, "Generate");
            ui.selectable_value(&mut self.tab, Tab::Train, "Train");
            ui.separator();
            let current = self
                .model
                .as_ref()
                .map_or("no model".to_string(), |m| m.name.clone());
            let mut pick: Option<PathBuf> = None;
            egui::ComboBox::from_id_salt("model")
                .selected_text(current)
                .width(180.0)
                .show_ui(ui, |ui| {
                    for p in &self.shipped {
                        let name = p
                            .file_stem()
                            .map(|s| s.to_string_lossy().into_owned())
                            .unwrap_or_default();
                        if ui.selectable_label(false, name).clicked() {
                            pick = Some(p.clone());
                        }
                    }
                    if self.shipped.is_empty() {
                        ui.label("no models in assets/");
                    }
                });
            if ui.button("Open checkpoint...").clicked()
                && let Some(p) = rfd::FileDialog::new()
                    .add_filter("checkpoint", &["ckpt"])
                    .pick_file()
            {
                pick = Some(p);
            }
            if let Some(p) = pick {
                self.open_model(&p);
            }
            if self.current.is_some() && self.model.is_some() {
                ui.separator();
                if let Some(path) = export_menu::ui(ui) {
                    self.export_current(&path);
                }
            }
        });
    }

    fn generate_controls(&mut self, ui: &mut egui::Ui) {
        let Some(model) = &self.model else {
            ui.label("No model yet: open a checkpoint (top bar) or train one in the Train tab.");
            return;
        };
        let classes = model.classes().to_vec();
        let fps = model.fps();
        if mixer::ui(ui, &classes, &mut self.state.mix, &mut self.state.blend) {
            self.dirty = true;
        }
        ui.separator();
        ui.heading("Clip");
        ui.horizontal(|ui| {
            ui.label("Seed");
            if ui.add(egui::DragValue::new(&mut self.state.seed)).changed() {
                self.dirty = true;
            }
            if ui.button("Reseed").on_hover_text("R").clicked() {
                self.reseed();
            }
        });
        ui.horizontal(|ui| {
            ui.label("Length");
            let (lo, hi) = (crate::sample::MIN_FRAMES, crate::sample::MAX_FRAMES);
            let changed = if self.state.length_in_seconds {
                let mut secs = self.state.frames as f32 / fps;
                let r = ui.add(
                    egui::DragValue::new(&mut secs)
                        .range(lo as f32 / fps..=hi as f32 / fps)
                        .speed(0.05)
                        .suffix(" s"),
                );
                if r.changed() {
                    self.state.frames = (secs * fps).round() as usize;
                }
                r.changed()
            } else {
                ui.add(
                    egui::DragValue::new(&mut self.state.frames)
                        .range(lo..=hi)
                        .suffix(" frames"),
                )
                .changed()
            };
            if changed {
                self.dirty = true;
            }
            ui.checkbox(&mut self.state.length_in_seconds, "in seconds");
        });
    }
}

impl eframe::App for StudioApp {
    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.state);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = &ui.ctx().clone();
        self.keyboard(ctx);
        if let Some(path) = self.training.poll(ctx) {
            self.open_model(&path);
        }
        let pointer_down = ctx.input(|i| i.pointer.any_down());
        self.regenerate_if_needed(pointer_down);
        if let Some(g) = &self.current {
            let dt = ctx.input(|i| i.stable_dt).min(0.1);
            self.state.player.advance(&g.clip, dt);
        }

        egui::Panel::top("top").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("status").show(ui, |ui| {
            ui.horizontal(|ui| {
                if let Some(e) = &self.error {
                    // The button first and the message wrapped: a long message (two
                    // skeletons' joint lists) pushed both past the window's edge.
                    let dismiss = ui.small_button("dismiss").clicked();
                    let text = egui::RichText::new(e).color(egui::Color32::from_rgb(248, 113, 113));
                    ui.add(egui::Label::new(text).wrap());
                    if dismiss {
                        self.error = None;
                    }
                } else if let Some(n) = &self.notice {
                    ui.label(n);
                } else {
                    ui.label("Space: play/pause | R: reseed | Left/Right: step | drag: orbit | right-drag: pan | scroll: zoom");
                }
            });
        });
        match self.tab {
            Tab::Generate => {
                egui::Panel::left("controls")
                    .resizable(true)
                    .default_size(330.0)
                    .show(ui, |ui| {
                        egui::ScrollArea::vertical().show(ui, |ui| self.generate_controls(ui));
                    });
                egui::Panel::right("latent")
                    .resizable(true)
                    .default_size(300.0)
                    .show(ui, |ui| {
                        let frame = self
                            .current
                            .as_ref()
                            .map_or(0, |g| self.state.player.frame(&g.clip));
                        let path = self
                            .current
                            .as_ref()
                            .map(|g| g.latent_2d.as_slice())
                            .unwrap_or(&[]);
                        latent_plot::ui(ui, path, &self.others, frame);
                    });
                // Disjoint borrows: the player changes while the clip is only read,
                // so the clip is not copied on every frame.
                let (current, real, player) = (&self.current, &self.real, &mut self.state.player);
                egui::CentralPanel::default().show(ui, |ui| {
                    if let Some(g) = current {
                        egui::Panel::bottom("timeline").show(ui, |ui| {
                            player.timeline_ui(ui, &g.clip, real.is_some());
                        });
                        player.view_ui(ui, &g.clip, real.as_ref());
                    } else {
                        ui.centered_and_justified(|ui| ui.label("No clip yet."));
                    }
                });
            }
            Tab::Train => {
                egui::CentralPanel::default().show(ui, |ui| {
                    if let Some(folder) = self.training.ui(ui, self.state.data_folder.as_deref()) {
                        self.choose_data_folder(&folder);
                    }
                });
            }
        }

        // An input changed during this frame: show its clip on the next one.
        if self.dirty
            || self.others_stale
            || self.state.player.playing
            || self.training.is_running()
        {
            ctx.request_repaint();
        }
        self.screenshot_step(ctx);
    }
}

impl StudioApp {
    /// Screenshot mode: let a few frames render, ask for a screenshot, save it from
    /// the callback, then close the window.
    fn screenshot_step(&mut self, ctx: &egui::Context) {
        let Some((path, frames)) = &mut self.screenshot else {
            return;
        };
        *frames += 1;
        ctx.request_repaint();
        if *frames == 10 {
            let path = path.clone();
            let done = self.screenshot_done.clone();
            let repaint = ctx.clone();
            let callback = egui::ScreenshotCallback::new(move |image| {
                match save_png(&path, &image) {
                    Ok(()) => eprintln!("saved {}", path.display()),
                    Err(e) => eprintln!("error: screenshot not saved: {e}"),
                }
                done.store(true, std::sync::atomic::Ordering::SeqCst);
                repaint.request_repaint();
            });
            ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(callback));
        }
        if self
            .screenshot_done
            .load(std::sync::atomic::Ordering::SeqCst)
        {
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
    crate::error::write_atomic(path, png.get_ref()).map_err(|e| e.to_string())
}
