//! The studio window: its parts, what happens on a change, and the layout of the
//! panels. What it remembers is in `state`, the keys in `keys`, the screenshot mode
//! in `screenshot`.

use super::engine::{Generated, Model};
use super::export_dialog::{self, ExportDialog, ExportRequest};
use super::path_field::{NO_DIALOG_MESSAGE, PathEvent, PathKind, path_field};
use super::player::Beside;
use super::real_clips::RealClipPicker;
use super::screenshot::Screenshot;
use super::state::{StudioOptions, Tab, UiState, shipped_models};
use super::{export_menu, latent_plot, mixer, training::TrainingPanel};

/// What the top bar's Open field takes.
const CHECKPOINT: PathKind = PathKind::File {
    label: "checkpoint",
    extensions: &["ckpt"],
};
use crate::clip::Clip;
use eframe::egui;
use std::path::{Path, PathBuf};

pub struct StudioApp {
    pub state: UiState,
    pub tab: Tab,
    pub shipped: Vec<PathBuf>,
    pub model: Option<Model>,
    pub current: Option<Generated>,
    pub others: Vec<Vec<[f64; 2]>>,
    pub real: Option<Clip>,
    /// The clips beside the generated one (`Player::beside`), named, and the mode
    /// they were made for.
    pub beside: Vec<(String, Generated)>,
    beside_for: Beside,
    real_clips: RealClipPicker,
    pub error: Option<String>,
    pub notice: Option<String>,
    pub training: TrainingPanel,
    /// The top bar's Open field.
    pub model_text: String,
    pub export_dialog: ExportDialog,
    dirty: bool,
    /// The other-seed paths no longer match the clip.
    others_stale: bool,
    /// The clip shown is a drag's preview: the exact one is made when it ends.
    previewed: bool,
    screenshot: Option<Screenshot>,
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
        let mut app = Self::with_state(state, options.screenshot);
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
    pub fn with_state(state: UiState, screenshot: Option<PathBuf>) -> Self {
        Self {
            state,
            tab: Tab::Generate,
            shipped: shipped_models(),
            model: None,
            current: None,
            others: Vec::new(),
            real: None,
            beside: Vec::new(),
            beside_for: Beside::Nothing,
            real_clips: RealClipPicker::default(),
            error: None,
            notice: None,
            training: TrainingPanel::default(),
            model_text: String::new(),
            export_dialog: ExportDialog::default(),
            dirty: true,
            others_stale: true,
            previewed: false,
            screenshot: screenshot.map(Screenshot::new),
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
                // Part mixtures of another model (or of a position model) do not apply.
                if !model.mixes_by_part() || self.state.parts.values().any(|m| m.len() != n) {
                    self.state.parts.clear();
                    self.state.editing = None;
                }
                // So do keys of another model's classes.
                if self.state.strip.keys.iter().any(|k| k.mix.len() != n) {
                    self.state.strip = Default::default();
                }
                self.state.blend.a = self.state.blend.a.min(n - 1);
                self.state.blend.b = self.state.blend.b.min(n - 1);
                self.state.model_path = Some(path.to_path_buf());
                self.model_text = path.display().to_string();
                self.model = Some(model);
                self.error = None;
                self.dirty = true;
                self.refresh_real_clip();
            }
            Err(e) => self.error = Some(format!("Could not open {}: {e}", path.display())),
        }
    }

    /// Writes the whole current clip to `path` as it plays (in place when the player
    /// shows it so): a notice when written, else a visible error; nothing else
    /// changes.
    pub fn export_current(&mut self, path: &Path) {
        let Some(g) = &self.current else { return };
        let request = ExportRequest {
            path: path.to_path_buf(),
            fps: g.clip.fps,
            from: 0.0,
            to: g.clip.frames() as f32 / g.clip.fps,
            in_place: self.state.player.in_place,
            looped: false,
        };
        self.export(&request);
    }

    /// What the Export dialog asks: the current clip (made anew at another frame rate,
    /// with the same seed, mixtures and keys), cut to the time range, written in the
    /// format of the path's extension; with clips beside it, one more file for each,
    /// named after it (`clip-seed-8.bvh`, `clip-walk.bvh`).
    pub fn export(&mut self, request: &ExportRequest) {
        let (Some(g), Some(model)) = (&self.current, &self.model) else {
            return;
        };
        let same_rate = (request.fps - g.clip.fps).abs() < 1e-3;
        let frames = (g.clip.frames() as f32 / g.clip.fps * request.fps).round() as usize;
        let made = if same_rate {
            Ok((g.clone(), self.beside.clone()))
        } else {
            let parts = self.part_mixes();
            let body = self.state.strip.timeline(&self.state.mix);
            (model.generate_at(&body, &parts, frames, request.fps, self.state.seed))
                .and_then(|g| Ok((g, self.beside_clips(request.fps, frames)?)))
        };
        let (main, beside) = match made {
            Ok(made) => made,
            Err(e) => {
                self.error = Some(format!("Export failed: {e}"));
                return;
            }
        };
        let mut files = vec![(request.path.clone(), main)];
        for (name, g) in beside {
            files.push((export_dialog::named_beside(&request.path, &name), g));
        }
        let mut written = Vec::new();
        for (path, g) in &files {
            let (clip, rig) = export_dialog::cut(&g.clip, g.rig.as_ref(), request.from, request.to);
            let options = crate::export::ExportOptions {
                rest: model.rest_offsets(),
                rig,
                in_place: request.in_place,
                looped: request.looped,
                ..Default::default()
            };
            match export_menu::write(path, &clip, &options) {
                Ok(m) => written.push(m),
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            }
        }
        self.error = None;
        self.notice = Some(match written.len() {
            1 => written.remove(0),
            n => format!("{} (and {} clips beside it)", written[0], n - 1),
        });
    }

    /// Takes `folder` as the data set folder (what the Train tab's Choose... does with
    /// the folder picked): its real clips stand beside the generated ones. A folder
    /// that does not load (no clips, mixed skeletons, unreadable files) is a visible
    /// error, and the folder and clips the studio had stay.
    pub fn choose_data_folder(&mut self, folder: &Path) {
        match super::real_clips::RealClips::load(folder) {
            Ok(source) => {
                self.state.data_folder = Some(folder.to_path_buf());
                self.real_clips.set_source(source);
                self.refresh_real_clip();
            }
            Err(e) => self.error = Some(format!("Data set folder: {e}")),
        }
    }

    /// The body parts that follow a mixture of their own, as the engine takes them.
    fn part_mixes(&self) -> Vec<(crate::dataset::parts::BodyPart, Vec<f32>)> {
        (self.state.parts.iter())
            .map(|(part, mix)| (*part, mix.clone()))
            .collect()
    }

    /// What a file or folder dropped on the window does: a checkpoint opens, a folder
    /// becomes the data set folder (the Train tab's, and the real clips'); anything
    /// else is a visible error.
    pub fn open_dropped(&mut self, path: &Path) {
        if path.is_dir() {
            self.choose_data_folder(path);
        } else if path.extension().is_some_and(|e| e == "ckpt") {
            self.open_model(path);
        } else {
            self.error = Some(format!(
                "Dropped {}: drop a .ckpt checkpoint to open it, or a data set folder",
                path.display()
            ));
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
    /// While a slider is held (`pointer_down`), only the clip itself is regenerated,
    /// by the model's half-precision preview ([`Model::generate_preview`]); the exact
    /// clip and the faint other-seed paths of the latent plot follow when it is let
    /// go, so a drag costs one quick generation per frame instead of five.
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
        if self.previewed && !pointer_down {
            self.dirty = true;
        }
        if !self.dirty {
            return;
        }
        self.dirty = false;
        let Some(model) = &self.model else { return };
        let parts = self.part_mixes();
        self.state.strip.fit(frames as f32 / model.fps());
        let body = self.state.strip.timeline(&self.state.mix);
        let preview = pointer_down && model.previews();
        let made = match preview {
            true => model.generate_preview(&body, &parts, frames, self.state.seed),
            false => model.generate(&body, &parts, frames, self.state.seed),
        };
        self.previewed = preview && made.is_ok();
        match made {
            Ok(g) => {
                self.others_stale = true;
                if self.state.player.frame(&g.clip) + 1 >= g.clip.frames()
                    && !self.state.player.playing
                {
                    self.state.player.time = 0.0;
                }
                self.current = Some(g);
                self.refresh_real_clip();
                self.beside_for = Beside::Nothing;
                self.beside.clear();
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Makes the clips beside the generated one anew when their mode or the clip
    /// changed.
    fn refresh_beside(&mut self) {
        let wanted = self.state.player.beside;
        if wanted == self.beside_for {
            return;
        }
        self.beside_for = wanted;
        let frames = self.state.frames;
        self.beside = match self.beside_clips(crate::sample::CLIP_FPS, frames) {
            Ok(clips) => clips,
            Err(e) => {
                self.error = Some(e);
                Vec::new()
            }
        };
    }

    /// The clips `Player::beside` asks for, at `fps` over `frames` frames: three other
    /// seeds of the same mixtures and keys, or each class of the body's mixture alone
    /// (up to three, the heaviest first; none for a pure class).
    pub fn beside_clips(
        &self,
        fps: f32,
        frames: usize,
    ) -> Result<Vec<(String, Generated)>, String> {
        let Some(model) = &self.model else {
            return Ok(Vec::new());
        };
        let parts = self.part_mixes();
        let seed = self.state.seed;
        match self.state.player.beside {
            Beside::Nothing => Ok(Vec::new()),
            Beside::Seeds => (1..=3u64)
                .map(|k| {
                    let body = self.state.strip.timeline(&self.state.mix);
                    let other = seed.wrapping_add(k);
                    let g = model.generate_at(&body, &parts, frames, fps, other)?;
                    Ok((format!("seed {other}"), g))
                })
                .collect(),
            Beside::Classes => {
                let mut classes: Vec<usize> = (0..self.state.mix.len())
                    .filter(|&c| self.state.mix[c] > 0.0)
                    .collect();
                if classes.len() < 2 {
                    return Ok(Vec::new());
                }
                classes.sort_by(|&a, &b| self.state.mix[b].total_cmp(&self.state.mix[a]));
                (classes.into_iter().take(3))
                    .map(|c| {
                        let mut pure = vec![0.0; self.state.mix.len()];
                        pure[c] = 1.0;
                        let body = crate::sample::Timeline::constant(pure);
                        let g = model.generate_at(&body, &[], frames, fps, seed)?;
                        Ok((model.classes()[c].clone(), g))
                    })
                    .collect()
            }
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
        if let Err(e) = self.real_clips.update(folder, &class, &mut self.real) {
            self.error = Some(format!("Real clips: {e}"));
            self.state.data_folder = None;
            self.real = None;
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
            let label = ui.label("Open");
            match path_field(ui, &label, &mut self.model_text, CHECKPOINT, 220.0) {
                Some(PathEvent::Chosen(p)) => pick = Some(p),
                Some(PathEvent::Invalid(e)) => self.error = Some(format!("Open: {e}")),
                Some(PathEvent::NoDialog) => self.error = Some(NO_DIALOG_MESSAGE.into()),
                None => {}
            }
            if let Some(p) = pick {
                self.open_model(&p);
            }
            if self.current.is_some() && self.model.is_some() {
                ui.separator();
                if ui.button("Export...").clicked()
                    && let Some(g) = &self.current
                {
                    let duration = g.clip.frames() as f32 / g.clip.fps;
                    self.export_dialog
                        .show_for(duration, self.state.player.in_place);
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
        if model.mixes_by_part() {
            let state = &mut self.state;
            let before = state.editing;
            if mixer::part_picker(ui, &mut state.editing, &mut state.parts, &state.mix) {
                self.dirty = true;
            }
            if state.editing.is_some() && state.editing != before {
                state.strip.editing = None;
            }
        }
        let state = &mut self.state;
        if let Some(k) = state.strip.editing.filter(|_| state.editing.is_none()) {
            ui.label(format!(
                "Mixing the key at {:.2} s",
                state.strip.keys[k].seconds
            ));
        }
        let mix = match (state.editing, state.strip.editing) {
            (Some(part), _) => (state.parts)
                .entry(part)
                .or_insert_with(|| state.mix.clone()),
            (None, Some(k)) => &mut state.strip.keys[k].mix,
            (None, None) => &mut state.mix,
        };
        if mixer::ui(ui, &classes, mix, &mut state.blend) {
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
        self.smoothing_control(ui);
    }

    /// The latent path's low-pass (a model with one): a slider, and the checkpoint's
    /// own value a click away.
    fn smoothing_control(&mut self, ui: &mut egui::Ui) {
        let Some(model) = &mut self.model else { return };
        let Some((mut a, own)) = model.smoothing() else {
            return;
        };
        let before = a;
        ui.horizontal(|ui| {
            let slider = egui::Slider::new(&mut a, 0.0..=0.9).fixed_decimals(2);
            ui.add(slider.text("smoothing")).on_hover_text(
                "The low-pass on the latent path: 0 is none; higher is smoother and slower",
            );
            let reset = egui::Button::new("model's");
            if ui.add_enabled(a != own, reset).clicked() {
                a = own;
            }
        });
        if a != before {
            match model.set_smoothing(a) {
                Ok(()) => {
                    self.dirty = true;
                    self.others_stale = true;
                }
                Err(e) => self.error = Some(e),
            }
        }
    }
}

impl eframe::App for StudioApp {
    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.state);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = &ui.ctx().clone();
        self.keyboard(ctx);
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .collect()
        });
        for path in dropped {
            self.open_dropped(&path);
        }
        if let Some(path) = self.training.poll(ctx) {
            self.open_model(&path);
        }
        let pointer_down = ctx.input(|i| i.pointer.any_down());
        self.regenerate_if_needed(pointer_down);
        self.refresh_beside();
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
                        let fps = self.current.as_ref().map_or(1.0, |g| g.clip.fps);
                        let keys: Vec<usize> = (self.state.strip.keys.iter())
                            .map(|k| (k.seconds * fps).round() as usize)
                            .collect();
                        let picked = latent_plot::ui(ui, path, &self.others, frame, &keys);
                        if let (Some(f), Some(g)) = (picked, &self.current) {
                            self.state.player.set_frame(&g.clip, f);
                            self.state.player.playing = false;
                        }
                    });
                // Disjoint borrows: the player changes while the clip is only read,
                // so the clip is not copied on every frame.
                let (current, real, state) = (&self.current, &self.real, &mut self.state);
                let beside: Vec<(&str, &Clip)> = (self.beside.iter())
                    .map(|(n, g)| (n.as_str(), &g.clip))
                    .collect();
                let mut keys_changed = false;
                egui::CentralPanel::default().show(ui, |ui| {
                    if let Some(g) = current {
                        egui::Panel::bottom("timeline").show(ui, |ui| {
                            state.player.timeline_ui(ui, &g.clip, real.is_some());
                            let duration = g.clip.frames() as f32 / g.clip.fps;
                            let before = state.strip.editing;
                            let (time, mix) = (state.player.time, &state.mix);
                            keys_changed = state.strip.ui(ui, duration, time, mix);
                            if state.strip.editing.is_some() && state.strip.editing != before {
                                state.editing = None;
                            }
                        });
                        state.player.view_ui(ui, &g.clip, real.as_ref(), &beside);
                    } else {
                        ui.centered_and_justified(|ui| ui.label("No clip yet."));
                    }
                });
                self.dirty |= keys_changed;
            }
            Tab::Train => {
                egui::CentralPanel::default().show(ui, |ui| {
                    self.training.mix = self.state.mix.clone();
                    // Until a folder is chosen, the one the open model learnt from.
                    let folder = (self.state.data_folder.clone())
                        .or_else(|| self.model.as_ref().and_then(|m| m.trained_on()));
                    let events = self.training.ui(ui, folder.as_deref());
                    if let Some(folder) = events.folder {
                        self.choose_data_folder(&folder);
                    }
                    if let Some(e) = events.error {
                        self.error = Some(e);
                    }
                });
            }
        }

        // An input changed during this frame: show its clip on the next one.
        if self.dirty
            || self.others_stale
            || self.previewed
            || self.state.player.playing
            || self.training.is_running()
            || self.training.preview_pending()
        {
            ctx.request_repaint();
        }
        if let Some(g) = &self.current {
            let duration = g.clip.frames() as f32 / g.clip.fps;
            match self.export_dialog.ui(ctx, duration) {
                Some(Ok(request)) => self.export(&request),
                Some(Err(e)) => self.error = Some(e),
                None => {}
            }
        }
        if ctx.input(|i| !i.raw.hovered_files.is_empty()) {
            let screen = ctx.content_rect();
            let painter = ctx.layer_painter(egui::LayerId::new(
                egui::Order::Foreground,
                egui::Id::unique("drop"),
            ));
            painter.rect_filled(screen, 0.0, egui::Color32::from_black_alpha(160));
            painter.text(
                screen.center(),
                egui::Align2::CENTER_CENTER,
                "Drop a .ckpt to open it, or a data set folder to train on",
                egui::FontId::proportional(22.0),
                egui::Color32::WHITE,
            );
        }
        if let Some(shot) = &mut self.screenshot {
            shot.step(ctx);
        }
    }
}
