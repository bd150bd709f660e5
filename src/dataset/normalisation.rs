//! The one normalisation of pose features: per-dimension mean and standard deviation
//! of the training frames. Training fits it ([`Normalisation::fit`]), the checkpoint
//! stores it, and training, sampling and evaluation apply it through these methods
//! only, so the model never sees features scaled two different ways.

use serde::{Deserialize, Serialize};

/// Per-dimension mean and standard deviation of a set of frames.
///
/// Serialised as `norm_mean` and `norm_std`, the keys checkpoints have always used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// Mean of each feature dimension.
    #[serde(rename = "norm_mean")]
    pub mean: Vec<f32>,
    /// Standard deviation of each dimension, never below [`Self::MIN_STD`].
    #[serde(rename = "norm_std")]
    pub std: Vec<f32>,
}

impl Normalisation {
    /// The floor of a dimension's std: a dimension that never moves in the training
    /// frames is divided by this, so it stays finite (and normalises to zero).
    pub const MIN_STD: f32 = 1e-4;

    /// The statistics of `frames` (each `dim` values), summed in f64; `None` when there
    /// are no frames.
    pub fn fit<'a>(frames: impl IntoIterator<Item = &'a [f32]>, dim: usize) -> Option<Self> {
        let mut sum = vec![0.0f64; dim];
        let mut sum_sq = vec![0.0f64; dim];
        let mut count = 0usize;
        for frame in frames {
            for (k, &v) in frame.iter().enumerate() {
                sum[k] += v as f64;
                sum_sq[k] += (v as f64) * (v as f64);
            }
            count += 1;
        }
        if count == 0 {
            return None;
        }
        let n = count as f64;
        let mean = sum.iter().map(|s| (s / n) as f32).collect();
        let std = sum_sq
            .iter()
            .zip(&sum)
            .map(|(sq, s)| ((sq / n - (s / n).powi(2)).max(0.0).sqrt() as f32).max(Self::MIN_STD))
            .collect();
        Some(Normalisation { mean, std })
    }

    /// Feature size D.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Whether it can be applied: one finite mean and one finite, positive std per
    /// dimension of `dim`.
    pub fn is_usable(&self, dim: usize) -> bool {
        self.mean.len() == dim
            && self.std.len() == dim
            && self.mean.iter().all(|v| v.is_finite())
            && self.std.iter().all(|v| v.is_finite() && *v > 0.0)
    }

    /// Raw features (frame-major, D per frame) to the model's space, in place.
    pub fn normalise(&self, features: &mut [f32]) {
        for frame in features.chunks_mut(self.dim()) {
            for (k, v) in frame.iter_mut().enumerate() {
                *v = (*v - self.mean[k]) / self.std[k];
            }
        }
    }

    /// The model's space back to raw features, in place.
    pub fn denormalise(&self, features: &mut [f32]) {
        for frame in features.chunks_mut(self.dim()) {
            for (k, v) in frame.iter_mut().enumerate() {
                *v = *v * self.std[k] + self.mean[k];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_frames_have_zero_mean_and_unit_std_and_come_back() {
        let raw: Vec<f32> = vec![1.0, 10.0, 3.0, 10.0, 5.0, 10.0];
        let norm = Normalisation::fit(raw.chunks(2), 2).unwrap();
        assert_eq!(norm.mean, vec![3.0, 10.0]);
        assert_eq!(norm.std[1], Normalisation::MIN_STD);
        let mut x = raw.clone();
        norm.normalise(&mut x);
        let col0: Vec<f32> = x.iter().step_by(2).copied().collect();
        assert!((col0.iter().sum::<f32>()).abs() < 1e-6);
        assert!((col0.iter().map(|v| v * v).sum::<f32>() / 3.0 - 1.0).abs() < 1e-5);
        assert!(x.iter().skip(1).step_by(2).all(|v| *v == 0.0));
        norm.denormalise(&mut x);
        for (a, b) in x.iter().zip(&raw) {
            assert!((a - b).abs() < 1e-5);
        }
        assert!(Normalisation::fit(std::iter::empty(), 2).is_none());
    }
}
