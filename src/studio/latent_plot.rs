//! The latent trajectory plot: the current clip's path through the model's latent
//! space in its fixed 2-D plane, a few other seeds faintly, the current frame and the
//! timeline's keys marked. Equal axes; hovering the path names the frame under the
//! pointer, and a click there sends the player to it.

use eframe::egui;
use egui_plot::{Line, Plot, PlotPoints, Points};

/// Draws the plot; returns the frame clicked on the path, if any.
pub fn ui(
    ui: &mut egui::Ui,
    path: &[[f64; 2]],
    others: &[Vec<[f64; 2]>],
    frame: usize,
    keys: &[usize],
) -> Option<usize> {
    ui.heading("Latent path");
    let shown = Plot::new("latent_path")
        .data_aspect(1.0)
        .allow_scroll(false)
        .show_axes([false, false])
        .height(ui.available_height().max(120.0))
        .show(ui, |plot| {
            for (k, other) in others.iter().enumerate() {
                plot.line(
                    Line::new(format!("seed {k}"), PlotPoints::from(other.clone()))
                        .color(egui::Color32::from_rgba_unmultiplied(150, 160, 175, 60))
                        .width(1.0),
                );
            }
            plot.line(
                Line::new("this clip", PlotPoints::from(path.to_vec()))
                    .color(egui::Color32::from_rgb(250, 204, 21))
                    .width(2.0),
            );
            if let Some(p) = path.first() {
                plot.points(
                    Points::new("start", vec![*p])
                        .radius(3.0)
                        .color(egui::Color32::from_gray(200)),
                );
            }
            let at_keys: Vec<[f64; 2]> =
                keys.iter().filter_map(|&k| path.get(k).copied()).collect();
            if !at_keys.is_empty() {
                plot.points(
                    Points::new("keys", at_keys)
                        .radius(4.0)
                        .shape(egui_plot::MarkerShape::Diamond)
                        .color(egui::Color32::from_rgb(56, 189, 248)),
                );
            }
            if let Some(p) = path.get(frame) {
                plot.points(
                    Points::new("current frame", vec![*p])
                        .radius(5.0)
                        .color(egui::Color32::from_rgb(239, 68, 68)),
                );
            }
        });
    let pointer = shown.response.hover_pos()?;
    let on_screen = |p: &[f64; 2]| {
        shown
            .transform
            .position_from_point(&egui_plot::PlotPoint::new(p[0], p[1]))
    };
    let hovered = nearest(path.iter().map(on_screen), pointer, PICK_RADIUS)?;
    let response = shown
        .response
        .on_hover_text(format!("frame {} (click to go there)", hovered + 1));
    response.clicked().then_some(hovered)
}

/// How near the pointer a frame of the path must be to be picked, in points.
const PICK_RADIUS: f32 = 10.0;

/// The index of the point nearest `pointer`, if it lies within `radius`.
pub fn nearest(
    points: impl Iterator<Item = egui::Pos2>,
    pointer: egui::Pos2,
    radius: f32,
) -> Option<usize> {
    let (index, distance) = points
        .map(|p| p.distance(pointer))
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    (distance <= radius).then_some(index)
}
