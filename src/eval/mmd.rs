//! Maximum mean discrepancy (MMD) between real and generated motion, as the protocol of
//! the field computes it: a Gaussian kernel k(a, b) = exp(-||a - b||^2 / bw) at 14
//! bandwidths bw = 10^-4 ..= 10^9, the unbiased estimate of MMD^2 with the diagonal
//! removed from all three terms, reported as sqrt(max(0, MMD^2)) at the bandwidth that
//! gives the largest value.
//!
//! `mmd_seq` compares whole sequences (each flattened into one vector), `mmd_avg` compares
//! the sets of frame t and averages over t.
//!
//! Speed: the squared distances of all pairs come from one GEMM (Gram trick
//! ||a||^2 + ||b||^2 - 2 a.b) shared by the 14 bandwidths, in row blocks so memory stays
//! bounded, and the kernel sums run on rayon.

use crate::matmul::{Mat, Parallelism, Src, matmul};
use rayon::prelude::*;

use super::{EvalError, count_vectors};

/// The kernel bandwidths bw of k(a, b) = exp(-||a - b||^2 / bw): 10^j for j = -4 ..= 9.
pub const BANDWIDTHS: [f64; 14] = [
    1e-4, 1e-3, 1e-2, 1e-1, 1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9,
];

const NB: usize = BANDWIDTHS.len();

/// One value per entry of [`BANDWIDTHS`].
pub type PerBandwidth = [f64; NB];

/// Rows per Gram block: blocks cover the pairs i < j, and smaller ones compute less of
/// the triangle below the diagonal; capped so a block holds at most `MAX_GRAM` entries.
const BLOCK_ROWS: usize = 128;
const MAX_GRAM: usize = 1 << 20;

/// The unbiased MMD^2 estimates at every bandwidth between two equal-sized sets of
/// `dim`-value vectors (`x`, `y`: [m, dim] row-major). Can be slightly negative.
pub fn mmd2_per_bandwidth(x: &[f32], y: &[f32], dim: usize) -> Result<PerBandwidth, EvalError> {
    let m = pair_size(x, y, dim)?;
    let (x, y) = (
        Rows::gather(x, m, dim, 0, dim),
        Rows::gather(y, m, dim, 0, dim),
    );
    Ok(mmd2(&x, &y, BLOCK_ROWS))
}

/// MMD between two equal-sized sets of `dim`-value vectors: the largest
/// sqrt(max(0, MMD^2)) over [`BANDWIDTHS`].
pub fn mmd(x: &[f32], y: &[f32], dim: usize) -> Result<f64, EvalError> {
    Ok(best(&mmd2_per_bandwidth(x, y, dim)?.map(root)).1)
}

/// MMD between two equal-sized sets of sequences (`x`, `y`: [m, frames, dim]), each
/// sequence flattened into one `frames * dim` vector.
pub fn mmd_seq(x: &[f32], y: &[f32], frames: usize, dim: usize) -> Result<f64, EvalError> {
    mmd(x, y, frames.saturating_mul(dim))
}

/// Per bandwidth, the MMD (sqrt(max(0, MMD^2))) between the sets of frame t of `x` and
/// `y` ([m, frames, dim]), averaged over the frames.
pub fn mmd_avg_per_bandwidth(
    x: &[f32],
    y: &[f32],
    frames: usize,
    dim: usize,
) -> Result<PerBandwidth, EvalError> {
    let stride = frames.saturating_mul(dim);
    let m = pair_size(x, y, stride)?;
    let mut mean = [0.0; NB];
    for t in 0..frames {
        let xt = Rows::gather(x, m, stride, t * dim, dim);
        let yt = Rows::gather(y, m, stride, t * dim, dim);
        for (acc, v) in mean.iter_mut().zip(mmd2(&xt, &yt, BLOCK_ROWS)) {
            *acc += root(v);
        }
    }
    Ok(mean.map(|v| v / frames as f64))
}

/// The frame-averaged MMD (see [`mmd_avg_per_bandwidth`]) at the bandwidth where it is
/// largest.
pub fn mmd_avg(x: &[f32], y: &[f32], frames: usize, dim: usize) -> Result<f64, EvalError> {
    Ok(best(&mmd_avg_per_bandwidth(x, y, frames, dim)?).1)
}

/// sqrt(max(0, mmd2)): an MMD from an MMD^2 estimate.
pub fn root(mmd2: f64) -> f64 {
    mmd2.max(0.0).sqrt()
}

/// (bandwidth, value) of the largest per-bandwidth value (the first on ties).
pub fn best(values: &PerBandwidth) -> (f64, f64) {
    let mut best = (BANDWIDTHS[0], values[0]);
    for (&bw, &v) in BANDWIDTHS.iter().zip(values) {
        if v > best.1 {
            best = (bw, v);
        }
    }
    best
}

