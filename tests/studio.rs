//! The studio driven headless with egui_kittest on wgpu (lavapipe in CI): the mixer,
//! reseed, scrubbing, the latent plot and the player, and a training run started and
//! stopped from the Train tab, on a tiny model trained on real HDM05 data.

mod common;

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use motion_studio::studio::{StudioApp, StudioOptions};
use std::path::PathBuf;
use std::sync::OnceLock;

fn tiny_model() -> PathBuf {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            let dir =
                std::env::temp_dir().join(format!("motion-studio-kittest-{}", std::process::id()));
            common::train_tiny(&dir, None)
        })
        .clone()
}

fn harness() -> Harness<'static, StudioApp> {
    let model = tiny_model();
    let mut h = Harness::builder()
        .with_size([1280.0, 800.0])
        .wgpu()
        .build_eframe(move |cc| {
            StudioApp::new(
                cc,
                StudioOptions {
                    model: Some(model),
                    screenshot: None,
                    fresh: true,
                },
            )
        });
    h.state_mut().state.player.playing = false;
    h.state_mut().state.player.time = 0.0;
    h.run_steps(3);
    h
}

fn positions(h: &Harness<'_, StudioApp>) -> Vec<glam::Vec3> {
    h.state()
        .current
        .as_ref()
        .expect("a clip")
        .clip
        .positions
        .clone()
}

#[test]
fn moving_a_class_slider_regenerates_and_keeps_the_mixture_on_the_simplex() {
    let mut h = harness();
    assert!(h.state().error.is_none(), "{:?}", h.state().error);
    let before = positions(&h);
    let others_before = h.state().others.clone();
    assert_eq!(h.state().state.mix[0], 1.0);
    // Click the middle of the third class's slider: its weight jumps to about half.
    h.get_by_label_contains("grabHighR").click();
    h.run_steps(2);
    let mix = h.state().state.mix.clone();
    assert!((mix.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{mix:?}");
    assert!(mix[2] > 0.05 && mix[2] < 0.95, "{mix:?}");
    assert!(mix[0] > 0.0, "the others scale, not vanish: {mix:?}");
    assert_ne!(positions(&h), before, "the clip follows the mix");
    assert_ne!(
        h.state().others,
        others_before,
        "so do the other seeds' paths, once let go"
    );

    h.get_all_by_label("solo").nth(4).unwrap().click();
    h.run_steps(2);
    assert_eq!(h.state().state.mix[4], 1.0);
}

#[test]
fn reseed_changes_the_clip_and_the_seed() {
    let mut h = harness();
    let (seed, before) = (h.state().state.seed, positions(&h));
    h.get_by_label_contains("Reseed").click();
    h.run_steps(2);
    assert_ne!(h.state().state.seed, seed);
    assert_ne!(positions(&h), before);
    // R does the same from the keyboard.
    let seed = h.state().state.seed;
    h.key_press(egui::Key::R);
    h.run_steps(2);
    assert_ne!(h.state().state.seed, seed);
}

#[test]
fn scrubbing_and_stepping_move_the_frame() {
    let mut h = harness();
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    assert_eq!(h.state().state.player.frame(&clip), 0);
    h.key_press(egui::Key::ArrowRight);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    assert_eq!(h.state().state.player.frame(&clip), 2);
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(2);
    assert_eq!(h.state().state.player.frame(&clip), 1);
    // Space plays; time moves on.
    h.key_press(egui::Key::Space);
    h.run_steps(10);
    assert!(h.state().state.player.playing);
    assert!(h.state().state.player.frame(&clip) > 1);
    // The frame counter, the latent plot and the player are on screen.
    h.get_by_label_contains("Latent path");
    h.get_by_label("Loop");
    h.get_by_label("Follow");
    let latent = &h.state().current.as_ref().unwrap().latent_2d;
    assert_eq!(latent.len(), clip.frames());
    assert_eq!(h.state().others.len(), 4, "four other seeds drawn faintly");
}

#[test]
fn the_player_draws_the_skeleton() {
    let mut h = harness();
    let image = h.render().expect("wgpu renders");
    // The 3-D view fills the middle of the window: its dark background and the
    // skeleton's left (blue) and right (orange) bones must be there.
    let (w, hgt) = (image.width(), image.height());
    let mut blue = 0;
    let mut orange = 0;
    for y in hgt / 6..hgt * 5 / 6 {
        for x in w * 3 / 10..w * 7 / 10 {
            let p = image.get_pixel(x, y).0;
            if p[2] > 150 && p[0] < 90 {
                blue += 1;
            }
            if p[0] > 170 && p[1] < 120 && p[2] < 60 {
                orange += 1;
            }
        }
    }
    assert!(blue > 200 && orange > 200, "blue {blue} orange {orange}");
}

#[test]
fn a_training_run_starts_and_stops_from_the_train_tab() {
    let mut h = harness();
    h.get_by_label("Train").click();
    h.run_steps(2);
    h.state_mut().state.data_folder = Some(common::hdm05());
    h.state_mut().training.config = Some(common::fixture("tiny_train.toml"));
    h.state_mut().training.steps = 2_000;
    h.state_mut().training.out_dir = Some(tempfile::tempdir().unwrap().keep());
    h.run_steps(2);
    h.get_by_label("Start").click();
    h.run_steps(2);
    assert!(h.state().training.is_running());
    // Wait (bounded) until progress arrives, then stop.
    for _ in 0..600 {
        h.run_steps(1);
        if h.state().training.progress.is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(
        h.state().training.progress.is_some(),
        "progress reached the tab"
    );
    assert!(
        !h.state().training.history.is_empty(),
        "loss charts have points"
    );
    h.get_by_label("Stop").click();
    for _ in 0..600 {
        h.run_steps(1);
        if !h.state().training.is_running() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(!h.state().training.is_running());
    assert!(h.state().training.latest_checkpoint.is_some());
    // The studio still works: back to Generate, a clip is there.
    h.get_by_label("Generate").click();
    h.run_steps(2);
    assert!(h.state().current.is_some());
}

#[test]
fn the_window_matches_its_snapshot_on_a_fixed_seed() {
    let mut h = harness();
    h.state_mut().state.seed = 7;
    h.state_mut().mark_dirty();
    h.run_steps(2);
    let clip = h.state().current.as_ref().unwrap().clip.clone();
    h.state_mut().state.player.set_frame(&clip, 20);
    h.run_steps(2);
    // Lavapipe renders the same pixels run after run; the tolerance absorbs
    // anti-aliasing differences between Mesa versions.
    let options = egui_kittest::SnapshotOptions::new()
        .threshold(2.0)
        .max_failed_pixels(400);
    h.snapshot_options("studio_seed_7_frame_20", &options);
}

#[test]
fn a_real_clip_of_the_main_class_can_stand_beside_the_generated_one() {
    let mut h = harness();
    assert!(h.state().real.is_none(), "no data folder, no real clip");
    h.state_mut().state.data_folder = Some(common::hdm05());
    h.state_mut().mark_dirty();
    h.run_steps(2);
    let real = h
        .state()
        .real
        .clone()
        .expect("a real clip once a folder is set");
    assert_eq!(real.joints, h.state().current.as_ref().unwrap().clip.joints);
    h.get_by_label("Real clip").click();
    h.run_steps(2);
    assert!(h.state().state.player.show_real);
    // Soloing another class swaps the real clip for one of that class.
    h.get_all_by_label("solo").nth(9).unwrap().click();
    h.run_steps(2);
    assert_ne!(h.state().real.as_ref().unwrap().positions, real.positions);
}
