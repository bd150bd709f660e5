//! motion-studio: human motion synthesis after Wang et al., "Learning Diverse
//! Stochastic Human-Action Generators by Learning Smooth Latent Transitions"
//! (AAAI 2020), with the file formats, data sets and tools around it.
//!
//! Data flows one way: files -> [`formats`] -> [`skeleton`] + [`kinematics`] ->
//! [`dataset`] -> model -> [`clip`] -> player and export.

pub mod clip;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod export;
pub mod formats;
pub mod kinematics;
pub mod render;
pub mod rotation;
pub mod skeleton;
pub mod studio;

pub use error::{Error, ParseError, Result};
pub mod device;
pub mod model;
pub mod sample;
pub mod train;
