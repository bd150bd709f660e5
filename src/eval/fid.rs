//! Fréchet distance between two feature sets (FID when the features come from a trained
//! classifier): each set is summarised by a Gaussian (mean, unbiased covariance) and
//!
//!   d^2 = ||mu_a - mu_b||^2 + tr(S_a) + tr(S_b) - 2 tr((S_a^{1/2} S_b S_a^{1/2})^{1/2}),
//!
//! the squared 2-Wasserstein distance between the two Gaussians. All in f64; the matrix
//! square roots go through symmetric eigendecompositions, which stay real and stable for
//! the (semi-)definite matrices here, unlike a general `sqrtm`.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::{EvalError, count_vectors};

/// Mean and covariance of a feature set; fit the real data once and reuse it.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
}

impl Gaussian {
    /// Mean and unbiased (n - 1) covariance of `features`: [n, dim] row-major, n >= 2.
    pub fn fit(features: &[f32], dim: usize) -> Result<Gaussian, EvalError> {
        let n = count_vectors(features, dim)?;
        if n < 2 {
            return Err(EvalError::TooFew { got: n, need: 2 });
        }
        // Column i of `x` is vector i (nalgebra is column-major, so no transpose).
        let mut x = DMatrix::from_iterator(dim, n, features.iter().map(|&v| f64::from(v)));
        let mean = x.column_mean();
        for mut col in x.column_iter_mut() {
            col -= &mean;
        }
        let cov = (&x * x.transpose()) / (n - 1) as f64;
        Ok(Gaussian { mean, cov })
    }

    /// A Gaussian from known parameters: `mean` (dim values) and `cov` (dim x dim,
    /// row-major, symmetric positive semi-definite; only its symmetric part is used).
    pub fn from_parts(mean: Vec<f64>, cov: Vec<f64>) -> Result<Gaussian, EvalError> {
        let dim = mean.len();
        if dim == 0 {
            return Err(EvalError::ZeroDim);
        }
        if cov.len() != dim * dim {
            return Err(EvalError::BadCovariance {
                dim,
                want: dim * dim,
                got: cov.len(),
            });
        }
        if let Some(index) = mean.iter().chain(&cov).position(|v| !v.is_finite()) {
            return Err(EvalError::NonFinite { index });
        }
        let cov = DMatrix::from_row_slice(dim, dim, &cov);
        Ok(Gaussian {
            mean: DVector::from_vec(mean),
            cov: symmetric_part(&cov),
        })
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }
}

/// Fréchet distance between the Gaussians fitted to `a` and `b` ([n_a, dim] and
/// [n_b, dim] row-major; the sizes may differ, each at least 2).
pub fn fid(a: &[f32], b: &[f32], dim: usize) -> Result<f64, EvalError> {
    frechet_distance(&Gaussian::fit(a, dim)?, &Gaussian::fit(b, dim)?)
}

/// Fréchet distance between two Gaussians of the same dimension. Never negative: rounding
/// below 0 is clamped.
pub fn frechet_distance(a: &Gaussian, b: &Gaussian) -> Result<f64, EvalError> {
    if a.dim() != b.dim() {
        return Err(EvalError::DimMismatch {
            left: a.dim(),
            right: b.dim(),
        });
    }
    let root_a = psd_sqrt(&a.cov)?;
    let inner = symmetric_part(&(&root_a * &b.cov * &root_a));
    let tr_cross: f64 = eigenvalues(inner)?.iter().map(|&l| l.max(0.0).sqrt()).sum();
    let d2 = (&a.mean - &b.mean).norm_squared() + a.cov.trace() + b.cov.trace() - 2.0 * tr_cross;
    Ok(d2.max(0.0))
}

