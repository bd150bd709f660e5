//! What one slider move costs the studio: regenerating the clip (180 frames, the
//! studio's default 6 s at 30 fps) and the four faint other-seed paths of the latent
//! plot, with the default model sizes.
//! (Weights do not change the cost, so an untrained model of the default sizes is
//! used; drawing is on the GPU and not measured here.)
//!
//! Run: `cargo bench --bench studio`.

use criterion::{Criterion, criterion_group, criterion_main};
use motion_studio::dataset::{DataConfig, Dataset};
use motion_studio::model::{ModelConfig, TrainConfig};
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
    let trainer = Trainer::new(
        ModelConfig::new(set.classes(), set.dim()),
        TrainConfig::new(),
        &motion_studio::device::training_device(),
    )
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
    group.bench_function("slider_move/clip_180_frames", |b| {
        b.iter(|| model.generate(&mix, 180, 7).unwrap())
    });
    group.bench_function("slider_move/clip_and_4_other_paths", |b| {
        b.iter(|| {
            let clip = model.generate(&mix, 180, 7).unwrap();
            let others = model.other_paths(&mix, 180, &seeds);
            (clip, others)
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
