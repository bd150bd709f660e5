//! The key strip under the player: the clip's timeline of mixtures. The whole body's
//! mixture holds from 0 s; each further key, a marker at its time, moves the clip to
//! its own mixture from then on (`sample::Timeline`). Click a marker to mix that key
//! with the sliders, drag it to move it, add one at the playhead, delete the one
//! picked.

use eframe::egui;
use serde::{Deserialize, Serialize};

/// A key after 0 s: from `seconds` on, the clip moves to `mix`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StripKey {
    pub seconds: f32,
    pub mix: Vec<f32>,
}

/// The strip's keys (in time order), the transition into each, and the one picked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct KeyStrip {
    pub keys: Vec<StripKey>,
    /// Seconds the mixture takes to move into a key's.
    pub transition: f32,
    /// The key the sliders mix; `None`: the mixture from 0 s.
    pub editing: Option<usize>,
}

impl Default for KeyStrip {
    fn default() -> Self {
        KeyStrip {
            keys: Vec::new(),
            transition: crate::sample::DEFAULT_TRANSITION,
            editing: None,
        }
    }
}

impl KeyStrip {
    /// Where a key may sit: a transition after the key before it (0 s for the first)
    /// and before the next, inside a clip of `duration` seconds.
    fn allowed(&self, k: usize, duration: f32) -> (f32, f32) {
        let before = if k == 0 {
            0.0
        } else {
            self.keys[k - 1].seconds
        };
        let after = self.keys.get(k + 1).map_or(duration, |n| n.seconds);
        (before + self.transition, after - self.transition.max(1e-3))
    }

    /// Adds a key at `seconds` holding `mix`, if there is room for it there; picks it.
    pub fn add(&mut self, seconds: f32, mix: Vec<f32>, duration: f32) -> bool {
        let k = self.keys.partition_point(|key| key.seconds < seconds);
        self.keys.insert(k, StripKey { seconds, mix });
        let (lo, hi) = self.allowed(k, duration);
        if seconds < lo || seconds > hi {
            self.keys.remove(k);
            return false;
        }
        self.editing = Some(k);
        true
    }

    /// Drops keys a shorter clip no longer reaches, and the pick if it went with them.
    pub fn fit(&mut self, duration: f32) {
        self.keys.retain(|k| k.seconds < duration);
        if self.editing.is_some_and(|k| k >= self.keys.len()) {
            self.editing = None;
        }
    }

