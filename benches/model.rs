//! One stage-2 iteration (1 D step + 2 G steps) at batch 32 and T = 32 at about
//! HDM05's shape (11 classes; D = 57, the feature size of an earlier joint subset,
//! kept so the figures in BENCHMARKS.md and the PyTorch reference's stay comparable;
//! HDM05's features are 51 now), and sampling a 64-frame clip at batch 1 from the shipped model
//! (`assets/hdm05.ckpt`), on the dedicated CPU path and on burn's, on the CPU backend.
//!
//! `stage2/stage2_iteration_b32_shipped_hdm05` is the shipped model's iteration: the
//! settings of `assets/hdm05.toml` (the rotation decoder and its forward kinematics,
//! a 96-frame rollout cut to 32-frame windows, the smoothness terms) on HDM05's train
//! clips, read from `$MOTION_STUDIO_DATA` or `../shared/data`.
//!
//! `cargo bench --bench model`; `MODEL_BENCH_PAPER=1` adds the authors' BiLSTM and
//! head sizes (256 per direction, 1024) for comparison with the defaults;
//! `MODEL_BENCH_DEVICES=cpu,wgpu` (any `train --device` names) adds the iteration on
//! each of those devices at batch 32 and at batch 512, which fills a GPU;
//! `MODEL_BENCH_DEVICES_ONLY=1` runs those alone, on the HDM05-shaped set, for a
//! machine with neither the data sets nor the shipped models (`scripts/gpu-check.sh`).
//! `benches/reference/run.sh` runs this beside the PyTorch reference (BENCHMARKS.md).

use std::hint::black_box;
use std::path::Path;

use burn::module::Module;
use burn::prelude::*;
use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use motion_studio::checkpoint::Checkpoint;
use motion_studio::dataset::Dataset;
use motion_studio::device::{inference_device, training_device};
use motion_studio::model::{InferenceGenerator, ModelConfig, TrainConfig};
use motion_studio::rng::{seeded_rng, standard_normal, uniform};
use motion_studio::sample::{LATENT_BOUND, Sampler};
use motion_studio::train::run_config::RunConfig;
use motion_studio::train::{TrainClip, Trainer, TrainingSet};

// The tests' data lookup: `$MOTION_STUDIO_DATA`, else `../shared/data`.
#[path = "../tests/common/mod.rs"]
mod common;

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
                rotations: Vec::new(),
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
    stage2_on(c, name, model, TrainConfig::new(), data, training_device());
}

/// The shipped HDM05 model's stage-2 iteration: `assets/hdm05.toml` on HDM05's train
/// clips, the model's sizes fitted to them as `train` fits them.
fn stage2_shipped(c: &mut Criterion) {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = RunConfig::read(&repo.join("assets/hdm05.toml")).expect("the shipped config");
    let ds = Dataset::load(&common::hdm05(), &config.data).expect("HDM05 loads");
    let set = TrainingSet::from_dataset(&ds, config.train.window).expect("a training set");
    let model = config
        .model_config(set.classes(), set.dim())
        .expect("valid sizes");
    let model = RunConfig::fit_to_set(model, &set);
    let device = training_device();
    let trainer = Trainer::new(model, config.train.clone(), &device).unwrap();
    let mut trainer = trainer.on_data(&set.info).expect("the rig");
    let mut rng = seeded_rng(0);
    trainer.stage1_iteration(&set, &mut rng).unwrap();
    let mut group = c.benchmark_group("stage2");
    group.sampling_mode(SamplingMode::Flat);
    group.bench_function("stage2_iteration_b32_shipped_hdm05", |b| {
        b.iter(|| black_box(trainer.stage2_iteration(&set, &mut rng).unwrap()))
    });
    group.finish();
}

fn stage2_on(
    c: &mut Criterion,
    name: &str,
    model: ModelConfig,
    config: TrainConfig,
    data: &TrainingSet,
    device: Device,
) {
    let mut trainer = Trainer::new(model, config, &device).unwrap();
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
    // As the CLI and the studio do (see its doc): without it a fifth of an iteration
    // is page faults.
    motion_studio::device::keep_freed_memory();
    let data = hdm05_shaped_set();
    let model = ModelConfig::new(CLASSES, DIM);
    let devices_only = std::env::var_os("MODEL_BENCH_DEVICES_ONLY").is_some();
    if devices_only {
        for (name, description) in motion_studio::device::available() {
            eprintln!("device {name}: {description}");
        }
    } else {
        stage2(c, "stage2_iteration_b32_t32", model.clone(), &data);
        stage2_shipped(c);
    }
    if std::env::var_os("MODEL_BENCH_PAPER").is_some() && !devices_only {
        let paper = model
            .clone()
            .with_sequence_hidden(256)
            .with_head_hidden(1024);
        stage2(c, "stage2_iteration_b32_t32_paper_sizes", paper, &data);
    }
    if let Ok(names) = std::env::var("MODEL_BENCH_DEVICES") {
        for name in names.split(',') {
            let device = name
                .parse::<motion_studio::device::DeviceName>()
                .and_then(motion_studio::device::open)
                .unwrap_or_else(|e| panic!("MODEL_BENCH_DEVICES: {e}"));
            for batch in [32, 512] {
                let config = TrainConfig::new().with_stage2_batch(batch);
                let id = format!("stage2_iteration_b{batch}_t32_{}", name.replace(':', ""));
                stage2_on(
                    c,
                    &id,
                    model.clone(),
                    config,
                    &data,
                    device.clone().autodiff(),
                );
            }
        }
    }

    if !devices_only {
        sampling(c);
        lstm_layers(c);
    }
}

