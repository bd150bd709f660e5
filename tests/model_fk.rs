//! Forward kinematics of the rotation decoder (src/model/fk.rs): the fused CPU op
//! gives the outputs and gradients of the same kinematics in burn's own ops, on the
//! real rig and statistics of HDM05, with and without autodiff.

mod common;

use burn::prelude::*;
use motion_studio::dataset::{DataConfig, Dataset};
use motion_studio::device::{inference_device, training_device};
use motion_studio::model::{ModelConfig, PoseFk};
use motion_studio::train::TrainingSet;

fn hdm05_fk() -> PoseFk {
    let config = DataConfig {
        fps: 15.0,
        ..DataConfig::default()
    };
    let ds = Dataset::load(&common::hdm05(), &config).unwrap();
    let set = TrainingSet::from_dataset(&ds, 16).unwrap();
    let mut model = ModelConfig::new(set.classes(), set.dim()).with_rotations(true);
    model.rotation_dim = ds.rig.dim();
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