    /// Draws the strip for a clip of `duration` seconds with the playhead at
    /// `playhead`; `body` is the mixture from 0 s, the one a new key starts from.
    /// Returns true when the keys changed (the clip must be made again).
    pub fn ui(&mut self, ui: &mut egui::Ui, duration: f32, playhead: f32, body: &[f32]) -> bool {
        let mut changed = false;
        ui.horizontal(|ui| {
            ui.label("Keys");
            let (rect, _) = ui.allocate_exact_size(
                egui::vec2((ui.available_width() - 330.0).max(120.0), 18.0),
                egui::Sense::hover(),
            );
            let x_of = |t: f32| rect.left() + rect.width() * (t / duration).clamp(0.0, 1.0);
            let painter = ui.painter_at(rect.expand(8.0));
            let line = egui::Stroke::new(1.0, egui::Color32::from_gray(110));
            painter.hline(rect.x_range(), rect.center().y, line);
            let playhead_x = x_of(playhead);
            painter.vline(
                playhead_x,
                rect.y_range(),
                egui::Stroke::new(1.0, egui::Color32::from_rgb(239, 68, 68)),
            );
            let marker = |painter: &egui::Painter, x: f32, picked: bool| {
                let fill = if picked {
                    egui::Color32::from_rgb(250, 204, 21)
                } else {
                    egui::Color32::from_gray(200)
                };
                let c = egui::pos2(x, rect.center().y);
                let points = vec![
                    c + egui::vec2(0.0, -7.0),
                    c + egui::vec2(6.0, 0.0),
                    c + egui::vec2(0.0, 7.0),
                    c + egui::vec2(-6.0, 0.0),
                ];
                painter.add(egui::Shape::convex_polygon(
                    points,
                    fill,
                    egui::Stroke::NONE,
                ));
            };
            // The mixture from 0 s: picked when no key is.
            let zero = ui.interact(
                egui::Rect::from_center_size(
                    egui::pos2(x_of(0.0), rect.center().y),
                    egui::vec2(14.0, 18.0),
                ),
                ui.scope_id().with("key_strip_zero"),
                egui::Sense::click(),
            );
            if zero.on_hover_text("The mixture from 0 s").clicked() {
                self.editing = None;
            }
            marker(&painter, x_of(0.0), self.editing.is_none());
            for k in 0..self.keys.len() {
                let x = x_of(self.keys[k].seconds);
                let response = ui.interact(
                    egui::Rect::from_center_size(
                        egui::pos2(x, rect.center().y),
                        egui::vec2(14.0, 18.0),
                    ),
                    ui.scope_id().with(("key_strip", k)),
                    egui::Sense::click_and_drag(),
                );
                if response.clicked() || response.drag_started() {
                    self.editing = Some(k);
                }
                if response.dragged() {
                    let dt = response.drag_delta().x / rect.width() * duration;
                    let (lo, hi) = self.allowed(k, duration);
                    let t = (self.keys[k].seconds + dt).clamp(lo, hi.max(lo));
                    if t != self.keys[k].seconds {
                        self.keys[k].seconds = t;
                        changed = true;
                    }
                }
                let response = response.on_hover_text(format!(
                    "Key at {:.2} s: drag to move",
                    self.keys[k].seconds
                ));
                let _ = response;
                marker(&painter, x, self.editing == Some(k));
            }
            if ui
                .button("Add key")
                .on_hover_text("A key at the playhead, holding the mixture from 0 s")
                .clicked()
            {
                changed |= self.add(playhead, body.to_vec(), duration);
            }
            if let Some(k) = self.editing
                && ui.button("Delete key").clicked()
            {
                self.keys.remove(k);
                self.editing = None;
                changed = true;
            }
            ui.label("transition");
            let response = ui.add(
                egui::DragValue::new(&mut self.transition)
                    .range(0.0..=2.0)
                    .speed(0.01)
                    .suffix(" s"),
            );
            if response.changed() {
                changed = true;
            }
        });
        changed
    }

    /// The timeline for the sampler: the mixture from 0 s, then the keys.
    pub fn timeline(&self, body: &[f32]) -> crate::sample::Timeline {
        let mut keys = vec![crate::sample::Key {
            seconds: 0.0,
            mix: body.to_vec(),
        }];
        keys.extend(self.keys.iter().map(|k| crate::sample::Key {
            seconds: k.seconds,
            mix: k.mix.clone(),
        }));
        crate::sample::Timeline {
            keys,
            transition: self.transition,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_go_in_order_and_only_where_there_is_room() {
        let mut strip = KeyStrip::default();
        assert!(strip.add(3.0, vec![1.0], 6.0));
        assert!(strip.add(1.0, vec![0.5], 6.0));
        assert_eq!(
            strip.keys.iter().map(|k| k.seconds).collect::<Vec<_>>(),
            [1.0, 3.0]
        );
        assert_eq!(strip.editing, Some(0));
        // Closer than the transition to a key, or at 0 s: no room.
        assert!(!strip.add(3.2, vec![1.0], 6.0));
        assert!(!strip.add(0.1, vec![1.0], 6.0));
        assert_eq!(strip.keys.len(), 2);
        let timeline = strip.timeline(&[0.0]);
        assert_eq!(timeline.keys.len(), 3);
        assert!(timeline.check(6.0).is_ok());
        // A shorter clip drops the keys past its end.
        strip.editing = Some(1);
        strip.fit(2.0);
        assert_eq!(strip.keys.len(), 1);
        assert_eq!(strip.editing, None);
    }
}
