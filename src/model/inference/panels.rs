//! Matrix-vector products for batch-1 inference: weights in column panels, outputs
//! in registers, fused multiply-adds where the CPU has them; and the same over
//! half-precision weights, for previews.

/// Columns of each panel of a [`Panels`] matrix: 8 AVX registers of 8 floats.
pub const BLOCK: usize = 64;

/// A matrix [rows, cols] stored as column panels of BLOCK columns, each panel
/// row-major and contiguous ([rows, BLOCK], the last one zero-padded).
///
/// A matrix-vector product walks one panel at a time with the panel's BLOCK outputs
/// in registers. In plain row-major order the same walk would jump a whole row
/// (4 KB for 4H = 1024) between consecutive loads, a new page each time, where the
/// hardware prefetcher stops; panels make every load sequential.
#[derive(Debug, Clone)]
pub struct Panels {
    rows: usize,
    cols: usize,
    data: Vec<f32>,
}

impl Panels {
    /// From a row-major [rows, cols] matrix.
    pub fn new(w: &[f32], rows: usize, cols: usize) -> Self {
        assert_eq!(w.len(), rows * cols, "a [rows, cols] matrix");
        let panels = cols.div_ceil(BLOCK);
        let mut data = vec![0.0; panels * rows * BLOCK];
        for p in 0..panels {
            let width = BLOCK.min(cols - p * BLOCK);
            for r in 0..rows {
                let dst = (p * rows + r) * BLOCK;
                let src = r * cols + p * BLOCK;
                data[dst..dst + width].copy_from_slice(&w[src..src + width]);
            }
        }
        Panels { rows, cols, data }
    }
}

/// out += x W, for W [x.len(), out.len()] in panels.
#[inline(always)]
pub fn matvec_acc<const FMA: bool>(out: &mut [f32], x: &[f32], w: &Panels) {
    debug_assert_eq!((x.len(), out.len()), (w.rows, w.cols));
    for (p, panel) in w.data.chunks_exact(w.rows * BLOCK).enumerate() {
        let start = p * BLOCK;
        let width = BLOCK.min(w.cols - start);
        let mut acc = [0.0f32; BLOCK];
        acc[..width].copy_from_slice(&out[start..start + width]);
        for (&a, row) in x.iter().zip(panel.chunks_exact(BLOCK)) {
            for (s, &wv) in acc.iter_mut().zip(row) {
                *s = madd::<FMA>(a, wv, *s);
            }
        }
        out[start..start + width].copy_from_slice(&acc[..width]);
    }
}

/// Rows of a panel one vector's accumulators run over before the next vector's:
/// 32 rows of BLOCK floats are 8 KB, which stay in L1 for all B vectors.
const CHUNK: usize = 32;

/// The order a product walks a matrix's panels in. Each panel holds whole output
/// columns, so the order changes no output's sum, only which weights come first.
///
/// A recurrence reads the same matrix at every step. Where the matrix is larger
/// than L2 (the generator's 1 MB recurrent matrix on a 512 KB L2), a walk in one
/// order evicts each panel before the next step comes back to it, and every step
/// streams the whole matrix from L3; walking back the way the last step came starts
/// on the panels it left in L2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    Ascending,
    Descending,
}

impl Sweep {
    /// Ascending at even steps, descending at odd ones.
    pub fn of_step(t: usize) -> Self {
        if t.is_multiple_of(2) {
            Sweep::Ascending
        } else {
            Sweep::Descending
        }
    }

    /// The panel indices of a matrix of `cols` columns, in this order.
    fn panels(self, cols: usize) -> impl Iterator<Item = usize> {
        let n = cols.div_ceil(BLOCK);
        (0..n).map(move |i| match self {
            Sweep::Ascending => i,
            Sweep::Descending => n - 1 - i,
        })
    }
}

