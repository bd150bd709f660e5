//! Forward kinematics of the rotation decoder (src/model/fk.rs): the fused CPU op
//! gives the outputs and gradients of the same kinematics in burn's own ops, on the
//! real rig and statistics of HDM05, with and without autodiff; and the term that
//! keeps the decoder's 6-D output near orthonormal is 0 on real rotations and trains
//! the decoder towards them.

mod common;

use burn::prelude::*;
use motion_studio::dataset::{DataConfig, Dataset};
use motion_studio::device::{inference_device, training_device};
use motion_studio::model::{ModelConfig, PoseFk, TrainConfig};
use motion_studio::rng::seeded_rng;
use motion_studio::train::{Losses, Trainer, TrainingSet};

/// HDM05's train set and a rotation model of its size (untrained sizes left default).
fn hdm05() -> (TrainingSet, ModelConfig) {
    let config = DataConfig {
        fps: 15.0,
        ..DataConfig::default()
    };
    let ds = Dataset::load(&common::hdm05(), &config).unwrap();
    let set = TrainingSet::from_dataset(&ds, 16).unwrap();
    let mut model = ModelConfig::new(set.classes(), set.dim()).with_rotations(true);
    model.rotation_dim = ds.rig.dim();
    (set, model)
}

fn hdm05_fk() -> PoseFk {
    let (set, model) = hdm05();
    set.info
        .pose_fk(&model)
        .unwrap()
        .expect("a rotation model has kinematics")
}

fn values(n: usize, seed: usize) -> Vec<f32> {
    (0..n)
        .map(|k| (((k + seed) * 7919 % 1000) as f32 / 500.0 - 1.0) * 1.5)
        .collect()
}

fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn the_fused_kinematics_match_burns_ops_in_values_and_gradients() {
    let fk = hdm05_fk();
    let (rows, dim) = (37, fk.rotation_dim());
    let input = values(rows * dim, 3);
    let weights = values(rows * fk.rig.position_dim(), 11);
    for device in [training_device(), inference_device()] {
        let x = || Tensor::<2>::from_data(TensorData::new(input.clone(), [rows, dim]), &device);
        let fused = to_vec(fk.forward(x()));
        let generic = to_vec(fk.forward_generic(x()));
        let err = max_diff(&fused, &generic);
        assert!(err < 1e-4, "outputs differ by {err}");
        assert_eq!(
            fused,
            fk.positions(&input),
            "the fused op runs the sampler's kinematics"
        );
    }
    let device = training_device();
    let x = Tensor::<2>::from_data(TensorData::new(input, [rows, dim]), &device).require_grad();
    let w = Tensor::<2>::from_data(
        TensorData::new(weights, [rows, fk.rig.position_dim()]),
        &device,
    );
    let fused = x
        .grad(&(fk.forward(x.clone()) * w.clone()).sum().backward())
        .unwrap();
    let generic = x
        .grad(&(fk.forward_generic(x.clone()) * w).sum().backward())
        .unwrap();
    let (fused, generic) = (to_vec(fused), to_vec(generic));
    let scale = generic.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let err = max_diff(&fused, &generic);
    assert!(scale > 1e-3, "the gradient is not all zero");
    assert!(
        err <= 1e-4 * scale.max(1.0),
        "gradients differ by {err} (largest {scale})"
    );
}

#[test]
fn the_orthonormality_term_is_zero_on_real_rotations_and_grows_off_them() {
    let (set, model) = hdm05();
    let fk = set.info.pose_fk(&model).unwrap().unwrap();
    let dim = fk.rotation_dim();
    let frames = 20;
    let real = set.clips[0].rotations[..frames * dim].to_vec();
    let device = inference_device();
    let score = |v: &[f32]| {
        let t = Tensor::<2>::from_data(TensorData::new(v.to_vec(), [frames, dim]), &device);
        fk.orthonormality(t).into_scalar::<f32>()
    };
    let on_real = score(&real);
    assert!(on_real < 1e-6, "real rotations score {on_real}");
    // The root's first column shrunk to a tenth: the shape a decoder flips a limb at.
    let mut raw = real.clone();
    fk.rotation.denormalise(&mut raw);
    for frame in raw.chunks_exact_mut(dim) {
        for v in &mut frame[3..6] {
            *v *= 0.1;
        }
    }
    fk.rotation.normalise(&mut raw);
    let shrunk = score(&raw);
    assert!(shrunk > 0.01, "a shrunk column scores {shrunk}");
}

