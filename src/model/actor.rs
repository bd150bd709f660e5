//! The ACTOR baseline (Petrovich, Black and Varol, ICCV 2021): a transformer VAE
//! conditioned on the action, the method later action-to-motion papers report against.
//!
//! The encoder reads a clip's poses with two learnt tokens of its class in front (the
//! "mu" and "sigma" tokens) and returns the clip's Gaussian from their two outputs.
//! The decoder is queried by sinusoidal positions of the frames' times; its memory is
//! one token, the sampled latent plus a learnt bias of the class. A mixture of classes
//! interpolates the tokens and the bias (ACTOR's own way to mix). Sampling draws the
//! latent from N(0, I) and runs the decoder alone; a frame's time may be fractional, so
//! a clip can be decoded at any rate.
//!
//! With the rotation representation the output layer emits the rig's rotation
//! features and the same forward kinematics as the paper's decoder (`model::fk`) turns
//! them into positions.

use burn::module::Param;
use burn::nn::transformer::{
    TransformerDecoder, TransformerDecoderConfig, TransformerDecoderInput, TransformerEncoder,
    TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use super::fk::PoseFk;

/// Sizes of an [`Actor`] (built from a [`ModelConfig`](super::ModelConfig)).
#[derive(Config, Debug)]
pub struct ActorConfig {
    /// K.
    pub classes: usize,
    /// D, the position features the encoder reads.
    pub pose_dim: usize,
    /// The output layer's size: D, or the rotation features.
    pub output_dim: usize,
    /// Token width, which is also the latent size.
    pub width: usize,
    /// Layers of the encoder, and of the decoder.
    pub layers: usize,
    /// Attention heads.
    pub heads: usize,
    /// Feed-forward width inside each layer.
    pub feed_forward: usize,
    /// Dropout inside the layers (ACTOR's 0.1).
    #[config(default = 0.1)]
    pub dropout: f64,
}

/// The VAE: encoder and decoder, each a stack of burn's transformer layers.
#[derive(Module, Debug)]
pub struct Actor {
    /// Pose -> token: [D] -> [W].
    pub embed: Linear,
    /// The classes' "mu" tokens, [K, W].
    pub mu_tokens: Param<Tensor<2>>,
    /// The classes' "sigma" (log-variance) tokens, [K, W].
    pub sigma_tokens: Param<Tensor<2>>,
    /// The classes' bias added to the latent in the decoder's memory, [K, W].
    pub class_bias: Param<Tensor<2>>,
    /// Reads [mu token, sigma token, poses].
    pub encoder: TransformerEncoder,
    /// Reads the time queries, attending to the memory token.
    pub decoder: TransformerDecoder,
    /// Token -> frame: [W] -> D or the rotation features.
    pub output: Linear,
    /// Rotation features -> positions (from the data, not the weights).
    #[module(skip)]
    pub fk: Option<PoseFk>,
    /// W.
    pub width: usize,
}

/// What the encoder makes of a clip.
#[derive(Debug, Clone)]
pub struct Posterior {
    /// [B, W].
    pub mu: Tensor<2>,
    /// log sigma^2, [B, W].
    pub log_var: Tensor<2>,
}

impl ActorConfig {
    /// Builds the VAE: burn's default initialisation, class tokens N(0, 1) as
    /// `torch.randn` gives ACTOR's.
    pub fn init(&self, device: &Device) -> Actor {
        let tokens = || {
            Param::from_tensor(Tensor::random(
                [self.classes, self.width],
                burn::tensor::Distribution::Normal(0.0, 1.0),
                device,
            ))
        };
        Actor {
            embed: LinearConfig::new(self.pose_dim, self.width).init(device),
            mu_tokens: tokens(),
            sigma_tokens: tokens(),
            class_bias: tokens(),
            encoder: TransformerEncoderConfig::new(
                self.width,
                self.feed_forward,
                self.heads,
                self.layers,
            )
            .with_dropout(self.dropout)
            .init(device),
            decoder: TransformerDecoderConfig::new(
                self.width,
                self.feed_forward,
                self.heads,
                self.layers,
            )
            .with_dropout(self.dropout)
            .init(device),
            output: LinearConfig::new(self.width, self.output_dim).init(device),
            fk: None,
            width: self.width,
        }
    }
}

impl Actor {
    /// The VAE with the forward kinematics its rotation output needs; `None` for
    /// positions.
    pub fn with_fk(mut self, fk: Option<PoseFk>) -> Self {
        self.fk = fk;
        self
    }

    /// x: [B, T, D] normalised poses, y: [B, K] -> the posterior, mu and log_var [B, W]
    pub fn encode(&self, x: Tensor<3>, y: Tensor<2>) -> Posterior {
        let [batch, frames, _] = x.dims();
        let device = x.device();
        let mu = y.clone().matmul(self.mu_tokens.val()).unsqueeze_dim::<3>(1); // [B, 1, W]
        let sigma = y.matmul(self.sigma_tokens.val()).unsqueeze_dim::<3>(1);
        let tokens = Tensor::cat(vec![mu, sigma, self.embed.forward(x)], 1); // [B, T+2, W]
        let times: Vec<f64> = (0..frames + 2).map(|t| t as f64).collect();
        let tokens = tokens + positions(&times, self.width, &device).unsqueeze_dim::<3>(0);
        let out = self
            .encoder
            .forward(TransformerEncoderInput::new(tokens.clone())); // [B, T+2, W]
        let first = |k: usize| out.clone().narrow(1, k, 1).reshape([batch, self.width]);
        Posterior {
            mu: first(0),
            log_var: first(1),
        }
    }

    /// The decoder's raw output at `times` (in model frames, any real value):
    /// z: [B, W], y: [B, K] -> [B, T, output]
    pub fn decode_raw(&self, z: Tensor<2>, y: Tensor<2>, times: &[f64]) -> Tensor<3> {
        let batch = z.dims()[0];
        let device = z.device();
        let memory = (z + y.matmul(self.class_bias.val())).unsqueeze_dim::<3>(1); // [B, 1, W]
        let queries = positions(times, self.width, &device)
            .unsqueeze_dim::<3>(0)
            .expand([batch, times.len(), self.width]); // [B, T, W]
        let out = self
            .decoder
            .forward(TransformerDecoderInput::new(queries, memory));
        self.output.forward(out)
    }

    /// Normalised poses at `times`: the raw output, through forward kinematics for a
    /// rotation model. z: [B, W], y: [B, K] -> poses [B, T, D]
    pub fn decode(&self, z: Tensor<2>, y: Tensor<2>, times: &[f64]) -> Tensor<3> {
        let raw = self.decode_raw(z, y, times);
        self.to_poses(raw)
    }

    /// The raw output as normalised poses: [B, T, output] -> [B, T, D]
    pub fn to_poses(&self, raw: Tensor<3>) -> Tensor<3> {
        match &self.fk {
            None => raw,
            Some(fk) => {
                let [batch, frames, dim] = raw.dims();
                let poses = fk.forward(raw.reshape([batch * frames, dim]));
                let pose_dim = poses.dims()[1];
                poses.reshape([batch, frames, pose_dim])
            }
        }
    }
}

/// The model frames 0, 1, ..., frames - 1, as the decoder's query times.
pub fn frame_times(frames: usize) -> Vec<f64> {
    (0..frames).map(|t| t as f64).collect()
}

/// Sinusoidal positions (Vaswani et al.) at real-valued times: [T] -> [T, W], with
/// sin(t w_i) and cos(t w_i) for w_i = 10000^(-2i/W).
pub fn positions(times: &[f64], width: usize, device: &Device) -> Tensor<2> {
    let mut data = vec![0.0f32; times.len() * width];
    for (row, &t) in data.chunks_mut(width).zip(times) {
        for (i, value) in row.iter_mut().enumerate() {
            let rate = 10_000f64.powf(-((i / 2 * 2) as f64) / width as f64);
            *value = if i % 2 == 0 {
                (t * rate).sin()
            } else {
                (t * rate).cos()
            } as f32;
        }
    }
    Tensor::from_data(TensorData::new(data, [times.len(), width]), device)
}
