//! motion-studio: human motion synthesis after Wang et al., "Learning Diverse
//! Stochastic Human-Action Generators by Learning Smooth Latent Transitions"
//! (AAAI 2020), with the file formats, data sets and tools around it.
//!
//! Data flows one way: files -> [`formats`] -> [`skeleton`] + [`kinematics`] ->
//! [`dataset`] -> model -> [`clip`] -> player and export.

pub mod clip;
pub mod dataset;
pub mod eval;
pub mod export;
pub mod render;
pub mod studio;

// The readers, skeleton and kinematics live in their own crate (fast to build and
// fuzz); re-exported so `motion_studio::formats` and `crate::formats` keep working.
pub use motion_formats::{Error, ParseError, Result};
pub use motion_formats::{error, formats, kinematics, rotation, skeleton};
pub mod device;
pub mod model;
pub mod sample;
pub mod train;