/// `model` made small and trained `steps` stage-1 steps on `set` from seed 7, with
/// `terms` (the stage-1 terms under test) set on a small batch: the trainer and its
/// last step's losses.
fn stage_one(
    set: &TrainingSet,
    model: &ModelConfig,
    terms: impl FnOnce(TrainConfig) -> TrainConfig,
    steps: usize,
) -> (Trainer, Losses) {
    let model = (model.clone().with_latent(4))
        .with_noise(8)
        .with_decoder_hidden(32)
        .with_critic_hidden(32);
    let config = (TrainConfig::new().with_seed(7))
        .with_stage1_batch(32)
        .with_critic_steps(1)
        .with_stage1_lr(1e-3);
    let trainer = Trainer::new(model, terms(config), &training_device()).unwrap();
    let mut trainer = trainer.on_data(&set.info).unwrap();
    let mut rng = seeded_rng(3);
    let mut last = Losses::default();
    for _ in 0..steps {
        last = trainer.stage1_iteration(set, &mut rng).unwrap();
    }
    (trainer, last)
}

#[test]
fn stage_one_with_the_orthonormality_term_learns_nearer_orthonormal_rotations() {
    let (set, model) = hdm05();
    let final_norm = |weight: f64| {
        let (_, last) = stage_one(&set, &model, |c| c.with_rotation_norm_weight(weight), 40);
        last.get("rotation_norm").expect("rotation_norm is logged")
    };
    let (off, on) = (final_norm(0.0), final_norm(10.0));
    assert!(off.is_finite() && off > 0.0, "{off}");
    eprintln!("rotation_norm after 40 steps: {on} with the term, {off} without");
    assert!(on < 0.5 * off, "{on} with the term vs {off} without");
}

#[test]
fn stage_one_with_the_gain_term_learns_a_more_even_decoder() {
    use motion_studio::model::one_hot;
    use motion_studio::rng::uniform;
    use motion_studio::train::stage1::{gain_excess, gain_steps};
    let (set, model) = hdm05();
    let device = training_device();
    // The same 256 latents and steps for both decoders, decoded as one batch as the
    // term decodes them.
    let n = 256;
    let mut draw = seeded_rng(11);
    let h = uniform(&mut draw, n * 4, -1.0, 1.0);
    let steps = gain_steps(&mut draw, n, 4);
    let labels: Vec<usize> = (0..n).map(|i| i % set.classes()).collect();
    let excess_after = |weight: f64| {
        let (trainer, last) = stage_one(&set, &model, |c| c.with_decoder_gain_weight(weight), 60);
        let logged = last.get("decoder_gain");
        let tensor =
            |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [n, 4]), &device);
        let stepped: Vec<f32> = h.iter().zip(&steps).map(|(a, b)| a + b).collect();
        let y = one_hot(&labels, set.classes(), &device);
        let poses = trainer.nets.generator.decoder.forward(
            Tensor::cat(vec![tensor(&h), tensor(&stepped)], 0),
            Tensor::cat(vec![y.clone(), y], 0),
        );
        let moved = poses.clone().narrow(0, n, n) - poses.narrow(0, 0, n);
        (gain_excess(moved).into_scalar::<f32>(), logged)
    };
    let ((off, off_logged), (on, on_logged)) = (excess_after(0.0), excess_after(20.0));
    eprintln!("gain excess after 60 steps: {on} with the term, {off} without");
    assert!(
        off_logged.is_none(),
        "off, the term is neither run nor logged"
    );
    assert!(on_logged.is_some_and(f32::is_finite), "{on_logged:?}");
    assert!(off.is_finite() && off > 0.0, "{off}");
    assert!(on < 0.5 * off, "{on} with the term vs {off} without");
}
