//! Every size and training constant, as `#[derive(Config)]` structs.
//!
//! Both derive serde (burn's `Config` requires `Serialize + DeserializeOwned`) and hold
//! no `Option`s, so they round-trip through TOML as well as JSON.

use burn::prelude::*;

use super::actor::{Actor, ActorConfig};
use super::classifier::SequenceNetConfig;
use super::critic::CriticConfig;
use super::generator::GeneratorConfig;
use super::{Classifier, Critic, Discriminator, Generator};

/// The most warm-up steps a model may ask for (see [`ModelConfig::lstm_warmup`]).
pub const MAX_WARMUP: usize = 300;

/// The model's sizes.
///
/// Defaults follow `../shared/docs/PAPER-NOTES.md` (the authors' code) where these 2
/// CPU cores can afford
/// them: latent 12, noise 64, generator LSTM 256, decoder 1024, critic 1024. The
/// classifier and discriminator are smaller than the authors' (BiLSTM 256 each way,
/// head 1024 on a 25,088-wide concatenation of all steps): they mean-pool the BiLSTM
/// over time (any length, and a small head) and use 64 units each way and a 256-wide
/// head. C and D run four times per generator step (real and fake clips each), so
/// their width sets the cost of stage 2: with the step-by-step LSTMs of the time
/// (`benches/model.rs`, batch 32, T = 32), one stage-2 iteration took 0.74-0.79 s
/// at these sizes, 2.35 s at the authors' C/D sizes, and 0.60 s with the generator
/// LSTM halved to 128 as well (kept at the authors' 256: it is the method's core).
/// Today's figures, with the fused LSTM, are in BENCHMARKS.md.
#[derive(Config, Debug, PartialEq)]
pub struct ModelConfig {
    /// Number of action classes K (the length of y).
    pub classes: usize,
    /// Pose feature size D.
    pub pose_dim: usize,
    /// Latent frame size L.
    #[config(default = 12)]
    pub latent: usize,
    /// Noise per step, xi_t ~ N(0, I_noise).
    #[config(default = 64)]
    pub noise: usize,
    /// Generator (SLTC) LSTM units.
    #[config(default = 256)]
    pub generator_hidden: usize,
    /// Frame decoder (GSDC) hidden width.
    #[config(default = 1024)]
    pub decoder_hidden: usize,
    /// Classifier and discriminator BiLSTM units per direction.
    #[config(default = 64)]
    pub sequence_hidden: usize,
    /// Classifier and discriminator dense head width.
    #[config(default = 256)]
    pub head_hidden: usize,
    /// Stage-1 critic hidden width.
    #[config(default = 1024)]
    pub critic_hidden: usize,
    /// true: residual latent steps h_{t+1} = h_t + v_t (eq. 3); false: the plain latent
    /// LSTM of eq. 2, h_{t+1} = Linear(o_t) (the ablation).
    #[config(default = true)]
    pub residual: bool,
    /// true: the pose-space RNN GAN baseline: the LSTM's head emits poses directly (no
    /// latent, the frame decoder unused, so no stage 1). h_0 ~ U(-1, 1)^L is fed to
    /// the LSTM at every step beside the noise and the label, as this clip's seed.
    #[config(default = false)]
    pub pose_space: bool,
    /// C and D see [x_t, s (x_{t+1} - x_t)] with this s. 1 is the paper's raw
    /// difference; 0 asks `train` to measure s = 1 / rms(x_{t+1} - x_t) on the train
    /// clips, so velocities reach C and D at the scale of the (z-scored) poses. At 15 fps
    /// HDM05's frame differences have an rms of 0.13: at s = 1, D was slow to notice
    /// that G's clips stood still (theirs moved 80 times less than real ones, and
    /// D's loss stayed at 1.33).
    #[config(default = 1.0)]
    pub velocity_scale: f64,
    /// |v_t| is clipped to this (per coordinate).
    #[config(default = 1.0)]
    pub v_clip: f64,
    /// lambda of a leaky residual latent, h_{t+1} = (1 - lambda) h_t + v_t. Not in the
    /// paper (0, the default, is its eq. 3): with lambda = 0 the latent integrates its
    /// steps, so steps that vary (the noise's doing) make a random walk whose spread
    /// grows with the clip's length, and the only way G found to keep long clips in
    /// the decoder's box was to stop moving. With lambda > 0 the path forgets its
    /// past with a time constant of 1 / lambda frames and varying steps keep it
    /// moving within a spread that does not grow.
    #[config(default = 0.0)]
    pub latent_leak: f64,
    /// The pole a of a low-pass the sampler runs the latent path through before
    /// decoding it: two passes of s_t = a s_{t-1} + (1 - a) h_t, from s_1 = h_1 (0, the
    /// default, is none). Not in the paper, and not in training: a sampling setting
    /// kept with the model because it was chosen for it, on its validation split
    /// (docs/EXPERIMENTS.md). The decoded clip shakes at the model's frame rate,
    /// the LSTM's own motion (scaling its noise down made it shake more): the shipped
    /// models' 10-second clips without the filter reach 1.4-1.7x and 2.9-3.9x real
    /// clips' acceleration, with it 0.9-1.2x and 1.0-1.5x, at some speed's cost. The
    /// filter is causal, so a longer clip still starts with a shorter one's frames, and its
    /// output is a weighted mean of the path, so it stays in the decoder's box.
    #[config(default = 0.0)]
    pub latent_smoothing: f64,
    /// Sampling only, like `latent_smoothing`: the generator's LSTM runs this many
    /// steps on noise of their own before a clip's first frame, and their outputs
    /// are dropped, so that a clip's first latent steps come from an LSTM already in
    /// motion; the latent path still starts at h_0, where the decoder and the short
    /// windows are at their best (0, the default, is none). From a zero state the
    /// LSTM's first steps are small: on its validation split the shipped HDM05
    /// model's first second moved at 0.53x real joint speed with none, 0.90x after
    /// 20 steps (docs/EXPERIMENTS.md). Each step costs what a frame's step does.
    #[config(default = 0)]
    pub lstm_warmup: usize,
    /// true: the frame decoder outputs each joint's rotation (6-D, Zhou et al. 2019)
    /// and the root's height and travel, and forward kinematics on the data's rigid
    /// skeleton (`model::fk`) turns them into the position features everything else
    /// sees, so bones keep their length. false: the paper's decoder of positions.
    #[config(default = false)]
    pub rotations: bool,
    /// The decoder's rotation feature size (3 + 6 R for R rig joints), from the data
    /// like `pose_dim`; 0 with `rotations` off.
    #[config(default = 0)]
    pub rotation_dim: usize,
    /// true: the ACTOR baseline (`model::actor`), a transformer VAE, in place of the
    /// paper's GAN: the `actor_*` sizes apply, the generator's and C's, D's and the
    /// critic's do not.
    #[config(default = false)]
    pub actor: bool,
    /// ACTOR's token width, also its latent size (the paper's 256).
    #[config(default = 128)]
    pub actor_width: usize,
    /// ACTOR's layers in the encoder, and in the decoder (the paper's 8).
    #[config(default = 4)]
    pub actor_layers: usize,
    /// ACTOR's attention heads (the paper's 4).
    #[config(default = 4)]
    pub actor_heads: usize,
    /// ACTOR's feed-forward width (the paper's 1024).
    #[config(default = 512)]
    pub actor_feed_forward: usize,
}

