//! Mixing actions by body part: the legs walk while the right arm waves.
//!
//! A soft class vector gives the average of two actions, not both at once. Here each
//! distinct mixture (the whole body's, and each part's that has its own) makes a clip
//! with the same seed and length, and each joint of the rig takes its local rotation
//! from its part's clip; the root (height, travel, heading) comes with the legs. The
//! result is put together by forward kinematics on the rig, so bones stay rigid and
//! the joints where parts meet (a shoulder on the chest) stay attached.
//!
//! A part's first joint below the root (the lowest spine joint, an arm's upper arm;
//! the legs' first joint is the root itself, which brings the heading) is the
//! exception: it keeps its own clip's orientation relative to the body's heading, not
//! relative to its parent, as game engines' "mesh-space" layered blends do. Copied
//! locally, an arm that waves above the head on an upright torso would point forward
//! when the body's clip bends over or sways its chest; this way the arm moves as it
//! does in its own clip, turned to face where the body faces. An arm's shoulder girdle
//! (a clavicle, Bandai's `Shoulder_*`) sits on the chest, so it keeps its rotation
//! relative to the chest and the turn is taken at the shoulder, the ball joint below
//! it: held in the world's axes, the girdle stuck out of a chest that leant or lay,
//! and shrugged to and fro on a walking one.

use std::ops::Range;
use std::sync::Arc;

use glam::{Mat3, Quat, Vec3};
use rayon::prelude::*;

use super::{Decoded, SampleOutput, Sampler, Timeline};
use crate::dataset::parts::BodyPart;
use crate::dataset::rig::{ROOT_VALUES, Rig};
use crate::model::ModelError;
use crate::rotation;

/// The clips a part mix was last made of (the body's and each part's), for
/// [`Sampler::sample_parts_cached`]: a slider drag moves one mixture, so only that
/// clip need be made again. One cache serves one sampler: the clips are its weights'.
#[derive(Debug, Clone, Default)]
pub struct ClipCache {
    clips: Vec<(ClipRequest, Arc<SampleOutput>)>,
}

/// What one clip of a part mix is made from.
#[derive(Debug, Clone, PartialEq)]
struct ClipRequest {
    timeline: Timeline,
    /// The columns decoded.
    decoded: Decoded,
    frames: usize,
    fps: f32,
    seed: u64,
}

impl Sampler {
    /// A clip of `frames` frames at `fps` in which the `parts` named follow their own
    /// class mixtures and the rest of the body follows `body` (one mixture, or keys
    /// over time). Needs a model that decodes joint rotations; with no parts this is
    /// [`sample_timeline`](Self::sample_timeline).
    pub fn sample_parts(
        &self,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        fps: f32,
        seed: u64,
    ) -> Result<SampleOutput, ModelError> {
        let mut cache = ClipCache::default();
        self.sample_parts_cached(body, parts, frames, fps, seed, &mut cache)
    }

