//! The classifier C, and the BiLSTM sequence network it shares in shape with the
//! discriminator D.

use burn::nn::{Linear, LinearConfig, Relu};
use burn::prelude::*;

use super::lstm::{Lstm, LstmConfig};

/// Sizes of a [`SequenceNet`].
#[derive(Config, Debug)]
pub struct SequenceNetConfig {
    /// Features per step.
    pub d_input: usize,
    /// BiLSTM units per direction.
    pub hidden: usize,
    /// Dense head width.
    pub head_hidden: usize,
    /// Outputs.
    pub d_output: usize,
}

/// BiLSTM over per-step features, mean-pooled over time (so any length works and the
/// head stays small, unlike the authors' concatenation of all steps), then
/// Linear -> ReLU -> Linear.
#[derive(Module, Debug)]
pub struct SequenceNet {
    /// Forward direction.
    pub forward_lstm: Lstm,
    /// Backward direction.
    pub backward_lstm: Lstm,
    /// 2H -> head_hidden.
    pub fc1: Linear,
    /// ReLU.
    pub act: Relu,
    /// head_hidden -> outputs.
    pub fc2: Linear,
}

impl SequenceNetConfig {
    /// Builds the network (burn's default Linear init for the head).
    pub fn init(&self, device: &Device) -> SequenceNet {
        let lstm = LstmConfig::new(self.d_input, self.hidden);
        SequenceNet {
            forward_lstm: lstm.init(device),
            backward_lstm: lstm.init(device),
            fc1: LinearConfig::new(2 * self.hidden, self.head_hidden).init(device),
            act: Relu::new(),
            fc2: LinearConfig::new(self.head_hidden, self.d_output).init(device),
        }
    }
}

impl SequenceNet {
    /// features: [B, S, F] -> [B, outputs]
    pub fn forward(&self, features: Tensor<3>) -> Tensor<2> {
        self.fc2.forward(self.embed(features))
    }

    /// The head's hidden layer, after its ReLU: the features evaluation compares
    /// (FID, diversity) when this network is the recogniser.
    ///
    /// features: [B, S, F] -> [B, head_hidden]
    pub fn embed(&self, features: Tensor<3>) -> Tensor<2> {
        let both = Tensor::cat(
            vec![
                self.forward_lstm.forward(features.clone(), false),
                self.backward_lstm.forward(features, true),
            ],
            2,
        ); // [B, S, 2H]
        let pooled = both.mean_dim(1).squeeze_dim::<2>(1); // [B, 2H]
        self.act.forward(self.fc1.forward(pooled))
    }
}

/// Per-step positions and velocities, the velocities times `velocity_scale`:
/// x: [B, T, D] -> [B, T-1, 2D] = [x_t, s (x_{t+1} - x_t)].
pub fn motion_features(x: Tensor<3>, velocity_scale: f64) -> Tensor<3> {
    let steps = x.dims()[1] - 1;
    let now = x.clone().narrow(1, 0, steps);
    let next = x.narrow(1, 1, steps);
    Tensor::cat(
        vec![now.clone(), (next - now).mul_scalar(velocity_scale)],
        2,
    )
}

/// C: sequence -> class logits.
#[derive(Module, Debug)]
pub struct Classifier {
    /// BiLSTM + head with K outputs.
    pub net: SequenceNet,
    /// See [`ModelConfig::velocity_scale`](super::ModelConfig).
    pub velocity_scale: f64,
}

impl Classifier {
    /// x: [B, T, D] (T >= 2) -> logits [B, K]
    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        self.net.forward(motion_features(x, self.velocity_scale))
    }

    /// x: [B, T, D] -> head features [B, head_hidden] (see [`SequenceNet::embed`])
    pub fn embed(&self, x: Tensor<3>) -> Tensor<2> {
        self.net.embed(motion_features(x, self.velocity_scale))
    }
}
