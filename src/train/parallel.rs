//! Data-parallel stage 2: each device takes an equal share of an iteration's batch.
//!
//! This is burn-train's multi-device strategy with the optimizer on the main device,
//! done with burn's own pieces: every update forks the network onto each device
//! (`Module::fork`), each device runs its share's forward and backward pass on its
//! own thread, [`GradientsParams::to_device`] brings the gradients to the main
//! device and [`GradientsAccumulator`] sums them, and one optimizer step updates the
//! main copy. Each share's loss is weighed by 1/N before its backward pass, so the
//! sum is the gradient of the whole batch's mean, as on one device: every stage-2
//! term is a mean over the batch's rows, and the shares are equal.
//!
//! burn 0.22's collective all-reduce (`burn::tensor::distributed`) runs on CUDA
//! (NCCL) alone: burn-flex and wgpu answer "not supported", so it cannot serve the
//! CPU and wgpu devices, and this path does not use it.
//!
//! Stage 1 stays on the main device: its decoder normalises each batch
//! (BatchNorm), and statistics over shares would not be the whole batch's.

use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::prelude::*;

use super::data::Batch;
use super::stage2::{Stage2Draw, Stage2Inputs};
use super::{Losses, Trainer};
use crate::model::ModelError;

impl Trainer {
    /// Trains on `devices` (each with autodiff; the first holds the networks and the
    /// optimizers): stage 2 splits each batch between them. One device is the usual
    /// single-device run. `stage2_batch` (and `mix_clips`) must divide by their
    /// number.
    pub fn set_devices(&mut self, devices: Vec<Device>) -> Result<(), ModelError> {
        let Some(main) = devices.first().cloned() else {
            return Err(ModelError::Config("no device to train on".into()));
        };
        if devices.iter().any(|d| !d.is_autodiff()) {
            return Err(ModelError::Config("training needs autodiff devices".into()));
        }
        let n = devices.len();
        for (name, count) in [
            ("stage2_batch", self.config.stage2_batch),
            ("mix_clips", self.config.mix_clips),
        ] {
            if count % n != 0 {
                return Err(ModelError::Config(format!(
                    "[train] {name} = {count} does not split evenly between {n} devices"
                )));
            }
        }
        if main != self.device {
            self.nets = self.nets.clone().fork(&main);
            self.device = main;
        }
        self.replicas = if n > 1 { devices } else { Vec::new() };
        Ok(())
    }

    /// The devices stage 2 splits its batch between; empty on one device.
    pub fn data_parallel_devices(&self) -> &[Device] {
        &self.replicas
    }

    pub(super) fn stage2_data_parallel(&mut self, real: &Batch, draw: &Stage2Draw) -> Losses {
        let cfg = self.config.clone();
        let n = self.replicas.len();
        let shares: Vec<Stage2Inputs> = (self.replicas.iter().enumerate())
            .map(|(i, device)| draw.share(real, i, n, device))
            .collect();
        let mut losses = Losses::default();

        // --- D step.
        let (d_loss, grads) = self.discriminator_gradients(&shares);
        self.nets.discriminator =
            self.discriminator_optim
                .step(cfg.stage2_lr, self.nets.discriminator.clone(), grads);
        losses.values.push(("d", d_loss));

        // --- G and C steps on the same noise; D is a constant here.
        let g_steps = cfg.g_steps.max(1);
        for g_step in 0..g_steps {
            let last = g_step + 1 == g_steps;
            let step = self.generator_gradients(&shares, last);
            self.nets.generator = self.generator_optim.step(
                cfg.stage2_lr,
                self.nets.generator.clone(),
                step.generator,
            );
            self.nets.classifier = self.classifier_optim.step(
                cfg.stage2_lr,
                self.nets.classifier.clone(),
                step.classifier,
            );
            if last {
                losses.values.extend(step.named);
                losses.values.push(("c_acc", step.c_acc));
            }
        }
        losses
    }

