//! The 3-D skeleton view, drawn with wgpu inside egui.
//!
//! `scene` turns poses into plain draw data (bones, joints, grid lines);
//! `skeleton_pass` owns the GPU side: pipelines built once from egui's render state,
//! kept in egui-wgpu's `callback_resources`, an offscreen colour + depth target (egui's
//! own pass may have no depth buffer) rendered in `prepare` and blitted in `paint`.

pub mod camera;
pub mod overlays;
pub mod palette;
pub mod scene;
pub mod skeleton_pass;

pub use camera::OrbitCamera;
pub use scene::{Instance, LineVertex, Scene};
