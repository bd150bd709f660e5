//! Clips out to the files other tools read: clip JSON, BVH (rotations fitted to the
//! positions), NPY, CSV, an animated GIF and a PNG contact sheet.
//!
//! `write_clip` picks the format from the extension and writes atomically: the file
//! appears complete or not at all, and an existing file is replaced only then.

pub mod bvh_fit;
pub mod csv;
pub mod npy;
pub mod render2d;

use crate::clip::Clip;
use crate::error::{Error, Result, write_atomic};
use crate::formats::bvh;
use glam::Vec3;
use std::path::Path;

pub const EXTENSIONS: [&str; 6] = ["json", "bvh", "npy", "csv", "gif", "png"];

#[derive(Debug, Clone, Default)]
pub struct ExportOptions {
    /// Rest offsets of the BVH skeleton (per joint, from its parent, metres): the
    /// model's data set gives them for generated clips; without them the clip's
    /// first frame is the rest pose.
    pub rest: Option<Vec<Vec3>>,
    /// Contact sheet: every k-th frame (default: eight cells).
    pub sheet_every: Option<usize>,
}

/// The BVH text of a clip, rotations fitted to its positions.
pub fn clip_to_bvh(clip: &Clip, rest: Option<&[Vec3]>) -> Result<String> {
    if clip.frames() == 0 {
        return Err(Error::Invalid(
            "cannot write a BVH of a clip with no frames".into(),
        ));
    }
    let rest = match rest {
        Some(r) if r.len() == clip.joints.len() => r.to_vec(),
        Some(r) => {
            return Err(Error::Invalid(format!(
                "rest pose has {} joints, the clip {}",
                r.len(),
                clip.joints.len()
            )));
        }
        None => bvh_fit::rest_from_frame(&clip.parents, clip.frame(0)),
    };
    let translating = bvh_fit::translating_joints(&clip.parents, &clip.positions);
    let motion = bvh_fit::fit(
        &clip.parents,
        &rest,
        &clip.positions,
        clip.fps,
        &translating,
    );
    let skeleton = bvh_fit::skeleton(&clip.joints, &clip.parents, &rest);
    let mut channels = bvh::standard_channels(&skeleton);
    for (j, chans) in channels.iter_mut().enumerate() {
        if translating[j] {
            use crate::rotation::Axis::*;
            chans.splice(
                0..0,
                [
                    bvh::Channel::Position(X),
                    bvh::Channel::Position(Y),
                    bvh::Channel::Position(Z),
                ],
            );
        }
    }
    bvh::write(&skeleton, &channels, &motion)
}

/// The output format a path's extension names, or an error listing the formats.
pub fn format_of(path: &Path) -> Result<String> {
    let ext = crate::formats::extension(path).unwrap_or_default();
    if EXTENSIONS.contains(&ext.as_str()) {
        Ok(ext)
    } else {
        Err(Error::Invalid(format!(
            "{}: unknown output format (expected .{})",
            path.display(),
            EXTENSIONS.join(", .")
        )))
    }
}

/// Encodes a clip in the format its path's extension names.
pub fn encode(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<Vec<u8>> {
    clip.validate()
        .map_err(|m| Error::Invalid(format!("{}: {m}", path.display())))?;
    Ok(match format_of(path)?.as_str() {
        "json" => clip.to_json().into_bytes(),
        "bvh" => clip_to_bvh(clip, options.rest.as_deref())?.into_bytes(),
        "npy" => npy::encode(clip),
        "csv" => csv::encode(clip).into_bytes(),
        "gif" => render2d::gif(clip)?,
        "png" => {
            let every = options
                .sheet_every
                .unwrap_or_else(|| render2d::sheet_step(clip.frames(), 8));
            render2d::contact_sheet(clip, every)?
        }
        _ => unreachable!("format_of only returns listed formats"),
    })
}

/// Writes a clip in the format its extension names, atomically.
pub fn write_clip(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<()> {
    let bytes = encode(path, clip, options)?;
    write_atomic(path, &bytes)
}
