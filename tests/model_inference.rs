//! The dedicated CPU inference path (src/model/inference/) gives the numbers burn's
//! generator gives, on the trained weights of the shipped model (rotation decoder,
//! whose forward kinematics run in burn's fused op on one side and on plain f32 on
//! the other) and of the position-decoder model it replaced.

use std::path::Path;

use burn::module::Module;
use burn::prelude::*;
use motion_studio::checkpoint::Checkpoint;
use motion_studio::device::inference_device;
use motion_studio::model::{Generator, InferenceGenerator};
use motion_studio::rng::{seeded_rng, standard_normal, uniform};
use motion_studio::sample::LATENT_BOUND;

fn shipped(name: &str) -> (Generator, Device) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(name);
    let device = inference_device();
    let checkpoint = Checkpoint::read(&path).expect("the shipped model loads");
    let generator = checkpoint.generator(&device).expect("its generator");
    (generator.valid(), device)
}

fn flat<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn the_fused_path_gives_burns_numbers_on_the_shipped_model() {
    fused_path_gives_burns_numbers("assets/hdm05.ckpt", true, Own::default());
}

#[test]
fn the_fused_path_gives_burns_numbers_with_another_leak() {
    let leak = Some(0.1);
    fused_path_gives_burns_numbers(
        "assets/hdm05.ckpt",
        true,
        Own {
            leak,
            ..Own::default()
        },
    );
}

#[test]
fn the_fused_path_gives_burns_numbers_without_smoothing_and_with_more() {
    for smoothing in [0.0, 0.8] {
        let own = Own {
            smoothing: Some(smoothing),
            ..Own::default()
        };
        fused_path_gives_burns_numbers("assets/hdm05.ckpt", true, own);
    }
}

#[test]
fn the_fused_path_gives_burns_numbers_with_the_lstm_warmed_up_or_not() {
    // HDM05's model: Bandai's decoder has folds (README, "Short of the mark") where
    // paths 5e-7 apart decode 2e-3 apart, with or without the warm-up.
    for (name, warmup) in [("assets/hdm05.ckpt", 0), ("assets/hdm05.ckpt", 15)] {
        let own = Own {
            warmup: Some(warmup),
            ..Own::default()
        };
        fused_path_gives_burns_numbers(name, true, own);
    }
}

#[test]
fn the_fused_path_gives_burns_numbers_on_the_position_decoder() {
    let name = "assets/baselines/hdm05-positions.ckpt";
    fused_path_gives_burns_numbers(name, false, Own::default());
}

/// A sampling setting of the model's own (`None`) or one in its place: `latent_leak`
/// (the shipped one's leaky since session 9), `latent_smoothing` (since session 17),
/// `lstm_warmup`.
#[derive(Default)]
struct Own {
    leak: Option<f64>,
    smoothing: Option<f64>,
    warmup: Option<usize>,
}