/// The four networks of one model, saved and loaded together.
#[derive(Module, Debug)]
pub struct Networks {
    /// G: SLTC (LSTM + v head) and GSDC (frame decoder).
    pub generator: Generator,
    /// C: action classifier.
    pub classifier: Classifier,
    /// D: stage-2 discriminator on (sequence, label) pairs.
    pub discriminator: Discriminator,
    /// Stage-1 WGAN critic on (frame, label) pairs.
    pub critic: Critic,
}

impl ModelConfig {
    /// Checks the sizes make a model (non-zero, clip positive).
    pub fn validate(&self) -> Result<(), String> {
        let sizes = [
            ("classes", self.classes),
            ("pose_dim", self.pose_dim),
            ("latent", self.latent),
            ("noise", self.noise),
            ("generator_hidden", self.generator_hidden),
            ("decoder_hidden", self.decoder_hidden),
            ("sequence_hidden", self.sequence_hidden),
            ("head_hidden", self.head_hidden),
            ("critic_hidden", self.critic_hidden),
        ];
        if let Some((name, _)) = sizes.iter().find(|(_, v)| *v == 0) {
            return Err(format!("model size `{name}` must be at least 1"));
        }
        if !(self.velocity_scale.is_finite() && self.velocity_scale > 0.0) {
            return Err(format!(
                "velocity_scale must be positive, got {}",
                self.velocity_scale
            ));
        }
        if !(self.v_clip.is_finite() && self.v_clip > 0.0) {
            return Err(format!("v_clip must be positive, got {}", self.v_clip));
        }
        if !(0.0..1.0).contains(&self.latent_leak) {
            return Err(format!(
                "latent_leak must be in [0, 1), got {}",
                self.latent_leak
            ));
        }
        if !(0.0..1.0).contains(&self.latent_smoothing) {
            return Err(format!(
                "latent_smoothing must be in [0, 1), got {}",
                self.latent_smoothing
            ));
        }
        if self.lstm_warmup > 0 && (self.actor || self.pose_space) {
            return Err(
                "lstm_warmup needs a latent path: ACTOR and the pose-space baseline \
                 have none"
                    .into(),
            );
        }
        if self.lstm_warmup > MAX_WARMUP {
            return Err(format!(
                "lstm_warmup must be at most {MAX_WARMUP} steps, got {}",
                self.lstm_warmup
            ));
        }
        if self.rotations && self.rotation_dim == 0 {
            return Err("the rotation decoder needs the data's rotation feature size".into());
        }
        if self.actor {
            if self.pose_space {
                return Err("ACTOR and the pose-space baseline are two models; pick one".into());
            }
            let sizes = [self.actor_width, self.actor_layers, self.actor_heads];
            if sizes.contains(&0) || self.actor_feed_forward == 0 {
                return Err("ACTOR's sizes must be at least 1".into());
            }
            if !self.actor_width.is_multiple_of(self.actor_heads) {
                return Err(format!(
                    "actor_width ({}) must be a multiple of actor_heads ({})",
                    self.actor_width, self.actor_heads
                ));
            }
        }
        if self.rotations && self.pose_space {
            return Err("the pose-space baseline has no decoder to output rotations".into());
        }
        Ok(())
    }

