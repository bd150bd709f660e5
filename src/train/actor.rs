//! Training the ACTOR baseline: one stage of reconstruction plus a weak KL term, as
//! Petrovich et al. train it (AdamW, KL weight 1e-5), on the same windows as the
//! paper's model. Its checkpoints hold the VAE and its optimizer state.

use std::path::Path;

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Bytes;

use super::{
    Losses, Stage, StepReport, TrainingSet, init_seeded, initialise_params, step_rng,
    with_burn_seed,
};
use crate::checkpoint::{
    ACTOR, Checkpoint, CheckpointHeader, DataInfo, FORMAT_VERSION, error, write_checkpoint,
};
use crate::model::actor::frame_times;
use crate::model::{Actor, ModelConfig, ModelError, TrainConfig, one_hot};
use crate::rng::{SeededRng, seeded_rng, standard_normal};

/// The section of the optimizer's state.
const OPTIM: &str = "optim.actor";
/// Windows the validation reconstruction is measured on.
const VALIDATION_WINDOWS: usize = 256;

/// The VAE, its AdamW optimizer and the step counter.
pub struct ActorTrainer {
    /// Sizes (`actor` set).
    pub model: ModelConfig,
    /// Schedule: `stage2_steps`, `stage2_lr`, `stage2_batch`, `window`, `kl_weight`.
    pub config: TrainConfig,
    /// The VAE.
    pub actor: Actor,
    /// Completed steps.
    pub step: u64,
    device: Device,
    optim: ModuleOptimizer,
}

/// The reconstruction terms of a batch, and the KL term, each a mean.
struct Terms {
    positions: Tensor<1>,
    rotations: Option<Tensor<1>>,
    kl: Tensor<1>,
}

impl ActorTrainer {
    /// A fresh VAE on `device` (with autodiff), initialised from `config.seed`, with
    /// the forward kinematics of `info` for a rotation model.
    pub fn new(
        model: ModelConfig,
        config: TrainConfig,
        info: &DataInfo,
        device: &Device,
    ) -> Result<Self, ModelError> {
        model.validate().map_err(ModelError::Config)?;
        if !model.actor {
            return Err(ModelError::Config("not an ACTOR model".into()));
        }
        if !device.is_autodiff() {
            return Err(ModelError::Config(
                "training needs an autodiff device".into(),
            ));
        }
        let fk = info.pose_fk(&model).map_err(ModelError::Data)?;
        let actor = init_seeded(config.seed, device, |cpu| model.init_actor(cpu));
        Ok(Self::from_actor(
            model,
            config,
            actor.with_fk(fk),
            0,
            device,
        ))
    }

    fn from_actor(
        model: ModelConfig,
        config: TrainConfig,
        actor: Actor,
        step: u64,
        device: &Device,
    ) -> Self {
        // torch's AdamW, which ACTOR trains with: betas (0.9, 0.999), eps 1e-8,
        // weight decay 0.01.
        let optim = AdamWConfig::new()
            .with_epsilon(1e-8)
            .with_weight_decay(0.01)
            .init();
        ActorTrainer {
            model,
            config,
            actor,
            step,
            device: device.clone(),
            optim,
        }
    }

    /// Steps of the schedule.
    pub fn total_steps(&self) -> u64 {
        self.config.stage2_steps as u64
    }

    /// One step: a batch of windows encoded, a latent drawn from each posterior,
    /// decoded, and the VAE updated on reconstruction (positions, and the rotation
    /// features the decoder emits where the data have them) plus `kl_weight` KL.
    /// Losses: `reconstruction` (positions), `rotation`, `kl`, `loss`.
    pub fn next_step(&mut self, data: &TrainingSet) -> Result<StepReport, ModelError> {
        let mut rng = step_rng(self.config.seed, self.step);
        // Dropout draws from burn's own RNG: seeded from the step, so that a resumed
        // run draws what the uninterrupted one did.
        let dropout_seed = rand::RngExt::random::<u64>(&mut rng);
        let terms = with_burn_seed(&self.device, dropout_seed, || self.terms(data, &mut rng));
        let mut loss = terms.positions.clone() + terms.kl.clone().mul_scalar(self.config.kl_weight);
        if let Some(r) = &terms.rotations {
            loss = loss + r.clone();
        }
        let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
        self.actor = self
            .optim
            .step(self.config.stage2_lr, self.actor.clone(), grads);
        self.step += 1;
        let mut losses = Losses::default();
        losses.push("reconstruction", terms.positions);
        if let Some(r) = terms.rotations {
            losses.push("rotation", r);
        }
        losses.push("kl", terms.kl);
        losses.push("loss", loss);
        Ok(StepReport {
            stage: Stage::Vae,
            step: self.step,
            losses: losses.check("actor", self.step)?,
        })
    }

