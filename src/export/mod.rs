//! Clips out to the files other tools read: clip JSON, BVH and glTF (a rotation
//! model's own joint rotations, or rotations fitted to the positions), NPY, CSV, an
//! animated GIF and a PNG contact sheet.
//!
//! `write_clip` picks the format from the extension and writes atomically: the file
//! appears complete or not at all, and an existing file is replaced only then.

pub mod bvh_fit;
pub mod csv;
mod format;
pub mod npy;
pub mod render2d;

use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::formats::{bvh, gltf};
use crate::fs::write_atomic;
use crate::kinematics::Motion;
use crate::skeleton::Skeleton;
use glam::Vec3;
use std::path::Path;

pub use format::Format;

#[derive(Debug, Clone, Default)]
pub struct ExportOptions {
    /// Rest offsets of the BVH skeleton (per joint, from its parent, metres): the
    /// model's data set gives them for generated clips (clip JSON records them, see
    /// `Clip::rest`); without them the clip's first frame is the rest pose.
    pub rest: Option<Vec<Vec3>>,
    /// Contact sheet: every k-th frame (default: eight cells).
    pub sheet_every: Option<usize>,
    /// The clip as joint rotations on a rigid skeleton (a rotation model's clip, see
    /// `Sampler::rig_motion`, or one a clip JSON carries, see `Clip::rig`): BVH and
    /// glTF then write these as they are, with no fit, and `rest` is not used; clip
    /// JSON records them.
    pub rig: Option<(Skeleton, Motion)>,
    /// Write the clip in place, its root's travel over the ground taken away (and
    /// the rig's with it: see `Clip::in_place`).
    pub in_place: bool,
    /// Write the clip's best loop, its end blended into its start (`Clip::looped`;
    /// before `in_place`, when both are asked for).
    pub looped: bool,
}

/// A clip's skeleton and joint rotations fitted to its positions (on `rest`, else its
/// first frame), and which joints translate (see [`bvh_fit::translating_joints`]).
fn fitted(clip: &Clip, rest: Option<&[Vec3]>) -> Result<(Skeleton, Motion, Vec<bool>)> {
    if clip.frames() == 0 {
        return Err(Error::Invalid(
            "cannot fit rotations to a clip with no frames".into(),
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
        None => crate::kinematics::offsets_from_positions(&clip.parents, clip.frame(0)),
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
    Ok((skeleton, motion, translating))
}

/// The BVH text of a clip, rotations fitted to its positions.
pub fn clip_to_bvh(clip: &Clip, rest: Option<&[Vec3]>) -> Result<String> {
    let (skeleton, motion, translating) = fitted(clip, rest)?;
    let channels = bvh::channels_translating(&skeleton, &translating);
    bvh::write(&skeleton, &channels, &motion)
}

/// The clip as it is to be written: its best loop and in place, where `options` ask.
fn shaped(
    path: &Path,
    clip: &Clip,
    options: &ExportOptions,
) -> Result<(Clip, Option<(Skeleton, Motion)>)> {
    let (clip, rig) = match options.looped {
        true => {
            let (clip, rig) = (clip.looped(options.rig.as_ref()))
                .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
            (clip, Some(rig))
        }
        false => (clip.clone(), options.rig.clone()),
    };
    Ok(match options.in_place {
        true => clip.in_place(rig.as_ref()),
        false => (clip, rig),
    })
}

/// Encodes a clip in the format its path's extension names.
pub fn encode(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<Vec<u8>> {
    Ok(encoded(path, clip, options)?.0)
}

/// The file's bytes, and the frames of the clip they hold.
fn encoded(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<(Vec<u8>, usize)> {
    clip.validate()
        .map_err(|m| Error::Invalid(format!("{}: {m}", path.display())))?;
    let format = Format::of(path)?;
    let (clip, rig) = shaped(path, clip, options)?;
    let bytes = encode_shaped(format, &clip, rig.as_ref(), options)?;
    Ok((bytes, clip.frames()))
}

fn encode_shaped(
    format: Format,
    clip: &Clip,
    rig: Option<&(Skeleton, Motion)>,
    options: &ExportOptions,
) -> Result<Vec<u8>> {
    Ok(match format {
        Format::Json => {
            let mut clip = clip.clone();
            match (rig, &options.rest) {
                (Some((skeleton, motion)), _) => {
                    // A rig that cannot be recorded leaves the positions, which are the clip.
                    let _ = clip.set_rig(skeleton, motion);
                }
                (None, Some(rest)) if rest.len() == clip.joints.len() => clip.set_rest(rest),
                (None, _) => {}
            }
            clip.to_json().into_bytes()
        }
        Format::Bvh => match rig {
            Some((skeleton, motion)) => {
                bvh::write(skeleton, &bvh::motion_channels(skeleton, motion), motion)?.into_bytes()
            }
            None => clip_to_bvh(clip, options.rest.as_deref())?.into_bytes(),
        },
        Format::Glb => match rig {
            Some((skeleton, motion)) => gltf::write_glb(skeleton, motion)?,
            None => {
                let (skeleton, motion, _) = fitted(clip, options.rest.as_deref())?;
                gltf::write_glb(&skeleton, &motion)?
            }
        },
        Format::Npy => npy::encode(clip),
        Format::Csv => csv::encode(clip).into_bytes(),
        Format::Gif => render2d::gif(clip)?,
        Format::Png => {
            let every = options
                .sheet_every
                .unwrap_or_else(|| render2d::sheet_step(clip.frames(), 8));
            render2d::contact_sheet(clip, every)?
        }
    })
}

/// Writes a clip in the format its extension names, atomically; the frames written
/// (a loop's, when `options` ask for one).
pub fn write_clip(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<usize> {
    let (bytes, frames) = encoded(path, clip, options)?;
    write_atomic(path, &bytes)?;
    Ok(frames)
}