    /// The generator alone (what a sampler needs).
    pub fn init_generator(&self, device: &Device) -> Generator {
        GeneratorConfig {
            classes: self.classes,
            pose_dim: self.pose_dim,
            decoder_dim: self.decoder_dim(),
            latent: self.latent,
            noise: self.noise,
            hidden: self.generator_hidden,
            decoder_hidden: self.decoder_hidden,
            residual: self.residual,
            pose_space: self.pose_space,
            v_clip: self.v_clip,
            latent_leak: self.latent_leak,
            latent_smoothing: self.latent_smoothing,
            lstm_warmup: self.lstm_warmup,
        }
        .init(device)
    }

    /// The ACTOR baseline's VAE (with `actor` set).
    pub fn init_actor(&self, device: &Device) -> Actor {
        ActorConfig {
            classes: self.classes,
            pose_dim: self.pose_dim,
            output_dim: self.decoder_dim(),
            width: self.actor_width,
            layers: self.actor_layers,
            heads: self.actor_heads,
            feed_forward: self.actor_feed_forward,
            dropout: 0.1,
        }
        .init(device)
    }

    /// The decoder's output size: the rotation features, or D.
    pub fn decoder_dim(&self) -> usize {
        if self.rotations {
            self.rotation_dim
        } else {
            self.pose_dim
        }
    }

    /// All four networks.
    pub fn init(&self, device: &Device) -> Networks {
        let seq = |extra: usize, out: usize| SequenceNetConfig {
            // per step: [x_t, x_{t+1} - x_t, extra]
            d_input: 2 * self.pose_dim + extra,
            hidden: self.sequence_hidden,
            head_hidden: self.head_hidden,
            d_output: out,
        };
        Networks {
            generator: self.init_generator(device),
            classifier: Classifier {
                net: seq(0, self.classes).init(device),
                velocity_scale: self.velocity_scale,
            },
            discriminator: Discriminator {
                net: seq(self.classes, 1).init(device),
                velocity_scale: self.velocity_scale,
            },
            critic: CriticConfig {
                pose_dim: self.pose_dim,
                classes: self.classes,
                hidden: self.critic_hidden,
            }
            .init(device),
        }
    }
}

