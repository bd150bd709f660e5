//! The studio's keyboard: Space play/pause, R reseed, Left/Right step a frame.

use super::app::StudioApp;
use eframe::egui;

impl StudioApp {
    /// Acts on this frame's key presses, unless a text field has the keyboard.
    pub(super) fn keyboard(&mut self, ctx: &egui::Context) {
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
}
