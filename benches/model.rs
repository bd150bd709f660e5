//! One stage-2 iteration (1 D step + 2 G steps) at batch 32 and T = 32, and sampling 64
//! frames at batch 1, at HDM05's shape (11 classes, D = 57), on the CPU backend.
//!
//! `cargo bench --bench model`; `MODEL_BENCH_PAPER=1` adds the authors' BiLSTM and
//! head sizes (256 per direction, 1024) for comparison with the defaults.

use std::hint::black_box;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use motion_studio::device::training_device;
use motion_studio::model::{ModelConfig, TrainConfig};
use motion_studio::sample::Sampler;
use motion_studio::train::checkpoint::DataInfo;
use motion_studio::train::{TrainClip, Trainer, TrainingSet, seeded_rng};

const CLASSES: usize = 11;
const DIM: usize = 57;

fn hdm05_shaped_set() -> TrainingSet {
    let clips = (0..CLASSES * 4)
        .map(|i| {
            let class = i % CLASSES;
            let frames = 24 + (i * 13) % 140;
            let features = (0..frames * DIM)
                .map(|k| ((k / DIM) as f32 * 0.1 * (1 + class) as f32 + (k % DIM) as f32).sin())
                .collect();
            TrainClip {
                class,
                frames,
                features,
            }
        })
        .collect();
    TrainingSet::from_features(
        clips,
        DIM,
        (0..CLASSES).map(|k| format!("class{k}")).collect(),
        30.0,
        vec![],
        vec![],
    )
    .expect("valid set")
}

fn stage2(c: &mut Criterion, name: &str, model: ModelConfig, data: &TrainingSet) {
    let mut trainer = Trainer::new(model, TrainConfig::new(), &training_device()).unwrap();
    let mut rng = seeded_rng(0);
    trainer.stage1_iteration(data, &mut rng).unwrap();
    // Flat sampling: an iteration takes most of a second, so criterion's default
    // (linearly growing) sample sizes would take minutes.
    let mut group = c.benchmark_group("stage2");
    group.sampling_mode(SamplingMode::Flat);
    group.bench_function(name, |b| {
        b.iter(|| black_box(trainer.stage2_iteration(data, &mut rng).unwrap()))
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    let data = hdm05_shaped_set();
    let model = ModelConfig::new(CLASSES, DIM);
    stage2(c, "stage2_iteration_b32_t32", model.clone(), &data);
    if std::env::var_os("MODEL_BENCH_PAPER").is_some() {
        let paper = model
            .clone()
            .with_sequence_hidden(256)
            .with_head_hidden(1024);
        stage2(c, "stage2_iteration_b32_t32_paper_sizes", paper, &data);
    }

    let trainer = Trainer::new(model.clone(), TrainConfig::new(), &training_device()).unwrap();
    let sampler = Sampler::from_generator(
        trainer.nets.generator.clone(),
        model,
        DataInfo::from_training_set(&data),
    );
    let mut mix = vec![0.0; CLASSES];
    mix[0] = 0.5;
    mix[3] = 0.5;
    let mut seed = 0;
    c.bench_function("sample_64_frames_b1", |b| {
        b.iter(|| {
            seed += 1;
            black_box(sampler.sample(&mix, 64, seed).unwrap())
        })
    });
}

criterion_group! {
    name = model;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(model);
