//! The one place that picks burn's device.
//!
//! A run names its devices as `cpu`, `wgpu` or `wgpu:N` (comma-separated for
//! data-parallel training: `wgpu:0,wgpu:1`), on the command line (`train
//! --device`), at the top of its TOML (`device = "wgpu"`) or in the studio's Train
//! tab; [`DeviceName`] and [`DeviceSet`] parse those names and [`open`] turns one into
//! burn's [`Device`], or into a one-line error that lists the devices this machine and
//! build have. wgpu is in every build (the studio links it anyway); burn's CUDA
//! backend is in none, see [`open`]. The CPU (burn-flex) is the default: it has the
//! fused LSTM and FK ops and the dedicated inference path; the other devices run
//! burn's generic ops.
//! Sampling and evaluation always run on [`inference_device`], the CPU: a checkpoint
//! holds no device, so a model trained anywhere samples here.
//!
//! [`keep_freed_memory`] sets how the CPU backend's buffers come back from the
//! allocator, which training depends on as much; [`prefer_cpu_by_default`] keeps
//! burn's own default device on the CPU.

use burn::prelude::Device;
use burn::tensor::{DeviceKind, DeviceType};
use std::fmt;
use std::str::FromStr;

/// The CPU device without autodiff.
pub fn base_device() -> Device {
    Device::flex()
}

/// The CPU device with first-order autodiff: where training runs unless told otherwise.
pub fn training_device() -> Device {
    base_device().autodiff()
}

/// The device sampling runs on: the CPU, no autodiff graph is recorded.
pub fn inference_device() -> Device {
    base_device()
}

/// One device, as a user names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum DeviceName {
    /// The CPU backend (burn-flex).
    #[default]
    Cpu,
    /// A wgpu adapter (Vulkan, Metal, DirectX or WebGPU): the N-th this machine lists,
    /// or without N the one wgpu picks (a high-power GPU first).
    Wgpu(Option<usize>),
    /// The N-th CUDA GPU: named, so that asking for one says why there is none.
    Cuda(usize),
}

impl fmt::Display for DeviceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceName::Cpu => write!(f, "cpu"),
            DeviceName::Wgpu(None) => write!(f, "wgpu"),
            DeviceName::Wgpu(Some(n)) => write!(f, "wgpu:{n}"),
            DeviceName::Cuda(n) => write!(f, "cuda:{n}"),
        }
    }
}

impl FromStr for DeviceName {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let text = text.trim();
        let (kind, index) = match text.split_once(':') {
            Some((kind, index)) => {
                let n = index
                    .parse::<usize>()
                    .map_err(|_| format!("device `{text}`: `{index}` is not a device number"))?;
                (kind, Some(n))
            }
            None => (text, None),
        };
        match (kind.to_ascii_lowercase().as_str(), index) {
            ("cpu", None) => Ok(DeviceName::Cpu),
            ("wgpu", n) => Ok(DeviceName::Wgpu(n)),
            ("cuda", n) => Ok(DeviceName::Cuda(n.unwrap_or(0))),
            _ => Err(format!(
                "unknown device `{text}` (expected cpu, wgpu, wgpu:N or cuda:N)"
            )),
        }
    }
}

/// The devices a run trains on: one, or several for data-parallel training, the
/// first of which holds the networks and the optimizers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceSet(Vec<DeviceName>);

impl DeviceSet {
    /// The set of one device.
    pub fn one(name: DeviceName) -> Self {
        Self(vec![name])
    }

    /// The devices, the main one first.
    pub fn names(&self) -> &[DeviceName] {
        &self.0
    }

    /// Opens every device, with autodiff (see [`open`]).
    pub fn open_for_training(&self) -> Result<Vec<Device>, String> {
        self.0
            .iter()
            .map(|name| open(*name).map(Device::autodiff))
            .collect()
    }
}

impl Default for DeviceSet {
    fn default() -> Self {
        Self::one(DeviceName::Cpu)
    }
}

impl fmt::Display for DeviceSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<String> = self.0.iter().map(ToString::to_string).collect();
        write!(f, "{}", names.join(","))
    }
}

impl FromStr for DeviceSet {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let names = text
            .split(',')
            .map(str::parse)
            .collect::<Result<Vec<DeviceName>, String>>()?;
        if names.is_empty() {
            return Err("no device named".into());
        }
        Ok(Self(names))
    }
}

