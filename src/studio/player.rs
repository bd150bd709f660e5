//! The 3-D skeleton player and its timeline: play, pause, scrub, speed, loop, follow
//! the root, orbit / pan / zoom with the mouse.

use crate::clip::Clip;
use crate::render::OrbitCamera;
use crate::render::skeleton_pass::SkeletonCallback;
use eframe::egui;
use eframe::egui_wgpu;
use glam::Vec3;
use serde::{Deserialize, Serialize};

pub const SPEEDS: [f32; 7] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0];

/// Which clips stand beside the generated one, on its timeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Beside {
    /// The clip alone.
    #[default]
    Nothing,
    /// Three other seeds of the same mixtures and keys.
    Seeds,
    /// The mixture's classes, each alone (up to three), beside their blend.
    Classes,
}

impl Beside {
    pub const ALL: [Beside; 3] = [Beside::Nothing, Beside::Seeds, Beside::Classes];

    pub fn label(self) -> &'static str {
        match self {
            Beside::Nothing => "nothing",
            Beside::Seeds => "3 other seeds",
            Beside::Classes => "its pure classes",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default)]
pub struct Player {
    /// Seconds into the clip.
    pub time: f32,
    pub playing: bool,
    pub speed: f32,
    pub looping: bool,
    pub follow: bool,
    pub camera: OrbitCamera,
    /// Show a real clip of the main class beside the generated one.
    pub show_real: bool,
    /// Motion trails of the hands and feet, a second before and after the frame.
    pub trails: bool,
    /// Onion-skin ghosts every `ghost_every` frames, three on each side.
    pub ghosts: bool,
    pub ghost_every: usize,
    /// Draw the figure with its root's travel taken away.
    pub in_place: bool,
    /// Mark the feet on the ground.
    pub contacts: bool,
    /// The clips drawn beside the generated one.
    pub beside: Beside,
}

impl Default for Player {
    fn default() -> Self {
        Self {
            time: 0.0,
            playing: true,
            speed: 1.0,
            looping: true,
            follow: true,
            camera: OrbitCamera::default(),
            show_real: false,
            trails: true,
            ghosts: false,
            ghost_every: 10,
            in_place: false,
            contacts: true,
            beside: Beside::Nothing,
        }
    }
}

impl Player {
    pub fn frame(&self, clip: &Clip) -> usize {
        let last = clip.frames().saturating_sub(1);
        ((self.time * clip.fps).floor().max(0.0) as usize).min(last)
    }

    pub fn set_frame(&mut self, clip: &Clip, frame: usize) {
        let last = clip.frames().saturating_sub(1);
        // Half a frame in, so rounding never lands on the previous frame.
        self.time = (frame.min(last) as f32 + 0.5) / clip.fps;
    }

    /// Moves one frame forward or back (pausing playback, as editors do).
    pub fn step(&mut self, clip: &Clip, delta: i64) {
        self.playing = false;
        let f = self.frame(clip) as i64 + delta;
        self.set_frame(clip, f.clamp(0, clip.frames() as i64 - 1) as usize);
    }

    /// Advances playback by `dt` seconds of wall time.
    pub fn advance(&mut self, clip: &Clip, dt: f32) {
        if !self.playing || clip.frames() == 0 {
            return;
        }
        let duration = clip.frames() as f32 / clip.fps;
        self.time += dt * self.speed;
        if self.time >= duration {
            if self.looping {
                self.time %= duration;
            } else {
                self.time = duration - 0.5 / clip.fps;
                self.playing = false;
            }
        }
    }

