//! Training: the two stages as step functions over one [`Trainer`], and checkpoints.
//!
//! Stage 1 pretrains the frame decoder as a conditional WGAN-GP on single frames
//! (eq. 7); stage 2 trains the latent LSTM, the classifier and the discriminator in the
//! bidirectional GAN game of eq. 5 with the decoder frozen. Each step returns its losses
//! as plain numbers, or an error if one of them is NaN or infinite. A trainer runs on
//! one device, or splits stage 2's batches between several (`parallel`).

pub mod actor;
pub mod data;
pub mod ema;
mod parallel;
pub mod run_config;
pub mod save;
pub mod session;
pub mod stage1;
pub mod stage2;

use burn::module::{ModuleVisitor, Param};
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::prelude::*;

use crate::checkpoint::DataInfo;
use crate::model::{DIVERGED, Generator, ModelConfig, ModelError, Networks, TrainConfig};
use crate::rng::{SeededRng, seeded_rng};
pub use actor::ActorTrainer;
pub use data::{Batch, FrameBatch, TrainClip, TrainingSet};

/// Named losses (and metrics) of one step, in a fixed order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Losses {
    /// (name, value) pairs.
    pub values: Vec<(&'static str, f32)>,
}

impl Losses {
    /// The value of `name`, if this step reported it.
    pub fn get(&self, name: &str) -> Option<f32> {
        self.values
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
    }

    fn push(&mut self, name: &'static str, tensor: Tensor<1>) {
        self.values.push((name, tensor.into_scalar::<f32>()));
    }

    /// Errors on the first NaN or infinite value, else on the first beyond
    /// [`DIVERGED`].
    fn check(self, stage: &'static str, step: u64) -> Result<Self, ModelError> {
        if let Some(&(name, value)) = self.values.iter().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                stage,
                step,
                name,
                value,
            });
        }
        match self.values.iter().find(|(_, v)| v.abs() > DIVERGED) {
            Some(&(name, value)) => Err(ModelError::Diverged {
                stage,
                step,
                name,
                value,
            }),
            None => Ok(self),
        }
    }
}

/// The networks, one Adam optimizer per trained part, and the step counter.
pub struct Trainer {
    /// Sizes.
    pub model: ModelConfig,
    /// Schedule and loss weights.
    pub config: TrainConfig,
    /// G, C, D and the critic.
    pub nets: Networks,
    /// Completed steps (stage-1 steps, then stage-2 iterations).
    pub step: u64,
    device: Device,
    /// With data-parallel training, every device stage 2 runs on, `device` first.
    replicas: Vec<Device>,
    decoder_optim: ModuleOptimizer,
    critic_optim: ModuleOptimizer,
    generator_optim: ModuleOptimizer,
    classifier_optim: ModuleOptimizer,
    discriminator_optim: ModuleOptimizer,
    decoder_frozen: bool,
    /// With `generator_ema` > 0, the moving average of G's weights over stage 2 (from
    /// its first iteration): what the checkpoint's sampler reads.
    pub generator_average: Option<Generator>,
}

impl Trainer {
    /// Fresh networks on `device` (an autodiff device, see [`crate::device`]),
    /// initialised from `config.seed`.
    pub fn new(
        model: ModelConfig,
        config: TrainConfig,
        device: &Device,
    ) -> Result<Self, ModelError> {
        model.validate().map_err(ModelError::Config)?;
        check_schedule(&config).map_err(ModelError::Config)?;
        if !device.is_autodiff() {
            return Err(ModelError::Config(
                "training needs an autodiff device".into(),
            ));
        }
        let nets = init_seeded(config.seed, device, |cpu| model.init(cpu));
        Ok(Self::from_networks(model, config, nets, 0, device))
    }

    /// Gives the rotation decoder the forward kinematics of the data it trains on (see
    /// [`DataInfo::pose_fk`]); a position model is returned as it is.
    pub fn on_data(mut self, info: &DataInfo) -> Result<Self, ModelError> {
        let fk = info.pose_fk(&self.model).map_err(ModelError::Data)?;
        self.nets.generator = self.nets.generator.with_fk(fk);
        Ok(self)
    }

    /// Continue from existing networks (a loaded checkpoint) at step `step`.
    pub fn from_networks(
        model: ModelConfig,
        config: TrainConfig,
        nets: Networks,
        step: u64,
        device: &Device,
    ) -> Self {
        initialise_params(&nets);
        let adam = AdamConfig::new()
            .with_beta_1(config.beta1)
            .with_beta_2(config.beta2);
        Trainer {
            model,
            config,
            nets,
            step,
            device: device.clone(),
            replicas: Vec::new(),
            decoder_optim: adam.init(),
            critic_optim: adam.init(),
            generator_optim: adam.init(),
            classifier_optim: adam.init(),
            discriminator_optim: adam.init(),
            decoder_frozen: false,
            generator_average: None,
        }
    }

    /// The device the networks live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The stage the next step belongs to.
    pub fn stage(&self) -> Stage {
        if self.step < self.config.stage1_steps as u64 {
            Stage::One
        } else {
            Stage::Two
        }
    }

    /// Steps of both stages together.
    pub fn total_steps(&self) -> u64 {
        (self.config.stage1_steps + self.config.stage2_steps) as u64
    }

    /// Whether both stages are done.
    pub fn finished(&self) -> bool {
        self.step >= self.total_steps()
    }

    /// The RNG of step `step`: seeded from the run's seed and the step alone, so a run
    /// resumed from a checkpoint draws exactly what the uninterrupted run would have.
    pub fn step_rng(&self, step: u64) -> SeededRng {
        step_rng(self.config.seed, step)
    }