    /// D's loss over all shares (their mean) and its gradient, summed on the main
    /// device.
    fn discriminator_gradients(&self, shares: &[Stage2Inputs]) -> (f32, GradientsParams) {
        let weight = 1.0 / shares.len() as f64;
        let generator = self.nets.generator.clone().no_grad();
        let classifier = self.nets.classifier.clone().no_grad();
        let discriminator = &self.nets.discriminator;
        let results = on_each(&self.replicas, shares, |device, share| {
            let generator = generator.clone().fork(device);
            let classifier = classifier.clone().fork(device);
            let d = discriminator.clone().fork(device);
            let fake = share.run_generator(&generator, false).poses.detach();
            let loss = share.discriminator_loss(&self.config, &classifier, &d, fake);
            let value = loss.clone().into_scalar::<f32>();
            let grads = GradientsParams::from_grads(loss.mul_scalar(weight).backward(), &d);
            (value, grads)
        });
        let mut sum = GradientsAccumulator::new();
        let mut loss = 0.0;
        for (value, grads) in results {
            loss += value * weight as f32;
            sum.accumulate(discriminator, grads.to_device(&self.device, discriminator));
        }
        (loss, sum.grads())
    }

    /// G's and C's objective over all shares against the current D: its terms (when
    /// `last`, the G step whose losses are logged) and the gradients, summed on the
    /// main device.
    fn generator_gradients(&self, shares: &[Stage2Inputs], last: bool) -> SharedGeneratorStep {
        let weight = 1.0 / shares.len() as f64;
        let (generator, classifier) = (&self.nets.generator, &self.nets.classifier);
        let discriminator = self.nets.discriminator.clone().no_grad();
        let pose_space = self.model.pose_space;
        let results = on_each(&self.replicas, shares, |device, share| {
            let g = generator.clone().fork(device);
            let c = classifier.clone().fork(device);
            let d = discriminator.clone().fork(device);
            let out = share.run_generator(&g, true);
            let terms = share.generator_terms(&self.config, pose_space, out, &c, &d, last);
            let values: Vec<(&'static str, f32)> = match last {
                true => (terms.named.iter())
                    .map(|(name, t)| (*name, t.clone().into_scalar::<f32>()))
                    .collect(),
                false => Vec::new(),
            };
            let mut grads = terms.total.mul_scalar(weight).backward();
            let g_grads = GradientsParams::from_module(&mut grads, &g);
            let c_grads = GradientsParams::from_module(&mut grads, &c);
            (values, terms.c_acc, g_grads, c_grads)
        });
        let (mut g_sum, mut c_sum) = (GradientsAccumulator::new(), GradientsAccumulator::new());
        let mut named: Vec<(&'static str, f32)> = Vec::new();
        let mut c_acc = 0.0;
        for (values, acc, g_grads, c_grads) in results {
            for (k, (name, value)) in values.into_iter().enumerate() {
                match named.get_mut(k) {
                    Some((_, total)) => *total += value * weight as f32,
                    None => named.push((name, value * weight as f32)),
                }
            }
            c_acc += acc.unwrap_or(0.0) * weight as f32;
            g_sum.accumulate(generator, g_grads.to_device(&self.device, generator));
            c_sum.accumulate(classifier, c_grads.to_device(&self.device, classifier));
        }
        SharedGeneratorStep {
            named,
            c_acc,
            generator: g_sum.grads(),
            classifier: c_sum.grads(),
        }
    }
}

/// [`Trainer::generator_gradients`]' answer.
struct SharedGeneratorStep {
    /// The G step's terms, each the mean over the shares (empty unless asked for).
    named: Vec<(&'static str, f32)>,
    c_acc: f32,
    generator: GradientsParams,
    classifier: GradientsParams,
}

/// Runs `work` for each (device, share) on its own thread and returns the answers in
/// device order.
fn on_each<T: Send>(
    devices: &[Device],
    shares: &[Stage2Inputs],
    work: impl Fn(&Device, &Stage2Inputs) -> T + Sync,
) -> Vec<T> {
    std::thread::scope(|scope| {
        let work = &work;
        let handles: Vec<_> = (devices.iter().zip(shares))
            .map(|(device, share)| scope.spawn(move || work(device, share)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::training_device;
    use crate::model::{ModelConfig, TrainConfig};
    use crate::rng::{seeded_rng, uniform};
    use burn::module::{ModuleVisitor, Param};

    /// The largest difference between `a`'s and `b`'s gradient of any of `module`'s
    /// parameters, the largest gradient, and how many parameters had one.
    fn compare<M: Module>(
        module: &M,
        a: &GradientsParams,
        b: &GradientsParams,
    ) -> (f32, f32, usize) {
        struct Compare<'a>(&'a GradientsParams, &'a GradientsParams, f32, f32, usize);
        impl ModuleVisitor for Compare<'_> {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                match (self.0.get::<D>(param.id), self.1.get::<D>(param.id)) {
                    (Some(x), Some(y)) => {
                        let x = x.into_data().try_to_vec::<f32>().unwrap();
                        let y = y.into_data().try_to_vec::<f32>().unwrap();
                        for (p, q) in x.iter().zip(&y) {
                            self.2 = self.2.max((p - q).abs());
                            self.3 = self.3.max(p.abs());
                        }
                        self.4 += 1;
                    }
                    (None, None) => {}
                    _ => panic!("a gradient on one side only"),
                }
            }
        }
        let mut visitor = Compare(a, b, 0.0, 0.0, 0);
        module.visit(&mut visitor);
        (visitor.2, visitor.3, visitor.4)
    }

    #[test]
    fn the_shares_gradients_sum_to_the_whole_batchs() {
        let model = ModelConfig::new(3, 6)
            .with_latent(4)
            .with_noise(8)
            .with_generator_hidden(16)
            .with_decoder_hidden(16)
            .with_sequence_hidden(8)
            .with_head_hidden(16)
            .with_critic_hidden(16);
        let (batch, frames) = (8, 8);
        let config = TrainConfig::new()
            .with_stage2_batch(batch)
            .with_window(frames)
            .with_mix_clips(2)
            .with_rollout(12);
        let device = training_device();
        let mut trainer = Trainer::new(model.clone(), config.clone(), &device).unwrap();
        // As stage 2 has it: the decoder frozen, its BatchNorm on running statistics.
        trainer.nets.generator.decoder = trainer.nets.generator.decoder.clone().freeze();
        let mut rng = seeded_rng(3);
        let poses = uniform(&mut rng, batch * frames * 6, -1.0, 1.0);
        let real = Batch {
            poses: Tensor::from_data(TensorData::new(poses, [batch, frames, 6]), &device),
            labels: vec![0, 1, 2, 0, 1, 2, 0, 1],
        };
        let draw = Stage2Draw::new(&mut rng, batch, frames, &model, &config);
        let whole = draw.share(&real, 0, 1, &device);
        let shares: Vec<Stage2Inputs> = (0..2).map(|i| draw.share(&real, i, 2, &device)).collect();
        trainer.replicas = vec![device.clone(), device.clone()];

        // D: what the one-device step differentiates, against the shares' sum.
        let nets = &trainer.nets;
        let generator = nets.generator.clone().no_grad();
        let fake = whole.run_generator(&generator, false).poses.detach();
        let classifier = nets.classifier.clone().no_grad();
        let loss = whole.discriminator_loss(&config, &classifier, &nets.discriminator, fake);
        let d_loss = loss.clone().into_scalar::<f32>();
        let single = GradientsParams::from_grads(loss.backward(), &nets.discriminator);
        let (shared_loss, shared) = trainer.discriminator_gradients(&shares);
        assert!(
            (d_loss - shared_loss).abs() < 1e-5,
            "{d_loss} against {shared_loss}"
        );
        let (diff, largest, count) = compare(&nets.discriminator, &single, &shared);
        assert!(count > 0 && largest > 0.0);
        assert!(
            diff <= 1e-5 * largest,
            "D: {diff} off, the largest gradient {largest}"
        );

        // G and C.
        let discriminator = nets.discriminator.clone().no_grad();
        let out = whole.run_generator(&nets.generator, true);
        let terms =
            whole.generator_terms(&config, false, out, &nets.classifier, &discriminator, true);
        let mut grads = terms.total.backward();
        let g_single = GradientsParams::from_module(&mut grads, &nets.generator);
        let c_single = GradientsParams::from_module(&mut grads, &nets.classifier);
        let step = trainer.generator_gradients(&shares, true);
        for ((name, t), (name_b, v)) in terms.named.into_iter().zip(&step.named) {
            let u = t.into_scalar::<f32>();
            assert_eq!(name, *name_b);
            assert!(
                (u - v).abs() <= 1e-5 * u.abs().max(1.0),
                "{name}: {u} against {v}"
            );
        }
        let nets = &trainer.nets;
        for (what, module_diff) in [
            ("G", compare(&nets.generator, &g_single, &step.generator)),
            ("C", compare(&nets.classifier, &c_single, &step.classifier)),
        ] {
            let (diff, largest, count) = module_diff;
            assert!(count > 0 && largest > 0.0, "{what} has gradients");
            assert!(
                diff <= 1e-5 * largest,
                "{what}: {diff} off, the largest gradient {largest}"
            );
        }
    }
}
