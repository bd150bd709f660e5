//! The class mixer: one slider per class with the mixture kept on the simplex, a solo
//! button per class, and a quick blend between two classes.

use std::collections::BTreeMap;

use crate::dataset::parts::BodyPart;
use eframe::egui;

/// The body-part picker: which mixture the sliders below edit, the whole body's or a
/// part's. Picking a part gives it the body's mixture to start from; "Follow body"
/// drops it. Returns true when the parts changed (the clip must be made again).
pub fn part_picker(
    ui: &mut egui::Ui,
    editing: &mut Option<BodyPart>,
    parts: &mut BTreeMap<BodyPart, Vec<f32>>,
    body: &[f32],
) -> bool {
    let mut changed = false;
    ui.horizontal_wrapped(|ui| {
        ui.label("Mix for");
        ui.selectable_value(editing, None, "Whole body");
        for part in BodyPart::ALL {
            let label = if parts.contains_key(&part) {
                format!("{} *", part.label())
            } else {
                part.label().to_string()
            };
            let response = ui
                .selectable_value(editing, Some(part), label)
                .on_hover_text(format!(
                    "Sliders mix the {} alone",
                    part.label().to_lowercase()
                ));
            if response.clicked() && !parts.contains_key(&part) {
                parts.insert(part, body.to_vec());
                changed = true;
            }
        }
    });
    if let Some(part) = *editing
        && ui
            .small_button("Follow body")
            .on_hover_text(format!(
                "The {} move with the whole body again",
                part.label().to_lowercase()
            ))
            .clicked()
    {
        parts.remove(&part);
        *editing = None;
        changed = true;
    }
    changed
}

/// Sets class `i`'s weight to `value` and rescales the others so the mixture still
/// sums to one, keeping their proportions (spread evenly when they were all zero).
pub fn set_weight(mix: &mut [f32], i: usize, value: f32) {
    let value = value.clamp(0.0, 1.0);
    let others: f32 = mix
        .iter()
        .enumerate()
        .filter(|(k, _)| *k != i)
        .map(|(_, w)| *w)
        .sum();
    let rest = 1.0 - value;
    let n_others = mix.len().saturating_sub(1);
    for (k, w) in mix.iter_mut().enumerate() {
        if k == i {
            *w = value;
        } else if others > 1e-9 {
            *w *= rest / others;
        } else if n_others > 0 {
            *w = rest / n_others as f32;
        }
    }
    if n_others == 0 {
        mix[i] = 1.0;
    }
}

/// All weight on one class.
pub fn solo(mix: &mut [f32], i: usize) {
    for (k, w) in mix.iter_mut().enumerate() {
        *w = if k == i { 1.0 } else { 0.0 };
    }
}

/// `1 - t` of class `a` and `t` of class `b`.
pub fn blend(mix: &mut [f32], a: usize, b: usize, t: f32) {
    let t = t.clamp(0.0, 1.0);
    for w in mix.iter_mut() {
        *w = 0.0;
    }
    mix[a] += 1.0 - t;
    mix[b] += t;
}

/// The mixer's own state besides the mixture.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, Default)]
pub struct BlendState {
    pub a: usize,
    pub b: usize,
    pub t: f32,
}

/// Draws the mixer. Returns true when the mixture changed.
pub fn ui(
    ui: &mut egui::Ui,
    classes: &[String],
    mix: &mut [f32],
    blend_state: &mut BlendState,
) -> bool {
    let mut changed = false;
    ui.heading("Mix");
    for (i, class) in classes.iter().enumerate() {
        ui.horizontal(|ui| {
            let mut value = mix[i];
            let slider = egui::Slider::new(&mut value, 0.0..=1.0)
                .show_value(false)
                .text(format!("{:>3.0}%  {class}", mix[i] * 100.0));
            let response = ui.add(slider);
            if response.changed() {
                set_weight(mix, i, value);
                changed = true;
            }
            if ui
                .small_button("solo")
                .on_hover_text(format!("Only {class}"))
                .clicked()
            {
                solo(mix, i);
                changed = true;
            }
        });
    }
    ui.separator();
    ui.label("Blend two classes");
    let n = classes.len();
    if n >= 2 {
        blend_state.a = blend_state.a.min(n - 1);
        blend_state.b = blend_state.b.min(n - 1);
        let mut picked = false;
        ui.horizontal(|ui| {
            picked |= class_combo(ui, "blend_a", classes, &mut blend_state.a);
            ui.label("to");
            picked |= class_combo(ui, "blend_b", classes, &mut blend_state.b);
        });
        let response = ui.add(egui::Slider::new(&mut blend_state.t, 0.0..=1.0).text("A to B"));
        if response.changed() || picked {
            blend(mix, blend_state.a, blend_state.b, blend_state.t);
            changed = true;
        }
    }
    changed
}

fn class_combo(ui: &mut egui::Ui, id: &str, classes: &[String], selected: &mut usize) -> bool {
    let mut changed = false;
    egui::ComboBox::from_id_salt(id)
        .selected_text(classes[*selected].as_str())
        .width(130.0)
        .show_ui(ui, |ui| {
            for (i, c) in classes.iter().enumerate() {
                changed |= ui.selectable_value(selected, i, c.as_str()).changed();
            }
        });
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sum(m: &[f32]) -> f32 {
        m.iter().sum()
    }

    #[test]
    fn moving_one_slider_keeps_the_simplex_and_proportions() {
        let mut m = vec![0.5, 0.3, 0.2];
        set_weight(&mut m, 0, 0.8);
        assert!((sum(&m) - 1.0).abs() < 1e-6);
        assert!((m[0] - 0.8).abs() < 1e-6);
        assert!(
            (m[1] / m[2] - 1.5).abs() < 1e-4,
            "others keep their ratio: {m:?}"
        );
        set_weight(&mut m, 0, 1.0);
        assert_eq!(m, vec![1.0, 0.0, 0.0]);
        set_weight(&mut m, 0, 0.4);
        assert!(
            (m[1] - 0.3).abs() < 1e-6 && (m[2] - 0.3).abs() < 1e-6,
            "{m:?}"
        );
        set_weight(&mut m, 2, 7.0);
        assert_eq!(m, vec![0.0, 0.0, 1.0]);
    }

    #[test]
    fn solo_and_blend() {
        let mut m = vec![0.2; 5];
        solo(&mut m, 3);
        assert_eq!(m, vec![0.0, 0.0, 0.0, 1.0, 0.0]);
        blend(&mut m, 0, 4, 0.25);
        assert_eq!(m, vec![0.75, 0.0, 0.0, 0.0, 0.25]);
        blend(&mut m, 2, 2, 0.6);
        assert!((sum(&m) - 1.0).abs() < 1e-6 && m[2] == 1.0);
    }
}