    /// Runs the next step of the schedule (stage 1 for the first `stage1_steps`, then
    /// stage 2) with its own [`step_rng`](Self::step_rng). This is the loop body of a
    /// training run; same seed and data give the same run, resumed or not.
    pub fn next_step(&mut self, data: &TrainingSet) -> Result<StepReport, ModelError> {
        if self.model.rotations && self.nets.generator.decoder.fk.is_none() {
            return Err(ModelError::Config(
                "the rotation decoder has no rig: make the trainer with `on_data`".into(),
            ));
        }
        let stage = self.stage();
        let mut rng = self.step_rng(self.step);
        let losses = match stage {
            Stage::One => self.stage1_iteration(data, &mut rng)?,
            // (`stage` never names the VAE's stage: that is `ActorTrainer`'s.)
            Stage::Two | Stage::Vae => self.stage2_iteration(data, &mut rng)?,
        };
        Ok(StepReport {
            stage,
            step: self.step,
            losses,
        })
    }
}

/// The RNG of a run's step: seeded from the run's seed and the step alone.
fn step_rng(seed: u64, step: u64) -> SeededRng {
    // SplitMix64 of (seed, step): neighbouring steps get unrelated streams.
    let mut z = seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    seeded_rng(z ^ (z >> 31))
}

/// Runs `run` with burn's RNG seeded with `seed`. burn's seed is global to the
/// backend, and parameters draw from it when they initialise (as dropout does when it
/// runs): burn's RNG lock ([`crate::rng::with_burn_rng`]) is held from seeding to the
/// last draw so that trainers on several threads at once, and checkpoints loaded
/// beside them, leave each run its own seed's numbers.
fn with_burn_seed<T>(device: &Device, seed: u64, run: impl FnOnce() -> T) -> T {
    crate::rng::with_burn_rng(|| {
        device.seed(seed);
        run()
    })
}

/// A module made by `init` from burn's RNG seeded with `seed`, on `device`. It is made
/// on the CPU and moved: burn's backends draw different numbers from the same seed,
/// and a run's seed should give the same weights on every device.
fn init_seeded<M: Module>(seed: u64, device: &Device, init: impl FnOnce(&Device) -> M) -> M {
    let cpu = crate::device::training_device();
    let module = with_burn_seed(&cpu, seed, || {
        let module = init(&cpu);
        initialise_params(&module);
        module
    });
    if *device == cpu {
        module
    } else {
        module.fork(device)
    }
}

/// The training stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Decoder pretraining (WGAN-GP on frames).
    One,
    /// The bidirectional GAN on sequences.
    Two,
    /// The ACTOR baseline's one stage (a VAE's reconstruction and KL).
    Vae,
}

impl Stage {
    /// The stage's name in the training log and the studio's charts.
    pub fn name(self) -> &'static str {
        match self {
            Stage::One => "stage1",
            Stage::Two => "stage2",
            Stage::Vae => "actor",
        }
    }
}

/// What [`Trainer::next_step`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The stage of the step.
    pub stage: Stage,
    /// The step counter after it (1 after the first step).
    pub step: u64,
    /// Its losses.
    pub losses: Losses,
}

/// The training settings no step can run with, as one line naming the key (a config
/// file's reader checks them too, to name the file).
pub(crate) fn check_schedule(config: &TrainConfig) -> Result<(), String> {
    let decay = config.generator_ema;
    if !(0.0..1.0).contains(&decay) {
        return Err(format!(
            "[train] generator_ema must be at least 0 (off) and below 1, got {decay}"
        ));
    }
    Ok(())
}

/// Forces burn's lazy parameter initialisation now.
///
/// burn 0.22 initialises a parameter on first use, and clones share the pending
/// initialisation: `module.clone().no_grad()` on a never-used module writes
/// "no gradient" into the shared state, so the original would come up without
/// gradients and never train. The training steps use such gradient-free copies (of D
/// for the G step, of G and C for the D step), so every parameter is initialised first.
fn initialise_params<M: Module>(module: &M) {
    struct Touch;
    impl ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Touch);
}

/// Binary cross-entropy of logits against a constant target, numerically stable:
/// -log sigmoid(z) = softplus(-z), -log(1 - sigmoid(z)) = softplus(z).
///
/// logits: [N, 1] -> [1]
fn bce_with_logits(logits: Tensor<2>, target_one: bool) -> Tensor<1> {
    let z = if target_one { logits.neg() } else { logits };
    // softplus(z) = max(z, 0) + log(1 + exp(-|z|))
    let softplus = z.clone().clamp_min(0.0) + z.abs().neg().exp().log1p();
    softplus.mean()
}

/// Cross-entropy of logits [N, K] against (soft or one-hot) targets [N, K] -> [1].
pub(crate) fn cross_entropy(logits: Tensor<2>, targets: Tensor<2>) -> Tensor<1> {
    let log_p = burn::tensor::activation::log_softmax(logits, 1);
    (log_p * targets).sum_dim(1).mean().neg()
}

/// The fraction of rows whose largest logit is at the label.
fn accuracy(logits: Tensor<2>, labels: &[usize]) -> f32 {
    let predicted = logits
        .argmax(1)
        .into_data()
        .iter::<i64>()
        .collect::<Vec<_>>();
    let hits = predicted
        .iter()
        .zip(labels)
        .filter(|(p, l)| **p as usize == **l)
        .count();
    hits as f32 / labels.len().max(1) as f32
}
