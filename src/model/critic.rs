//! The stage-1 WGAN critic on single frames, with its input gradient in closed form.
//!
//! WGAN-GP needs d/d(weights) of a function of d(critic)/d(input). burn has only
//! first-order autodiff (calling `backward` on a gradient panics), so the input
//! gradient cannot come from a backward pass. For this two-layer MLP it is short to
//! write out by the chain rule:
//!
//! f(x, y) = relu([x, y] W1 + b1) w2 + b2,
//! df/dx  = (relu'(a) * w2^T) W1_x^T,   a = [x, y] W1 + b1,
//!
//! where W1_x are the rows of W1 that multiply x. relu' is a 0/1 mask whose own
//! derivative is zero almost everywhere, so treating it as a constant (detached) is
//! exact; everything else is ordinary tensor algebra that first-order autodiff
//! differentiates with respect to W1 and w2.

use burn::nn::{Linear, LinearConfig, Relu};
use burn::prelude::*;

/// Sizes of a [`Critic`].
#[derive(Config, Debug)]
pub struct CriticConfig {
    /// D.
    pub pose_dim: usize,
    /// K.
    pub classes: usize,
    /// Hidden width (1024 in the authors' code).
    pub hidden: usize,
}

/// [pose, y] -> Linear -> ReLU -> Linear 1.
#[derive(Module, Debug)]
pub struct Critic {
    /// [D + K] -> hidden.
    pub fc1: Linear,
    /// ReLU.
    pub act: Relu,
    /// hidden -> 1.
    pub fc2: Linear,
    /// D: the first D input rows of `fc1` see the pose.
    pub pose_dim: usize,
}

impl CriticConfig {
    /// Builds the critic (burn's default Linear init).
    pub fn init(&self, device: &Device) -> Critic {
        Critic {
            fc1: LinearConfig::new(self.pose_dim + self.classes, self.hidden).init(device),
            act: Relu::new(),
            fc2: LinearConfig::new(self.hidden, 1).init(device),
            pose_dim: self.pose_dim,
        }
    }
}

impl Critic {
    /// pose: [N, D], y: [N, K] -> score [N, 1]
    pub fn forward(&self, pose: Tensor<2>, y: Tensor<2>) -> Tensor<2> {
        let pre = self.fc1.forward(Tensor::cat(vec![pose, y], 1));
        self.fc2.forward(self.act.forward(pre))
    }

    /// The exact gradient of the score with respect to the pose, one row per sample,
    /// as a differentiable function of the critic's weights.
    ///
    /// pose: [N, D], y: [N, K] -> d score / d pose [N, D]
    pub fn input_gradient(&self, pose: Tensor<2>, y: Tensor<2>) -> Tensor<2> {
        let pre = self.fc1.forward(Tensor::cat(vec![pose, y], 1)); // [N, H]
        let hidden = pre.dims()[1];
        // relu'(a): a constant 0/1 mask (its derivative is 0 almost everywhere).
        let mask = pre.greater_elem(0.0).float().detach(); // [N, H]
        let w2 = self.fc2.weight.val().reshape([1, hidden]); // [1, H]
        let w1_pose = self.fc1.weight.val().narrow(0, 0, self.pose_dim); // [D, H]
        (mask * w2).matmul(w1_pose.transpose()) // [N, D]
    }

    /// WGAN-GP's two-sided penalty lambda * E[(||grad_x f(x_hat, y)|| - 1)^2] on
    /// x_hat = eps * real + (1 - eps) * fake.
    ///
    /// `real, fake: [N, D]` (treated as constants), `y: [N, K]`, `eps: [N, 1]` in
    /// [0, 1] -> `[1]`
    pub fn gradient_penalty(
        &self,
        real: Tensor<2>,
        fake: Tensor<2>,
        y: Tensor<2>,
        eps: Tensor<2>,
        lambda: f64,
    ) -> Tensor<1> {
        let (real, fake) = (real.detach(), fake.detach());
        let one_minus = eps.clone().neg().add_scalar(1.0);
        let x_hat = real * eps + fake * one_minus; // [N, D]
        let grad = self.input_gradient(x_hat, y); // [N, D]
        // The tiny epsilon keeps sqrt differentiable at a zero gradient.
        let norm = grad.square().sum_dim(1).add_scalar(1e-12).sqrt(); // [N, 1]
        norm.sub_scalar(1.0).square().mean().mul_scalar(lambda)
    }
}
