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
use crate::model::{
    Classifier, Discriminator, Generator, GeneratorOutput, ModelConfig, ModelError, TrainConfig,
};
use std::ops::Range;

/// What one stage-2 iteration draws from its RNG, on the host, in the order the draws
/// were always made (a seed's run depends on it). One draw of labels, h_0 and noise
/// serves the D step and every G step.
pub(super) struct Stage2Draw {
    batch: usize,
    frames: usize,
    /// Frames G runs for: `rollout`, at least the window.
    run: usize,
    latent: usize,
    noise: usize,
    classes: usize,
    fake_labels: Vec<usize>,
    /// [batch, latent], [batch, run - 1, noise], [batch, classes].
    h0: Vec<f32>,
    xi: Vec<f32>,
    gumbel: Vec<f32>,
    /// With `mix_clips` > 0: the mixtures' labels [m, classes], h_0 and noise.
    mixes: Option<(Vec<f32>, Vec<f32>, Vec<f32>)>,
    /// With a rollout longer than the window: each generated clip's window start,
    /// the one-hot clips' first, then the mixtures'.
    starts: Option<Vec<usize>>,
}

impl Stage2Draw {
    pub(super) fn new(
        rng: &mut SeededRng,
        batch: usize,
        frames: usize,
        model: &ModelConfig,
        cfg: &TrainConfig,
    ) -> Self {
        let (latent, classes, noise) = (model.latent, model.classes, model.noise);
        let run = cfg.rollout.max(frames);
        let fake_labels: Vec<usize> = (0..batch).map(|_| rng.random_range(0..classes)).collect();
        let h0 = uniform(rng, batch * latent, -1.0, 1.0);
        let xi = standard_normal(rng, batch * (run - 1) * noise);
        let gumbel = gumbel_noise(rng, batch * classes);
        // Drawn after the rest, and only when on, so runs without mixtures draw the
        // same numbers as before the option existed.
        let mixes = (cfg.mix_clips > 0 && classes >= 2).then(|| {
            let m = cfg.mix_clips;
            let y = mixture_labels(rng, m, classes);
            let h0 = uniform(rng, m * latent, -1.0, 1.0);
            let xi = standard_normal(rng, m * (run - 1) * noise);
            (y, h0, xi)
        });
        let generated = batch + mixes.as_ref().map_or(0, |(y, _, _)| y.len() / classes);
        // Drawn last, and only for rollouts, so windows-only runs draw as before.
        let starts = (run > frames).then(|| {
            (0..generated)
                .map(|_| rng.random_range(0..=run - frames))
                .collect()
        });
        Self {
            batch,
            frames,
            run,
            latent,
            noise,
            classes,
            fake_labels,
            h0,
            xi,
            gumbel,
            mixes,
            starts,
        }
    }

    /// The mixtures drawn.
    fn mix_count(&self) -> usize {
        self.mixes
            .as_ref()
            .map_or(0, |(y, _, _)| y.len() / self.classes)
    }

