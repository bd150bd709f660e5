//! The generator's exponential moving average over stage 2 (`generator_ema`).
//!
//! GAN training does not settle: one run's clips move, freeze and shake by turns
//! between checkpoints a few hundred iterations apart (docs/EXPERIMENTS.md). An
//! average of the generator's weights over the last iterations, kept beside the
//! weights being trained, is the field's remedy (Yazici et al., ICLR 2019; ProGAN and
//! StyleGAN sample from one). The average is what a checkpoint's sampler reads; the
//! trained weights stay in the checkpoint too, so a run resumes exactly.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::prelude::*;

use crate::model::{Generator, ModelConfig};
use crate::rng::with_burn_rng;

/// A copy of `generator` that shares nothing with it, to start an average from: a
/// fresh generator given its weights and buffers. A clone would share BatchNorm's
/// running statistics (burn keeps them behind an `Arc`), and moving the average would
/// then write into the trained generator's, changing the run it watches.
pub fn detached_copy(generator: &Generator, model: &ModelConfig, device: &Device) -> Generator {
    let fresh = with_burn_rng(|| model.init_generator(device));
    let record = generator.clone().into_record();
    (fresh.try_load_record(record))
        .expect("a generator's record fits a generator of its sizes")
        .with_fk(generator.decoder.fk.clone())
}

/// `average` moved towards `online`: each float parameter and buffer (burn's mappers
/// see BatchNorm's running statistics as parameters too) becomes
/// `decay * average + (1 - decay) * online`, out of the autodiff graph. The two
/// modules must have the same structure and share no buffers
/// ([`detached_copy`]).
pub fn moved_towards<M: Module>(average: M, online: &M, decay: f64) -> M {
    struct Collect(Vec<Tensor<1>>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.push(param.val().detach().flatten(0, D - 1));
        }
    }
    struct Blend {
        online: std::vec::IntoIter<Tensor<1>>,
        decay: f64,
    }
    impl ModuleMapper for Blend {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let online = (self.online.next()).expect("the average and the online module match");
            let decay = self.decay;
            param.map(|average| {
                let shape = average.shape();
                average.detach().mul_scalar(decay) + online.reshape(shape).mul_scalar(1.0 - decay)
            })
        }
    }
    let mut collect = Collect(Vec::new());
    online.visit(&mut collect);
    let mut blend = Blend {
        online: collect.0.into_iter(),
        decay,
    };
    let moved = average.map(&mut blend);
    assert!(
        blend.online.next().is_none(),
        "the average and the online module match"
    );
    moved
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};

    fn weights(m: &Linear) -> Vec<f32> {
        m.weight.val().into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn the_average_moves_by_one_minus_the_decay() {
        let device = crate::device::training_device();
        let a = crate::rng::with_burn_rng(|| LinearConfig::new(3, 2).init(&device));
        let b = crate::rng::with_burn_rng(|| LinearConfig::new(3, 2).init(&device));
        let (wa, wb) = (weights(&a), weights(&b));
        assert_ne!(wa, wb, "two fresh layers differ");
        let moved = moved_towards(a, &b, 0.75);
        for ((m, a), b) in weights(&moved).iter().zip(&wa).zip(&wb) {
            assert!(
                (m - (0.75 * a + 0.25 * b)).abs() < 1e-6,
                "{m} from {a} and {b}"
            );
        }
        let bias = moved.bias.as_ref().unwrap().val();
        assert_eq!(bias.dims(), [2], "shapes are kept");
    }
}
