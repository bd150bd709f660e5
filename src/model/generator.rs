//! The generator G: smooth latent transitions (SLTC, an implicit LSTM) decoded frame by
//! frame by a shared decoder (GSDC).

use burn::nn::{BatchNorm, BatchNormConfig, Initializer, Linear, LinearConfig, Relu};
use burn::prelude::*;

use super::fk::PoseFk;
use super::lstm::{Lstm, LstmConfig};

/// Sizes of a [`Generator`] (built from a [`ModelConfig`](super::ModelConfig)).
#[derive(Config, Debug)]
pub struct GeneratorConfig {
    /// K.
    pub classes: usize,
    /// D.
    pub pose_dim: usize,
    /// The decoder's output: D, or the rotation features forward kinematics turns into D.
    pub decoder_dim: usize,
    /// L.
    pub latent: usize,
    /// Noise per step.
    pub noise: usize,
    /// LSTM units.
    pub hidden: usize,
    /// Decoder hidden width.
    pub decoder_hidden: usize,
    /// Residual latent (eq. 3) or plain (eq. 2).
    pub residual: bool,
    /// The pose-space baseline: the LSTM emits poses, no latent.
    pub pose_space: bool,
    /// Clip of v_t.
    pub v_clip: f64,
    /// lambda of h_{t+1} = (1 - lambda) h_t + v_t (0: eq. 3).
    pub latent_leak: f64,
    /// The pole of sampling's low-pass on the latent path (0: none).
    pub latent_smoothing: f64,
    /// LSTM steps sampling runs before a clip's first frame (0: none).
    pub lstm_warmup: usize,
}

/// GSDC: [h_t, y] -> Linear -> BatchNorm -> ReLU -> Linear -> x_t, shared by all frames;
/// in the rotation representation the last layer's output goes through forward
/// kinematics to x_t.
#[derive(Module, Debug)]
pub struct FrameDecoder {
    /// [L + K] -> hidden.
    pub fc1: Linear,
    /// Over the hidden features.
    pub norm: BatchNorm,
    /// ReLU.
    pub act: Relu,
    /// hidden -> D (or the rotation features), no output activation.
    pub fc2: Linear,
    /// Rotation features -> positions: the rig and the normalisations, which come from
    /// the data (the checkpoint's `DataInfo`), not from the weights.
    #[module(skip)]
    pub fk: Option<PoseFk>,
}

impl FrameDecoder {
    /// Folds BatchNorm's pending running-statistics update into its stored value.
    ///
    /// burn's `RunningState` keeps the latest update aside (per thread) until it is
    /// read with `value_sync`; saving a record or the inference path reads the stored
    /// value and would miss the last training step. Call before freezing or saving.
    pub fn sync_running_stats(&self) {
        let _ = self.norm.running_mean.value_sync();
        let _ = self.norm.running_var.value_sync();
    }

    /// h: [N, L], y: [N, K] -> poses [N, D]
    pub fn forward(&self, h: Tensor<2>, y: Tensor<2>) -> Tensor<2> {
        let out = self.forward_features(h, y);
        match &self.fk {
            Some(fk) => fk.forward(out),
            None => out,
        }
    }

    /// The last layer's output, before any forward kinematics: the rotation features
    /// of a rotation decoder, the poses of a position decoder.
    ///
    /// h: [N, L], y: [N, K] -> [N, 3 + 6R] (or [N, D])
    pub fn forward_features(&self, h: Tensor<2>, y: Tensor<2>) -> Tensor<2> {
        let x = self.fc1.forward(Tensor::cat(vec![h, y], 1));
        self.fc2.forward(self.act.forward(self.norm.forward(x)))
    }
}

/// Passes of sampling's one-pole low-pass on the latent path (see
/// [`ModelConfig::latent_smoothing`](super::ModelConfig)). One pass lets a share 1 - a
/// of every jump in the path's velocity through at once: its gain falls as 1 / f, and
/// acceleration, which weighs a frequency by f^2, hardly falls. Two passes fall as
/// 1 / f^2; three or four at the same lag traded acceleration for speed no better on
/// the validation splits (docs/EXPERIMENTS.md).
pub const SMOOTHING_PASSES: usize = 2;