/// The training schedule and loss weights (`../shared/docs/PAPER-NOTES.md`, "Losses
/// and schedule").
#[derive(Config, Debug, PartialEq)]
pub struct TrainConfig {
    /// Seeds burn's parameter init and every batch and noise draw.
    #[config(default = 0)]
    pub seed: u64,
    /// Stage-1 generator steps (decoder WGAN-GP).
    #[config(default = 5000)]
    pub stage1_steps: usize,
    /// Stage-2 iterations (each 1 D step + `g_steps` G steps).
    #[config(default = 12500)]
    pub stage2_steps: usize,
    /// Stage-1 Adam learning rate (decoder and critic).
    #[config(default = 1e-3)]
    pub stage1_lr: f64,
    /// Stage-2 Adam learning rate (generator, classifier, discriminator).
    #[config(default = 1e-4)]
    pub stage2_lr: f64,
    /// Adam beta_1.
    #[config(default = 0.5)]
    pub beta1: f32,
    /// Adam beta_2.
    #[config(default = 0.9)]
    pub beta2: f32,
    /// Frames per critic step in stage 1.
    #[config(default = 64)]
    pub stage1_batch: usize,
    /// Clips per stage-2 step.
    #[config(default = 32)]
    pub stage2_batch: usize,
    /// Frames per training window T.
    #[config(default = 32)]
    pub window: usize,
    /// Frames G runs for in stage 2 before C and D see `window` of them, cut from each
    /// clip at a random start. Not in the paper (0, or anything up to `window`, runs
    /// G for the window alone, as the paper does): a generator that only ever ran for
    /// its window had never been asked what comes after it, and 10-second clips
    /// shook (HDM05) or froze (Bandai) past the first window. Rolled out for the
    /// length users ask for, any window of the clip may be the one D, C and the
    /// smoothness and box terms see.
    #[config(default = 0)]
    pub rollout: usize,
    /// Critic steps per decoder step in stage 1.
    #[config(default = 5)]
    pub critic_steps: usize,
    /// Gradient-penalty weight lambda.
    #[config(default = 10.0)]
    pub gp_lambda: f64,
    /// Weight in stage 1 of the decoder's distance from orthonormal rotations
    /// (`PoseFk::orthonormality`, logged as `rotation_norm`), rotation decoders only.
    /// Not in the paper (0 turns it off): positions see only the directions Gram-Schmidt
    /// makes of the 6-D output, so nothing else keeps the decoder away from outputs
    /// where those directions turn fast, and limbs flipped between frames. At 1 it
    /// thinned the flips on both validation splits but moved joint speed out of
    /// 0.8-1.2x real (docs/EXPERIMENTS.md); HDM05's shipped config sets it to 1e-4, to
    /// hold the raw output bounded beside `decoder_gain_weight`.
    #[config(default = 0.0)]
    pub rotation_norm_weight: f64,
    /// Weight in stage 1 of the decoder's gain excess (logged as `decoder_gain`): for
    /// each latent h of the batch and a random step of length `DECODER_GAIN_STEP`, the
    /// pose's change over the step's length, g, against the batch's mean gain a, as
    /// mean(max(g / a - 1, 0)^2). Not in the paper (0 turns it off): where the decoder
    /// folds, a small latent step throws a hand or foot a long way, and a clip that
    /// crosses the fold jerks (Bandai's walk: 7-57x the median frame's gain,
    /// `examples/decoder_folds.rs`); scale-free, so it flattens the folds without
    /// shrinking the decoder's range. At 1 (with `rotation_norm_weight` 1e-4, which
    /// keeps the raw 6-D output bounded under it) it removed those jerks on both
    /// validation splits and on HDM05's full data; HDM05's shipped model, chosen among
    /// its validation runs, trains with it at 1. Bandai's does not: on its validation
    /// split it froze the clips at the shipped stage-2 length (docs/EXPERIMENTS.md).
    #[config(default = 0.0)]
    pub decoder_gain_weight: f64,
    /// Decay of the moving average of G's weights over stage 2 (`train::ema`), per
    /// iteration: 0.995 averages over about the last 200. Not in the paper (0 keeps
    /// none): a checkpoint's sampler reads the average where there is one, which
    /// smooths out the swings of one run between checkpoints. At 0.995 the averaged
    /// clips moved slower than the trained weights' on both validation splits, FID no
    /// better (docs/EXPERIMENTS.md), so the shipped configs leave it off.
    #[config(default = 0.0)]
    pub generator_ema: f64,
    /// Generator steps per discriminator step in stage 2 (same noise).
    #[config(default = 2)]
    pub g_steps: usize,
    /// sigma_2 of eq. 4: weight of sum_t ||x_{t+1} - x_t||^2.
    #[config(default = 1e-4)]
    pub pose_smooth_weight: f64,
    /// Weight of sum_t ||x_{t+1} - 2 x_t + x_{t-1}||^2 (per clip, averaged over the
    /// batch): the poses' acceleration. Not in the paper (0 turns it off). Eq. 4's
    /// sigma_2 term weighs every frequency of the motion by its square and this one by
    /// its fourth power, so it quiets frame-to-frame jitter while slowing the motion
    /// itself far less: on HDM05's validation split, 10-second clips at sigma_2 = 1e-2
    /// still shook (acceleration 1.6-2.9x real's), and sigma_2 = 1e-1 slowed them.
    #[config(default = 0.0)]
    pub pose_accel_weight: f64,
    /// sigma_1 of eq. 4: weight of sum_t ||h_{t+1} - h_t||^2 (per clip, averaged over
    /// the batch; the authors' code sums over the batch, see `train::stage2`).
    #[config(default = 0.1)]
    pub latent_smooth_weight: f64,
    /// Weight of sum_t ||max(|h_t| - 1, 0)||^2 (per clip, averaged over the batch): keeps
    /// the latent path in the box U(-1, 1)^L the decoder was pretrained on. Not in the
    /// paper (0 turns it off): without it the path can leave the decoder's domain,
    /// where the frozen decoder extrapolates linearly and poses come apart.
    #[config(default = 1.0)]
    pub latent_box_weight: f64,
    /// Weight of the cycle loss of eq. 6 (plus C's cross-entropy on real clips).
    #[config(default = 0.01)]
    pub cycle_weight: f64,
    /// Clips per stage-2 iteration drawn from two-class mixtures y = l e_a + (1 - l) e_b
    /// (l ~ U(0, 1)), which G must make C read back as that mixture (a soft cycle loss
    /// of eq. 6 that trains G alone). Not in the paper (0, the default, turns it off): the paper relies on
    /// the latent's smoothness alone for mixtures, and on HDM05 a 50/50 mix then read
    /// as both classes in only 11 of 55 pairs. D never sees these clips: no real clip
    /// carries a mixed label, so D would tell them apart by the label alone. Tried on
    /// HDM05 with 8 clips a step over the shipped schedule, it did not help: 10 and 11
    /// of 55 pairs at weights 0.5 and 2.0 (FID 4.47 and 6.75 against 4.11 for the same
    /// schedule without it), so the shipped configs leave it off.
    #[config(default = 0)]
    pub mix_clips: usize,
    /// Weight of the mixtures' soft cycle loss (with `mix_clips` > 0).
    #[config(default = 0.1)]
    pub mix_weight: f64,
    /// false: stage 2 freezes the pretrained decoder (the authors' code); true: it goes
    /// on training with G at the stage-2 learning rate (needed when stage 1 is
    /// skipped, the no-pretraining ablation). Tried on HDM05 after pretraining, it
    /// kept D and G balanced but the figures lost their shape within 750 iterations.
    #[config(default = false)]
    pub finetune_decoder: bool,
    /// true: pair real clips with the classifier's label y~ = C(x) (the paper's eq. 5);
    /// false: with their true label (the authors' code).
    #[config(default = true)]
    pub pair_real_with_classifier_label: bool,
    /// Weight of the ACTOR baseline's KL term (the paper's 1e-5; its reconstruction
    /// terms weigh 1). ACTOR runs as one stage in stage 2's place: `stage2_steps`,
    /// `stage2_lr` and `stage2_batch` are its steps, learning rate and batch.
    #[config(default = 1e-5)]
    pub kl_weight: f64,
    /// Every this many train clips (of each class, in order) one is held out, and the
    /// ACTOR baseline's reconstruction is measured on them at each log line
    /// (`val_reconstruction`): the evidence that it learnt, read from no test clip.
    /// 0 holds none out.
    #[config(default = 0)]
    pub validation_every: usize,
    /// Log every this many steps.
    #[config(default = 50)]
    pub log_every: usize,
    /// Write a checkpoint every this many steps.
    #[config(default = 1000)]
    pub checkpoint_every: usize,
}

