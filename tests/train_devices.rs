//! Training on another device than the CPU, and on several at once.
//!
//! wgpu runs on this machine's software Vulkan (lavapipe, which `.ci/run` installs):
//! the rotation model trained on it with real data logs the CPU's losses, its
//! checkpoint resumes on the CPU and samples there; and data-parallel stage 2 on two
//! devices equals one device with the whole batch.

mod common;
mod model_common;

use burn::prelude::*;
use model_common::{synthetic_set, tiny_model, tiny_train};
use motion_studio::checkpoint::Checkpoint;
use motion_studio::device::{self, DeviceName, DeviceSet, inference_device, training_device};
use motion_studio::rng::{seeded_rng, standard_normal, uniform};
use motion_studio::sample::Sampler;
use motion_studio::train::Trainer;
use motion_studio::train::session::{self, Control, TrainRequest};
use std::path::Path;

/// How far apart a loss may be on two devices, relative: float sums in another order,
/// over a dozen Adam steps (2.5e-7 measured, cpu against lavapipe).
const LOSS_TOLERANCE: f32 = 1e-4;

fn wgpu() -> Device {
    device::open(DeviceName::Wgpu(None))
        .unwrap_or_else(|e| panic!("{e} (.ci/run installs lavapipe: mesa-vulkan-drivers)"))
}

fn train_on(out: &Path, device: Option<&str>, steps: Option<usize>, resume: bool) -> TrainRequest {
    TrainRequest {
        data: common::hdm05(),
        out: out.to_path_buf(),
        config: Some(common::fixture("tiny_rotation.toml")),
        steps,
        seed: Some(4),
        resume,
        device: device.map(|d| d.parse::<DeviceSet>().unwrap()),
    }
}

/// Every logged (step, loss name, value) of a run folder.
fn logged(out: &Path) -> Vec<(u64, String, f32)> {
    let log = std::fs::read_to_string(out.join(session::LOG_FILE)).unwrap();
    let mut rows = Vec::new();
    for line in log.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let step = v["step"].as_u64().unwrap();
        for (name, value) in v.as_object().unwrap() {
            if !["step", "stage", "seconds"].contains(&name.as_str()) {
                rows.push((step, name.clone(), value.as_f64().unwrap() as f32));
            }
        }
    }
    rows
}

fn close(a: f32, b: f32, tolerance: f32) -> bool {
    (a - b).abs() <= tolerance * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn the_rotation_model_trains_on_wgpu_as_on_the_cpu_and_resumes_and_samples_on_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let (on_cpu, on_wgpu) = (dir.path().join("cpu"), dir.path().join("wgpu"));
    let run = |request: TrainRequest| {
        session::run(&request, &Control::default(), &mut |_| {}).unwrap_or_else(|e| panic!("{e}"))
    };
    run(train_on(&on_cpu, None, None, false));
    let checkpoint = run(train_on(&on_wgpu, Some("wgpu"), None, false));

    // Both stages, every logged loss, on real HDM05 windows through FK.
    let (cpu, gpu) = (logged(&on_cpu), logged(&on_wgpu));
    assert_eq!(cpu.len(), gpu.len());
    assert!(cpu.iter().any(|(_, name, _)| name == "wasserstein"));
    assert!(cpu.iter().any(|(_, name, _)| name == "g_adv"));
    let mut worst = 0.0f32;
    for ((step, name, a), (step_b, name_b, b)) in cpu.iter().zip(&gpu) {
        assert_eq!((step, name), (step_b, name_b));
        assert!(
            close(*a, *b, LOSS_TOLERANCE),
            "step {step} {name}: cpu {a}, wgpu {b}"
        );
        worst = worst.max((a - b).abs() / a.abs().max(b.abs()).max(1.0));
    }
    eprintln!("largest relative difference of a logged loss, cpu against wgpu: {worst:e}");

    // The wgpu run's checkpoint: its generator gives the same frames on the CPU as
    // on wgpu, within float tolerance.
    let c = Checkpoint::read(&checkpoint).unwrap();
    let on_gpu = c.generator(&wgpu()).unwrap();
    let on_cpu_generator = c.generator(&inference_device()).unwrap();
    let (k, l, n, t) = (
        c.header.model.classes,
        c.header.model.latent,
        c.header.model.noise,
        30,
    );
    let rng = seeded_rng(8);
    let inputs = |device: &Device| {
        let mut y = vec![0.0f32; 2 * k];
        y[1] = 1.0;
        y[k + 3] = 1.0;
        let h0 = uniform(&mut rng.clone(), 2 * l, -1.0, 1.0);
        let xi = standard_normal(&mut rng.clone(), 2 * (t - 1) * n);
        (
            Tensor::<2>::from_data(TensorData::new(y, [2, k]), device),
            Tensor::<2>::from_data(TensorData::new(h0, [2, l]), device),
            Tensor::<3>::from_data(TensorData::new(xi, [2, t - 1, n]), device),
        )
    };
    let (y, h0, xi) = inputs(&wgpu());
    let a = on_gpu.forward(y, h0, xi).poses.into_data();
    let (y, h0, xi) = inputs(&inference_device());
    let b = on_cpu_generator.forward(y, h0, xi).poses.into_data();
    let (a, b) = (
        a.try_to_vec::<f32>().unwrap(),
        b.try_to_vec::<f32>().unwrap(),
    );
    let largest = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f32::max);
    eprintln!("largest difference of a frame's feature, wgpu against the CPU: {largest:e}");
    assert!(
        largest < 1e-4,
        "frames differ by {largest} between wgpu and the CPU"
    );

    // The sampler (the CPU's dedicated inference path) makes its clips.
    let sampler = Sampler::from_checkpoint(&checkpoint).unwrap();
    let mut mix = vec![0.0; k];
    mix[0] = 1.0;
    let clip = sampler.sample(&mix, 60, 1).unwrap();
    assert!(clip.features.iter().all(|v| v.is_finite()));

    // The wgpu run resumes on the CPU: four more steps, as the CPU's own run does.
    let total = c.header.train.stage1_steps + c.header.train.stage2_steps;
    run(train_on(&on_wgpu, Some("cpu"), Some(total + 4), true));
    run(train_on(&on_cpu, Some("cpu"), Some(total + 4), true));
    let resumed = Checkpoint::read(&checkpoint).unwrap().header.step;
    assert_eq!(resumed as usize, total + 4);
    let (cpu, gpu) = (logged(&on_cpu), logged(&on_wgpu));
    for ((step, name, a), (_, _, b)) in cpu.iter().zip(&gpu).filter(|(r, _)| r.0 > total as u64) {
        assert!(
            close(*a, *b, LOSS_TOLERANCE),
            "resumed step {step} {name}: {a} against {b}"
        );
    }
}

