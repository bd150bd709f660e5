//! What the model layer fails with: building, training, checkpoints and sampling
//! share one error type, so a command or the studio reports any of them the same way.

use std::path::PathBuf;

/// What model training, checkpoints and sampling fail with.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The training data do not fit together.
    #[error("training data: {0}")]
    Data(String),
    /// A configuration is unusable.
    #[error("configuration: {0}")]
    Config(String),
    /// A loss became NaN or infinite; training must stop.
    #[error("{stage} step {step}: loss `{name}` is {value} (not finite); stopping")]
    NonFinite {
        /// "stage1" or "stage2".
        stage: &'static str,
        /// The trainer's step counter when it happened.
        step: u64,
        /// Which loss.
        name: &'static str,
        /// Its value.
        value: f32,
    },
    /// A loss grew past [`DIVERGED`]: the run blew up (a learning rate far too high)
    /// even though every number is still finite; training must stop.
    #[error(
        "{stage} step {step}: loss `{name}` is {value:e}, beyond {DIVERGED:e}: training diverged \
         (is the learning rate too high?); stopping"
    )]
    Diverged {
        /// "stage1" or "stage2".
        stage: &'static str,
        /// The trainer's step counter when it happened.
        step: u64,
        /// Which loss.
        name: &'static str,
        /// Its value.
        value: f32,
    },
    /// A checkpoint could not be written or read.
    #[error("checkpoint {}: {message}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A sampling request is out of range.
    #[error("sampling: {0}")]
    Sample(String),
}

/// The largest loss magnitude a run may report. The losses are means over z-scored
/// features and a latent in [-1, 1]^L, and stay within a few hundred in healthy runs;
/// with a learning rate of 1e6 they reached 1e29 at the first step yet stayed finite,
/// and the run went on to overwrite its good checkpoint with the wreck.
pub const DIVERGED: f32 = 1e10;
