//! Dense matrix products on plain slices through the `gemm` crate (the kernels
//! burn-flex's matmul uses): the one safe wrapper of its unsafe call, in f32 for the
//! fused LSTM's training kernel and the batch-1 inference path, and in f64 for the
//! MMD's Gram matrices.

pub(crate) use gemm::Parallelism;
use gemm::gemm;

/// The element types the products run in.
pub(crate) trait Element: Copy + 'static {
    const ZERO: Self;
    const ONE: Self;
}

impl Element for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
}

impl Element for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
}

/// A destination matrix: row-major with the given row stride.
pub(crate) struct Mat<'a, T> {
    data: &'a mut [T],
    row_stride: usize,
}

impl<'a, T> Mat<'a, T> {
    pub(crate) fn rows(data: &'a mut [T], cols: usize) -> Self {
        Self::strided(data, cols)
    }
    pub(crate) fn strided(data: &'a mut [T], row_stride: usize) -> Self {
        Mat { data, row_stride }
    }
}

/// A source matrix as strides over a slice: element (r, c) at r * row + c * col.
pub(crate) struct Src<'a, T> {
    data: &'a [T],
    row: usize,
    col: usize,
}

impl<'a, T> Src<'a, T> {
    pub(crate) fn rows(data: &'a [T], cols: usize) -> Self {
        Src {
            data,
            row: cols,
            col: 1,
        }
    }
    pub(crate) fn strided(data: &'a [T], row_stride: usize) -> Self {
        Src {
            data,
            row: row_stride,
            col: 1,
        }
    }
    /// The transpose of a row-major matrix with `cols` columns.
    pub(crate) fn transposed(data: &'a [T], cols: usize) -> Self {
        Src {
            data,
            row: 1,
            col: cols,
        }
    }

    fn last_index(&self, rows: usize, cols: usize) -> usize {
        (rows - 1) * self.row + (cols - 1) * self.col
    }
}

/// dst (+)= a b for a [m, k] and b [k, n], through the `gemm` crate (the kernels
/// burn-flex's matmul uses), on rayon's threads or on the caller's alone.
pub(crate) fn matmul<T: Element>(
    dst: Mat<'_, T>,
    a: Src<'_, T>,
    b: Src<'_, T>,
    (m, k, n): (usize, usize, usize),
    accumulate: bool,
    threads: Parallelism,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                dst.data[r * dst.row_stride..r * dst.row_stride + n].fill(T::ZERO);
            }
        }
        return;
    }
    // The bounds gemm will touch, checked here so the unsafe call below stays in them.
    assert!(a.last_index(m, k) < a.data.len(), "lhs out of bounds");
    assert!(b.last_index(k, n) < b.data.len(), "rhs out of bounds");
    assert!(
        (m - 1) * dst.row_stride + n <= dst.data.len(),
        "dst out of bounds"
    );
    // SAFETY: every index gemm reads or writes is inside its slice (checked above);
    // dst is a &mut borrow, so it aliases neither source. With read_dst (accumulate)
    // false, gemm overwrites dst with 1 * a b and never reads it.
    unsafe {
        gemm(
            m,
            n,
            k,
            dst.data.as_mut_ptr(),
            1,
            dst.row_stride as isize,
            accumulate,
            a.data.as_ptr(),
            a.col as isize,
            a.row as isize,
            b.data.as_ptr(),
            b.col as isize,
            b.row as isize,
            T::ONE,
            T::ONE,
            false,
            false,
            false,
            threads,
        );
    }
}

/// a b as a new row-major [m, n] matrix: [`matmul`] into a fresh buffer.
pub(crate) fn product<T: Element>(
    a: Src<'_, T>,
    b: Src<'_, T>,
    (m, k, n): (usize, usize, usize),
    threads: Parallelism,
) -> Vec<T> {
    let mut out = vec![T::ZERO; m * n];
    matmul(Mat::rows(&mut out, n), a, b, (m, k, n), false, threads);
    out
}
