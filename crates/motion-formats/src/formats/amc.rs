//! Acclaim AMC motion, read against its ASF skeleton (`formats::asf`), and the lookup
//! that finds an AMC file's ASF.
//!
//! A frame's local rotation of bone b is `C · M · C⁻¹`, with C the bone's ASF `axis`
//! and M composed from the AMC values in `dof` order, the first listed applied first
//! (`dof rx ry rz` gives `Rz · Ry · Rx`); that is the rotation of the joint at the
//! bone's start, as `Asf::skeleton` places it. Angles in degrees unless the ASF says
//! `angle rad` (or the AMC `:RADIANS`); translations in ASF length units.

use crate::error::ParseError;
use crate::formats::asf::{Asf, Dof, extrinsic};
use crate::formats::text::{self, show};
use crate::kinematics::Motion;
use crate::rotation;
use glam::{DQuat, DVec3};
use std::path::{Path, PathBuf};

/// Composes the rotation of dof values in their listed order, the first applied
/// first: `R_last · ... · R_first`.
fn dof_rotation(dofs: &[Dof], values: &[f64], degrees: bool) -> (DQuat, DVec3) {
    let mut q = DQuat::IDENTITY;
    let mut t = DVec3::ZERO;
    for (dof, &v) in dofs.iter().zip(values) {
        match dof {
            Dof::Rotate(a) => {
                let deg = if degrees { v } else { v.to_degrees() };
                q = rotation::axis_rotation(*a, deg) * q;
            }
            Dof::Translate(a) => t[a.index()] = v,
        }
    }
    (q, t)
}

/// The root's values hold rotations per axis; ASF `:root axis` says in which order
/// they compose (first letter applied first).
fn root_rotation(asf: &Asf, values: &[f64], degrees: bool) -> (DQuat, DVec3) {
    let mut angle = [0.0f64; 3];
    let mut t = DVec3::ZERO;
    for (dof, &v) in asf.root_order.iter().zip(values) {
        match dof {
            Dof::Rotate(a) => angle[a.index()] = if degrees { v } else { v.to_degrees() },
            Dof::Translate(a) => t[a.index()] = v,
        }
    }
    let ordered = [0, 1, 2].map(|k| angle[asf.root_axis_order[k].index()]);
    (extrinsic(&asf.root_axis_order, ordered), t)
}

/// A parsed AMC file: per frame, the raw values of each bone in ASF bone order.
pub fn read_amc(path: &Path, asf: &Asf) -> crate::error::Result<Motion> {
    let bytes = crate::fs::read_file(path)?;
    Ok(parse_amc(&bytes, path, asf, fps_from_name(path))?)
}

/// HDM05 and CMU put the frame rate at the end of the name: `..._120.amc`.
pub fn fps_from_name(path: &Path) -> f32 {
    path.file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.rsplit('_').next())
        .and_then(|s| s.parse::<f32>().ok())
        .filter(|f| (1.0..=1000.0).contains(f))
        .unwrap_or(120.0)
}

