//! What one slider move costs the studio: regenerating the clip (180 frames, the
//! studio's default 6 s at 30 fps) and the four faint other-seed paths of the latent
//! plot, with the default model sizes and the rotation decoder; and a 10-second clip
//! of the shipped HDM05 model composed of two parts' mixtures over a timeline of
//! three keys, made whole and made again as one part's slider is dragged (the other
//! clips cached), exactly, without the latent low-pass, and as the studio previews it
//! while the slider is held.
//! Then what one frame
//! of the Generate tab costs on the CPU while a clip plays: the player's scene alone
//! (trails, ghosts and contacts off, then on, then with three more clips beside it),
//! and the whole window's frame driven by egui_kittest without a GPU (the studio's
//! code and egui's, not the drawing): one clip plain, then four clips (three other
//! seeds beside it) with trails, ghosts and contacts.
//! (Weights do not change the cost, so an untrained model of the default sizes is
//! used; drawing is on the GPU and not measured here.)
//!
//! Run: `cargo bench --bench studio`.

use criterion::{Criterion, criterion_group, criterion_main};
use egui_kittest::Harness;
use motion_studio::dataset::parts::BodyPart;
use motion_studio::dataset::{DataConfig, Dataset};
use motion_studio::model::{ModelConfig, TrainConfig};
use motion_studio::sample::{ClipCache, Key, Sampler, Timeline};
use motion_studio::studio::engine::Model;
use motion_studio::studio::player::{Beside, Player};
use motion_studio::studio::{StudioApp, StudioOptions};
use motion_studio::train::{Trainer, TrainingSet};
use std::path::PathBuf;

// The tests' data lookup: `$MOTION_STUDIO_DATA`, else `../shared/data`.
#[path = "../tests/common/mod.rs"]
mod common;
use common::data_dir;

fn bench(c: &mut Criterion) {
    let ds = Dataset::load(&data_dir().join("hdm05"), &DataConfig::default()).unwrap();
    let set = TrainingSet::from_dataset(&ds, 32).unwrap();
    let mut config = ModelConfig::new(set.classes(), set.dim()).with_rotations(true);
    config.rotation_dim = ds.rig.dim();
    let trainer = Trainer::new(
        config,
        TrainConfig::new(),
        &motion_studio::device::training_device(),
    )
    .and_then(|t| t.on_data(&set.info))
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("default-size.ckpt");
    trainer.save_checkpoint(&path, &set.info).unwrap();
    let model = Model::open(&path).unwrap();
    let mut mix = vec![0.0f32; set.classes()];
    mix[0] = 0.6;
    mix[3] = 0.4;
    let seeds = [11u64, 12, 13, 14];
    let mut group = c.benchmark_group("studio");
    let body = Timeline::constant(mix.clone());
    group.bench_function("slider_move/clip_180_frames", |b| {
        b.iter(|| model.generate(&body, &[], 180, 7).unwrap())
    });
    group.bench_function("slider_move/clip_and_4_other_paths", |b| {
        b.iter(|| {
            let clip = model.generate(&body, &[], 180, 7).unwrap();
            let others = model.other_paths(&mix, 180, &seeds);
            (clip, others)
        })
    });
    // Legs on class 3, the right arm on class 5, the body from class 0 to 1 and back;
    // on the shipped HDM05 model, whose rate (15 fps) sets how many frames the LSTM
    // runs for a 30-fps clip (the default-size model above learns at 30).
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let sampler = Sampler::from_checkpoint(&shipped).unwrap();
    let one = |c: usize| {
        let mut m = vec![0.0f32; sampler.model.classes];
        m[c] = 1.0;
        m
    };
    let key = |seconds: f32, c: usize| Key {
        seconds,
        mix: one(c),
    };
    let timeline = Timeline {
        keys: vec![key(0.0, 0), key(4.0, 1), key(8.0, 0)],
        transition: 0.5,
    };
    let parts = [(BodyPart::Legs, one(3)), (BodyPart::RightArm, one(5))];
    group.bench_function("compose/clip_300_frames_2_parts_3_keys", |b| {
        b.iter(|| {
            sampler
                .sample_parts(&timeline, &parts, 300, 30.0, 7)
                .unwrap()
        })
    });
    // Dragging the right arm's slider: the body's and the legs' clips come from the
    // cache, the arm's is made again (its mix moves between two values).
    let dragged = |drag: usize| {
        let mut arm = one(5);
        arm[6] = (drag % 2) as f32 * 0.1;
        [(BodyPart::Legs, one(3)), (BodyPart::RightArm, arm)]
    };
    let mut drag_bench = |name: &str, sampler: &Sampler| {
        let mut cache = ClipCache::default();
        let mut drag = 0usize;
        group.bench_function(name, |b| {
            b.iter(|| {
                drag += 1;
                sampler
                    .sample_parts_cached(&timeline, &dragged(drag), 300, 30.0, 7, &mut cache)
                    .unwrap()
            })
        });
    };
    drag_bench("compose/drag_one_part_300_frames_2_parts_3_keys", &sampler);
    // The same drag without the latent low-pass (`latent_smoothing` 0): what the
    // filter costs a drag, measured beside it.
    let mut unsmoothed = Sampler::from_checkpoint(&shipped).unwrap();
    unsmoothed.set_latent_smoothing(0.0).unwrap();
    drag_bench(
        "compose/drag_one_part_300_frames_2_parts_3_keys_unsmoothed",
        &unsmoothed,
    );
    // The same drag as the studio makes it while the slider is held: by the model
    // with half-precision LSTM weights (`Sampler::preview`), its own kept clips.
    if let Some(preview) = sampler.preview() {
        drag_bench(
            "compose/drag_one_part_300_frames_2_parts_3_keys_preview",
            &preview,
        );
    }
    // One frame of the view while the clip plays.
    let clip = model.generate(&body, &[], 180, 7).unwrap().clip;
    let mut player = Player {
        trails: false,
        ghosts: false,
        contacts: false,
        ..Player::default()
    };
    player.set_frame(&clip, 90);
    group.bench_function("frame/player_scene_plain", |b| {
        b.iter(|| player.scene(&clip, None, &[], 1.5))
    });
    player.trails = true;
    player.ghosts = true;
    player.contacts = true;
    group.bench_function("frame/player_scene_trails_ghosts_contacts", |b| {
        b.iter(|| player.scene(&clip, None, &[], 1.5))
    });
    let beside = [&clip, &clip, &clip];
    group.bench_function("frame/player_scene_4_clips_trails_ghosts_contacts", |b| {
        b.iter(|| player.scene(&clip, None, &beside, 1.5))
    });
    let window = |trails: bool| {
        let path = path.clone();
        let mut h = Harness::builder()
            .with_size([1280.0, 800.0])
            .build_eframe(move |cc| {
                StudioApp::new(
                    cc,
                    StudioOptions {
                        model: Some(path),
                        screenshot: None,
                        fresh: true,
                    },
                )
            });
        let player = &mut h.state_mut().state.player;
        (player.trails, player.ghosts, player.contacts) = (trails, trails, trails);
        if trails {
            player.beside = Beside::Seeds;
        }
        h.run_steps(3);
        h
    };
    let mut plain = window(false);
    group.bench_function("frame/window_playing_plain", |b| {
        b.iter(|| plain.run_steps(1))
    });
    let mut busy = window(true);
    group.bench_function("frame/window_playing_4_clips_trails_ghosts_contacts", |b| {
        b.iter(|| busy.run_steps(1))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