    /// [`sample_parts`](Self::sample_parts), taking from `cache` the clips whose
    /// mixture, length, rate and seed have not changed since the call that filled it
    /// (the same bit for bit: a clip depends on nothing else), and leaving this call's
    /// clips there.
    pub fn sample_parts_cached(
        &self,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        fps: f32,
        seed: u64,
        cache: &mut ClipCache,
    ) -> Result<SampleOutput, ModelError> {
        if parts.is_empty() {
            return self.sample_timeline(body, frames, fps, seed);
        }
        let Some(info) = self
            .data
            .rotations
            .as_ref()
            .filter(|_| self.model.rotations)
        else {
            return Err(ModelError::Sample(
                "mixing by body part needs a model that decodes joint rotations; this one \
                 decodes positions"
                    .into(),
            ));
        };
        for (k, (part, _)) in parts.iter().enumerate() {
            if parts[..k].iter().any(|(p, _)| p == part) {
                return Err(ModelError::Sample(format!(
                    "the part `{part}` is given twice"
                )));
            }
        }
        let rig = &info.rig;
        let joint_parts = BodyPart::of_joints(&rig.names, &rig.parents);
        // Each joint's source: its part's clip, or the body's (`None`).
        let mut source: Vec<Option<usize>> = vec![None; rig.len()];
        for (k, (part, _)) in parts.iter().enumerate() {
            for j in (0..rig.len()).filter(|&j| joint_parts[j] == *part) {
                source[j] = Some(k);
            }
        }
        let turned = turned_joints(rig, &source);
        // Of the part clips' world rotations, `compose_frame` reads the root's (the
        // heading) and the turned joints'; those and their ancestors are made.
        let mut needed: Vec<bool> = (0..rig.len()).map(|j| j == 0 || turned[j]).collect();
        for j in (1..rig.len()).rev() {
            if needed[j] {
                needed[rig.parents[j] as usize] = true;
            }
        }
        // The body's clip is decoded whole; a part's, at the joints read from it: its
        // own and those whose world rotations are made (with the root's values).
        let mut requests = vec![(self.checked(body, frames, fps)?, Decoded::Rotations(None))];
        for (k, (_, mix)) in parts.iter().enumerate() {
            let read: Vec<bool> = (0..rig.len())
                .map(|j| needed[j] || source[j] == Some(k))
                .collect();
            let columns = Decoded::Rotations(Some(joint_columns(&read)));
            requests.push((Timeline::constant(self.normalise_mix(mix)?), columns));
        }
        let made = self.clips_of(requests, frames, fps, seed, cache)?;
        let (body, part_clips) = (&made[0], &made[1..]);
        let mut rotations = rotations_of(body).to_vec();
        let own: Vec<(BodyPart, Vec<f32>)> = (parts.iter().zip(part_clips))
            .map(|((part, _), clip)| (*part, clip.mix.clone()))
            .collect();
        let clips: Vec<&[f32]> = part_clips.iter().map(|c| rotations_of(c)).collect();
        let dim = rig.dim();
        // Frames are put together and posed independently: a share of them a core.
        let position_dim = rig.position_dim();
        let facing = Facing::of(rig);
        let sources = Sources {
            of_joint: &source,
            turned: &turned,
        };
        let mut features = vec![0.0; frames * position_dim];
        let share = frames.div_ceil(rayon::current_num_threads()).max(1);
        (rotations.par_chunks_mut(share * dim))
            .zip(features.par_chunks_mut(share * position_dim))
            .enumerate()
            .for_each(|(c, (ours, positions))| {
                let mut theirs = vec![vec![Mat3::IDENTITY; rig.len()]; clips.len()];
                let mut world = vec![Mat3::IDENTITY; rig.len()];
                let mut pos = vec![Vec3::ZERO; rig.len()];
                let pairs =
                    (ours.chunks_exact_mut(dim)).zip(positions.chunks_exact_mut(position_dim));
                for (i, (ours, positions)) in pairs.enumerate() {
                    let f = (c * share + i) * dim;
                    for (world, clip) in theirs.iter_mut().zip(&clips) {
                        rig.world_rotations(&clip[f..f + dim], world, &needed);
                    }
                    let frame_of = |k: usize| &clips[k][f..f + dim];
                    compose_frame(rig, &facing, ours, &sources, &theirs, frame_of, &mut world);
                    // `world` is every joint's world rotation now: the pose's.
                    rig.positions(ours, &world, &mut pos);
                    rig.write_position_features(ours, &pos, positions);
                }
            });
        Ok(SampleOutput {
            frames: body.frames,
            fps: body.fps,
            features,
            latent: body.latent.clone(),
            rotations: Some(rotations),
            mix: body.mix.clone(),
            parts: own,
            timeline: body.timeline.clone(),
            seed: body.seed,
        })
    }
}

impl Sampler {
    /// One clip for each of the `timelines` (checked), decoded as each asks, from
    /// `cache` where it has the clip, made otherwise; `cache` then holds these clips.
    fn clips_of(
        &self,
        timelines: Vec<(Timeline, Decoded)>,
        frames: usize,
        fps: f32,
        seed: u64,
        cache: &mut ClipCache,
    ) -> Result<Vec<Arc<SampleOutput>>, ModelError> {
        let requests: Vec<ClipRequest> = (timelines.into_iter())
            .map(|(timeline, decoded)| ClipRequest {
                timeline,
                decoded,
                frames,
                fps,
                seed,
            })
            .collect();
        let cached = |r: &ClipRequest| cache.clips.iter().find(|(c, _)| c == r);
        let missing: Vec<(Timeline, Decoded)> = (requests.iter())
            .filter(|r| cached(r).is_none())
            .map(|r| (r.timeline.clone(), r.decoded.clone()))
            .collect();
        let mut made = match self.fast {
            // Their LSTMs stepped together; their own poses are not needed.
            Some(_) if !missing.is_empty() => self.latent_clips(&missing, frames, fps, seed)?,
            _ => (missing.iter())
                .map(|(t, _)| self.sample_timeline(t, frames, fps, seed))
                .collect::<Result<_, _>>()?,
        }
        .into_iter();
        let clips: Vec<Arc<SampleOutput>> = (requests.iter())
            .map(|r| match cached(r) {
                Some((_, clip)) => Arc::clone(clip),
                None => Arc::new(made.next().expect("a clip made for each one missing")),
            })
            .collect();
        cache.clips = requests.into_iter().zip(clips.iter().cloned()).collect();
        Ok(clips)
    }
}