    /// Share `part` of `parts` as tensors on `device`: an equal slice of the real
    /// windows, of the one-hot clips and of the mixtures (the caller checks that
    /// `parts` divides their counts).
    pub(super) fn share(
        &self,
        real: &Batch,
        part: usize,
        parts: usize,
        device: &Device,
    ) -> Stage2Inputs {
        let slice = |n: usize| (part * n / parts)..((part + 1) * n / parts);
        let rows = slice(self.batch);
        let mix_rows = slice(self.mix_count());
        let b = rows.len();
        let steps = self.run - 1;
        let tensor2 = |v: &[f32], r: &Range<usize>, w: usize| {
            Tensor::<2>::from_data(
                TensorData::new(v[r.start * w..r.end * w].to_vec(), [r.len(), w]),
                device,
            )
        };
        let tensor3 = |v: &[f32], r: &Range<usize>| {
            let w = steps * self.noise;
            Tensor::<3>::from_data(
                TensorData::new(
                    v[r.start * w..r.end * w].to_vec(),
                    [r.len(), steps, self.noise],
                ),
                device,
            )
        };
        let x_real = if parts == 1 {
            real.poses.clone()
        } else {
            real.poses
                .clone()
                .narrow(0, rows.start, b)
                .to_device(device)
        };
        let real_labels = real.labels[rows.clone()].to_vec();
        let y_true = one_hot(&real_labels, self.classes, device);
        let y_fake = one_hot(&self.fake_labels[rows.clone()], self.classes, device);
        let h0 = tensor2(&self.h0, &rows, self.latent);
        let xi = tensor3(&self.xi, &rows);
        let gumbel = tensor2(&self.gumbel, &rows, self.classes);
        let mixes = self.mixes.as_ref().map(|(y, h, x)| {
            (
                tensor2(y, &mix_rows, self.classes),
                tensor2(h, &mix_rows, self.latent),
                tensor3(x, &mix_rows),
            )
        });
        let (y_gen, h0_gen, xi_gen) = match &mixes {
            Some((y, h, x)) => (
                Tensor::cat(vec![y_fake.clone(), y.clone()], 0),
                Tensor::cat(vec![h0.clone(), h.clone()], 0),
                Tensor::cat(vec![xi.clone(), x.clone()], 0),
            ),
            None => (y_fake.clone(), h0.clone(), xi.clone()),
        };
        let starts = self.starts.as_ref().map(|s| {
            let mut own = s[rows.clone()].to_vec();
            own.extend_from_slice(&s[self.batch + mix_rows.start..self.batch + mix_rows.end]);
            own
        });
        Stage2Inputs {
            generated: b + mix_rows.len(),
            x_real,
            real_labels,
            y_true,
            y_fake,
            h0,
            xi,
            gumbel,
            y_mix: mixes.map(|(y, _, _)| y),
            y_gen,
            h0_gen,
            xi_gen,
            starts,
            batch: b,
            frames: self.frames,
        }
    }
}

/// One device's share of a stage-2 iteration, as tensors on that device: the real
/// windows and G's inputs for as many one-hot clips, and its mixtures.
#[derive(Clone)]
pub(super) struct Stage2Inputs {
    /// Real windows [b, T, D] and their classes.
    x_real: Tensor<3>,
    real_labels: Vec<usize>,
    /// [b, K] one-hot: the real windows' classes, the one-hot clips' classes.
    y_true: Tensor<2>,
    y_fake: Tensor<2>,
    /// The one-hot clips' h_0 [b, L] and noise [b, run - 1, noise].
    h0: Tensor<2>,
    xi: Tensor<3>,
    /// Gumbel noise [b, K] for the draw y~ ~ C(x).
    gumbel: Tensor<2>,
    /// The mixtures' labels [m, K].
    y_mix: Option<Tensor<2>>,
    /// Every clip's inputs, one-hot ones first, then the mixtures.
    y_gen: Tensor<2>,
    h0_gen: Tensor<2>,
    xi_gen: Tensor<3>,
    starts: Option<Vec<usize>>,
    /// b, b + m and T.
    batch: usize,
    generated: usize,
    frames: usize,
}

impl Stage2Inputs {
    /// G's clips cut to the window: the one-hot ones, or (`all`) the mixtures too.
    pub(super) fn run_generator(&self, generator: &Generator, all: bool) -> GeneratorOutput {
        let (y, h0, xi, clips) = match all {
            true => (&self.y_gen, &self.h0_gen, &self.xi_gen, self.generated),
            false => (&self.y_fake, &self.h0, &self.xi, self.batch),
        };
        let (y, h0, xi) = (y.clone(), h0.clone(), xi.clone());
        match &self.starts {
            Some(s) => generator.forward_windows(y, h0, xi, &s[..clips], self.frames),
            None => generator.forward(y, h0, xi),
        }
    }