/// One LSTM layer forward and backward over a batch of 32 sequences of 31 steps, at
/// the generator's size (75 -> 256) and the discriminator's (2 x 57 + 11 -> 64): the
/// fused op against the same layer built from burn's ops step by step.
fn lstm_layers(c: &mut Criterion) {
    use motion_studio::model::lstm::LstmConfig;
    let device = training_device();
    let mut group = c.benchmark_group("lstm_fwd_bwd_b32_s31");
    group.sample_size(10);
    for (name, input, hidden) in [("generator", 75, 256), ("discriminator", 125, 64)] {
        let lstm = LstmConfig::new(input, hidden).init(&device);
        let values = standard_normal(&mut seeded_rng(1), 32 * 31 * input);
        let x = || {
            Tensor::<3>::from_data(TensorData::new(values.clone(), [32, 31, input]), &device)
                .require_grad()
        };
        group.bench_function(format!("{name}_fused"), |b| {
            b.iter(|| black_box(lstm.forward(x(), false).sum().backward()))
        });
        group.bench_function(format!("{name}_burn_steps"), |b| {
            b.iter(|| black_box(lstm.forward_steps(x(), false).sum().backward()))
        });
    }
    group.finish();
}

/// A 64-frame clip of a 50/50 mix from the shipped model: through the `Sampler` (the
/// dedicated path, seeding, forward kinematics and un-normalising included), at 30
/// fps, from the position decoder it replaced, and the same generator pass on burn's
/// ops for comparison.
fn sampling(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let sampler = Sampler::from_checkpoint(&path).expect("the shipped model");
    let classes = sampler.model.classes;
    let mut mix = vec![0.0; classes];
    mix[0] = 0.5;
    mix[3] = 0.5;
    let mut seed = 0;
    c.bench_function("sample_64_frames_b1", |b| {
        b.iter(|| {
            seed += 1;
            black_box(sampler.sample(&mix, 64, seed).unwrap())
        })
    });
    // What a user asks for: 64 frames at 30 fps from the 15 fps model (32 model frames
    // and 64 decoded from the latent path between them).
    c.bench_function("sample_64_frames_at_30fps_b1", |b| {
        b.iter(|| {
            seed += 1;
            black_box(sampler.sample_at(&mix, 64, 30.0, seed).unwrap())
        })
    });
    // The same clip from the position decoder the shipped model replaced: what the
    // rotation decoder's forward kinematics cost.
    let positions = Sampler::from_checkpoint(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/baselines/hdm05-positions.ckpt"),
    )
    .expect("the position decoder");
    c.bench_function("sample_64_frames_b1_position_decoder", |b| {
        b.iter(|| {
            seed += 1;
            black_box(positions.sample(&mix, 64, seed).unwrap())
        })
    });

    let device = inference_device();
    let checkpoint = Checkpoint::read(&path).unwrap();
    let generator = checkpoint.generator(&device).unwrap().valid();
    let (latent, noise) = (sampler.model.latent, sampler.model.noise);
    let mut rng = seeded_rng(0);
    let h0 = uniform(&mut rng, latent, -1.0, 1.0);
    let xi = standard_normal(&mut rng, 63 * noise);
    // The dedicated path alone, without seeding and un-normalising.
    let fused = InferenceGenerator::from_generator(&generator).expect("a latent model");
    let bound = Some(LATENT_BOUND as f32);
    c.bench_function("generate_64_frames_b1", |b| {
        b.iter(|| black_box(fused.generate(&mix, &h0, &xi, bound)))
    });
    c.bench_function("sample_64_frames_b1_burn_ops", |b| {
        b.iter(|| {
            let out = generator.forward_bounded(
                Tensor::from_data(TensorData::new(mix.clone(), [1, classes]), &device),
                Tensor::from_data(TensorData::new(h0.clone(), [1, latent]), &device),
                Tensor::from_data(TensorData::new(xi.clone(), [1, 63, noise]), &device),
                Some(LATENT_BOUND),
            );
            black_box(out.poses.into_data())
        })
    });
}

criterion_group! {
    name = model;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(model);
