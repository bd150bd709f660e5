//! Evaluation of generated motion against real motion: the statistics the field reports
//! (MMD over frames and sequences, FID, diversity, multimodality), as pure math on flat
//! `f32` feature sets so they can be tested without a model.
//!
//! A feature set is a row-major slice: `n` vectors of `dim` floats each (for sequences,
//! `frames * dim` floats per vector, frame-major).

mod candidate;
mod composition;
pub mod fid;
pub mod long;
pub mod mmd;
pub mod plot;
pub mod protocol;
pub mod real;
pub mod recogniser;
pub mod report;
mod scoring;
pub mod stats;

/// Why a statistic could not be computed: bad shapes or values, never a panic.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    #[error("the vector dimension must be positive")]
    ZeroDim,
    #[error("{len} values are not a whole number of {dim}-value vectors")]
    Ragged { len: usize, dim: usize },
    #[error("the two sets must have the same size, got {left} and {right} vectors")]
    SizeMismatch { left: usize, right: usize },
    #[error("need at least {need} vectors, got {got}")]
    TooFew { got: usize, need: usize },
    #[error("value {index} is not finite")]
    NonFinite { index: usize },
    #[error("{labels} labels for {vectors} vectors")]
    LabelMismatch { labels: usize, vectors: usize },
    #[error("no pairs of vectors to average over")]
    NoPairs,
    #[error("the dimensions differ: {left} and {right}")]
    DimMismatch { left: usize, right: usize },
    #[error("a {dim} x {dim} covariance needs {want} values, got {got}")]
    BadCovariance { dim: usize, want: usize, got: usize },
    #[error("the symmetric eigendecomposition did not converge")]
    NoConvergence,
}

/// Number of `dim`-value vectors in `values`, checking the shape and that every value is
/// finite.
pub(crate) fn count_vectors(values: &[f32], dim: usize) -> Result<usize, EvalError> {
    if dim == 0 {
        return Err(EvalError::ZeroDim);
    }
    if !values.len().is_multiple_of(dim) {
        return Err(EvalError::Ragged {
            len: values.len(),
            dim,
        });
    }
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(EvalError::NonFinite { index });
    }
    Ok(values.len() / dim)
}
