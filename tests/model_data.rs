//! The training-set helpers: normalisation, windows with padding, frames, validation.

use motion_studio::device::inference_device;
use motion_studio::model::ModelError;
use motion_studio::rng::{seeded_rng, standard_normal};
use motion_studio::train::{TrainClip, TrainingSet};

fn set() -> TrainingSet {
    // Clip 0: 3 frames of class 0; clip 1: 50 frames of class 1. D = 2.
    let short = TrainClip {
        class: 0,
        frames: 3,
        features: vec![0.0, 10.0, 1.0, 11.0, 2.0, 12.0],
        rotations: Vec::new(),
    };
    let long = TrainClip {
        class: 1,
        frames: 50,
        features: (0..100)
            .map(|i| (i / 2) as f32 * if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect(),
        rotations: Vec::new(),
    };
    TrainingSet::from_features(
        vec![short, long],
        2,
        vec!["a".into(), "b".into()],
        30.0,
        vec!["root".into()],
        vec![-1],
    )
    .unwrap()
}

#[test]
fn from_features_z_scores_every_dimension() {
    let s = set();
    let frames: Vec<&[f32]> = s.clips.iter().flat_map(|c| c.features.chunks(2)).collect();
    for k in 0..2 {
        let n = frames.len() as f32;
        let mean = frames.iter().map(|f| f[k]).sum::<f32>() / n;
        let var = frames.iter().map(|f| (f[k] - mean).powi(2)).sum::<f32>() / n;
        assert!(
            mean.abs() < 1e-4 && (var - 1.0).abs() < 1e-3,
            "dim {k}: {mean} {var}"
        );
    }
    // Un-normalising gives the raw value back.
    let raw = s.clips[0].features[1] * s.info.norm.std[1] + s.info.norm.mean[1];
    assert!((raw - 10.0).abs() < 1e-4);
}

#[test]
fn short_clips_are_padded_by_holding_their_last_frame() {
    let s = set();
    let device = inference_device();
    let mut rng = seeded_rng(0);
    let mut seen_short = false;
    for _ in 0..20 {
        let batch = s.sample_windows(4, 8, &mut rng, &device);
        assert_eq!(batch.poses.dims(), [4, 8, 2]);
        let v = batch.poses.into_data().try_into_vec::<f32>().unwrap();
        for (b, &label) in batch.labels.iter().enumerate() {
            let frame = |t: usize| &v[(b * 8 + t) * 2..(b * 8 + t + 1) * 2];
            if label == 0 {
                seen_short = true;
                assert_eq!(frame(0), &s.clips[0].features[0..2]);
                for t in 2..8 {
                    assert_eq!(frame(t), &s.clips[0].features[4..6], "held last frame");
                }
            } else {
                // A window of the long clip: consecutive frames step by one raw unit.
                let step = (frame(1)[0] - frame(0)[0]) * s.info.norm.std[0];
                assert!((step - 1.0).abs() < 1e-4);
            }
        }
    }
    assert!(seen_short);
}

#[test]
fn frames_and_noise_have_the_asked_shapes_and_moments() {
    let s = set();
    let frames = s.sample_frames(10, &mut seeded_rng(1), &inference_device());
    assert_eq!(frames.poses.dims(), [10, 2]);
    assert_eq!(frames.labels.len(), 10);
    let z = standard_normal(&mut seeded_rng(2), 20_001);
    let mean = z.iter().sum::<f32>() / z.len() as f32;
    let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / z.len() as f32;
    assert!(
        mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
        "{mean} {var}"
    );
}

#[test]
fn inconsistent_sets_are_rejected() {
    let mut s = set();
    s.clips[0].class = 5;
    assert!(matches!(s.validate(), Err(ModelError::Data(_))));
    let mut s = set();
    s.info.norm.std.pop();
    assert!(s.validate().is_err());
    let mut s = set();
    s.clips[1].features.pop();
    assert!(s.validate().is_err());
    let bad = TrainClip {
        class: 0,
        frames: 2,
        features: vec![0.0; 3],
        rotations: Vec::new(),
    };
    assert!(
        TrainingSet::from_features(vec![bad], 2, vec!["a".into()], 30.0, vec![], vec![]).is_err()
    );
}