/// The common size m of two sets, checked: same size, at least 2, finite values.
fn pair_size(x: &[f32], y: &[f32], dim: usize) -> Result<usize, EvalError> {
    let (mx, my) = (count_vectors(x, dim)?, count_vectors(y, dim)?);
    if mx != my {
        return Err(EvalError::SizeMismatch {
            left: mx,
            right: my,
        });
    }
    if mx < 2 {
        return Err(EvalError::TooFew { got: mx, need: 2 });
    }
    Ok(mx)
}

/// A set of vectors in f64 ([n, dim] row-major) and their squared norms.
///
/// f64, not f32: the Gram trick cancels ||a||^2 + ||b||^2 (~dim each for z-scored
/// features) against 2 a.b. Measured on 1,000 x 1,000 N(0, 1) vectors of 1,824 values:
/// sgemm distances are off by 1.2e-3 on average (7e-3 at worst), dgemm ones by 4e-12.
/// Averaged over a million pairs the f32 error moves the winning bandwidth's MMD by only
/// ~1e-7 relative, but it grows where pairs are close for their bandwidth: between a set
/// and near-duplicates of it, MMD^2 at bw = 0.1 was off by 0.2% (f64: 5e-11). dgemm takes
/// ~2.7x as long (~220 vs ~80 ms per 1,000^2 Gram here), a fraction of a second in all.
struct Rows {
    data: Vec<f64>,
    norms: Vec<f64>,
    dim: usize,
}

impl Rows {
    /// Row i is `values[i * stride + offset..][..dim]`, for i in 0..n.
    fn gather(values: &[f32], n: usize, stride: usize, offset: usize, dim: usize) -> Rows {
        let mut data = Vec::with_capacity(n * dim);
        for i in 0..n {
            let start = i * stride + offset;
            data.extend(values[start..start + dim].iter().map(|&v| f64::from(v)));
        }
        let norms = data
            .chunks_exact(dim)
            .map(|r| r.iter().map(|v| v * v).sum())
            .collect();
        Rows { data, norms, dim }
    }

    fn len(&self) -> usize {
        self.norms.len()
    }
}

/// out[r, c] = a_{rows.start + r} . b_{cols_start + c}, out: [rows.len(), n_b - cols_start].
fn gram_block(
    a: &Rows,
    rows: std::ops::Range<usize>,
    b: &Rows,
    cols_start: usize,
    out: &mut [f64],
) {
    let (m, n, k) = (rows.len(), b.len() - cols_start, a.dim);
    // a's rows times b's rows transposed (k x n: element (p, c) at c * k + p).
    matmul(
        Mat::rows(out, n),
        Src::rows(&a.data[rows.start * k..rows.end * k], k),
        Src::transposed(&b.data[cols_start * k..], k),
        (m, k, n),
        false,
        Parallelism::Rayon(0),
    );
}

/// The MMD^2 estimate per bandwidth: 2 sum_{i<j} h_ij / (m (m - 1)) with
/// h_ij = k(x_i, x_j) + k(y_i, y_j) - k(x_i, y_j) - k(x_j, y_i), which is the
/// diagonal-free sum over i != j of k(x_i, x_j) + k(y_i, y_j) - 2 k(x_i, y_j) grouped by
/// unordered pair. The grouping sums small differences instead of subtracting large sums
/// and is exactly 0 when x == y (the four kernels are then bit-identical).
fn mmd2(x: &Rows, y: &Rows, block_rows: usize) -> PerBandwidth {
    let m = x.len();
    let block = block_rows.min(MAX_GRAM / m).max(1);
    let mut total = [0.0; NB];
    let mut grams = vec![0.0; 4 * block.min(m) * m];
    for r0 in (0..m).step_by(block) {
        // Rows [r0, r1) against columns [r0, m): the pairs i < j of these rows.
        let r1 = (r0 + block).min(m);
        let cols = m - r0;
        let size = (r1 - r0) * cols;
        let (gxx, rest) = grams[..4 * size].split_at_mut(size);
        let (gyy, rest) = rest.split_at_mut(size);
        let (gxy, gyx) = rest.split_at_mut(size);
        gram_block(x, r0..r1, x, r0, gxx);
        gram_block(y, r0..r1, y, r0, gyy);
        gram_block(x, r0..r1, y, r0, gxy);
        gram_block(y, r0..r1, x, r0, gyx);
        let (gxx, gyy, gxy, gyx) = (&*gxx, &*gyy, &*gxy, &*gyx);
        // One partial sum per row, added in row order: the result does not depend on
        // how rayon splits the work.
        let rows: Vec<PerBandwidth> = (r0..r1)
            .into_par_iter()
            .map(|i| {
                let mut acc = [0.0; NB];
                let row = (i - r0) * cols;
                for c in (i + 1 - r0)..cols {
                    let j = r0 + c;
                    // Squared distance from the Gram entry; rounding can dip below 0.
                    let dist = |g: &[f64], na: f64, nb: f64| (na + nb - 2.0 * g[row + c]).max(0.0);
                    let kxx = kernels(dist(gxx, x.norms[i], x.norms[j]));
                    let kyy = kernels(dist(gyy, y.norms[i], y.norms[j]));
                    let kxy = kernels(dist(gxy, x.norms[i], y.norms[j]));
                    let kyx = kernels(dist(gyx, y.norms[i], x.norms[j]));
                    for (b, a) in acc.iter_mut().enumerate() {
                        *a += (kxx[b] + kyy[b]) - (kxy[b] + kyx[b]);
                    }
                }
                acc
            })
            .collect();
        for acc in rows {
            for (t, v) in total.iter_mut().zip(acc) {
                *t += v;
            }
        }
    }
    let pairs = (m * (m - 1)) as f64;
    total.map(|s| 2.0 * s / pairs)
}

