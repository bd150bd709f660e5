//! Training data as the model sees it: normalised clips, and seeded random batches.
//!
//! Every random draw of training and sampling goes through [`TrainRng`], a seeded
//! xoshiro256++ generator from `rand`, so results never depend on burn's global RNG.

use burn::prelude::*;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::ModelError;

/// The seeded RNG behind every batch, noise and h_0 draw (portable and reproducible).
pub type TrainRng = Xoshiro256PlusPlus;

/// A [`TrainRng`] from a seed.
pub fn seeded_rng(seed: u64) -> TrainRng {
    TrainRng::seed_from_u64(seed)
}

/// `n` draws of U(lo, hi).
pub fn uniform(rng: &mut TrainRng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// `n` draws of N(0, 1) (Box-Muller, so no extra crate and no version drift).
pub fn standard_normal(rng: &mut TrainRng, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        // u1 in (0, 1] so the log is finite.
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let theta = std::f64::consts::TAU * u2;
        out.push((r * theta.cos()) as f32);
        out.push((r * theta.sin()) as f32);
    }
    out.truncate(n);
    out
}

/// Rows of one-hot labels: [labels.len(), classes].
pub fn one_hot(labels: &[usize], classes: usize, device: &Device) -> Tensor<2> {
    let mut data = vec![0.0f32; labels.len() * classes];
    for (row, &label) in labels.iter().enumerate() {
        data[row * classes + label] = 1.0;
    }
    Tensor::from_data(TensorData::new(data, [labels.len(), classes]), device)
}

/// One clip of normalised features.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainClip {
    /// Class index into [`TrainingSet::class_names`].
    pub class: usize,
    /// Number of frames.
    pub frames: usize,
    /// frames * dim values, frame-major, already normalised.
    pub features: Vec<f32>,
}

/// Everything training needs, and what a checkpoint keeps so that it alone can
/// generate (normalisation, classes, skeleton, frame rate).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// Normalised features, one clip each.
    pub clips: Vec<TrainClip>,
    /// Pose feature size D.
    pub dim: usize,
    /// Class names; a clip's `class` indexes this.
    pub class_names: Vec<String>,
    /// Per-dimension mean of the raw features (length D).
    pub norm_mean: Vec<f32>,
    /// Per-dimension std of the raw features (length D).
    pub norm_std: Vec<f32>,
    /// Frames per second.
    pub fps: f32,
    /// Joint names of the skeleton the features describe.
    pub joint_names: Vec<String>,
    /// Parent index of each joint (-1 for the root).
    pub joint_parents: Vec<i32>,
}

/// A batch of windows.
#[derive(Debug, Clone)]
pub struct Batch {
    /// [B, T, D] normalised features.
    pub poses: Tensor<3>,
    /// Class of each window.
    pub labels: Vec<usize>,
}

/// A batch of single frames (stage 1).
#[derive(Debug, Clone)]
pub struct FrameBatch {
    /// [N, D] normalised features.
    pub poses: Tensor<2>,
    /// Class of each frame.
    pub labels: Vec<usize>,
}

impl TrainingSet {
    /// Builds a set from raw (not normalised) clips: computes the per-dimension mean and
    /// std over all frames (std floored at 1e-4 so constant dimensions stay finite) and
    /// normalises every clip with them.
    pub fn from_features(
        raw: Vec<TrainClip>,
        dim: usize,
        class_names: Vec<String>,
        fps: f32,
        joint_names: Vec<String>,
        joint_parents: Vec<i32>,
    ) -> Result<Self, ModelError> {
        let mut sum = vec![0.0f64; dim];
        let mut sum_sq = vec![0.0f64; dim];
        let mut count = 0usize;
        for clip in &raw {
            if dim == 0 || clip.features.len() != clip.frames * dim {
                return Err(ModelError::Data(format!(
                    "a clip holds {} values, not frames ({}) * dim ({dim})",
                    clip.features.len(),
                    clip.frames
                )));
            }
            for frame in clip.features.chunks(dim) {
                for (k, &v) in frame.iter().enumerate() {
                    sum[k] += v as f64;
                    sum_sq[k] += (v as f64) * (v as f64);
                }
            }
            count += clip.frames;
        }
        if count == 0 {
            return Err(ModelError::Data("the training set has no frames".into()));
        }
        let n = count as f64;
        let norm_mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
        let norm_std: Vec<f32> = sum_sq
            .iter()
            .zip(&sum)
            .map(|(sq, s)| ((sq / n - (s / n).powi(2)).max(0.0).sqrt() as f32).max(1e-4))
            .collect();
        let clips = raw
            .into_iter()
            .map(|mut clip| {
                for frame in clip.features.chunks_mut(dim) {
                    for (k, v) in frame.iter_mut().enumerate() {
                        *v = (*v - norm_mean[k]) / norm_std[k];
                    }
                }
                clip
            })
            .collect();
        let set = TrainingSet {
            clips,
            dim,
            class_names,
            norm_mean,
            norm_std,
            fps,
            joint_names,
            joint_parents,
        };
        set.validate()?;
        Ok(set)
    }