    /// D's loss: real pairs -> 1, fake pairs (`fake`, detached) -> 0. `classifier`
    /// (a constant here) labels the real windows when they pair with C's draw.
    pub(super) fn discriminator_loss(
        &self,
        cfg: &TrainConfig,
        classifier: &Classifier,
        discriminator: &Discriminator,
        fake: Tensor<3>,
    ) -> Tensor<1> {
        let y_real = if cfg.pair_real_with_classifier_label {
            let logits = classifier.forward(self.x_real.clone());
            straight_through_label(logits, self.gumbel.clone()).detach()
        } else {
            self.y_true.clone()
        };
        bce_with_logits(discriminator.forward(self.x_real.clone(), y_real), true)
            + bce_with_logits(discriminator.forward(fake, self.y_fake.clone()), false)
    }

    /// G's and C's objective on G's clips `out` (all of them, see
    /// [`run_generator`](Self::run_generator)) against a constant D, with its terms
    /// named in the order the log has them, and C's accuracy on the real windows when
    /// `with_accuracy`.
    pub(super) fn generator_terms(
        &self,
        cfg: &TrainConfig,
        pose_space: bool,
        out: GeneratorOutput,
        classifier: &Classifier,
        discriminator: &Discriminator,
        with_accuracy: bool,
    ) -> GeneratorTerms {
        let (batch, generated, frames) = (self.batch, self.generated, self.frames);
        let device = self.x_real.device();
        // The first `batch` clips carry one-hot labels, the rest (if any) mixtures.
        let one_hot_poses = out.poses.clone().narrow(0, 0, batch);
        let g_adv = bce_with_logits(
            discriminator.forward(one_hot_poses, self.y_fake.clone()),
            true,
        );

        let real_logits = classifier.forward(self.x_real.clone()); // [B, K]
        let c_adv = if cfg.pair_real_with_classifier_label {
            // C plays against D too: it wants (x, C(x)) to look generated.
            let y_tilde = straight_through_label(real_logits.clone(), self.gumbel.clone());
            bce_with_logits(discriminator.forward(self.x_real.clone(), y_tilde), false)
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
        let latent_box = if pose_space {
            Tensor::zeros([1], &device) // no latent to keep in a box
        } else {
            let outside = (out.latents.clone().abs() - 1.0).clamp_min(0.0);
            outside.square().sum().div_scalar(generated as f64)
        };

        // Eq. 6 (C must recover y from G's clips) plus C's cross-entropy on real clips.
        let fake_logits = classifier.forward(out.poses.clone().narrow(0, 0, batch));
        let cycle = cross_entropy(real_logits.clone(), self.y_true.clone())
            + cross_entropy(fake_logits, self.y_fake.clone());
        // The same for the mixtures against their soft labels, through a C held
        // constant: trained on them, C learned to spot a mixture clip and call it
        // mixed (its loss fell, the recogniser's reading of the 50/50 mixes did not
        // move), where G is the one to change.
        let mix_cycle = self.y_mix.as_ref().map(|y_mix| {
            let classifier = classifier.clone().no_grad();
            let mix_poses = out.poses.narrow(0, batch, generated - batch);
            cross_entropy(classifier.forward(mix_poses), y_mix.clone())
        });

        let mut total = g_adv.clone()
            + c_adv.clone()
            + pose_smooth.clone().mul_scalar(cfg.pose_smooth_weight)
            + pose_accel.clone().mul_scalar(cfg.pose_accel_weight)
            + latent_smooth.clone().mul_scalar(cfg.latent_smooth_weight)
            + latent_box.clone().mul_scalar(cfg.latent_box_weight)
            + cycle.clone().mul_scalar(cfg.cycle_weight);
        let mut named = vec![
            ("g_adv", g_adv),
            ("c_adv", c_adv),
            ("pose_smooth", pose_smooth),
            ("pose_accel", pose_accel),
            ("latent_smooth", latent_smooth),
            ("latent_box", latent_box),
            ("cycle", cycle),
        ];
        if let Some(mix_cycle) = mix_cycle {
            total = total + mix_cycle.clone().mul_scalar(cfg.mix_weight);
            named.push(("mix_cycle", mix_cycle));
        }
        named.push(("g_total", total.clone()));
        GeneratorTerms {
            total,
            named,
            c_acc: with_accuracy.then(|| accuracy(real_logits, &self.real_labels)),
        }
    }
}

/// [`Stage2Inputs::generator_terms`]' answer.
pub(super) struct GeneratorTerms {
    /// What G and C minimise.
    pub(super) total: Tensor<1>,
    /// Its terms (and itself, `g_total`), in the log's order.
    pub(super) named: Vec<(&'static str, Tensor<1>)>,
    /// C's accuracy on the real windows, when asked for.
    pub(super) c_acc: Option<f32>,
}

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
    /// `pose_smooth`, `pose_accel`, `latent_smooth`, `latent_box`, `cycle`,
    /// `mix_cycle` (with `mix_clips` > 0: a constant C's cross-entropy against the
    /// mixtures' soft labels), `g_total`; and
    /// `c_acc`, C's accuracy on the real batch (a metric, not a loss). The smoothness
    /// and box terms average over every generated clip, mixtures included. On several
    /// devices (see [`Trainer::set_devices`]) each takes an equal share of the batch.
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
        let draw = Stage2Draw::new(rng, batch, frames, &self.model, &self.config);
        let losses = if self.replicas.len() > 1 {
            self.stage2_data_parallel(real, &draw)
        } else {
            self.stage2_one_device(real, &draw)
        };
        let decay = self.config.generator_ema;
        if decay > 0.0 {
            let online = &self.nets.generator;
            self.generator_average = Some(match self.generator_average.take() {
                Some(average) => super::ema::moved_towards(average, online, decay),
                None => super::ema::detached_copy(online, &self.model, &self.device),
            });
        }
        self.step += 1;
        losses.check("stage2", self.step)
    }