/// The rotation feature columns of the joints `read` marks, with the root's values,
/// as contiguous ranges (in a rig's hierarchy order a part's joints are one).
fn joint_columns(read: &[bool]) -> Vec<Range<usize>> {
    let mut ranges = vec![Range {
        start: 0,
        end: ROOT_VALUES,
    }];
    for j in (0..read.len()).filter(|&j| read[j]) {
        let block = ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6;
        match ranges.last_mut() {
            Some(last) if last.end == block.start => last.end = block.end,
            _ => ranges.push(block),
        }
    }
    ranges
}

/// A clip's rotation features: every clip of a part mix has them.
fn rotations_of(clip: &SampleOutput) -> &[f32] {
    clip.rotations.as_deref().expect("a rotation model's clip")
}

/// Where each joint of a part mix takes its rotation from.
struct Sources<'a> {
    /// The part clip of each joint, or the body's (`None`).
    of_joint: &'a [Option<usize>],
    /// The joints that take their clip's world rotation, turned to the body's heading
    /// ([`turned_joints`]).
    turned: &'a [bool],
}

/// The joints of a part mix that keep their own clip's orientation relative to the
/// body's heading: each part's first joint, or for a shoulder girdle (a first joint
/// named as a clavicle or shoulder whose one child in the part is an upper arm) that
/// child.
fn turned_joints(rig: &Rig, source: &[Option<usize>]) -> Vec<bool> {
    let mut turned = vec![false; rig.len()];
    for j in 1..rig.len() {
        if source[j].is_none() || source[rig.parents[j] as usize] == source[j] {
            continue;
        }
        let children: Vec<usize> = (j + 1..rig.len())
            .filter(|&c| rig.parents[c] as usize == j && source[c] == source[j])
            .collect();
        match children[..] {
            [arm] if is_girdle(&rig.names[j]) && is_upper_arm(&rig.names[arm]) => {
                turned[arm] = true
            }
            _ => turned[j] = true,
        }
    }
    turned
}

/// A shoulder girdle's name: `lclavicle`, `Shoulder_L`, `LeftShoulder`, `l_collar`.
fn is_girdle(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    ["clavicle", "collar", "shoulder"]
        .iter()
        .any(|w| lower.contains(w))
}

/// An upper arm's name: `lhumerus`, `UpperArm_L`, `LeftArm` (not a forearm's).
fn is_upper_arm(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    lower.contains("humerus")
        || (lower.contains("arm") && !lower.contains("fore") && !lower.contains("lower"))
}

/// One frame of a part mix, in place over the body's rotation features `ours`: each
/// joint whose source names a part clip takes that clip's local rotation (`frame_of`
/// its features, `theirs` its joints' world rotations), except the turned joints,
/// which take their clip's world rotation turned from that clip's heading to the
/// body's (`facing`, the rig's). The root follows its own source like any joint, with
/// its height and travel. `world` (one a rig joint) is scratch for the result's world
/// rotations.
fn compose_frame<'a>(
    rig: &Rig,
    facing: &Facing,
    ours: &mut [f32],
    sources: &Sources,
    theirs: &[Vec<Mat3>],
    frame_of: impl Fn(usize) -> &'a [f32],
    world: &mut [Mat3],
) {
    let block = |j: usize| ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6;
    let source = sources.of_joint;
    if let Some(k) = source[0] {
        ours[..ROOT_VALUES].copy_from_slice(&frame_of(k)[..ROOT_VALUES]);
        ours[block(0)].copy_from_slice(&frame_of(k)[block(0)]);
    }
    let six = |frame: &[f32], j: usize| {
        let s = &frame[block(j)];
        rotation::from_6d([s[0], s[1], s[2], s[3], s[4], s[5]])
    };
    world[0] = six(ours, 0);
    let body_heading = facing.heading(world[0]);
    for j in 1..rig.len() {
        let p = rig.parents[j] as usize;
        if let Some(k) = source[j] {
            if !sources.turned[j] {
                ours[block(j)].copy_from_slice(&frame_of(k)[block(j)]);
            } else {
                let turn = Mat3::from_quat(body_heading * facing.heading(theirs[k][0]).inverse());
                let local = world[p].transpose() * turn * theirs[k][j];
                ours[block(j)].copy_from_slice(&rotation::matrix_to_6d(local));
            }
        }
        world[j] = world[p] * six(ours, j);
    }
}

