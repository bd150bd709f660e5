//! The paper's networks: generator G (SLTC + GSDC), classifier C, discriminator D and
//! the stage-1 critic, and the ACTOR baseline's VAE, all `#[derive(Module)]` structs
//! built from one [`ModelConfig`].

pub mod actor;
pub mod classifier;
pub mod config;
pub mod critic;
pub mod discriminator;
mod error;
mod fastmath;
pub mod fk;
mod fk_op;
mod flex_buffers;
pub mod generator;
pub mod inference;
pub mod lstm;
mod lstm_cell;
pub mod lstm_kernel;
pub mod lstm_op;

pub use actor::Actor;
pub use classifier::Classifier;
pub use config::{ModelConfig, Networks, TrainConfig};
pub use critic::Critic;
pub use discriminator::Discriminator;
pub use error::{DIVERGED, ModelError};
pub use fk::PoseFk;
pub use generator::{FrameDecoder, Generator, GeneratorOutput};
pub use inference::InferenceGenerator;

use burn::prelude::*;

/// Rows of one-hot labels: [labels.len(), classes].
pub fn one_hot(labels: &[usize], classes: usize, device: &Device) -> Tensor<2> {
    let mut data = vec![0.0f32; labels.len() * classes];
    for (row, &label) in labels.iter().enumerate() {
        data[row * classes + label] = 1.0;
    }
    Tensor::from_data(TensorData::new(data, [labels.len(), classes]), device)
}