/// The generator. Stage 1 trains only `decoder`; stage 2 trains `lstm` and `head` with
/// the decoder frozen.
#[derive(Module, Debug)]
pub struct Generator {
    /// SLTC: input [xi_t, y] per step.
    pub lstm: Lstm,
    /// o_t -> v_t (residual) or h_{t+1} (plain); o_t -> x_t in the pose-space baseline.
    pub head: Linear,
    /// GSDC.
    pub decoder: FrameDecoder,
    /// L.
    pub latent: usize,
    /// Noise per step.
    pub noise: usize,
    /// Residual latent (eq. 3) or plain (eq. 2).
    pub residual: bool,
    /// The pose-space baseline (see [`ModelConfig::pose_space`](super::ModelConfig)).
    pub pose_space: bool,
    /// Clip of v_t.
    pub v_clip: f64,
    /// lambda of h_{t+1} = (1 - lambda) h_t + v_t (see
    /// [`ModelConfig::latent_leak`](super::ModelConfig)).
    pub latent_leak: f64,
    /// The pole a of sampling's low-pass on the latent path (see
    /// [`ModelConfig::latent_smoothing`](super::ModelConfig)); training never applies it.
    pub latent_smoothing: f64,
    /// The LSTM steps sampling runs and drops before a clip's first frame (see
    /// [`ModelConfig::lstm_warmup`](super::ModelConfig)); training never runs them.
    pub lstm_warmup: usize,
}

/// What one generator pass returns.
#[derive(Debug, Clone)]
pub struct GeneratorOutput {
    /// Decoded frames [B, T, D] (normalised feature space).
    pub poses: Tensor<3>,
    /// Latent frames h_1..h_T [B, T, L]; the poses themselves in the pose-space
    /// baseline, which has no latent ([B, T, D]).
    pub latents: Tensor<3>,
    /// Latent steps [B, T-1, L]: v_t (residual) or h_{t+1} - h_t (plain, pose space,
    /// a leaky or bounded residual path).
    pub velocities: Tensor<3>,
}

impl GeneratorConfig {
    /// Decoder weights N(0, 0.02), biases 0 (`../shared/docs/PAPER-NOTES.md`); LSTM see [`LstmConfig`].
    pub fn init(&self, device: &Device) -> Generator {
        let normal = Initializer::Normal {
            mean: 0.0,
            std: 0.02,
        };
        let dense = |i: usize, o: usize| {
            let mut layer = LinearConfig::new(i, o)
                .with_initializer(normal.clone())
                .init(device);
            layer.bias = Some(burn::module::Param::from_tensor(Tensor::zeros([o], device)));
            layer
        };
        let (lstm_input, head_output) = if self.pose_space {
            (self.noise + self.classes + self.latent, self.pose_dim)
        } else {
            (self.noise + self.classes, self.latent)
        };
        Generator {
            lstm: LstmConfig::new(lstm_input, self.hidden).init(device),
            head: dense(self.hidden, head_output),
            decoder: FrameDecoder {
                fc1: dense(self.latent + self.classes, self.decoder_hidden),
                norm: BatchNormConfig::new(self.decoder_hidden).init(device),
                act: Relu::new(),
                fc2: dense(self.decoder_hidden, self.decoder_dim),
                fk: None,
            },
            latent: self.latent,
            noise: self.noise,
            residual: self.residual,
            pose_space: self.pose_space,
            v_clip: self.v_clip,
            latent_leak: self.latent_leak,
            latent_smoothing: self.latent_smoothing,
            lstm_warmup: self.lstm_warmup,
        }
    }
}

impl Generator {
    /// The generator with the forward kinematics its rotation decoder needs (see
    /// [`FrameDecoder::fk`]); `None` for a position decoder.
    pub fn with_fk(mut self, fk: Option<PoseFk>) -> Self {
        self.decoder.fk = fk;
        self
    }

    /// Runs G for T = noise steps + 1 frames. h0 and the noise come in as tensors so a
    /// caller that draws them from a seeded RNG gets a deterministic sample.
    ///
    /// y: [B, K] (one-hot or any mixture), h0: [B, L] (U(-1, 1) in training),
    /// noise: [B, T-1, Z] (N(0, I)) -> poses [B, T, D], latents [B, T, L],
    /// velocities [B, T-1, L]
    pub fn forward(&self, y: Tensor<2>, h0: Tensor<2>, noise: Tensor<3>) -> GeneratorOutput {
        self.run(y, h0, noise, None, false)
    }

    /// What sampling computes: [`forward`](Self::forward) with the residual latent
    /// path held inside [-bound, bound]^L step by step, h_{t+1} = clamp(h_t + v_t),
    /// when `bound` is given (beyond the training window nothing keeps the path in the
    /// box the decoder knows, and outside it the decoder extrapolates linearly:
    /// figures grow limbs), then through the low-pass of
    /// [`ModelConfig::latent_smoothing`](super::ModelConfig) before decoding.
    /// `latents` are the path decoded and `velocities` its steps. The noise starts
    /// with the `lstm_warmup` steps the LSTM runs before the clip's first frame.
    ///
    /// noise: [B, W + T - 1, Z] with W = `lstm_warmup` -> as `forward`
    pub fn forward_bounded(
        &self,
        y: Tensor<2>,
        h0: Tensor<2>,
        noise: Tensor<3>,
        bound: Option<f64>,
    ) -> GeneratorOutput {
        self.run(y, h0, noise, bound, true)
    }

