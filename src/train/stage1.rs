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
use crate::rng::{SeededRng, uniform};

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
    /// loss) and, for a rotation decoder, `rotation_norm` (weighed in by
    /// `rotation_norm_weight`).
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
        let decoder = &self.nets.generator.decoder;
        let features = decoder.forward_features(h, y.clone());
        let (fake, rotation_norm) = match &decoder.fk {
            Some(fk) => (
                fk.forward(features.clone()),
                Some(fk.orthonormality(features)),
            ),
            None => (features, None),
        };
        // A gradient-free copy of the critic: only the decoder learns here.
        let critic = self.nets.critic.clone().no_grad();
        let adversarial = critic.forward(fake, y).mean().neg();
        let loss = match &rotation_norm {
            Some(norm) if self.config.rotation_norm_weight > 0.0 => {
                adversarial.clone() + norm.clone().mul_scalar(self.config.rotation_norm_weight)
            }
            _ => adversarial.clone(),
        };
        let grads = GradientsParams::from_grads(loss.backward(), &self.nets.generator.decoder);
        self.nets.generator.decoder =
            self.decoder_optim
                .step(lr, self.nets.generator.decoder.clone(), grads);
        losses.push("decoder", adversarial);
        if let Some(norm) = rotation_norm {
            losses.push("rotation_norm", norm);
        }
        self.step += 1;
        losses.check("stage1", self.step)
    }

    pub(super) fn tensor2(&self, values: Vec<f32>, shape: [usize; 2]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(values, shape), &self.device)
    }
}