/// `out[b] += x[b] W` for B vectors at once, W [x[b].len(), out[b].len()] in panels:
/// each weight comes from memory once for all B and from L1 for the others. Each
/// output sums its terms in [`matvec_acc`]'s order, so the results are the same bit
/// for bit, whichever way the panels are swept.
#[inline(always)]
pub fn matvec_acc_batch<const FMA: bool, const B: usize>(
    out: [&mut [f32]; B],
    x: [&[f32]; B],
    w: &Panels,
    sweep: Sweep,
) {
    for b in 0..B {
        debug_assert_eq!((x[b].len(), out[b].len()), (w.rows, w.cols));
    }
    for p in sweep.panels(w.cols) {
        let panel = &w.data[p * w.rows * BLOCK..(p + 1) * w.rows * BLOCK];
        let start = p * BLOCK;
        let width = BLOCK.min(w.cols - start);
        let mut acc = [[0.0f32; BLOCK]; B];
        for b in 0..B {
            acc[b][..width].copy_from_slice(&out[b][start..start + width]);
        }
        for (c, rows) in panel.chunks(CHUNK * BLOCK).enumerate() {
            for b in 0..B {
                // One vector's accumulators at a time, in registers.
                let mut sum = acc[b];
                for (&a, row) in x[b][c * CHUNK..].iter().zip(rows.chunks_exact(BLOCK)) {
                    for (s, &wv) in sum.iter_mut().zip(row) {
                        *s = madd::<FMA>(a, wv, *s);
                    }
                }
                acc[b] = sum;
            }
        }
        for b in 0..B {
            out[b][start..start + width].copy_from_slice(&acc[b][..width]);
        }
    }
}

/// A [`Panels`] matrix with its weights rounded to IEEE half precision (the bits, as
/// `u16`): half the bytes, so the generator's recurrent matrix (1 MB at the default
/// sizes) fits a 1 MB L2 cache that the full matrix overflows. For previews only:
/// each weight moves by up to 2^-11 of itself (by up to 2^-25 below 2^-14).
#[derive(Debug, Clone)]
pub struct HalfPanels {
    rows: usize,
    cols: usize,
    data: Vec<u16>,
}

impl Panels {
    /// The largest weight's magnitude.
    pub fn max_abs(&self) -> f32 {
        self.data.iter().fold(0.0, |m, w| m.max(w.abs()))
    }
}

impl HalfPanels {
    /// The weights of `full`, rounded to the nearest half.
    pub fn new(full: &Panels) -> Self {
        HalfPanels {
            rows: full.rows,
            cols: full.cols,
            data: (full.data.iter())
                .map(|&w| half::f16::from_f32(w).to_bits())
                .collect(),
        }
    }
}

/// [`matvec_acc_batch`] over half-precision weights, each widened to `f32` (F16C) as
/// it is loaded, in the same order, so every output sums its terms as it would from
/// the full weights rounded.
///
/// # Safety
/// The CPU must have AVX2, FMA and F16C.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,f16c")]
pub unsafe fn matvec_acc_batch_half<const B: usize>(
    out: [&mut [f32]; B],
    x: [&[f32]; B],
    w: &HalfPanels,
    sweep: Sweep,
) {
    use std::arch::x86_64::{
        __m128i, __m256, _mm_loadu_si128, _mm256_cvtph_ps, _mm256_fmadd_ps, _mm256_loadu_ps,
        _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };
    const LANES: usize = BLOCK / 8;
    for b in 0..B {
        assert_eq!((x[b].len(), out[b].len()), (w.rows, w.cols));
    }
    for p in sweep.panels(w.cols) {
        let panel = &w.data[p * w.rows * BLOCK..(p + 1) * w.rows * BLOCK];
        let start = p * BLOCK;
        let width = BLOCK.min(w.cols - start);
        let mut acc = [[0.0f32; BLOCK]; B];
        for b in 0..B {
            acc[b][..width].copy_from_slice(&out[b][start..start + width]);
        }
        for (c, rows) in panel.chunks(CHUNK * BLOCK).enumerate() {
            for b in 0..B {
                // SAFETY: `acc[b]` holds BLOCK = 8 LANES floats; each row of `rows`
                // holds BLOCK halves, read eight at a time.
                unsafe {
                    // A loop, not `array::from_fn`: a closure would be compiled
                    // without this function's target features.
                    let mut sum: [__m256; LANES] = [_mm256_setzero_ps(); LANES];
                    for (k, s) in sum.iter_mut().enumerate() {
                        *s = _mm256_loadu_ps(acc[b].as_ptr().add(8 * k));
                    }
                    for (&a, row) in x[b][c * CHUNK..].iter().zip(rows.chunks_exact(BLOCK)) {
                        let a = _mm256_set1_ps(a);
                        for (k, s) in sum.iter_mut().enumerate() {
                            let h = _mm_loadu_si128(row.as_ptr().add(8 * k) as *const __m128i);
                            *s = _mm256_fmadd_ps(a, _mm256_cvtph_ps(h), *s);
                        }
                    }
                    for (k, s) in sum.iter().enumerate() {
                        _mm256_storeu_ps(acc[b].as_mut_ptr().add(8 * k), *s);
                    }
                }
            }
        }
        for b in 0..B {
            out[b][start..start + width].copy_from_slice(&acc[b][..width]);
        }
    }
}

