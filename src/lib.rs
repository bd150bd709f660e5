//! motion-studio: human motion synthesis after Wang et al., "Learning Diverse
//! Stochastic Human-Action Generators by Learning Smooth Latent Transitions"
//! (AAAI 2020), with the file formats, data sets and tools around it.
//!
//! Data flows one way, each layer using only those above it:
//!
//! ```text
//! formats, skeleton, kinematics (crate motion-formats)
//!   -> dataset (clips, features, Normalisation)
//!   -> model (the networks, ModelError)            rng (the one seeded RNG)
//!   -> checkpoint (the file format, DataInfo)
//!   -> sample (inference)      train (the two stages, save and resume)
//!   -> clip -> export, render
//!   -> eval, studio, the command line
//! ```

pub mod checkpoint;
pub mod clip;
pub mod dataset;
pub mod device;
pub mod eval;
pub mod export;
mod matmul;
pub mod model;
pub mod render;
pub mod rng;
pub mod sample;
pub mod studio;
pub mod train;

// The readers, skeleton and kinematics live in their own crate (fast to build and
// fuzz); re-exported so `motion_studio::formats` and `crate::formats` keep working.
pub use motion_formats::{Error, ParseError, Result};
pub use motion_formats::{error, formats, fs, kinematics, rotation, skeleton};
