//! The trainer's state in and out of a checkpoint: the four networks, the five
//! optimizer states, the step and the stage, and G's moving average where it keeps
//! one. The file format itself is [`crate::checkpoint`]'s.

use std::path::Path;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use burn::store::ModuleRecord;

use super::{Trainer, check_schedule};
use crate::checkpoint::{
    Checkpoint, CheckpointHeader, DataInfo, FORMAT_VERSION, GENERATOR_AVERAGE, NETWORKS, error,
    write_checkpoint,
};
use crate::model::{ModelError, Networks};

impl Trainer {
    /// Writes a checkpoint of the networks, optimizers and step, atomically.
    pub fn save_checkpoint(&self, path: &Path, data: &DataInfo) -> Result<(), ModelError> {
        let record = |m: ModuleRecord| m.into_bytes().map(|b| b.to_vec());
        let optim = |o: &ModuleOptimizer| o.into_bytes().map(|b| b.to_vec());
        let nets = &self.nets;
        // A step that failed (a NaN in its batch, say) has already applied its update:
        // never let such weights replace the last good checkpoint.
        if let Some(name) = non_finite_network(nets) {
            return Err(error(
                path,
                format!("not written: the {name}'s weights are not finite"),
            ));
        }
        nets.generator.decoder.sync_running_stats();
        let parts = [
            ("generator", record(nets.generator.clone().into_record())),
            ("classifier", record(nets.classifier.clone().into_record())),
            (
                "discriminator",
                record(nets.discriminator.clone().into_record()),
            ),
            ("critic", record(nets.critic.clone().into_record())),
            ("optim.decoder", optim(&self.decoder_optim)),
            ("optim.critic", optim(&self.critic_optim)),
            ("optim.generator", optim(&self.generator_optim)),
            ("optim.classifier", optim(&self.classifier_optim)),
            ("optim.discriminator", optim(&self.discriminator_optim)),
        ];
        let average = (self.generator_average.as_ref())
            .map(|g| (GENERATOR_AVERAGE, record(g.clone().into_record())));
        let mut sections = Vec::with_capacity(parts.len() + 1);
        for (name, bytes) in parts.into_iter().chain(average) {
            let bytes = bytes.map_err(|e| error(path, format!("encoding {name}: {e}")))?;
            sections.push((name.to_string(), bytes));
        }
        let header = CheckpointHeader {
            format_version: FORMAT_VERSION,
            model: self.model.clone(),
            train: self.config.clone(),
            step: self.step,
            decoder_frozen: self.decoder_frozen,
            data: data.clone(),
            sections: vec![],
        };
        write_checkpoint(path, header, &sections)
    }

    /// A trainer that continues where `checkpoint` stopped: networks, optimizer
    /// states, step counter and stage. `device` must have autodiff.
    pub fn resume(checkpoint: Checkpoint, device: &Device) -> Result<Trainer, ModelError> {
        let nets = checkpoint.networks(device)?;
        let mut trainer = Trainer::from_networks(
            checkpoint.header.model.clone(),
            checkpoint.header.train.clone(),
            nets,
            checkpoint.header.step,
            device,
        );
        let optim = |name: &str, o| checkpoint.optimizer(name, o);
        trainer.decoder_optim = optim("optim.decoder", trainer.decoder_optim)?;
        trainer.critic_optim = optim("optim.critic", trainer.critic_optim)?;
        trainer.generator_optim = optim("optim.generator", trainer.generator_optim)?;
        trainer.classifier_optim = optim("optim.classifier", trainer.classifier_optim)?;
        trainer.discriminator_optim = optim("optim.discriminator", trainer.discriminator_optim)?;
        trainer.generator_average = checkpoint.generator_average(device)?;
        check_schedule(&trainer.config).map_err(|e| error(&checkpoint.path, e))?;
        if checkpoint.header.decoder_frozen {
            trainer.nets.generator.decoder = trainer.nets.generator.decoder.freeze();
            trainer.decoder_frozen = true;
        }
        Ok(trainer)
    }
}

/// Whether every parameter of `module` is finite.
pub(super) fn finite<M: Module>(module: &M) -> bool {
    struct AllFinite(bool);
    impl ModuleVisitor for AllFinite {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0 = self.0 && param.val().is_finite().all().into_scalar::<bool>();
        }
    }
    let mut visitor = AllFinite(true);
    module.visit(&mut visitor);
    visitor.0
}

/// The first network with a NaN or infinite parameter, if any.
fn non_finite_network(nets: &Networks) -> Option<&'static str> {
    let checks = [
        finite(&nets.generator),
        finite(&nets.classifier),
        finite(&nets.discriminator),
        finite(&nets.critic),
    ];
    NETWORKS
        .into_iter()
        .zip(checks)
        .find(|(_, ok)| !ok)
        .map(|(name, _)| name)
}