/// Where a body faces, in the root's own axes: `left`, the line from its right hip to
/// its left, and `forward`, square to that line and to the spine. Taken from the
/// rig's rest offsets, as data sets' roots turn their axes every way (HDM05's X runs
/// hip to hip, Bandai's up the spine).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Facing {
    forward: Vec3,
    left: Vec3,
}

impl Facing {
    /// From the root's hips and its other child (the spine); the root's Z and X where
    /// the rig names no hips.
    fn of(rig: &Rig) -> Self {
        let hips = crate::skeleton::hips(&rig.names, &rig.parents);
        let spine = (1..rig.len())
            .find(|&j| rig.parents[j] == 0 && hips.is_none_or(|(l, r)| j != l && j != r));
        let from_rig = || {
            let (l, r) = hips?;
            let left = (Vec3::from(rig.offsets[l]) - Vec3::from(rig.offsets[r])).try_normalize()?;
            let up = Vec3::from(rig.offsets[spine?]);
            let up = (up - left * up.dot(left)).try_normalize()?;
            // A body facing +Z with Y up has its left at +X: forward = left x up.
            Some(Facing {
                forward: left.cross(up),
                left,
            })
        };
        from_rig().unwrap_or(Facing {
            forward: Vec3::Z,
            left: Vec3::X,
        })
    }

