//! Stage 2: the bidirectional GAN game of eq. 5 with smoothness (eq. 4) and cycle
//! (eq. 6) terms; the decoder stays frozen.
//!
//! Pairs: (real x, y~) against (G(y, xi), y) with y ~ uniform over classes. y~ is a
//! label drawn from C's distribution on x (the paper's eq. 5, default) or x's true
//! label (the authors' code, `pair_real_with_classifier_label = false`). Each
//! iteration: one D update, then `g_steps` updates of G and C on the same noise,
//! Adam(beta 0.5, 0.9). With `mix_clips` > 0, G also makes that many clips from
//! two-class mixtures each step, held only to a constant C's reading of the mixture and
//! to the smoothness and box terms (see `TrainConfig::mix_clips`). With `rollout`
//! longer than the window, G runs that many frames and every clip is cut to one
//! window at a random start before C, D and the terms see it (see
//! `TrainConfig::rollout`).
//!
//! The draw y~ ~ C(x) is one-hot, as eq. 5 has it, through the straight-through
//! Gumbel-softmax trick: D sees a one-hot label, C gets the gradient of the softmax.
//! Feeding D C's softmax itself would hand it a shortcut: real pairs would carry soft
//! labels and fake pairs one-hot ones, and D would learn to tell them apart by the
//! label alone (it did, within a few hundred steps on synthetic data).

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::activation::softmax;
use rand::RngExt;

use super::data::{Batch, TrainingSet};
use crate::model::one_hot;
use crate::rng::{SeededRng, standard_normal, uniform};

/// A one-hot label drawn from softmax(logits) with Gumbel noise `gumbel` (the
/// Gumbel-max trick), carrying the gradient of softmax(logits + gumbel) back to the
/// logits (straight-through). Its value is exactly one-hot.
///
/// logits, gumbel: [B, K] -> [B, K]
pub fn straight_through_label(logits: Tensor<2>, gumbel: Tensor<2>) -> Tensor<2> {
    let [batch, classes] = logits.dims();
    let soft = softmax(logits + gumbel, 1);
    let picks: Vec<usize> = soft
        .clone()
        .argmax(1)
        .into_data()
        .iter::<i64>()
        .map(|k| k as usize)
        .collect();
    debug_assert_eq!(picks.len(), batch);
    let hard = one_hot(&picks, classes, &soft.device());
    // soft - soft is exactly 0 in value (in this order: (hard + soft) - soft would
    // round), so this is hard in value with the gradient of soft.
    hard + (soft.clone() - soft.detach())
}

/// `n` two-class mixtures over `classes` (>= 2) classes, row-major [n, classes]:
/// l e_a + (1 - l) e_b with a != b uniform and l ~ U(0, 1).
fn mixture_labels(rng: &mut SeededRng, n: usize, classes: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; n * classes];
    for row in out.chunks_exact_mut(classes) {
        let a = rng.random_range(0..classes);
        let b = (a + rng.random_range(1..classes)) % classes;
        let l: f32 = rng.random_range(0.0..1.0);
        row[a] = l;
        row[b] = 1.0 - l;
    }
    out
}

/// `n` draws of the standard Gumbel distribution, -ln(-ln u).
fn gumbel_noise(rng: &mut SeededRng, n: usize) -> Vec<f32> {
    uniform(rng, n, f32::EPSILON, 1.0)
        .into_iter()
        .map(|u| -(-u.ln()).ln())
        .collect()
}
use super::{Losses, Trainer, accuracy, bce_with_logits, cross_entropy};
use crate::model::ModelError;

impl Trainer {
    /// Draws `stage2_batch` windows of `window` frames and runs
    /// [`stage2_step`](Self::stage2_step).
    pub fn stage2_iteration(
        &mut self,
        data: &TrainingSet,
        rng: &mut SeededRng,
    ) -> Result<Losses, ModelError> {
        let batch = data.sample_windows(
            self.config.stage2_batch,
            self.config.window,
            rng,
            &self.device,
        );
        self.stage2_step(&batch, rng)
    }

