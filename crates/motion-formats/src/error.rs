//! Errors that name the file (and the line, where there is one) they came from.

use std::fmt;
use std::path::{Path, PathBuf};

/// A motion file could not be read or understood.
///
/// Displayed as `path:line: message`, the way compilers report errors, so a terminal
/// or an editor can jump straight to the offending line.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub path: PathBuf,
    /// 1-based line number, where the problem sits on one line.
    pub line: Option<usize>,
    pub message: String,
}

impl ParseError {
    pub fn new(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.path.display(), line, self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for ParseError {}

/// Everything the library can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// The OS's reason is in the message and is not also the error's `source()`:
    /// callers print the chain (`{:#}`), which would say it twice.
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}

impl Error {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            error: source,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