/// a b + c, fused where the CPU has it (without FMA, `mul_add` is a slow libm call).
#[inline(always)]
pub fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matvec_matches_a_plain_loop_on_ragged_sizes() {
        for (rows, cols) in [(3, 5), (7, 64), (5, 130), (1, 1024)] {
            let w: Vec<f32> = (0..rows * cols)
                .map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.1)
                .collect();
            let x: Vec<f32> = (0..rows).map(|k| k as f32 * 0.5 - 1.0).collect();
            let mut out: Vec<f32> = (0..cols).map(|k| k as f32).collect();
            let expected: Vec<f32> = (0..cols)
                .map(|j| j as f32 + (0..rows).map(|i| x[i] * w[i * cols + j]).sum::<f32>())
                .collect();
            let panels = Panels::new(&w, rows, cols);
            let mut first = out.clone();
            let mut second: Vec<f32> = out.iter().map(|v| -v).collect();
            let other: Vec<f32> = x.iter().map(|v| v * 0.3 + 0.1).collect();
            matvec_acc::<false>(&mut out, &x, &panels);
            for (a, b) in out.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-4, "{rows}x{cols}: {a} vs {b}");
            }
            // Two at once: each the same bit for bit as alone.
            let mut alone = second.clone();
            matvec_acc::<false>(&mut alone, &other, &panels);
            let (mut back, mut back_other) = (first.clone(), second.clone());
            matvec_acc_batch::<false, 2>(
                [&mut first, &mut second],
                [&x, &other],
                &panels,
                Sweep::Ascending,
            );
            // Swept the other way: the same bits.
            matvec_acc_batch::<false, 2>(
                [&mut back, &mut back_other],
                [&x, &other],
                &panels,
                Sweep::Descending,
            );
            assert_eq!((&first, &second), (&back, &back_other), "{rows}x{cols}");
            assert_eq!((first, second), (out, alone), "{rows}x{cols}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn half_weights_give_the_full_kernels_sums_of_the_rounded_weights() {
        if !(crate::model::fastmath::avx2_fma() && std::is_x86_feature_detected!("f16c")) {
            return;
        }
        for (rows, cols) in [(3, 5), (40, 64), (70, 130), (256, 1024)] {
            let w: Vec<f32> = (0..rows * cols)
                .map(|k| ((k * 37 % 101) as f32 - 50.0) * 0.0123)
                .collect();
            let rounded: Vec<f32> = (w.iter())
                .map(|&v| half::f16::from_f32(v).to_f32())
                .collect();
            assert_ne!(rounded, w, "the rounding changes weights");
            let half = HalfPanels::new(&Panels::new(&w, rows, cols));
            let full = Panels::new(&rounded, rows, cols);
            let x: Vec<f32> = (0..rows).map(|k| (k as f32 * 0.37).sin()).collect();
            let y: Vec<f32> = (0..rows).map(|k| (k as f32 * 0.11).cos()).collect();
            let start: Vec<f32> = (0..cols).map(|k| k as f32 * 0.01).collect();
            let (mut a, mut b) = (start.clone(), start.clone());
            let (mut c, mut d) = (start.clone(), start);
            matvec_acc_batch::<true, 2>([&mut a, &mut b], [&x, &y], &full, Sweep::Ascending);
            // SAFETY: the CPU has AVX2, FMA and F16C, checked above.
            unsafe {
                matvec_acc_batch_half::<2>([&mut c, &mut d], [&x, &y], &half, Sweep::Descending)
            };
            assert_eq!((a, b), (c, d), "{rows}x{cols}");
        }
    }
}