impl TrainConfig {
    /// Checks the schedule can run, before any of it does: a window of one frame, an
    /// empty batch or a negative weight would otherwise fail (or train nothing) only
    /// when its stage came, after minutes of the other.
    pub fn validate(&self) -> Result<(), String> {
        if self.stage1_steps == 0 && self.stage2_steps == 0 {
            return Err(
                "stage1_steps and stage2_steps are both 0: nothing would train, and the \
                 checkpoint would be an untrained model"
                    .into(),
            );
        }
        if self.window < 2 {
            return Err(format!(
                "window must be 2 frames or more (stage 2 and C read motion), got {}",
                self.window
            ));
        }
        for (name, size) in [
            ("stage1_batch", self.stage1_batch),
            ("stage2_batch", self.stage2_batch),
            ("critic_steps", self.critic_steps),
            ("g_steps", self.g_steps),
        ] {
            if size == 0 {
                return Err(format!("{name} must be 1 or more"));
            }
        }
        for (name, rate) in [("stage1_lr", self.stage1_lr), ("stage2_lr", self.stage2_lr)] {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(format!("{name} must be positive, got {rate}"));
            }
        }
        for (name, beta) in [
            ("beta1", self.beta1 as f64),
            ("beta2", self.beta2 as f64),
            ("generator_ema", self.generator_ema),
        ] {
            if !(0.0..1.0).contains(&beta) {
                return Err(format!("{name} must be in [0, 1), got {beta}"));
            }
        }
        let weights = [
            ("gp_lambda", self.gp_lambda),
            ("rotation_norm_weight", self.rotation_norm_weight),
            ("decoder_gain_weight", self.decoder_gain_weight),
            ("pose_smooth_weight", self.pose_smooth_weight),
            ("pose_accel_weight", self.pose_accel_weight),
            ("latent_smooth_weight", self.latent_smooth_weight),
            ("latent_box_weight", self.latent_box_weight),
            ("cycle_weight", self.cycle_weight),
            ("mix_weight", self.mix_weight),
            ("kl_weight", self.kl_weight),
        ];
        for (name, weight) in weights {
            if !(weight.is_finite() && weight >= 0.0) {
                return Err(format!("{name} must be 0 or more, got {weight}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schedule_that_cannot_run_is_refused_by_name() {
        assert_eq!(TrainConfig::new().validate(), Ok(()));
        let refused = |config: TrainConfig| config.validate().unwrap_err();
        assert!(refused(TrainConfig::new().with_window(1)).starts_with("window must be"));
        assert!(refused(TrainConfig::new().with_stage2_batch(0)).starts_with("stage2_batch"));
        assert!(refused(TrainConfig::new().with_stage2_lr(0.0)).starts_with("stage2_lr"));
        assert!(refused(TrainConfig::new().with_beta2(1.0)).starts_with("beta2"));
        let e = refused(TrainConfig::new().with_cycle_weight(-1.0));
        assert_eq!(e, "cycle_weight must be 0 or more, got -1");
        // Either stage alone may run, but not neither.
        let stage1_only = TrainConfig::new().with_stage2_steps(0);
        assert_eq!(stage1_only.clone().validate(), Ok(()));
        assert!(refused(stage1_only.with_stage1_steps(0)).contains("both 0"));
    }

    #[test]
    fn an_lstm_warmup_needs_a_latent_path_and_stays_under_its_bound() {
        let model = ModelConfig::new(3, 6).with_lstm_warmup(15);
        assert_eq!(model.validate(), Ok(()));
        for baseline in [
            model.clone().with_actor(true),
            model.clone().with_pose_space(true),
        ] {
            let e = baseline.validate().unwrap_err();
            assert!(e.contains("lstm_warmup needs a latent path"), "{e}");
        }
        let e = model
            .with_lstm_warmup(MAX_WARMUP + 1)
            .validate()
            .unwrap_err();
        assert!(e.contains("at most 300"), "{e}");
    }
}
