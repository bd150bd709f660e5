//! The paper's networks: generator G (SLTC + GSDC), classifier C, discriminator D and
//! the stage-1 critic, all `#[derive(Module)]` structs built from one [`ModelConfig`].

pub mod classifier;
pub mod config;
pub mod critic;
pub mod discriminator;
mod fastmath;
pub mod generator;
pub mod inference;
pub mod lstm;
pub mod lstm_kernel;
pub mod lstm_op;
mod matmul;

pub use classifier::Classifier;
pub use config::{ModelConfig, Networks, TrainConfig};
pub use critic::Critic;
pub use discriminator::Discriminator;
pub use generator::{FrameDecoder, Generator, GeneratorOutput};
pub use inference::InferenceGenerator;
