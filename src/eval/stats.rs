//! Summary statistics of the field's protocol (as in Action2Motion, Guo et al. 2020):
//! mean and 95% confidence interval over repeated evaluations, diversity (spread of all
//! generated features) and multimodality (spread within one action class).
//!
//! The random pairs come from a caller's RNG (`&mut crate::rng::SeededRng` or any
//! `rand::Rng`) so an evaluation is reproducible from its seed.

use rand::{Rng, RngExt};

use super::{EvalError, count_vectors};

/// Mean and 95% half-width 1.96 * s / sqrt(n) (s: sample standard deviation) of repeated
/// measurements. The half-width is 0 for fewer than 2 values; the mean of none is NaN.
pub fn mean_ci95(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, 1.96 * var.sqrt() / n.sqrt())
}

/// Diversity: the mean Euclidean distance over `pairs` (200 in the protocol) random pairs
/// (i, j), i != j, of the vectors of `features` ([n, dim] row-major, n >= 2).
pub fn diversity<R: Rng + ?Sized>(
    features: &[f32],
    dim: usize,
    pairs: usize,
    rng: &mut R,
) -> Result<f64, EvalError> {
    let n = count_vectors(features, dim)?;
    if n < 2 {
        return Err(EvalError::TooFew { got: n, need: 2 });
    }
    if pairs == 0 {
        return Err(EvalError::NoPairs);
    }
    let all: Vec<usize> = (0..n).collect();
    Ok(mean_pair_distance(features, dim, &all, pairs, rng))
}

/// Multimodality: per class, the mean Euclidean distance over `pairs_per_class` (20 in
/// the protocol) random same-class pairs i != j; averaged over the classes with at least
/// 2 vectors. `labels[i]` is the class of vector i; classes are visited in increasing
/// order, so the draws depend only on the data and the RNG.
pub fn multimodality<R: Rng + ?Sized>(
    features: &[f32],
    labels: &[usize],
    dim: usize,
    pairs_per_class: usize,
    rng: &mut R,
) -> Result<f64, EvalError> {
    let n = count_vectors(features, dim)?;
    if labels.len() != n {
        return Err(EvalError::LabelMismatch {
            labels: labels.len(),
            vectors: n,
        });
    }
    if pairs_per_class == 0 {
        return Err(EvalError::NoPairs);
    }
    let mut classes = std::collections::BTreeMap::<usize, Vec<usize>>::new();
    for (i, &label) in labels.iter().enumerate() {
        classes.entry(label).or_default().push(i);
    }
    let means: Vec<f64> = classes
        .values()
        .filter(|members| members.len() >= 2)
        .map(|members| mean_pair_distance(features, dim, members, pairs_per_class, rng))
        .collect();
    if means.is_empty() {
        return Err(EvalError::NoPairs);
    }
    Ok(means.iter().sum::<f64>() / means.len() as f64)
}

/// Mean distance over `pairs` uniform random ordered pairs of distinct entries of
/// `members` (indices of vectors in `features`; at least 2).
fn mean_pair_distance<R: Rng + ?Sized>(
    features: &[f32],
    dim: usize,
    members: &[usize],
    pairs: usize,
    rng: &mut R,
) -> f64 {
    let k = members.len();
    let row = |i: usize| &features[members[i] * dim..][..dim];
    let total: f64 = (0..pairs)
        .map(|_| {
            // j uniform over the k - 1 entries other than i: no rejection loop.
            let i = rng.random_range(0..k);
            let mut j = rng.random_range(0..k - 1);
            if j >= i {
                j += 1;
            }
            distance(row(i), row(j))
        })
        .sum();
    total / pairs as f64
}

fn distance(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&p, &q)| (f64::from(p) - f64::from(q)).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded_rng;

    #[test]
    fn mean_and_interval_of_a_known_list() {
        let (mean, half) = mean_ci95(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(mean, 3.0);
        // Sample variance 2.5.
        assert!((half - 1.96 * 2.5f64.sqrt() / 5f64.sqrt()).abs() < 1e-12);
        assert_eq!(mean_ci95(&[7.0]), (7.0, 0.0));
        assert!(mean_ci95(&[]).0.is_nan());
    }

    #[test]
    fn diversity_of_known_configurations() {
        let mut rng = seeded_rng(8);
        // Two points 3 apart: every pair is at distance 3.
        assert_eq!(diversity(&[0.0, 0.0, 3.0, 0.0], 2, 200, &mut rng), Ok(3.0));
        // Unit square: 4 sides of 1 and 2 diagonals of sqrt 2 among the 6 pairs.
        let square = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let want = (4.0 + 2.0 * 2f64.sqrt()) / 6.0;
        let got = diversity(&square, 2, 20_000, &mut rng).unwrap();
        assert!((got - want).abs() < 0.01, "{got} vs {want}");
    }

    #[test]
    fn clusters_have_low_multimodality_and_high_diversity() {
        let mut rng = seeded_rng(9);
        let (classes, per_class, dim) = (5, 10, 3);
        let mut features = Vec::new();
        let mut labels = Vec::new();
        for c in 0..classes {
            for p in 0..per_class {
                // Class c sits around (100 c, 0, 0), its points within 0.1 of it.
                let jitter = 0.01 * p as f32;
                features.extend([100.0 * c as f32 + jitter, jitter, -jitter]);
                labels.push(c);
            }
        }
        // A class with one vector has no pairs and does not count.
        features.extend([1e4, 0.0, 0.0]);
        labels.push(99);
        let multi = multimodality(&features, &labels, dim, 20, &mut rng).unwrap();
        let div = diversity(&features, dim, 200, &mut rng).unwrap();
        assert!(multi > 0.0 && multi < 0.2, "{multi}");
        assert!(div > 100.0, "{div}");
    }

    #[test]
    fn rejects_bad_input() {
        let mut rng = seeded_rng(10);
        let f = [0.0f32; 6];
        assert_eq!(
            diversity(&f[..3], 3, 200, &mut rng),
            Err(EvalError::TooFew { got: 1, need: 2 })
        );
        assert_eq!(diversity(&f, 3, 0, &mut rng), Err(EvalError::NoPairs));
        assert_eq!(
            multimodality(&f, &[0], 3, 20, &mut rng),
            Err(EvalError::LabelMismatch {
                labels: 1,
                vectors: 2
            })
        );
        assert_eq!(
            multimodality(&f, &[0, 1], 3, 20, &mut rng),
            Err(EvalError::NoPairs)
        );
    }
}
