//! The one place that picks burn's device.
//!
//! Everything else asks for [`training_device`] or [`inference_device`]. The CPU
//! backend (burn-flex) is the default; to train on a GPU, enable burn's `cuda` (or
//! `wgpu`) feature and return `Device::cuda(0)` (or `Device::wgpu(..)`) from
//! [`base_device`]: no other file changes.

use burn::prelude::Device;

/// The device without autodiff.
pub fn base_device() -> Device {
    Device::flex()
}

/// The device training runs on: [`base_device`] with first-order autodiff.
pub fn training_device() -> Device {
    base_device().autodiff()
}

/// The device sampling runs on: no autodiff graph is recorded.
pub fn inference_device() -> Device {
    base_device()
}