pub fn parse_amc(bytes: &[u8], path: &Path, asf: &Asf, fps: f32) -> Result<Motion, ParseError> {
    let err = |line: usize, msg: String| ParseError::new(path, Some(line), msg);
    let n = asf.bones.len();
    let skeleton = asf.skeleton();
    let mut degrees = asf.degrees;
    // Values of the frame being read, per bone; `None` until the bone's line is seen.
    let mut frame: Vec<Option<Vec<f64>>> = vec![None; n];
    let mut frame_start: Option<(usize, usize)> = None; // (frame number, line)
    let mut rotations = Vec::new();
    let mut translations = Vec::new();

    let mut finish = |frame: &mut Vec<Option<Vec<f64>>>,
                      number: usize,
                      line: usize,
                      degrees: bool|
     -> Result<(), ParseError> {
        for (b, bone) in asf.bones.iter().enumerate() {
            let values = match frame[b].take() {
                Some(v) => v,
                None if bone.dofs.is_empty() => Vec::new(),
                None => {
                    return Err(err(
                        line,
                        format!(
                            "frame {number} has no values for bone `{}` (truncated?)",
                            bone.name
                        ),
                    ));
                }
            };
            let (m, t) = if b == 0 {
                root_rotation(asf, &values, degrees)
            } else {
                dof_rotation(&bone.dofs, &values, degrees)
            };
            let local = (bone.axis * m * bone.axis.inverse()).normalize();
            rotations.push(rotation::to_f32(local));
            let translation = if b == 0 {
                asf.root_position + t * asf.length_scale
            } else {
                skeleton.joints[b].offset.as_dvec3() + t * asf.length_scale
            };
            translations.push(translation.as_vec3());
        }
        Ok(())
    };

    // The last line with anything on it: where a truncated last frame is reported.
    let mut last_line = 1;
    for (line, bytes) in text::lines(bytes) {
        let mut words = text::words(bytes);
        let Some(first) = words.next() else { continue };
        last_line = line;
        if first.starts_with(b"#") {
            continue;
        }
        if first.starts_with(b":") {
            match first.to_ascii_uppercase().as_slice() {
                b":DEGREES" => degrees = true,
                b":RADIANS" => degrees = false,
                _ => {}
            }
            continue;
        }
        if first.iter().all(u8::is_ascii_digit) {
            let number: usize = show(first)
                .parse()
                .map_err(|_| err(line, format!("bad frame number `{}`", show(first))))?;
            if let Some((prev, prev_line)) = frame_start {
                finish(&mut frame, prev, prev_line, degrees)?;
                if prev.checked_add(1) != Some(number) {
                    return Err(err(line, format!("frame {number} follows frame {prev}")));
                }
            }
            frame_start = Some((number, line));
            continue;
        }
        let name = show(first);
        let Some((number, _)) = frame_start else {
            return Err(err(
                line,
                format!("bone line `{name}` before the first frame number"),
            ));
        };
        let b = asf.bone_index(&name).ok_or_else(|| {
            err(
                line,
                format!(
                    "unknown bone `{name}` in frame {number}; the skeleton {} has no such bone",
                    asf.path.display()
                ),
            )
        })?;
        let values = words
            .map(|w| text::number(w, path, line))
            .collect::<Result<Vec<f64>, _>>()?;
        let expected = asf.bones[b].dofs.len();
        if values.len() != expected {
            return Err(err(
                line,
                format!(
                    "bone `{name}` has {} values, its dof list has {expected}",
                    values.len()
                ),
            ));
        }
        if frame[b].is_some() {
            return Err(err(
                line,
                format!("bone `{name}` appears twice in frame {number}"),
            ));
        }
        frame[b] = Some(values);
    }
    match frame_start {
        Some((number, _)) => finish(&mut frame, number, last_line, degrees)?,
        None => return Err(ParseError::new(path, None, "no frames in the file")),
    }
    Ok(Motion {
        fps,
        joints: n,
        rotations,
        translations,
    })
}

/// Finds the ASF skeleton of an AMC file: `HDM_<actor>.asf` for HDM05 names
/// (`HDM_<actor>_...amc`), `<subject>.asf` for CMU names (`<subject>_<take>.amc`),
/// looked for beside the file, in a `skeletons/` folder beside it, and in the same
/// places up to four folders above; or the only `.asf` beside the file.
pub fn find_skeleton(amc: &Path) -> Option<PathBuf> {
    let stem = amc.file_stem()?.to_string_lossy().into_owned();
    let parts: Vec<&str> = stem.split('_').collect();
    let mut names = Vec::new();
    if parts.len() >= 2 && parts[0].eq_ignore_ascii_case("HDM") {
        names.push(format!("HDM_{}.asf", parts[1]));
    }
    names.push(format!("{}.asf", parts[0]));
    let mut dir = amc.parent();
    for _ in 0..5 {
        let Some(d) = dir else { break };
        for name in &names {
            for candidate in [d.join(name), d.join("skeletons").join(name)] {
                if candidate.is_file() {
                    return Some(candidate);
                }
            }
        }
        dir = d.parent();
    }
    let beside = amc.parent()?;
    let asfs: Vec<PathBuf> = std::fs::read_dir(beside)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("asf")))
        .collect();
    (asfs.len() == 1).then(|| asfs[0].clone())
}