/// The devices this machine and build offer, with a description of each:
/// `cpu`, then every wgpu adapter.
pub fn available() -> Vec<(DeviceName, String)> {
    let mut out = vec![(DeviceName::Cpu, "the CPU (burn-flex)".to_string())];
    for (n, device) in wgpu_devices().iter().enumerate() {
        out.push((DeviceName::Wgpu(Some(n)), describe(device)));
    }
    out
}

/// burn's device for `name` (without autodiff), or a one-line error naming the
/// devices that are available. Nothing runs on the device here: wgpu's adapters are
/// only listed.
///
/// `cuda:N` is always such an error: burn's CUDA backend (cubecl-cuda) builds
/// cubecl-llvm, whose build script downloads LLVM from outside the crate registry,
/// which this project's build machines cannot reach, so no build here has it. An
/// NVIDIA GPU trains through `wgpu` (Vulkan).
pub fn open(name: DeviceName) -> Result<Device, String> {
    let unavailable = |why: String| {
        let names: Vec<String> = available().iter().map(|(n, _)| n.to_string()).collect();
        format!("{why}; available here: {}", names.join(", "))
    };
    match name {
        DeviceName::Cpu => Ok(base_device()),
        DeviceName::Wgpu(index) => {
            let devices = wgpu_devices();
            match index {
                _ if devices.is_empty() => Err(unavailable(
                    "device `wgpu`: this machine has no wgpu adapter (no Vulkan, Metal or DirectX driver)"
                        .into(),
                )),
                None => Ok(Device::wgpu(DeviceKind::DefaultDevice)),
                Some(n) => devices.get(n).cloned().ok_or_else(|| {
                    unavailable(format!(
                        "device `{name}`: this machine has {} wgpu adapter(s)",
                        devices.len()
                    ))
                }),
            }
        }
        DeviceName::Cuda(n) => open_cuda(n).map_err(unavailable),
    }
}

fn open_cuda(n: usize) -> Result<Device, String> {
    Err(format!(
        "device `cuda:{n}`: this build has no CUDA backend (an NVIDIA GPU trains through `wgpu`)"
    ))
}

/// wgpu's adapters, in the order `wgpu:N` numbers them.
fn wgpu_devices() -> Vec<Device> {
    Device::enumerate(DeviceType::Wgpu).to_vec()
}

/// burn's own description of a device, without its wrapper.
fn describe(device: &Device) -> String {
    let text = format!("{device:?}");
    text.strip_prefix("Device<")
        .and_then(|t| t.strip_suffix('>'))
        .unwrap_or(&text)
        .to_string()
}

/// Makes burn's default device the CPU unless `BURN_DEVICE` already names one. Call
/// first thing in `main`, before any thread starts.
///
/// burn picks its default device from the backends built in, a GPU before the CPU,
/// and it puts there what it makes without a device: an optimizer state read back
/// from a checkpoint waits there until its next step moves it to its parameter. With
/// the wgpu backend built in, resuming a CPU run would then start wgpu, which fails
/// on a machine without a GPU driver.
pub fn prefer_cpu_by_default() {
    if std::env::var_os("BURN_DEVICE").is_none() {
        // SAFETY: called at the start of `main`, before any other thread exists, so
        // nothing reads the environment while it changes.
        unsafe { std::env::set_var("BURN_DEVICE", "flex") };
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_names_parse_and_print_back() {
        for text in ["cpu", "wgpu", "wgpu:1", "cuda:0", "cuda:3"] {
            let name: DeviceName = text.parse().unwrap();
            assert_eq!(name.to_string(), text);
        }
        assert_eq!("CUDA".parse::<DeviceName>(), Ok(DeviceName::Cuda(0)));
        let set: DeviceSet = "cuda:0, cuda:1".parse().unwrap();
        assert_eq!(set.names(), &[DeviceName::Cuda(0), DeviceName::Cuda(1)]);
        assert_eq!(set.to_string(), "cuda:0,cuda:1");
        for bad in ["gpu", "cpu:1", "wgpu:x", "", "cpu,,cpu"] {
            let e = bad.parse::<DeviceSet>().unwrap_err();
            assert!(!e.contains('\n') && e.contains("device"), "{bad}: {e}");
        }
    }

    #[test]
    fn an_unavailable_device_is_one_line_naming_those_available() {
        let e = open(DeviceName::Wgpu(Some(99))).unwrap_err();
        assert!(
            e.contains("wgpu:99") && e.contains("available here: cpu"),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
        let e = open(DeviceName::Cuda(0)).unwrap_err();
        assert!(
            e.contains("no CUDA backend") && e.contains("available here: cpu"),
            "{e}"
        );
    }
}
