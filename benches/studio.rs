//! What one slider move costs the studio: regenerating the clip (180 frames, the
//! studio's default 6 s at 30 fps) and the four faint other-seed paths of the latent
//! plot, with the default model sizes and the rotation decoder; and a 10-second clip
//! composed of two parts' mixtures over a timeline of three keys.
//! (Weights do not change the cost, so an untrained model of the default sizes is
//! used; drawing is on the GPU and not measured here.)
//!
//! Run: `cargo bench --bench studio`.

use criterion::{Criterion, criterion_group, criterion_main};
use motion_studio::dataset::parts::BodyPart;
use motion_studio::dataset::{DataConfig, Dataset};
use motion_studio::model::{ModelConfig, TrainConfig};
use motion_studio::sample::{Key, Sampler, Timeline};
use motion_studio::studio::engine::Model;
use motion_studio::train::{Trainer, TrainingSet};
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    std::env::var_os("MOTION_STUDIO_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"))
}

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
    // Legs on class 3, the right arm on class 5, the body from class 0 to 1 and back.
    let sampler = Sampler::from_checkpoint(&path).unwrap();
    let one = |c: usize| {
        let mut m = vec![0.0f32; set.classes()];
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
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
