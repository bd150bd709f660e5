//! The field's recognition network: an action classifier trained on real train clips
//! only, whose hidden features FID, diversity and multimodality compare, and whose
//! accuracy on generated clips says whether they show the action asked for.
//!
//! It has the structure of the model's classifier C (BiLSTM over positions and
//! velocities, mean-pooled, dense head), so it doubles as the "independently trained
//! classifier of the same structure" of the paper's Table 2. Action2Motion uses a
//! 2-layer GRU; any recogniser trained on real data serves the protocol, as long as
//! every model and the real floor are scored by the same one.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation::softmax;

use crate::device::{inference_device, training_device};
use crate::model::Classifier;
use crate::model::classifier::SequenceNetConfig;
use crate::model::one_hot;
use crate::rng::seeded_rng;
use crate::train::{TrainingSet, cross_entropy};

/// How the recogniser is trained. It sees velocities scaled to unit rms (see
/// [`ModelConfig::velocity_scale`](crate::model::ModelConfig)), so it tells moving
/// clips from still ones.
#[derive(Debug, Clone, PartialEq)]
pub struct RecogniserConfig {
    /// BiLSTM units per direction.
    pub hidden: usize,
    /// Head width (the feature size).
    pub head_hidden: usize,
    /// Adam steps.
    pub steps: usize,
    /// Windows per step.
    pub batch: usize,
    /// Frames per window.
    pub window: usize,
    /// Adam learning rate.
    pub lr: f64,
    /// Seeds the init and the batches: the same seed and data give the same network.
    pub seed: u64,
}

impl Default for RecogniserConfig {
    fn default() -> Self {
        Self {
            hidden: 64,
            head_hidden: 256,
            steps: 1500,
            batch: 32,
            window: 32,
            lr: 1e-3,
            seed: 0,
        }
    }
}

/// A trained recogniser on the inference device.
#[derive(Debug, Clone)]
pub struct Recogniser {
    net: Classifier,
    device: Device,
}

/// What the recogniser says about a set of clips.
#[derive(Debug, Clone, PartialEq)]
pub struct Recognition {
    /// Head features, `clips * feature_dim`.
    pub features: Vec<f32>,
    /// Feature size.
    pub feature_dim: usize,
    /// Class probabilities, `clips * classes`.
    pub probabilities: Vec<f32>,
}

impl Recognition {
    /// The most probable class of each clip.
    pub fn predictions(&self, classes: usize) -> Vec<usize> {
        self.probabilities
            .chunks(classes)
            .map(|p| {
                p.iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map_or(0, |(k, _)| k)
            })
            .collect()
    }
}

impl Recogniser {
    /// Trains on random windows of the train clips of `set` (normalised features),
    /// reporting `(step, loss)` every 100 steps.
    pub fn train(
        set: &TrainingSet,
        config: &RecogniserConfig,
        progress: &mut dyn FnMut(usize, f32),
    ) -> Self {
        let device = training_device();
        let classes = set.classes();
        let velocity_scale = 1.0 / set.velocity_rms().max(1e-6);
        // Initialised from burn's RNG, seeded: under its lock (`rng::with_burn_rng`).
        let mut net = crate::rng::with_burn_rng(|| {
            device.seed(config.seed);
            Classifier {
                velocity_scale,
                net: SequenceNetConfig {
                    d_input: 2 * set.dim(),
                    hidden: config.hidden,
                    head_hidden: config.head_hidden,
                    d_output: classes,
                }
                .init(&device),
            }
        });
        let mut optim: ModuleOptimizer = AdamConfig::new().init();
        let mut rng = seeded_rng(config.seed);
        for step in 1..=config.steps {
            let batch = set.sample_windows(config.batch, config.window, &mut rng, &device);
            let target = one_hot(&batch.labels, classes, &device);
            let loss = cross_entropy(net.forward(batch.poses), target);
            if step % 100 == 0 || step == config.steps {
                progress(step, loss.clone().into_scalar::<f32>());
            }
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(config.lr, net, grads);
        }
        let device = inference_device();
        Self {
            net: net.valid().to_device(&device),
            device,
        }
    }

    /// Features and probabilities of `clips` (normalised, `n * frames * dim`), in
    /// batches of 256 to bound memory.
    pub fn recognise(&self, clips: &[f32], frames: usize, dim: usize) -> Recognition {
        let per_clip = frames * dim;
        let mut out = Recognition {
            features: Vec::new(),
            feature_dim: 0,
            probabilities: Vec::new(),
        };
        for chunk in clips.chunks(256 * per_clip) {
            let n = chunk.len() / per_clip;
            let x = Tensor::<3>::from_data(
                TensorData::new(chunk.to_vec(), [n, frames, dim]),
                &self.device,
            );
            let features = self.net.embed(x); // [n, F]
            out.feature_dim = features.dims()[1];
            let probabilities = softmax(self.net.net.fc2.forward(features.clone()), 1);
            out.features.extend(to_vec(features));
            out.probabilities.extend(to_vec(probabilities));
        }
        out
    }
}

fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("the networks output f32")
}
