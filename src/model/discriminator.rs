//! The stage-2 discriminator D on (sequence, label) pairs: a standard GAN
//! discriminator (sigmoid cross-entropy), not a critic.

use burn::prelude::*;

use super::classifier::{SequenceNet, motion_features};

/// D: (sequence, label) -> one logit.
#[derive(Module, Debug)]
pub struct Discriminator {
    /// BiLSTM + head with one output; its input is [x_t, x_{t+1} - x_t, y].
    pub net: SequenceNet,
    /// See [`ModelConfig::velocity_scale`](super::ModelConfig).
    pub velocity_scale: f64,
}

impl Discriminator {
    /// x: [B, T, D] (T >= 2), y: [B, K] (one-hot, mixed or C's probabilities)
    /// -> logit [B, 1]
    pub fn forward(&self, x: Tensor<3>, y: Tensor<2>) -> Tensor<2> {
        let features = motion_features(x, self.velocity_scale); // [B, T-1, 2D]
        let [batch, steps, _] = features.dims();
        let classes = y.dims()[1];
        let y_steps = y.unsqueeze_dim::<3>(1).expand([batch, steps, classes]);
        self.net.forward(Tensor::cat(vec![features, y_steps], 2))
    }
}