    /// [`forward`](Self::forward) and [`forward_bounded`](Self::forward_bounded):
    /// the path inside `bound`, decoded; when `sampling`, with the sampling settings
    /// training never applies: the LSTM's warm-up first and the low-pass after.
    fn run(
        &self,
        y: Tensor<2>,
        h0: Tensor<2>,
        noise: Tensor<3>,
        bound: Option<f64>,
        sampling: bool,
    ) -> GeneratorOutput {
        if self.pose_space {
            return self.forward_pose_space(y, h0, noise);
        }
        let warmup = if sampling { self.lstm_warmup } else { 0 };
        let (latents, velocities) = self.latent_path(y.clone(), h0, noise, warmup, bound);
        let (latents, velocities) = if sampling && self.latent_smoothing > 0.0 {
            let smoothed = self.smoothed(latents);
            let steps = velocities.dims()[1];
            let v = smoothed.clone().narrow(1, 1, steps) - smoothed.clone().narrow(1, 0, steps);
            (smoothed, v)
        } else {
            (latents, velocities)
        };
        GeneratorOutput {
            poses: self.decode(latents.clone(), y),
            latents,
            velocities,
        }
    }

    /// The latent path through sampling's low-pass: two passes of
    /// s_t = a s_{t-1} + (1 - a) h_t from s_1 = h_1 (see
    /// [`ModelConfig::latent_smoothing`](super::ModelConfig)).
    ///
    /// latents: [B, T, L] -> [B, T, L]
    fn smoothed(&self, mut latents: Tensor<3>) -> Tensor<3> {
        let a = self.latent_smoothing;
        let frames = latents.dims()[1];
        for _ in 0..SMOOTHING_PASSES {
            let mut state = latents.clone().narrow(1, 0, 1);
            let mut rows = vec![state.clone()];
            for t in 1..frames {
                state = state.mul_scalar(a) + latents.clone().narrow(1, t, 1).mul_scalar(1.0 - a);
                rows.push(state.clone());
            }
            latents = Tensor::cat(rows, 1);
        }
        latents
    }

    /// G run for T = noise steps + 1 frames, cut to the `window` frames from `starts[b]`
    /// of each clip b: what stage 2's long rollouts show C and D (see
    /// `TrainConfig::rollout`). The latent path is cut before decoding, so the decoder
    /// runs on the windows alone.
    ///
    /// y: [B, K], h0: [B, L], noise: [B, T-1, Z], starts: B offsets with
    /// start + window <= T -> poses [B, window, D], latents [B, window, L],
    /// velocities [B, window-1, L]
    pub fn forward_windows(
        &self,
        y: Tensor<2>,
        h0: Tensor<2>,
        noise: Tensor<3>,
        starts: &[usize],
        window: usize,
    ) -> GeneratorOutput {
        let cut = |t: Tensor<3>, len: usize| {
            let clips = starts
                .iter()
                .enumerate()
                .map(|(b, &s)| t.clone().narrow(0, b, 1).narrow(1, s, len))
                .collect();
            Tensor::cat(clips, 0)
        };
        if self.pose_space {
            let out = self.forward_pose_space(y, h0, noise);
            return GeneratorOutput {
                poses: cut(out.poses, window),
                latents: cut(out.latents, window),
                velocities: cut(out.velocities, window - 1),
            };
        }
        let (latents, velocities) = self.latent_path(y.clone(), h0, noise, 0, None);
        let latents = cut(latents, window);
        GeneratorOutput {
            poses: self.decode(latents.clone(), y),
            latents,
            velocities: cut(velocities, window - 1),
        }
    }

