//! The one place that picks burn's device.
//!
//! Everything else asks for [`training_device`] or [`inference_device`]. The CPU
//! backend (burn-flex) is the default; to train on a GPU, enable burn's `cuda` (or
//! `wgpu`) feature and return `Device::cuda(0)` (or `Device::wgpu(..)`) from
//! [`base_device`]: no other file changes. [`keep_freed_memory`] sets how the CPU
//! backend's buffers come back from the allocator, which training depends on as much.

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

/// Keeps freed blocks in the process heap instead of handing them back to the kernel.
/// Call once, at the start of a process that trains.
///
/// glibc's malloc maps each block above its mmap threshold (128 KB at first, rising
/// with what is freed) afresh and unmaps it on free, and trims the heap's top; every
/// page of the next such block then arrives zeroed through a page fault. A stage-2
/// iteration allocates and frees hundreds of buffers of 0.1-4 MB (burn's tensors, the
/// LSTM kernel's tapes): on this project's machine that was 15,000 page faults an
/// iteration, 14% of its CPU time spent in the kernel and 20% of its wall time. With
/// a fixed 32 MB threshold (glibc's largest) and no trimming, the blocks are reused.
/// Memory stays at the run's peak, which a training run reaches in its first
/// iterations. Elsewhere than Linux with glibc this does nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            // SAFETY: mallopt only sets allocator parameters, under malloc's own lock;
            // if either call fails (returns 0), glibc keeps its defaults, which are
            // correct, only slower.
            unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
                libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
            }
        });
    }
}
