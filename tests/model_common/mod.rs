//! Synthetic data and small models shared by the model tests.
#![allow(dead_code)]

use motion_studio::model::{ModelConfig, TrainConfig};
use motion_studio::train::{TrainClip, TrainingSet};

pub const CLASSES: usize = 3;
pub const DIM: usize = 6;

/// Per-class sinusoids: class k moves every dimension at its own frequency and
/// amplitude, so a sequence model can tell the classes apart from a few frames.
pub fn synthetic_set(clips_per_class: usize) -> TrainingSet {
    let mut clips = Vec::new();
    for class in 0..CLASSES {
        for c in 0..clips_per_class {
            let frames = 20 + 7 * c; // some shorter than a 32-frame window
            let mut features = Vec::with_capacity(frames * DIM);
            for t in 0..frames {
                for j in 0..DIM {
                    let freq = 0.15 + 0.2 * class as f32;
                    let phase = j as f32 * 0.7 + c as f32 * 0.3;
                    let amp = 1.0 + class as f32;
                    features.push(amp * (freq * t as f32 + phase).sin() + 0.3 * j as f32);
                }
            }
            clips.push(TrainClip {
                class,
                frames,
                features,
                rotations: Vec::new(),
            });
        }
    }
    TrainingSet::from_features(
        clips,
        DIM,
        (0..CLASSES).map(|k| format!("class{k}")).collect(),
        30.0,
        vec!["root".into(), "a".into()],
        vec![-1, 0],
    )
    .expect("valid synthetic set")
}

/// A model small enough for debug-profile tests.
pub fn tiny_model() -> ModelConfig {
    ModelConfig::new(CLASSES, DIM)
        .with_latent(4)
        .with_noise(8)
        .with_generator_hidden(24)
        .with_decoder_hidden(32)
        .with_sequence_hidden(24)
        .with_head_hidden(32)
        .with_critic_hidden(32)
}

/// A short schedule for the tiny model.
pub fn tiny_train() -> TrainConfig {
    TrainConfig::new()
        .with_seed(7)
        .with_stage1_batch(32)
        .with_stage2_batch(16)
        .with_window(16)
}