    /// The latent path of [`forward_bounded`](Self::forward_bounded) (not the
    /// pose-space baseline's).
    ///
    /// The LSTM's first `warmup` steps only move its state: their outputs are dropped.
    ///
    /// y: [B, K], h0: [B, L], noise: [B, W + T - 1, Z] (W = `warmup`) -> latents
    /// [B, T, L], velocities [B, T-1, L]
    fn latent_path(
        &self,
        y: Tensor<2>,
        h0: Tensor<2>,
        noise: Tensor<3>,
        warmup: usize,
        bound: Option<f64>,
    ) -> (Tensor<3>, Tensor<3>) {
        let [batch, run, _] = noise.dims();
        let steps = run - warmup;
        let classes = y.dims()[1];
        // [B, W + T - 1, K]: the label is fed at every step.
        let y_steps = y.unsqueeze_dim::<3>(1).expand([batch, run, classes]);
        // [B, T-1, H]
        let out = self
            .lstm
            .forward(Tensor::cat(vec![noise, y_steps], 2), false)
            .narrow(1, warmup, steps);
        // [B, T-1, L]
        let step = self.head.forward(out);
        let h0_3 = h0.unsqueeze_dim::<3>(1); // [B, 1, L]
        let differences = |latents: Tensor<3>| {
            let v = latents.clone().narrow(1, 1, steps) - latents.clone().narrow(1, 0, steps);
            (latents, v)
        };
        if self.residual {
            let v = step.clamp(-self.v_clip, self.v_clip);
            let keep = 1.0 - self.latent_leak;
            if let Some(b) = bound {
                let mut path = vec![h0_3.clamp(-b, b)];
                for t in 0..steps {
                    let next =
                        (path[t].clone().mul_scalar(keep) + v.clone().narrow(1, t, 1)).clamp(-b, b);
                    path.push(next);
                }
                differences(Tensor::cat(path, 1))
            } else if self.latent_leak > 0.0 {
                // h_t = keep^t h_0 + sum_{s<t} keep^(t-1-s) v_s: one product with a
                // lower-triangular [T-1, T-1] matrix of powers.
                let device = v.device();
                let powers: Vec<f32> = (0..=steps).map(|n| keep.powi(n as i32) as f32).collect();
                let mut decay = vec![0.0f32; steps * steps];
                for i in 0..steps {
                    for s in 0..=i {
                        decay[i * steps + s] = powers[i - s];
                    }
                }
                let decay = Tensor::<2>::from_data(TensorData::new(decay, [steps, steps]), &device)
                    .unsqueeze_dim::<3>(0)
                    .expand([batch, steps, steps]);
                let start =
                    Tensor::<1>::from_data(TensorData::new(powers[1..].to_vec(), [steps]), &device)
                        .reshape([1, steps, 1]);
                let path = decay.matmul(v) + h0_3.clone() * start;
                differences(Tensor::cat(vec![h0_3, path], 1))
            } else {
                // h_{t+1} = h_t + v_t, i.e. h_0 plus the running sum of the steps.
                let path = h0_3.clone() + v.clone().cumsum(1);
                (Tensor::cat(vec![h0_3, path], 1), v)
            }
        } else {
            differences(Tensor::cat(vec![h0_3, step], 1))
        }
    }

    /// The shared decoder over every frame of every clip as one batch.
    ///
    /// latents: [B, T, L], y: [B, K] -> poses [B, T, D]
    fn decode(&self, latents: Tensor<3>, y: Tensor<2>) -> Tensor<3> {
        let [batch, frames, _] = latents.dims();
        let classes = y.dims()[1];
        let flat_h = latents.reshape([batch * frames, self.latent]);
        let flat_y = y
            .unsqueeze_dim::<3>(1)
            .expand([batch, frames, classes])
            .reshape([batch * frames, classes]);
        let poses = self.decoder.forward(flat_h, flat_y);
        let pose_dim = poses.dims()[1];
        poses.reshape([batch, frames, pose_dim])
    }

    /// The pose-space baseline: T LSTM steps on [xi_t, y, h_0] (a zero noise step
    /// first, so T frames come from T - 1 noise steps as in the latent model), each
    /// output mapped to a pose.
    ///
    /// y: [B, K], h0: [B, L], noise: [B, T-1, Z] -> poses [B, T, D] (also as
    /// `latents`), velocities [B, T-1, D]
    fn forward_pose_space(&self, y: Tensor<2>, h0: Tensor<2>, noise: Tensor<3>) -> GeneratorOutput {
        let [batch, steps, width] = noise.dims();
        let frames = steps + 1;
        let device = noise.device();
        let noise = Tensor::cat(vec![Tensor::zeros([batch, 1, width], &device), noise], 1);
        let per_step = |t: Tensor<2>| {
            let w = t.dims()[1];
            t.unsqueeze_dim::<3>(1).expand([batch, frames, w])
        };
        let input = Tensor::cat(vec![noise, per_step(y), per_step(h0)], 2); // [B, T, Z+K+L]
        let poses = self.head.forward(self.lstm.forward(input, false)); // [B, T, D]
        let velocities = poses.clone().narrow(1, 1, steps) - poses.clone().narrow(1, 0, steps);
        GeneratorOutput {
            latents: poses.clone(),
            poses,
            velocities,
        }
    }
}
