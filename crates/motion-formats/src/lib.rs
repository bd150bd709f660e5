//! Motion-capture files in, skeletons and joint positions out: the first stage of
//! motion-studio's one-way flow (files -> skeleton + kinematics -> dataset -> model).
//!
//! Every reader works on bytes it is given as well as on paths, so the fuzz targets
//! (`fuzz/`) drive the same code a user's file does. A reader never panics: a bad
//! file is a [`ParseError`] naming the file and the line.

pub mod error;
pub mod formats;
pub mod fs;
pub mod kinematics;
pub mod rotation;
pub mod skeleton;

pub use error::{Error, ParseError, Result};