    /// Number of classes K.
    pub fn classes(&self) -> usize {
        self.class_names.len()
    }

    /// The root mean square of x_{t+1} - x_t over every pair of consecutive frames of
    /// every clip (normalised features).
    pub fn velocity_rms(&self) -> f64 {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for clip in &self.clips {
            let frames: Vec<&[f32]> = clip.features.chunks(self.dim).collect();
            for pair in frames.windows(2) {
                for (a, b) in pair[0].iter().zip(pair[1]) {
                    sum += ((b - a) as f64).powi(2);
                    n += 1;
                }
            }
        }
        (sum / n.max(1) as f64).sqrt()
    }

    /// Checks the invariants the batch samplers rely on.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Data(m));
        if self.dim == 0 || self.clips.is_empty() || self.class_names.is_empty() {
            return bad("the training set needs clips, classes and dim >= 1".into());
        }
        if self.norm_mean.len() != self.dim || self.norm_std.len() != self.dim {
            return bad(format!("norm mean/std must have length dim = {}", self.dim));
        }
        if self.norm_std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return bad("norm std must be finite and positive".into());
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!("fps must be positive, got {}", self.fps));
        }
        if self.joint_names.len() != self.joint_parents.len() {
            return bad("joint names and parents differ in length".into());
        }
        for (i, clip) in self.clips.iter().enumerate() {
            if clip.class >= self.classes() {
                return bad(format!(
                    "clip {i} has class {} of {}",
                    clip.class,
                    self.classes()
                ));
            }
            if clip.frames == 0 || clip.features.len() != clip.frames * self.dim {
                return bad(format!(
                    "clip {i}: {} values for {} frames",
                    clip.features.len(),
                    clip.frames
                ));
            }
            if clip.features.iter().any(|v| !v.is_finite()) {
                return bad(format!("clip {i} holds a NaN or infinite value"));
            }
        }
        Ok(())
    }

    /// `batch` windows of `window` frames: a random clip, a random start; a clip shorter
    /// than the window is padded by holding its last frame.
    pub fn sample_windows(
        &self,
        batch: usize,
        window: usize,
        rng: &mut TrainRng,
        device: &Device,
    ) -> Batch {
        let mut data = Vec::with_capacity(batch * window * self.dim);
        let mut labels = Vec::with_capacity(batch);
        for _ in 0..batch {
            let clip = &self.clips[rng.random_range(0..self.clips.len())];
            let start = if clip.frames > window {
                rng.random_range(0..=clip.frames - window)
            } else {
                0
            };
            for t in 0..window {
                let frame = (start + t).min(clip.frames - 1);
                data.extend_from_slice(&clip.features[frame * self.dim..(frame + 1) * self.dim]);
            }
            labels.push(clip.class);
        }
        Batch {
            poses: Tensor::from_data(TensorData::new(data, [batch, window, self.dim]), device),
            labels,
        }
    }

    /// `n` single frames, each from a random clip at a random time (stage 1).
    pub fn sample_frames(&self, n: usize, rng: &mut TrainRng, device: &Device) -> FrameBatch {
        let mut data = Vec::with_capacity(n * self.dim);
        let mut labels = Vec::with_capacity(n);
        for _ in 0..n {
            let clip = &self.clips[rng.random_range(0..self.clips.len())];
            let frame = rng.random_range(0..clip.frames);
            data.extend_from_slice(&clip.features[frame * self.dim..(frame + 1) * self.dim]);
            labels.push(clip.class);
        }
        FrameBatch {
            poses: Tensor::from_data(TensorData::new(data, [n, self.dim]), device),
            labels,
        }
    }
}
