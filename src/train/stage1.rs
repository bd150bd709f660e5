//! Stage 1: the frame decoder as a conditional WGAN-GP on single frames (eq. 7).
//!
//! The decoder maps h ~ U(-1, 1)^L and a label to a pose; the critic scores
//! (pose, label) pairs. Each step: `critic_steps` critic updates, each on a fresh batch
//! of real frames, then one decoder update.

use burn::optim::GradientsParams;
use burn::prelude::*;

use super::data::{FrameBatch, TrainingSet};
use super::{Losses, Trainer};
use crate::model::{ModelError, one_hot};
use crate::rng::{SeededRng, standard_normal, uniform};

/// The length of the latent step over which the gain term measures the decoder's
/// gain: under half a 30-fps frame's step in the shipped models' clips (0.12-0.17),
/// short enough to see a fold, long enough for f32.
pub const DECODER_GAIN_STEP: f32 = 0.05;

/// n latent steps [n * L] of length [`DECODER_GAIN_STEP`] in uniformly random
/// directions.
pub fn gain_steps(rng: &mut SeededRng, n: usize, latent: usize) -> Vec<f32> {
    let mut steps = standard_normal(rng, n * latent);
    for step in steps.chunks_mut(latent.max(1)) {
        let norm = step.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
        step.iter_mut().for_each(|v| *v *= DECODER_GAIN_STEP / norm);
    }
    steps
}

/// The gain term of `decoder_gain_weight`: each row's pose change g = |moved_i|
/// against the batch's mean a (held fixed: the term shapes the gain, not its scale),
/// mean(max(g / a - 1, 0)^2). The step's length cancels in g / a.
///
/// moved: [n, D] -> [1]
pub fn gain_excess(moved: Tensor<2>) -> Tensor<1> {
    let gain = moved.square().sum_dim(1).add_scalar(1e-12).sqrt(); // [n, 1]
    let mean = gain.clone().mean().detach().add_scalar(1e-12); // [1]
    let excess = (gain / mean.unsqueeze_dim::<2>(1))
        .sub_scalar(1.0)
        .clamp_min(0.0);
    excess.square().mean()
}

impl Trainer {
    /// Draws `critic_steps` batches of `stage1_batch` real frames and runs
    /// [`stage1_step`](Self::stage1_step).
    pub fn stage1_iteration(
        &mut self,
        data: &TrainingSet,
        rng: &mut SeededRng,
    ) -> Result<Losses, ModelError> {
        let batches: Vec<FrameBatch> = (0..self.config.critic_steps.max(1))
            .map(|_| data.sample_frames(self.config.stage1_batch, rng, &self.device))
            .collect();
        self.stage1_step(&batches, rng)
    }

    /// One stage-1 step: one critic update per batch in `real`, then one decoder
    /// update (conditioned on the labels of `real[0]`). Losses: `critic` (the critic's
    /// full loss), `gp` (its penalty term), `wasserstein` (E[f(real)] - E[f(fake)], the
    /// critic's distance estimate) of the last critic update, `decoder` (its adversarial
    /// loss), for a rotation decoder `rotation_norm` (weighed in by
    /// `rotation_norm_weight`) and, with `decoder_gain_weight`, `decoder_gain`.
    pub fn stage1_step(
        &mut self,
        real: &[FrameBatch],
        rng: &mut SeededRng,
    ) -> Result<Losses, ModelError> {
        if real.is_empty() {
            return Err(ModelError::Config(
                "stage 1 needs at least one batch".into(),
            ));
        }
        let lr = self.config.stage1_lr;
        let latent = self.model.latent;
        let classes = self.model.classes;
        let mut losses = Losses::default();
        for (i, batch) in real.iter().enumerate() {
            let n = batch.labels.len();
            let y = one_hot(&batch.labels, classes, &self.device); // [n, K]
            let h = self.tensor2(uniform(rng, n * latent, -1.0, 1.0), [n, latent]);
            // The critic step must not train the decoder: cut the graph at the fake.
            let fake = self.nets.generator.decoder.forward(h, y.clone()).detach(); // [n, D]
            let eps = self.tensor2(uniform(rng, n, 0.0, 1.0), [n, 1]);
            let critic = &self.nets.critic;
            let real_score = critic.forward(batch.poses.clone(), y.clone()).mean();
            let fake_score = critic.forward(fake.clone(), y.clone()).mean();
            let gp =
                critic.gradient_penalty(batch.poses.clone(), fake, y, eps, self.config.gp_lambda);
            let wasserstein = real_score - fake_score;
            let loss = gp.clone() - wasserstein.clone();
            let grads = GradientsParams::from_grads(loss.backward(), critic);
            self.nets.critic = self.critic_optim.step(lr, self.nets.critic.clone(), grads);
            if i + 1 == real.len() {
                losses.push("critic", loss);
                losses.push("gp", gp);
                losses.push("wasserstein", wasserstein);
            }
        }

        let labels = &real[0].labels;
        let n = labels.len();
        let y = one_hot(labels, classes, &self.device);
        let h = self.tensor2(uniform(rng, n * latent, -1.0, 1.0), [n, latent]);
        let gain_weight = self.config.decoder_gain_weight;
        // With the gain term, each h is decoded beside h + a small step, in one batch
        // so that BatchNorm normalises both alike; without it, the RNG stream and the
        // batch are what they always were.
        let (h, y_all) = if gain_weight > 0.0 {
            let step = self.tensor2(gain_steps(rng, n, latent), [n, latent]);
            let stepped = h.clone() + step;
            (
                Tensor::cat(vec![h, stepped], 0),
                Tensor::cat(vec![y.clone(), y.clone()], 0),
            )
        } else {
            (h, y.clone())
        };
        let decoder = &self.nets.generator.decoder;
        let features = decoder.forward_features(h, y_all); // [n or 2n, F]
        let (poses, rotation_norm) = match &decoder.fk {
            Some(fk) => (
                fk.forward(features.clone()),
                Some(fk.orthonormality(features)),
            ),
            None => (features, None),
        };
        let (fake, gain) = if gain_weight > 0.0 {
            let fake = poses.clone().narrow(0, 0, n);
            let moved = poses.narrow(0, n, n) - fake.clone();
            (fake, Some(gain_excess(moved)))
        } else {
            (poses, None)
        };
        // A gradient-free copy of the critic: only the decoder learns here.
        let critic = self.nets.critic.clone().no_grad();
        let adversarial = critic.forward(fake, y).mean().neg();
        let mut loss = match &rotation_norm {
            Some(norm) if self.config.rotation_norm_weight > 0.0 => {
                adversarial.clone() + norm.clone().mul_scalar(self.config.rotation_norm_weight)
            }
            _ => adversarial.clone(),
        };
        if let Some(gain) = &gain {
            loss = loss + gain.clone().mul_scalar(gain_weight);
        }
        let grads = GradientsParams::from_grads(loss.backward(), &self.nets.generator.decoder);
        self.nets.generator.decoder =
            self.decoder_optim
                .step(lr, self.nets.generator.decoder.clone(), grads);
        losses.push("decoder", adversarial);
        if let Some(norm) = rotation_norm {
            losses.push("rotation_norm", norm);
        }
        if let Some(gain) = gain {
            losses.push("decoder_gain", gain);
        }
        self.step += 1;
        losses.check("stage1", self.step)
    }

    pub(super) fn tensor2(&self, values: Vec<f32>, shape: [usize; 2]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(values, shape), &self.device)
    }
}
