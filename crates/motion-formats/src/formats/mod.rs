//! Motion capture file formats: text in, `Skeleton` + `Motion` out (and back), plus
//! glTF binary export (`gltf`).

pub mod amc;
pub mod asf;
pub mod bvh;
pub mod gltf;
mod text;

use crate::error::{Error, Result};
use crate::kinematics::Motion;
use crate::skeleton::Skeleton;
use std::path::{Path, PathBuf};

/// A clip read from any supported file, as joint transforms.
#[derive(Debug, Clone)]
pub struct LoadedMotion {
    pub skeleton: Skeleton,
    pub motion: Motion,
    /// The ASF file an AMC clip was read with.
    pub skeleton_file: Option<PathBuf>,
}

/// Reads a `.bvh` or `.amc` file. An AMC file needs its ASF: `skeleton`, or the one
/// `amc::find_skeleton` finds.
pub fn load_motion(path: &Path, skeleton: Option<&Path>) -> Result<LoadedMotion> {
    match extension(path).as_deref() {
        Some("bvh") => {
            let bvh = bvh::read_file(path, bvh::BvhUnits::Auto)?;
            Ok(LoadedMotion {
                skeleton: bvh.skeleton,
                motion: bvh.motion,
                skeleton_file: None,
            })
        }
        Some("amc") => {
            let asf_path = match skeleton {
                Some(p) => p.to_path_buf(),
                None => amc::find_skeleton(path).ok_or_else(|| {
                    Error::Invalid(format!(
                        "{}: no ASF skeleton found for this AMC file (looked for HDM_<actor>.asf or <subject>.asf beside it and in skeletons/ folders above it); pass --skeleton",
                        path.display()
                    ))
                })?,
            };
            let asf = asf::read_asf(&asf_path)?;
            let motion = amc::read_amc(path, &asf)?;
            Ok(LoadedMotion {
                skeleton: asf.skeleton(),
                motion,
                skeleton_file: Some(asf_path),
            })
        }
        _ => Err(Error::Invalid(format!(
            "{}: unknown motion format (expected .bvh or .amc)",
            path.display()
        ))),
    }
}

/// Lower-case file extension.
pub fn extension(path: &Path) -> Option<String> {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}