/// exp(-d / bw) for every bandwidth. The bandwidths are powers of ten, so
/// exp(-d / 10^(j-1)) = exp(-d / 10^j)^10: one exp every third bandwidth, and three
/// squarings and a product in between (relative error stays ~1e-14). Terms below the
/// smallest normal f64 are dropped (they are < 1e-307), and since exp(-d / bw) falls with
/// bw, so are all those at smaller bandwidths.
#[inline]
fn kernels(d: f64) -> PerBandwidth {
    let mut k = [0.0; NB];
    let mut e = 1.0;
    for b in (0..NB).rev() {
        e = if (NB - 1 - b).is_multiple_of(3) {
            (-d / BANDWIDTHS[b]).exp()
        } else {
            let e2 = e * e;
            let e8 = (e2 * e2) * (e2 * e2);
            e8 * e2
        };
        if e < f64::MIN_POSITIVE {
            break;
        }
        k[b] = e;
    }
    k
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    use super::*;

    /// n draws of N(0, 1) (Box-Muller).
    fn normals(rng: &mut StdRng, n: usize) -> Vec<f32> {
        use rand::RngExt;
        (0..n)
            .map(|_| {
                let u1: f64 = 1.0 - rng.random::<f64>();
                let u2: f64 = rng.random::<f64>();
                ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
            })
            .collect()
    }

    /// The protocol's estimate, directly: O(m^2 dim) in f64, three separate sums.
    fn reference_mmd2(x: &[f32], y: &[f32], dim: usize) -> PerBandwidth {
        let m = x.len() / dim;
        let d2 = |a: &[f32], i: usize, b: &[f32], j: usize| -> f64 {
            (0..dim)
                .map(|k| (f64::from(a[i * dim + k]) - f64::from(b[j * dim + k])).powi(2))
                .sum()
        };
        BANDWIDTHS.map(|bw| {
            let mut s = 0.0;
            for i in 0..m {
                for j in 0..m {
                    if i != j {
                        s += (-d2(x, i, x, j) / bw).exp() + (-d2(y, i, y, j) / bw).exp()
                            - 2.0 * (-d2(x, i, y, j) / bw).exp();
                    }
                }
            }
            s / (m * (m - 1)) as f64
        })
    }

    fn assert_close(got: &PerBandwidth, want: &PerBandwidth) {
        for ((bw, g), w) in BANDWIDTHS.iter().zip(got).zip(want) {
            let tol = 1e-6 * w.abs() + 1e-12;
            assert!((g - w).abs() <= tol, "bandwidth {bw}: {g} vs {w}");
        }
    }

    #[test]
    fn matches_the_direct_estimate() {
        let mut rng = StdRng::seed_from_u64(1);
        let (m, dim) = (37, 5);
        let x = normals(&mut rng, m * dim);
        let y: Vec<f32> = normals(&mut rng, m * dim)
            .iter()
            .map(|v| 0.3 * v + 0.2)
            .collect();
        let want = reference_mmd2(&x, &y, dim);
        assert_close(&mmd2_per_bandwidth(&x, &y, dim).unwrap(), &want);
        // Several row blocks, including a short last one.
        let (xr, yr) = (
            Rows::gather(&x, m, dim, 0, dim),
            Rows::gather(&y, m, dim, 0, dim),
        );
        assert_close(&mmd2(&xr, &yr, 8), &want);
        assert_close(&mmd2(&xr, &yr, 1), &want);
        let fast = mmd(&x, &y, dim).unwrap();
        let slow = best(&want.map(root)).1;
        assert!((fast - slow).abs() <= 1e-6 * slow, "{fast} vs {slow}");
    }

    #[test]
    fn near_zero_for_one_distribution_and_grows_with_a_shift() {
        let mut rng = StdRng::seed_from_u64(2);
        let (m, dim) = (200, 8);
        let x = normals(&mut rng, m * dim);
        let y = normals(&mut rng, m * dim);
        let values: Vec<f64> = [0.0f32, 0.5, 1.0, 2.0]
            .iter()
            .map(|s| {
                let shifted: Vec<f32> = y.iter().map(|v| v + s).collect();
                mmd(&x, &shifted, dim).unwrap()
            })
            .collect();
        assert!(values[0] < 0.1, "{values:?}");
        assert!(values.windows(2).all(|w| w[0] < w[1]), "{values:?}");
        assert!(values[1] > 3.0 * values[0], "{values:?}");
    }

    #[test]
    fn symmetric_and_exactly_zero_on_identical_sets() {
        let mut rng = StdRng::seed_from_u64(3);
        let (m, dim) = (50, 6);
        let x = normals(&mut rng, m * dim);
        let y: Vec<f32> = normals(&mut rng, m * dim).iter().map(|v| v + 0.5).collect();
        let (xy, yx) = (mmd(&x, &y, dim).unwrap(), mmd(&y, &x, dim).unwrap());
        assert!((xy - yx).abs() <= 1e-12 * xy, "{xy} vs {yx}");
        assert_eq!(mmd2_per_bandwidth(&x, &x, dim).unwrap(), [0.0; NB]);
        assert_eq!(mmd(&x, &x, dim).unwrap(), 0.0);
        assert_eq!(mmd_avg(&x, &x, 3, 2).unwrap(), 0.0);
    }

    #[test]
    fn frame_average_is_the_mean_of_per_frame_mmds() {
        let mut rng = StdRng::seed_from_u64(4);
        let (m, frames, dim) = (40, 3, 4);
        let x = normals(&mut rng, m * frames * dim);
        // Frame t of y is shifted by t: frame 0 matches x's distribution, later ones
        // drift further.
        let y: Vec<f32> = normals(&mut rng, m * frames * dim)
            .iter()
            .enumerate()
            .map(|(k, v)| v + ((k / dim) % frames) as f32)
            .collect();
        let frame = |s: &[f32], t: usize| -> Vec<f32> {
            s.chunks_exact(dim)
                .skip(t)
                .step_by(frames)
                .flatten()
                .copied()
                .collect()
        };
        let per_frame: Vec<PerBandwidth> = (0..frames)
            .map(|t| {
                mmd2_per_bandwidth(&frame(&x, t), &frame(&y, t), dim)
                    .unwrap()
                    .map(root)
            })
            .collect();
        let avg = mmd_avg_per_bandwidth(&x, &y, frames, dim).unwrap();
        for (b, &got) in avg.iter().enumerate() {
            let want = per_frame.iter().map(|p| p[b]).sum::<f64>() / frames as f64;
            assert!((got - want).abs() <= 1e-12 * want, "{b}: {got} vs {want}");
        }
        let best_of = |t: usize| best(&per_frame[t]).1;
        assert!(best_of(0) < best_of(1) && best_of(1) < best_of(2));
        assert!(best_of(0) < 0.3);
        assert_eq!(mmd_avg(&x, &y, frames, dim).unwrap(), best(&avg).1);
        // The flattened sequences see the same drift.
        assert!(mmd_seq(&x, &y, frames, dim).unwrap() > best_of(0));
    }

    #[test]
    fn rejects_bad_input() {
        let x = vec![0.0f32; 12];
        assert_eq!(
            mmd(&x, &x[..8], 4),
            Err(EvalError::SizeMismatch { left: 3, right: 2 })
        );
        assert_eq!(
            mmd(&x[..4], &x[..4], 4),
            Err(EvalError::TooFew { got: 1, need: 2 })
        );
        assert_eq!(mmd(&x, &x, 5), Err(EvalError::Ragged { len: 12, dim: 5 }));
        assert_eq!(mmd(&x, &x, 0), Err(EvalError::ZeroDim));
        assert_eq!(mmd_seq(&x, &x, 0, 4), Err(EvalError::ZeroDim));
        let mut bad = x.clone();
        bad[7] = f32::NAN;
        assert_eq!(mmd(&x, &bad, 4), Err(EvalError::NonFinite { index: 7 }));
        assert_eq!(
            mmd_avg(&bad, &x, 3, 2),
            Err(EvalError::NonFinite { index: 7 })
        );
    }
}