    /// The timeline rows: play/pause, the scrub slider, frame counter, speed, loop;
    /// then what the view shows (camera, in place, trails, ghosts, contacts, the real
    /// clip).
    pub fn timeline_ui(&mut self, ui: &mut egui::Ui, clip: &Clip, has_real: bool) {
        ui.horizontal(|ui| {
            let label = if self.playing { "Pause" } else { "Play" };
            if ui.button(label).on_hover_text("Space").clicked() {
                self.playing = !self.playing;
            }
            let last = clip.frames().saturating_sub(1);
            let mut frame = self.frame(clip);
            let slider = egui::Slider::new(&mut frame, 0..=last).show_value(false);
            let width = (ui.available_width() - 200.0).max(120.0);
            ui.spacing_mut().slider_width = width;
            if ui
                .add(slider)
                .on_hover_text("Scrub; Left/Right step a frame")
                .changed()
            {
                self.set_frame(clip, frame);
                self.playing = false;
            }
            ui.monospace(format!("{:>3}/{:<3}", frame + 1, clip.frames()));
            egui::ComboBox::from_id_salt("speed")
                .selected_text(format!("{}x", self.speed))
                .width(60.0)
                .show_ui(ui, |ui| {
                    for s in SPEEDS {
                        ui.selectable_value(&mut self.speed, s, format!("{s}x"));
                    }
                });
            ui.checkbox(&mut self.looping, "Loop");
        });
        ui.horizontal_wrapped(|ui| {
            ui.checkbox(&mut self.follow, "Follow")
                .on_hover_text("The camera tracks the root; off, it stays put");
            ui.checkbox(&mut self.in_place, "In place")
                .on_hover_text("Take the root's travel away");
            ui.checkbox(&mut self.trails, "Trails")
                .on_hover_text("Paths of the hands and feet, a second each way");
            ui.checkbox(&mut self.ghosts, "Ghosts")
                .on_hover_text("Onion skin: the pose every few frames around this one");
            if self.ghosts {
                ui.add(
                    egui::DragValue::new(&mut self.ghost_every)
                        .range(1..=60)
                        .suffix(" fr"),
                );
            }
            ui.checkbox(&mut self.contacts, "Contacts")
                .on_hover_text("Mark the feet on the ground");
            ui.label("Beside:");
            egui::ComboBox::from_id_salt("beside")
                .selected_text(self.beside.label())
                .show_ui(ui, |ui| {
                    for b in Beside::ALL {
                        ui.selectable_value(&mut self.beside, b, b.label());
                    }
                });
            ui.add_enabled(
                has_real,
                egui::Checkbox::new(&mut self.show_real, "Real clip"),
            )
            .on_disabled_hover_text(
                "Pick a data set folder in the Train tab to compare with real clips",
            );
        });
    }

    /// The 3-D view of the current frame (and of `real` and the `beside` clips, each
    /// with its name, beside it).
    pub fn view_ui(
        &mut self,
        ui: &mut egui::Ui,
        clip: &Clip,
        real: Option<&Clip>,
        beside: &[(&str, &Clip)],
    ) {
        let size = ui.available_size().max(egui::vec2(64.0, 64.0));
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        if response.dragged_by(egui::PointerButton::Primary) {
            let d = response.drag_delta();
            self.camera.orbit(d.x, d.y);
        }
        if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
        {
            let d = response.drag_delta();
            self.follow = false;
            self.camera.pan(d.x, d.y);
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(scroll / 50.0);
            }
        }
        let frame = self.frame(clip);
        if self.follow && clip.frames() > 0 {
            let root = clip.frame(frame)[0] + self.shift(clip, frame);
            self.camera.target = Vec3::new(root.x, 0.9, root.z);
        }
        let others: Vec<&Clip> = beside.iter().map(|(_, c)| *c).collect();
        let scene = self.scene(clip, real, &others, rect.width() / rect.height());
        let ppp = ui.ctx().pixels_per_point();
        let px = [
            (rect.width() * ppp).round() as u32,
            (rect.height() * ppp).round() as u32,
        ];
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            SkeletonCallback { scene, size: px },
        ));
        ui.painter().text(
            rect.left_top() + egui::vec2(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            format!(
                "frame {} / {}   {:.2} s",
                frame + 1,
                clip.frames(),
                frame as f32 / clip.fps
            ),
            egui::FontId::monospace(12.0),
            egui::Color32::from_gray(200),
        );
        // Who is who, left to right.
        let mut legend = vec![("generated".to_string(), egui::Color32::from_gray(220))];
        if self.show_real && real.is_some() {
            legend.push(("real (dim)".into(), egui::Color32::from_gray(150)));
        }
        for (k, (name, _)) in beside.iter().enumerate() {
            let [r, g, b, _] = super::player_scene::beside_colour(k);
            let colour =
                egui::Color32::from_rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8);
            legend.push((name.to_string(), colour));
        }
        if legend.len() > 1 {
            let mut at = rect.right_top() + egui::vec2(-8.0, 6.0);
            for (text, colour) in legend.iter().rev() {
                let r = ui.painter().text(
                    at,
                    egui::Align2::RIGHT_TOP,
                    text,
                    egui::FontId::proportional(12.0),
                    *colour,
                );
                at.x = r.left() - 12.0;
            }
        }
    }
}