    /// The turn about the vertical (Y) that faces the way a root of world rotation `r`
    /// faces, over the ground: the way `forward` points and the way `left` turned a
    /// quarter points, summed, so each counts as much as it lies level. Forward alone
    /// would do for a body upright, but where it nears the vertical (a body lying on
    /// its back, bent double) its bearing over the ground is noise: in a generated
    /// HDM05 lieDownFloor clip it swung through 150 degrees while the hips' line held
    /// within 10, and arms turned by it spun. The hips' line alone fails the same way
    /// for a body lying on its side.
    fn heading(&self, r: Mat3) -> Quat {
        let (f, l) = (r * self.forward, r * self.left);
        // Left turned a quarter about Y points where forward does on a body upright.
        let (ahead_x, ahead_z) = (f.x - l.z, f.z + l.x);
        Quat::from_rotation_y(ahead_x.atan2(ahead_z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_2;

    #[test]
    fn the_columns_of_the_joints_read_are_the_root_values_and_their_blocks_merged() {
        let read = [true, false, true, true, false, true];
        let r = ROOT_VALUES;
        assert_eq!(
            joint_columns(&read),
            vec![0..r + 6, r + 12..r + 24, r + 30..r + 36]
        );
        assert_eq!(joint_columns(&[true]), vec![0..r + 6]);
    }

    #[test]
    fn an_arm_turns_at_its_shoulder_below_its_girdle_and_other_parts_at_their_first_joint() {
        let rig = |names: &[&str], parents: &[i32]| Rig {
            names: names.iter().map(|n| n.to_string()).collect(),
            parents: parents.to_vec(),
            offsets: vec![[0.0; 3]; names.len()],
            subset: (0..names.len()).collect(),
        };
        // HDM05's and Bandai's arms hang from a girdle; the right arm follows clip 0,
        // the torso clip 1, the rest the body.
        let hdm05 = rig(
            &[
                "root",
                "lowerback",
                "thorax",
                "rclavicle",
                "rhumerus",
                "rradius",
            ],
            &[-1, 0, 1, 2, 3, 4],
        );
        let source = [None, Some(1), Some(1), Some(0), Some(0), Some(0)];
        let turned = [false, true, false, false, true, false];
        assert_eq!(turned_joints(&hdm05, &source), turned);
        let bandai = rig(
            &[
                "Hips",
                "Spine",
                "Chest",
                "Shoulder_R",
                "UpperArm_R",
                "LowerArm_R",
            ],
            &[-1, 0, 1, 2, 3, 4],
        );
        assert_eq!(turned_joints(&bandai, &source), turned);
        // An arm with no girdle turns at its first joint, a shoulder named so or not.
        for first in ["RightShoulder", "RightArm"] {
            let bare = rig(&["Hips", "Chest", first, "RightForeArm"], &[-1, 0, 1, 2]);
            let source = [None, None, Some(0), Some(0)];
            assert_eq!(
                turned_joints(&bare, &source),
                [false, false, true, false],
                "{first}"
            );
        }
    }

    /// HDM05's root axes: X from the right hip to the left, Y up, Z forward.
    const HIPS_ALONG_X: Facing = Facing {
        forward: Vec3::Z,
        left: Vec3::X,
    };

    #[test]
    fn the_heading_is_the_turn_about_the_vertical_alone() {
        let heading = |r: Quat| HIPS_ALONG_X.heading(Mat3::from_quat(r));
        for yaw in [-2.5f32, -0.3, 0.0, 1.0, 3.0] {
            let turn = Quat::from_rotation_y(yaw);
            // A pelvis tipped forward, or rolled, still faces the same way.
            let tipped = turn * Quat::from_rotation_x(0.6);
            let rolled = turn * Quat::from_rotation_z(-0.4);
            for r in [turn, tipped, rolled] {
                assert!(heading(r).angle_between(turn) < 1e-4, "yaw {yaw}");
            }
            // Both at once, near enough.
            let both = turn * Quat::from_rotation_x(0.6) * Quat::from_rotation_z(-0.4);
            assert!(heading(both).angle_between(turn) < 0.15);
        }
    }

    #[test]
    fn a_body_lying_on_its_back_faces_the_way_its_hips_do() {
        let heading = |r: Quat| HIPS_ALONG_X.heading(Mat3::from_quat(r));
        // Lying face up, forward a few degrees off the vertical, wobbling every way:
        // its bearing over the ground goes round the compass, the hips' line holds.
        let lying = Quat::from_rotation_y(0.7) * Quat::from_rotation_x(-FRAC_PI_2);
        for k in 0..12 {
            let wobble_axis = Vec3::new((k as f32).cos(), 0.0, (k as f32).sin());
            let h = heading(Quat::from_axis_angle(wobble_axis, 0.1) * lying);
            let off = h.angle_between(Quat::from_rotation_y(0.7));
            assert!(off < 0.12, "wobble {k}: {off}");
        }
        // Lying on the side (the hips' line vertical): forward tells.
        let side = Quat::from_rotation_y(-1.2) * Quat::from_rotation_z(FRAC_PI_2);
        assert!(heading(side).angle_between(Quat::from_rotation_y(-1.2)) < 1e-3);
    }

    #[test]
    fn the_facing_comes_from_the_rigs_hips_and_spine_whatever_the_roots_axes() {
        // A root whose X runs up the spine and whose hips sit along Z (Bandai's axes).
        let rig = Rig {
            names: ["Hips", "Spine", "LeftUpLeg", "RightUpLeg"]
                .map(String::from)
                .to_vec(),
            parents: vec![-1, 0, 0, 0],
            offsets: vec![
                [0.0; 3],
                [0.1, 0.0, 0.0],
                [0.0, -0.02, 0.09],
                [0.0, -0.02, -0.09],
            ],
            subset: vec![0, 1, 2, 3],
        };
        let facing = Facing::of(&rig);
        assert!(facing.left.abs_diff_eq(Vec3::Z, 1e-6), "{facing:?}");
        // Stood upright (local X onto world Y) facing yaw 0.4, then bent 80 degrees
        // forward about the hips' line: the heading stays.
        let upright = Quat::from_rotation_y(0.4) * Quat::from_rotation_arc(Vec3::X, Vec3::Y);
        let h = facing.heading(Mat3::from_quat(upright));
        let bent = upright * Quat::from_axis_angle(facing.left, 80f32.to_radians());
        let hb = facing.heading(Mat3::from_quat(bent));
        assert!(h.angle_between(hb) < 1e-4, "{h:?} {hb:?}");
        // Turning the body turns its heading by as much.
        let turned = Quat::from_rotation_y(1.1) * bent;
        let ht = facing.heading(Mat3::from_quat(turned));
        assert!((ht * hb.inverse()).angle_between(Quat::from_rotation_y(1.1)) < 1e-4);
        // No hips named: the root's own Z and X.
        let plain = Rig {
            names: ["a", "b"].map(String::from).to_vec(),
            parents: vec![-1, 0],
            offsets: vec![[0.0; 3], [0.0, 1.0, 0.0]],
            subset: vec![0, 1],
        };
        assert_eq!(Facing::of(&plain), HIPS_ALONG_X);
    }
}