/// (m + m^T) / 2: removes the asymmetry rounding leaves in products of symmetric matrices.
fn symmetric_part(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Eigendecomposition of a symmetric matrix, or an error if it does not converge.
fn eigen(m: DMatrix<f64>) -> Result<SymmetricEigen<f64, nalgebra::Dyn>, EvalError> {
    // max_niter 0 = until convergence; convergence is guaranteed for finite symmetric
    // input, the error covers what rounding might still do.
    SymmetricEigen::try_new(m, f64::EPSILON, 0).ok_or(EvalError::NoConvergence)
}

fn eigenvalues(m: DMatrix<f64>) -> Result<DVector<f64>, EvalError> {
    Ok(eigen(m)?.eigenvalues)
}

/// The PSD square root V diag(sqrt(max(l, 0))) V^T of a symmetric matrix; eigenvalues
/// a hair below 0 (rounding of a semi-definite covariance) count as 0.
fn psd_sqrt(m: &DMatrix<f64>) -> Result<DMatrix<f64>, EvalError> {
    let e = eigen(m.clone())?;
    let mut scaled = e.eigenvectors.clone();
    for (mut col, &l) in scaled.column_iter_mut().zip(e.eigenvalues.iter()) {
        col *= l.max(0.0).sqrt();
    }
    Ok(symmetric_part(&(scaled * e.eigenvectors.transpose())))
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    use super::*;

    fn normal(rng: &mut StdRng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// n draws of mean + l z (z ~ N(0, I), l lower-triangular, row-major), [n, dim].
    fn sample(rng: &mut StdRng, n: usize, mean: &[f64], l: &[f64]) -> Vec<f32> {
        let dim = mean.len();
        let mut out = Vec::with_capacity(n * dim);
        for _ in 0..n {
            let z: Vec<f64> = (0..dim).map(|_| normal(rng)).collect();
            for r in 0..dim {
                let lz: f64 = (0..=r).map(|c| l[r * dim + c] * z[c]).sum();
                out.push((mean[r] + lz) as f32);
            }
        }
        out
    }

    /// l l^T, row-major.
    fn cov_of(l: &[f64], dim: usize) -> Vec<f64> {
        let mut cov = vec![0.0; dim * dim];
        for r in 0..dim {
            for c in 0..dim {
                cov[r * dim + c] = (0..dim).map(|k| l[r * dim + k] * l[c * dim + k]).sum();
            }
        }
        cov
    }

    #[test]
    fn near_zero_for_one_gaussian_and_shrinks_with_n() {
        let mut rng = StdRng::seed_from_u64(5);
        let mean = [0.5, -1.0, 0.0, 2.0];
        let l = [
            1.0, 0., 0., 0., 0.5, 1.0, 0., 0., 0., 0., 2.0, 0., 0.2, 0., 0.3, 0.7,
        ];
        let values: Vec<f64> = [250, 1000, 4000]
            .iter()
            .map(|&n| {
                fid(
                    &sample(&mut rng, n, &mean, &l),
                    &sample(&mut rng, n, &mean, &l),
                    4,
                )
                .unwrap()
            })
            .collect();
        assert!(values[2] < 0.02, "{values:?}");
        assert!(values[0] > values[1] && values[1] > values[2], "{values:?}");
    }

    #[test]
    fn matches_the_closed_form_of_the_true_parameters() {
        // dim 4: a correlated 2 x 2 block and a diagonal 2 x 2 block, so the distance is
        // the sum of the blocks' distances, each in closed form:
        // - diagonal: sum (mu_a - mu_b)^2 + (sigma_a - sigma_b)^2;
        // - 2 x 2: tr(S_a^{1/2} S_b S_a^{1/2})^{1/2} = sqrt(tr(S_a S_b) + 2 sqrt(det S_a det S_b)),
        //   since that matrix has the eigenvalues of S_a S_b.
        let (mean_a, mean_b): ([f64; 4], [f64; 4]) = ([0.0, 1.0, -0.5, 0.0], [0.5, 0.0, 0.0, 1.5]);
        let la: [f64; 16] = [
            1.0, 0., 0., 0., 0.8, 0.6, 0., 0., 0., 0., 1.0, 0., 0., 0., 0., 0.5,
        ];
        let lb: [f64; 16] = [
            1.5, 0., 0., 0., -0.4, 0.9, 0., 0., 0., 0., 2.0, 0., 0., 0., 0., 1.0,
        ];
        let (sa, sb) = (cov_of(&la, 4), cov_of(&lb, 4));
        let block = |s: &[f64]| [s[0], s[1], s[4], s[5]];
        let (a2, b2) = (block(&sa), block(&sb));
        let det = |m: [f64; 4]| m[0] * m[3] - m[1] * m[2];
        let tr_ab = a2[0] * b2[0] + a2[1] * b2[2] + a2[2] * b2[1] + a2[3] * b2[3];
        let cross = (tr_ab + 2.0 * (det(a2) * det(b2)).sqrt()).sqrt();
        let mean_term: f64 = mean_a
            .iter()
            .zip(&mean_b)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        let want = mean_term + a2[0] + a2[3] + b2[0] + b2[3] - 2.0 * cross
            + (la[10] - lb[10]).powi(2)
            + (la[15] - lb[15]).powi(2);

        let truth = frechet_distance(
            &Gaussian::from_parts(mean_a.to_vec(), sa).unwrap(),
            &Gaussian::from_parts(mean_b.to_vec(), sb).unwrap(),
        )
        .unwrap();
        assert!((truth - want).abs() < 1e-9, "{truth} vs {want}");

        let mut rng = StdRng::seed_from_u64(6);
        let n = 4000;
        let estimate = fid(
            &sample(&mut rng, n, &mean_a, &la),
            &sample(&mut rng, n, &mean_b, &lb),
            4,
        )
        .unwrap();
        assert!(
            (estimate - want).abs() < 0.05 * want,
            "{estimate} vs {want}"
        );
    }

    #[test]
    fn zero_against_itself() {
        let mut rng = StdRng::seed_from_u64(7);
        let l = [1.0, 0., 0., 0.3, 0.5, 0., -0.2, 0.1, 0.01];
        let a = sample(&mut rng, 500, &[1.0, 2.0, 3.0], &l);
        assert!(fid(&a, &a, 3).unwrap() < 1e-6);
    }

    #[test]
    fn rejects_bad_input() {
        let a = [0.0f32; 8];
        assert_eq!(
            fid(&a, &a[..2], 2),
            Err(EvalError::TooFew { got: 1, need: 2 })
        );
        assert_eq!(fid(&a, &a, 3), Err(EvalError::Ragged { len: 8, dim: 3 }));
        assert_eq!(
            fid(&a, &[f32::INFINITY, 0.0, 0.0, 0.0], 2),
            Err(EvalError::NonFinite { index: 0 })
        );
        let g2 = Gaussian::fit(&a, 2).unwrap();
        let g4 = Gaussian::fit(&a, 4).unwrap();
        assert!(frechet_distance(&g2, &g4).is_err());
        assert!(Gaussian::from_parts(vec![0.0; 2], vec![1.0; 3]).is_err());
    }
}