    fn stage2_one_device(&mut self, real: &Batch, draw: &Stage2Draw) -> Losses {
        let cfg = self.config.clone();
        let inputs = draw.share(real, 0, 1, &self.device);
        let mut losses = Losses::default();

        // G's weights move only in the G steps, so the D step's fake clips are exactly
        // those of the first G step, and one tracked pass serves both. Not with a
        // decoder in training (each pass updates its BatchNorm's running statistics)
        // or with mixtures (the G steps' batch is larger): those keep two passes.
        let mut first_pass = (self.decoder_frozen && inputs.y_mix.is_none())
            .then(|| inputs.run_generator(&self.nets.generator, true));

        // --- D step: real pairs -> 1, fake pairs -> 0.
        let fake = match &first_pass {
            Some(out) => out.poses.clone().detach(),
            None => {
                let generator = self.nets.generator.clone().no_grad();
                inputs.run_generator(&generator, false).poses.detach()
            }
        };
        let classifier = self.nets.classifier.clone().no_grad();
        let d = &self.nets.discriminator;
        let loss = inputs.discriminator_loss(&cfg, &classifier, d, fake);
        let grads = GradientsParams::from_grads(loss.backward(), d);
        self.nets.discriminator =
            self.discriminator_optim
                .step(cfg.stage2_lr, self.nets.discriminator.clone(), grads);
        losses.push("d", loss);

        // --- G and C steps on the same noise; D is a constant here.
        let discriminator = self.nets.discriminator.clone().no_grad();
        let g_steps = cfg.g_steps.max(1);
        for g_step in 0..g_steps {
            let last = g_step + 1 == g_steps;
            let out = first_pass
                .take()
                .unwrap_or_else(|| inputs.run_generator(&self.nets.generator, true));
            let terms = inputs.generator_terms(
                &cfg,
                self.model.pose_space,
                out,
                &self.nets.classifier,
                &discriminator,
                last,
            );
            let mut grads = terms.total.backward();
            let g_grads = GradientsParams::from_module(&mut grads, &self.nets.generator);
            let c_grads = GradientsParams::from_module(&mut grads, &self.nets.classifier);
            self.nets.generator =
                self.generator_optim
                    .step(cfg.stage2_lr, self.nets.generator.clone(), g_grads);
            self.nets.classifier =
                self.classifier_optim
                    .step(cfg.stage2_lr, self.nets.classifier.clone(), c_grads);
            if last {
                for (name, value) in terms.named {
                    losses.push(name, value);
                }
                losses.values.push(("c_acc", terms.c_acc.unwrap_or(0.0)));
            }
        }
        losses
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