/// A trainer of the tiny model past stage 1, on the CPU.
fn past_stage1(config: motion_studio::model::TrainConfig) -> Trainer {
    let data = synthetic_set(3);
    let mut trainer = Trainer::new(tiny_model(), config, &training_device()).unwrap();
    let mut rng = seeded_rng(2);
    for _ in 0..2 {
        trainer.stage1_iteration(&data, &mut rng).unwrap();
    }
    trainer
}

/// Every parameter of the generator and the classifier, flattened.
fn weights(trainer: &Trainer) -> Vec<f32> {
    let nets = &trainer.nets;
    let mut out = Vec::new();
    for t in [
        nets.generator.lstm.input.weight.val(),
        nets.generator.head.weight.val(),
    ] {
        out.extend(t.into_data().try_to_vec::<f32>().unwrap());
    }
    out.extend(
        (nets.classifier.net.fc2.weight.val().into_data())
            .try_to_vec::<f32>()
            .unwrap(),
    );
    out
}

#[test]
fn data_parallel_stage2_on_two_devices_equals_one_device_with_the_whole_batch() {
    let data = synthetic_set(3);
    // Mixtures and a rollout longer than the window: every part of the batch splits.
    let config = tiny_train()
        .with_stage2_batch(16)
        .with_mix_clips(4)
        .with_rollout(24)
        .with_g_steps(2);
    for devices in [
        vec![training_device(), training_device()],
        vec![training_device(), wgpu().autodiff()],
    ] {
        let mut one = past_stage1(config.clone());
        let mut two = past_stage1(config.clone());
        two.set_devices(devices.clone()).unwrap();
        assert_eq!(two.data_parallel_devices().len(), 2);
        let mut rng = seeded_rng(5);
        for iteration in 0..3 {
            let a = one.stage2_iteration(&data, &mut rng.clone()).unwrap();
            let b = two.stage2_iteration(&data, &mut rng).unwrap();
            assert_eq!(a.values.len(), b.values.len());
            for ((name, x), (name_b, y)) in a.values.iter().zip(&b.values) {
                assert_eq!(name, name_b);
                assert!(
                    close(*x, *y, 1e-4),
                    "{devices:?} iteration {iteration} {name}: one device {x}, two {y}"
                );
            }
        }
        let (a, b) = (weights(&one), weights(&two));
        let largest = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max);
        assert!(largest < 1e-4, "{devices:?}: weights differ by {largest}");
    }

    // A batch that does not split evenly is refused, naming the key.
    let mut three = past_stage1(config);
    let e = three
        .set_devices(vec![training_device(); 3])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("stage2_batch = 16") && e.contains("3 devices"),
        "{e}"
    );
}