    /// The mean squared error of reconstructed positions (normalised) on the same
    /// windows of `data` every time, each decoded from its posterior mean, without
    /// dropout.
    pub fn validation_reconstruction(&self, data: &TrainingSet) -> f32 {
        let actor = self.actor.valid();
        let mut rng = seeded_rng(self.config.seed ^ 0x7a11_da7e);
        let device = actor.embed.weight.device();
        let (batch, _) = data.sample_windows_with_rotations(
            VALIDATION_WINDOWS,
            self.config.window,
            &mut rng,
            &device,
        );
        let y = one_hot(&batch.labels, self.model.classes, &device);
        let posterior = actor.encode(batch.poses.clone(), y.clone());
        let times = frame_times(self.config.window);
        let poses = actor.decode(posterior.mu, y, &times);
        (poses - batch.poses)
            .powi_scalar(2)
            .mean()
            .into_scalar::<f32>()
    }

    fn terms(&self, data: &TrainingSet, rng: &mut SeededRng) -> Terms {
        let (actor, batch, window) = (&self.actor, self.config.stage2_batch, self.config.window);
        let (real, rotations) =
            data.sample_windows_with_rotations(batch, window, rng, &self.device);
        let y = one_hot(&real.labels, self.model.classes, &self.device);
        let posterior = actor.encode(real.poses.clone(), y.clone());
        // The reparameterisation: z = mu + sigma eps, eps ~ N(0, I).
        let width = self.model.actor_width;
        let eps = Tensor::from_data(
            TensorData::new(standard_normal(rng, batch * width), [batch, width]),
            &self.device,
        );
        let z = posterior.mu.clone() + posterior.log_var.clone().mul_scalar(0.5).exp() * eps;
        let raw = actor.decode_raw(z, y, &frame_times(window));
        let poses = actor.to_poses(raw.clone());
        // KL(N(mu, sigma^2) || N(0, I)), averaged over the batch and the latent's
        // dimensions as ACTOR's code does.
        let (mu, log_var) = (posterior.mu, posterior.log_var);
        let kl = (log_var.clone().add_scalar(1.0) - mu.powi_scalar(2) - log_var.exp())
            .mean()
            .mul_scalar(-0.5);
        Terms {
            positions: (poses - real.poses).powi_scalar(2).mean(),
            rotations: (rotations.filter(|_| actor.fk.is_some()))
                .map(|r| (raw - r).powi_scalar(2).mean()),
            kl,
        }
    }

    /// Writes a checkpoint of the VAE, its optimizer and the step, atomically.
    pub fn save_checkpoint(&self, path: &Path, data: &DataInfo) -> Result<(), ModelError> {
        // As the GAN's trainer: weights a failed step left behind never replace the
        // last good checkpoint.
        if !super::save::finite(&self.actor) {
            return Err(error(path, "not written: ACTOR's weights are not finite"));
        }
        let encode = |bytes: Result<Bytes, _>, name: &str| {
            bytes
                .map(|b| b.to_vec())
                .map_err(|e| error(path, format!("encoding {name}: {e}")))
        };
        let sections = vec![
            (
                ACTOR.to_string(),
                encode(self.actor.clone().into_record().into_bytes(), ACTOR)?,
            ),
            (OPTIM.to_string(), encode(self.optim.into_bytes(), OPTIM)?),
        ];
        let header = CheckpointHeader {
            format_version: FORMAT_VERSION,
            model: self.model.clone(),
            train: self.config.clone(),
            step: self.step,
            decoder_frozen: false,
            data: data.clone(),
            sections: vec![],
        };
        write_checkpoint(path, header, &sections)
    }

    /// A trainer that continues where `checkpoint` stopped.
    pub fn resume(checkpoint: Checkpoint, device: &Device) -> Result<Self, ModelError> {
        let actor = checkpoint.actor(device)?;
        initialise_params(&actor);
        let mut trainer = Self::from_actor(
            checkpoint.header.model.clone(),
            checkpoint.header.train.clone(),
            actor,
            checkpoint.header.step,
            device,
        );
        trainer.optim = checkpoint.optimizer(OPTIM, trainer.optim)?;
        Ok(trainer)
    }
}
