//! The scoring every row of the report shares, the real floor's and each model's:
//! per-class MMD against the real test windows, and the recogniser's FID, diversity
//! and multimodality over repeated draws.

use std::collections::BTreeMap;

use super::recogniser::Recognition;
use super::report::{ClassScores, Interval};
use super::{EvalError, fid, mmd, stats};
use crate::rng::SeededRng;

/// Pairs for diversity, and same-class pairs per class for multimodality.
const DIVERSITY_PAIRS: usize = 200;
const MULTIMODALITY_PAIRS: usize = 20;

pub(super) fn e<T>(r: Result<T, EvalError>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

/// The real test clips every row is compared with, pooled over classes.
pub(super) struct TestSet {
    /// Normalised clips, class-major.
    pub clips: Vec<f32>,
    pub labels: Vec<usize>,
    /// The recogniser's reading of `clips`.
    pub recognition: Recognition,
}

/// Class-major concatenation and labels.
pub(super) fn pooled(sets: &[Vec<f32>], per_clip: usize) -> (Vec<f32>, Vec<usize>) {
    let mut all = Vec::new();
    let mut labels = Vec::new();
    for (c, s) in sets.iter().enumerate() {
        all.extend_from_slice(s);
        labels.extend(std::iter::repeat_n(c, s.len() / per_clip));
    }
    (all, labels)
}

pub(super) fn accuracy(predicted: &[usize], labels: &[usize]) -> f64 {
    let hits = predicted.iter().zip(labels).filter(|(p, l)| p == l).count();
    hits as f64 / labels.len().max(1) as f64
}

/// The accuracy on the clips labelled `class` alone.
pub(super) fn class_accuracy(predicted: &[usize], labels: &[usize], class: usize) -> f64 {
    let (mut hits, mut n) = (0usize, 0usize);
    for (p, l) in predicted.iter().zip(labels).filter(|(_, l)| **l == class) {
        n += 1;
        hits += usize::from(p == l);
    }
    hits as f64 / n.max(1) as f64
}

pub(super) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Per-class MMD of `sets[c]` against `test[c]`, for every class with 2 clips or more.
pub(super) struct ClassMmd {
    /// (class, MMD_avg, MMD_seq).
    pub rows: Vec<(usize, f64, f64)>,
}

impl ClassMmd {
    pub fn of(
        sets: &[Vec<f32>],
        test: &[Vec<f32>],
        counts: &[usize],
        frames: usize,
        dim: usize,
    ) -> Result<Self, String> {
        let mut rows = Vec::new();
        for (c, &count) in counts.iter().enumerate() {
            if count < 2 {
                continue;
            }
            let avg = e(mmd::mmd_avg(&sets[c], &test[c], frames, dim))?;
            let seq = e(mmd::mmd_seq(&sets[c], &test[c], frames, dim))?;
            rows.push((c, avg, seq));
        }
        Ok(ClassMmd { rows })
    }

    /// Means over classes: (MMD_avg, MMD_seq).
    pub fn means(&self) -> (f64, f64) {
        let avg: Vec<f64> = self.rows.iter().map(|r| r.1).collect();
        let seq: Vec<f64> = self.rows.iter().map(|r| r.2).collect();
        (mean(&avg), mean(&seq))
    }

    /// The per-class table: `recogniser(c)` and `classifier(c)` give the accuracies.
    pub fn table(
        &self,
        class_names: &[String],
        counts: &[usize],
        recogniser: impl Fn(usize) -> f64,
        classifier: impl Fn(usize) -> Option<f64>,
    ) -> BTreeMap<String, ClassScores> {
        self.rows
            .iter()
            .map(|&(c, mmd_avg, mmd_seq)| {
                let scores = ClassScores {
                    clips: counts[c],
                    mmd_avg,
                    mmd_seq,
                    recogniser_accuracy: recogniser(c),
                    classifier_accuracy: classifier(c),
                };
                (class_names[c].clone(), scores)
            })
            .collect()
    }
}

/// FID, diversity and multimodality, one value per repeat.
#[derive(Default)]
pub(super) struct FeatureScores {
    pub fid: Vec<f64>,
    pub diversity: Vec<f64>,
    pub multimodality: Vec<f64>,
}

impl FeatureScores {
    /// One repeat: the FID of `compared` against the test features, and the variety
    /// (diversity, then multimodality, drawing pairs from `rng`) of `variety`.
    pub fn push(
        &mut self,
        compared: &[f32],
        test: &Recognition,
        variety: (&[f32], &[usize]),
        rng: &mut SeededRng,
    ) -> Result<(), String> {
        let fdim = test.feature_dim;
        let (features, labels) = variety;
        self.fid.push(e(fid::fid(compared, &test.features, fdim))?);
        let diversity = stats::diversity(features, fdim, DIVERSITY_PAIRS, rng);
        self.diversity.push(e(diversity)?);
        let multimodality = stats::multimodality(features, labels, fdim, MULTIMODALITY_PAIRS, rng);
        self.multimodality.push(e(multimodality)?);
        Ok(())
    }

    pub fn fid_interval(&self) -> Interval {
        Interval::of(&self.fid)
    }
}