    /// One stage-2 iteration on a batch of real windows [B, T, D] (T >= 2); the fake
    /// clips have the same B and T. Losses: `d` (D's loss), and of the last G step
    /// `g_adv`, `c_adv` (C's adversarial term, 0 with true-label pairing),
    /// `pose_smooth`, `pose_accel`, `latent_smooth`, `latent_box`, `cycle`, `g_total`,
    /// `mix_cycle` (with `mix_clips` > 0: a constant C's cross-entropy against the
    /// mixtures' soft labels); and
    /// `c_acc`, C's accuracy on the real batch (a metric, not a loss). The smoothness
    /// and box terms average over every generated clip, mixtures included.
    pub fn stage2_step(&mut self, real: &Batch, rng: &mut SeededRng) -> Result<Losses, ModelError> {
        let [batch, frames, _] = real.poses.dims();
        if frames < 2 || batch == 0 {
            return Err(ModelError::Config(format!(
                "stage 2 needs windows of at least 2 frames, got {batch} x {frames}"
            )));
        }
        if !self.decoder_frozen && !self.config.finetune_decoder {
            // Stage 2 trains only the LSTM, the v head, C and D (`../shared/docs/PAPER-NOTES.md`). Freezing
            // also puts the decoder's BatchNorm on its running statistics.
            self.nets.generator.decoder.sync_running_stats();
            self.nets.generator.decoder = self.nets.generator.decoder.clone().freeze();
            self.decoder_frozen = true;
        }
        let cfg = self.config.clone();
        let (latent, classes, noise) = (self.model.latent, self.model.classes, self.model.noise);
        let device = self.device.clone();

        // One draw of labels, h_0 and noise serves the D step and both G steps.
        let fake_labels: Vec<usize> = (0..batch).map(|_| rng.random_range(0..classes)).collect();
        let y_fake = one_hot(&fake_labels, classes, &device);
        let y_true = one_hot(&real.labels, classes, &device);
        let h0 = self.tensor2(uniform(rng, batch * latent, -1.0, 1.0), [batch, latent]);
        // G runs for `rollout` frames (at least the window) and is cut to the window.
        let run = cfg.rollout.max(frames);
        let xi = self.tensor3(
            standard_normal(rng, batch * (run - 1) * noise),
            [batch, run - 1, noise],
        );
        let gumbel = self.tensor2(gumbel_noise(rng, batch * classes), [batch, classes]);
        // Drawn after the rest, and only when on, so runs without mixtures draw the
        // same numbers as before the option existed.
        let mixes = (cfg.mix_clips > 0 && classes >= 2).then(|| {
            let m = cfg.mix_clips;
            let y = self.tensor2(mixture_labels(rng, m, classes), [m, classes]);
            let h0 = self.tensor2(uniform(rng, m * latent, -1.0, 1.0), [m, latent]);
            let xi = self.tensor3(
                standard_normal(rng, m * (run - 1) * noise),
                [m, run - 1, noise],
            );
            (y, h0, xi)
        });
        let generated = batch + mixes.as_ref().map_or(0, |(y, _, _)| y.dims()[0]);
        let (y_gen, h0_gen, xi_gen) = match &mixes {
            Some((y, h, x)) => (
                Tensor::cat(vec![y_fake.clone(), y.clone()], 0),
                Tensor::cat(vec![h0.clone(), h.clone()], 0),
                Tensor::cat(vec![xi.clone(), x.clone()], 0),
            ),
            None => (y_fake.clone(), h0.clone(), xi.clone()),
        };
        // Drawn last, and only for rollouts, so windows-only runs draw as before.
        let starts: Option<Vec<usize>> = (run > frames).then(|| {
            (0..generated)
                .map(|_| rng.random_range(0..=run - frames))
                .collect()
        });
        let generator_pass =
            |generator: &crate::model::Generator, y, h0, xi, clips: usize| match &starts {
                Some(s) => generator.forward_windows(y, h0, xi, &s[..clips], frames),
                None => generator.forward(y, h0, xi),
            };
        // Every clip G makes this iteration: one-hot ones first, then any mixtures.
        let all_clips = |generator: &crate::model::Generator| {
            generator_pass(
                generator,
                y_gen.clone(),
                h0_gen.clone(),
                xi_gen.clone(),
                generated,
            )
        };
        let x_real = real.poses.clone();
        let mut losses = Losses::default();

        // G's weights move only in the G steps, so the D step's fake clips are exactly
        // those of the first G step, and one tracked pass serves both. Not with a
        // decoder in training (each pass updates its BatchNorm's running statistics)
        // or with mixtures (the G steps' batch is larger): those keep two passes.
        let mut first_pass =
            (self.decoder_frozen && mixes.is_none()).then(|| all_clips(&self.nets.generator));

        // --- D step: real pairs -> 1, fake pairs -> 0.
        {
            let fake = match &first_pass {
                Some(out) => out.poses.clone().detach(),
                None => {
                    let generator = self.nets.generator.clone().no_grad();
                    generator_pass(&generator, y_fake.clone(), h0.clone(), xi.clone(), batch)
                        .poses
                        .detach()
                }
            };
            let y_real = if cfg.pair_real_with_classifier_label {
                let classifier = self.nets.classifier.clone().no_grad();
                straight_through_label(classifier.forward(x_real.clone()), gumbel.clone()).detach()
            } else {
                y_true.clone()
            };
            let d = &self.nets.discriminator;
            let loss = bce_with_logits(d.forward(x_real.clone(), y_real), true)
                + bce_with_logits(d.forward(fake, y_fake.clone()), false);
            let grads = GradientsParams::from_grads(loss.backward(), d);
            self.nets.discriminator = self.discriminator_optim.step(
                cfg.stage2_lr,
                self.nets.discriminator.clone(),
                grads,
            );
            losses.push("d", loss);
        }

        // --- G and C steps on the same noise; D is a constant here.
        let discriminator = self.nets.discriminator.clone().no_grad();
        for g_step in 0..cfg.g_steps.max(1) {
            // The first `batch` clips carry one-hot labels, the rest (if any) mixtures.
            let out = first_pass
                .take()
                .unwrap_or_else(|| all_clips(&self.nets.generator));
            let one_hot_poses = out.poses.clone().narrow(0, 0, batch);
            let g_adv = bce_with_logits(discriminator.forward(one_hot_poses, y_fake.clone()), true);

            let real_logits = self.nets.classifier.forward(x_real.clone()); // [B, K]
            let c_adv = if cfg.pair_real_with_classifier_label {
                // C plays against D too: it wants (x, C(x)) to look generated.
                let y_tilde = straight_through_label(real_logits.clone(), gumbel.clone());
                bce_with_logits(discriminator.forward(x_real.clone(), y_tilde), false)
            } else {
                Tensor::zeros([1], &device)
            };

            // Eq. 4, per clip summed over time and features, averaged over the batch.
            // The authors' code sums the latent term over the batch instead (32 times
            // stronger at batch 32): on HDM05 that froze the clips (||v||^2 per clip fell
            // to 0.007 within 400 iterations, the figures stood still). With the batch
            // mean alone, a 1,000-step run let the latent wander out of the box
            // U(-1,1)^L the decoder was pretrained on (||v||^2 per clip grew to 9) and the
            // poses came apart; the box term below keeps it in.
            let steps = frames - 1;
            let dx = out.poses.clone().narrow(1, 1, steps) - out.poses.clone().narrow(1, 0, steps);
            let pose_smooth = dx.clone().square().sum().div_scalar(generated as f64);
            let pose_accel = if steps >= 2 {
                let ddx = dx.clone().narrow(1, 1, steps - 1) - dx.narrow(1, 0, steps - 1);
                ddx.square().sum().div_scalar(generated as f64)
            } else {
                Tensor::zeros([1], &device) // a 2-frame window has no acceleration
            };
            let latent_smooth = out.velocities.square().sum().div_scalar(generated as f64);
            let latent_box = if self.model.pose_space {
                Tensor::zeros([1], &device) // no latent to keep in a box
            } else {
                let outside = (out.latents.clone().abs() - 1.0).clamp_min(0.0);
                outside.square().sum().div_scalar(generated as f64)
            };

            // Eq. 6 (C must recover y from G's clips) plus C's cross-entropy on real clips.
            let fake_logits = self
                .nets
                .classifier
                .forward(out.poses.clone().narrow(0, 0, batch));
            let cycle = cross_entropy(real_logits.clone(), y_true.clone())
                + cross_entropy(fake_logits, y_fake.clone());
            // The same for the mixtures against their soft labels, through a C held
            // constant: trained on them, C learned to spot a mixture clip and call it
            // mixed (its loss fell, the recogniser's reading of the 50/50 mixes did not
            // move), where G is the one to change.
            let mix_cycle = match &mixes {
                Some((y_mix, _, _)) => {
                    let classifier = self.nets.classifier.clone().no_grad();
                    let mix_poses = out.poses.narrow(0, batch, generated - batch);
                    cross_entropy(classifier.forward(mix_poses), y_mix.clone())
                }
                None => Tensor::zeros([1], &device),
            };

            let total = g_adv.clone()
                + c_adv.clone()
                + pose_smooth.clone().mul_scalar(cfg.pose_smooth_weight)
                + pose_accel.clone().mul_scalar(cfg.pose_accel_weight)
                + latent_smooth.clone().mul_scalar(cfg.latent_smooth_weight)
                + latent_box.clone().mul_scalar(cfg.latent_box_weight)
                + cycle.clone().mul_scalar(cfg.cycle_weight)
                + mix_cycle.clone().mul_scalar(cfg.mix_weight);
            let mut grads = total.backward();
            let g_grads = GradientsParams::from_module(&mut grads, &self.nets.generator);
            let c_grads = GradientsParams::from_module(&mut grads, &self.nets.classifier);
            self.nets.generator =
                self.generator_optim
                    .step(cfg.stage2_lr, self.nets.generator.clone(), g_grads);
            self.nets.classifier =
                self.classifier_optim
                    .step(cfg.stage2_lr, self.nets.classifier.clone(), c_grads);

            if g_step + 1 == cfg.g_steps.max(1) {
                losses.push("g_adv", g_adv);
                losses.push("c_adv", c_adv);
                losses.push("pose_smooth", pose_smooth);
                losses.push("pose_accel", pose_accel);
                losses.push("latent_smooth", latent_smooth);
                losses.push("latent_box", latent_box);
                losses.push("cycle", cycle);
                if mixes.is_some() {
                    losses.push("mix_cycle", mix_cycle);
                }
                losses.push("g_total", total);
                losses
                    .values
                    .push(("c_acc", accuracy(real_logits, &real.labels)));
            }
        }
        self.step += 1;
        losses.check("stage2", self.step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded_rng;

    #[test]
    fn mixture_labels_mix_two_distinct_classes_and_sum_to_one() {
        let classes = 5;
        let rows = mixture_labels(&mut seeded_rng(4), 500, classes);
        let mut pairs = std::collections::HashSet::new();
        for row in rows.chunks_exact(classes) {
            let used: Vec<usize> = (0..classes).filter(|&k| row[k] > 0.0).collect();
            assert!(used.len() <= 2 && !used.is_empty(), "{row:?}");
            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{row:?}");
            assert!(row.iter().all(|&p| (0.0..=1.0).contains(&p)));
            if used.len() == 2 {
                pairs.insert((used[0], used[1]));
            }
        }
        assert_eq!(pairs.len(), classes * (classes - 1) / 2, "every pair drawn");
    }
}