fn fused_path_gives_burns_numbers(name: &str, rotations: bool, own: Own) {
    let (mut generator, device) = shipped(name);
    if let Some(leak) = own.leak {
        generator.latent_leak = leak;
    }
    if let Some(smoothing) = own.smoothing {
        generator.latent_smoothing = smoothing;
    }
    if let Some(warmup) = own.warmup {
        generator.lstm_warmup = warmup;
    }
    let run = |frames: usize| generator.lstm_warmup + frames - 1;
    assert_eq!(generator.decoder.fk.is_some(), rotations, "{name}");
    let fast = InferenceGenerator::from_generator(&generator).expect("a latent model");
    let (classes, latent, noise) = (
        generator.decoder.fc1.weight.dims()[0] - generator.latent,
        generator.latent,
        generator.noise,
    );
    let mut one_hot = vec![0.0; classes];
    one_hot[3] = 1.0;
    let mut half = vec![0.0; classes];
    half[0] = 0.5;
    half[classes - 2] = 0.5;
    let even = vec![1.0 / classes as f32; classes];
    for (case, (mix, frames, bound)) in [
        (&one_hot, 8, Some(LATENT_BOUND)),
        (&half, 64, Some(LATENT_BOUND)),
        (&even, 200, Some(LATENT_BOUND)),
        (&half, 48, None),
    ]
    .into_iter()
    .enumerate()
    {
        let mut rng = seeded_rng(case as u64);
        let h0 = uniform(&mut rng, latent, -1.0, 1.0);
        let xi = standard_normal(&mut rng, run(frames) * noise);
        let ours = fast.generate(mix, &h0, &xi, bound.map(|b| b as f32));
        assert_eq!(
            ours.rotations.is_some(),
            rotations,
            "rotation features beside the poses"
        );
        let burn = generator.forward_bounded(
            Tensor::from_data(TensorData::new(mix.clone(), [1, classes]), &device),
            Tensor::from_data(TensorData::new(h0, [1, latent]), &device),
            Tensor::from_data(TensorData::new(xi, [1, run(frames), noise]), &device),
            bound,
        );
        assert_eq!(
            ours.latents.len(),
            frames * latent,
            "the warm-up makes no frames"
        );
        let (poses, latents) = (flat(burn.poses), flat(burn.latents));
        assert_eq!(ours.poses.len(), poses.len());
        let scale = poses.iter().map(|v| v.abs()).fold(0.0, f32::max);
        let (dp, dl) = (
            max_abs_diff(&ours.poses, &poses),
            max_abs_diff(&ours.latents, &latents),
        );
        eprintln!(
            "case {case}: {frames} frames, max |diff| poses {dp:.2e} (of {scale:.2}), latents {dl:.2e}"
        );
        // Float sums in another order, fused multiply-adds and a polynomial exp:
        // measured 2e-6 on poses (1e-5 on the unbounded path, whose poses reach 12)
        // in units of the data's standard deviation, and no growth over 200 frames.
        // With a leak the weights were not trained for, the unbounded case 3 once
        // measured latents within 4e-7 but poses within 1.9e-4 after the decoder
        // and kinematics: the path is what this case checks.
        let pose_tolerance = if own.leak.is_some() { 1e-3 } else { 1e-4 };
        assert!(
            dp < pose_tolerance && dl < 1e-5,
            "case {case}: poses {dp}, latents {dl}"
        );
    }
}

#[test]
fn the_pose_space_baseline_has_no_fused_path() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/baselines/hdm05-pose-rnn.ckpt");
    let checkpoint = Checkpoint::read(&path).expect("the baseline loads");
    let generator = checkpoint.generator(&inference_device()).unwrap();
    assert!(InferenceGenerator::from_generator(&generator).is_none());
}

#[test]
fn clips_stepped_together_are_each_the_same_bit_for_bit_as_alone() {
    let (mut generator, _) = shipped("assets/hdm05.ckpt");
    // The warm-up's steps read a timeline's first label.
    generator.lstm_warmup = 7;
    let fast = InferenceGenerator::from_generator(&generator).expect("a latent model");
    let (classes, latent, noise, frames) = (11, generator.latent, generator.noise, 40);
    // Five clips (a group of four and one alone), each its own seed and label; one
    // label changes frame by frame, as a timeline's does.
    let clips: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = (0..5)
        .map(|c| {
            let mut rng = seeded_rng(100 + c as u64);
            let h0 = uniform(&mut rng, latent, -1.0, 1.0);
            let xi = standard_normal(&mut rng, (7 + frames - 1) * noise);
            let y = if c == 2 {
                (0..frames)
                    .flat_map(|f| {
                        let w = f as f32 / (frames - 1) as f32;
                        (0..classes).map(move |k| match k {
                            0 => 1.0 - w,
                            4 => w,
                            _ => 0.0,
                        })
                    })
                    .collect()
            } else {
                (0..classes).map(|k| f32::from(k == c)).collect()
            };
            (y, h0, xi)
        })
        .collect();
    let inputs: Vec<_> = (clips.iter())
        .map(|(y, h0, xi)| (y.as_slice(), h0.as_slice(), xi.as_slice()))
        .collect();
    let bound = Some(LATENT_BOUND as f32);
    let together = fast.latent_paths(&inputs, bound);
    assert_eq!(together.len(), 5);
    for (c, ((y, h0, xi), path)) in clips.iter().zip(&together).enumerate() {
        let alone = fast.generate(y, h0, xi, bound).latents;
        assert_eq!(path, &alone, "clip {c}");
        assert_eq!(path, &fast.latent_paths(&[inputs[c]], bound)[0], "clip {c}");
    }
    assert_ne!(together[0], together[1], "each clip its own path");
}
