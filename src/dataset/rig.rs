//! The rigid skeleton the rotation representation moves, and its features.
//!
//! The rig is the position subset ([`JointSubset`]) plus the joints between kept
//! joints that rotate in the data: without a clavicle the "bone" from the chest to a
//! shoulder stretches whenever the clavicle moves. Joints between kept ones that never
//! rotate (HDM05's hip joints) are folded: their offset and rotation go into their
//! child's. Leaf joints the subset drops (fingers, toes) are simply left out.
//!
//! Rotation feature frame (`3 + 6 R` for R rig joints):
//! `[root height, root dx, root dz, 6-D root rotation in the world, 6-D local
//! rotation of every other rig joint]`, the first three as in the position features
//! (`features::encode`), rotations in the continuous 6-D form
//! ([`rotation::to_6d`]). [`Rig::position_features`] is the forward kinematics back to
//! the subset's positions; the model's differentiable copy is `model::fk`.

use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::features::{self, JointSubset, TRAVEL};
use crate::kinematics::{Motion, forward_frame};
use crate::rotation;
use crate::skeleton::{Joint, Skeleton};

/// HDM05 / CMU joints between kept ones that rotate (the hip joints do not).
const CMU_PATH: [&str; 4] = ["lowerback", "upperneck", "lclavicle", "rclavicle"];
/// Bandai-Namco dataset 2.
const BANDAI_PATH: [&str; 2] = ["Shoulder_L", "Shoulder_R"];

/// Values of a rotation feature frame before the joints' 6-D blocks.
pub const ROOT_VALUES: usize = 3;

/// A rigid skeleton: joints, parents and rest offsets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    pub names: Vec<String>,
    /// Parent within the rig, -1 for the root; parents come before children.
    pub parents: Vec<i32>,
    /// Rest offset of each joint from its parent, metres, in the parent's frame; the
    /// root's is zero.
    pub offsets: Vec<[f32; 3]>,
    /// Where each joint of the position subset sits in the rig, the root first.
    pub subset: Vec<usize>,
}

impl Rig {
    /// Joints R.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Rotation feature size of one frame, `3 + 6 R`.
    pub fn dim(&self) -> usize {
        ROOT_VALUES + 6 * self.len()
    }

    /// Position feature size of one frame, `3 J` for the subset's J joints.
    pub fn position_dim(&self) -> usize {
        3 * self.subset.len()
    }

    /// What forward kinematics relies on, checked once where a rig is read from a file.
    pub fn check(&self) -> Result<(), String> {
        let n = self.len();
        let parents_ok = self.parents.len() == n
            && n > 0
            && self.parents[0] == -1
            && (self.parents.iter().enumerate().skip(1)).all(|(j, &p)| p >= 0 && p < j as i32);
        if !parents_ok {
            return Err(
                "the rig's parents do not form a skeleton rooted at its first joint".into(),
            );
        }
        if self.offsets.len() != n || self.offsets.iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!(
                "the rig has {} usable offsets for {n} joints",
                self.offsets.len()
            ));
        }
        if self.subset.first() != Some(&0) || self.subset.iter().any(|&j| j >= n) {
            return Err("the rig's subset does not start at its root".into());
        }
        Ok(())
    }

    /// The world rotations of the joints `needed` marks (each with its ancestors
    /// marked too) for one feature frame, into `rot`: the same values as
    /// [`pose`](Self::pose)'s; other joints' entries are left as they are.
    pub fn world_rotations(&self, frame: &[f32], rot: &mut [Mat3], needed: &[bool]) {
        let block = |j: usize| {
            let s = &frame[ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6];
            rotation::from_6d([s[0], s[1], s[2], s[3], s[4], s[5]])
        };
        rot[0] = block(0);
        for j in (1..self.len()).filter(|&j| needed[j]) {
            rot[j] = rot[self.parents[j] as usize] * block(j);
        }
    }

    /// Every joint's world rotation and position (root at `(0, height, 0)`) for one
    /// feature frame, into `rot` and `pos` (R each).
    pub fn pose(&self, frame: &[f32], rot: &mut [Mat3], pos: &mut [Vec3]) {
        let block = |j: usize| {
            let s = &frame[ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6];
            rotation::from_6d([s[0], s[1], s[2], s[3], s[4], s[5]])
        };
        rot[0] = block(0);
        for j in 1..self.len() {
            rot[j] = rot[self.parents[j] as usize] * block(j);
        }
        self.positions(frame, rot, pos);
    }

    /// Every joint's position (root at `(0, height, 0)`) for one feature frame whose
    /// joints' world rotations are `rot`, into `pos` (R each).
    pub fn positions(&self, frame: &[f32], rot: &[Mat3], pos: &mut [Vec3]) {
        pos[0] = Vec3::new(0.0, frame[0], 0.0);
        for j in 1..self.len() {
            let p = self.parents[j] as usize;
            pos[j] = pos[p] + rot[p] * Vec3::from_array(self.offsets[j]);
        }
    }

    /// One frame's position features ([`position_dim`](Self::position_dim) values,
    /// `features::encode`'s layout) from its rotation features and its joints'
    /// positions, into `out`.
    pub fn write_position_features(&self, frame: &[f32], pos: &[Vec3], out: &mut [f32]) {
        out[..ROOT_VALUES].copy_from_slice(&frame[..ROOT_VALUES]);
        for (k, &j) in self.subset[1..].iter().enumerate() {
            let at = ROOT_VALUES + 3 * k;
            out[at..at + 3].copy_from_slice(&(pos[j] - pos[0]).to_array());
        }
    }

    /// Position features (`features::encode`'s layout) of `frames * dim()` rotation
    /// features: the forward kinematics the sampler and the tests use.
    pub fn position_features(&self, features: &[f32]) -> Vec<f32> {
        let (dim, n) = (self.dim(), self.len());
        let mut rot = vec![Mat3::IDENTITY; n];
        let mut pos = vec![Vec3::ZERO; n];
        let position_dim = self.position_dim();
        let mut out = vec![0.0; features.len() / dim * position_dim];
        for (frame, out) in features
            .chunks_exact(dim)
            .zip(out.chunks_exact_mut(position_dim))
        {
            self.pose(frame, &mut rot, &mut pos);
            self.write_position_features(frame, &pos, out);
        }
        out
    }

    /// The rig as a skeleton (root offset zero, no end sites).
    pub fn skeleton(&self) -> Skeleton {
        let joints = (self.names.iter().zip(&self.parents).zip(&self.offsets))
            .map(|((name, &parent), offset)| {
                Joint::new(
                    name,
                    (parent >= 0).then_some(parent as usize),
                    Vec3::from_array(*offset),
                )
            })
            .collect();
        Skeleton { joints }
    }

    /// `frames * dim()` rotation features as joint rotations on [`Rig::skeleton`]: the
    /// root starts at the ground's origin and moves by the features' travel (as
    /// `features::decode` places it), every joint turns by its feature rotation.
    pub fn motion(&self, features: &[f32], fps: f32) -> (Skeleton, Motion) {
        let n = self.len();
        let frames = features.len() / self.dim();
        let mut rotations = Vec::with_capacity(frames * n);
        let mut translations = Vec::with_capacity(frames * n);
        let (mut x, mut z) = (0.0f32, 0.0f32);
        for frame in features.chunks_exact(self.dim()) {
            for j in 0..n {
                let s = &frame[ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6];
                let m = rotation::from_6d([s[0], s[1], s[2], s[3], s[4], s[5]]);
                rotations.push(Quat::from_mat3(&m).normalize());
            }
            translations.push(Vec3::new(x, frame[0], z));
            translations.extend(self.offsets[1..].iter().map(|o| Vec3::from_array(*o)));
            x += frame[TRAVEL[0]];
            z += frame[TRAVEL[1]];
        }
        let motion = Motion {
            fps,
            joints: n,
            rotations,
            translations,
        };
        (self.skeleton(), motion)
    }
}

/// How a source skeleton maps onto its rig: the skeleton index of each rig joint and
/// the folded joints between it and its rig parent.
#[derive(Debug, Clone)]
pub struct RigMap {
    names: Vec<String>,
    parents: Vec<i32>,
    subset: Vec<usize>,
    /// Skeleton index of each rig joint.
    joints: Vec<usize>,
    /// Skeleton indices of the folded joints above each rig joint, top down.
    folded: Vec<Vec<usize>>,
}

impl RigMap {
    /// The rig of a skeleton and its position subset.
    pub fn new(skeleton: &Skeleton, subset: &JointSubset) -> Result<Self, String> {
        let root = subset.indices[0];
        let known: &[&str] = if subset.names.iter().any(|n| n == "lfemur") {
            &CMU_PATH
        } else if subset.names.iter().any(|n| n == "UpperLeg_L") {
            &BANDAI_PATH
        } else {
            &[]
        };
        // Rig joints: the subset and the rotating joints on the way up from each kept
        // joint to the nearest kept ancestor (every such joint, for unknown skeletons).
        let mut in_rig = vec![false; skeleton.len()];
        for &k in &subset.indices {
            in_rig[k] = true;
        }
        for &k in &subset.indices[1..] {
            let mut a = skeleton.joints[k].parent;
            while let Some(p) = a {
                if subset.indices.contains(&p) {
                    break;
                }
                if known.is_empty() || known.contains(&skeleton.joints[p].name.as_str()) {
                    in_rig[p] = true;
                }
                a = skeleton.joints[p].parent;
            }
            if a.is_none() {
                return Err(format!(
                    "joint `{}` is not below the root `{}`",
                    skeleton.joints[k].name, skeleton.joints[root].name
                ));
            }
        }
        // Skeleton order keeps parents before children; the root is the smallest.
        let joints: Vec<usize> = (0..skeleton.len()).filter(|&j| in_rig[j]).collect();
        if joints[0] != root {
            return Err(format!(
                "joint `{}` comes before the root `{}`",
                skeleton.joints[joints[0]].name, skeleton.joints[root].name
            ));
        }
        let mut parents = vec![-1];
        let mut folded = vec![Vec::new()];
        for &j in &joints[1..] {
            let mut chain = Vec::new();
            let mut a = skeleton.joints[j].parent;
            while let Some(p) = a {
                if in_rig[p] {
                    break;
                }
                chain.push(p);
                a = skeleton.joints[p].parent;
            }
            let p = a.ok_or_else(|| {
                format!("joint `{}` is not below the root", skeleton.joints[j].name)
            })?;
            chain.reverse();
            parents.push(joints.iter().position(|&r| r == p).expect("rig parent") as i32);
            folded.push(chain);
        }
        let subset_in_rig = subset
            .indices
            .iter()
            .map(|k| {
                joints
                    .iter()
                    .position(|r| r == k)
                    .expect("subset joints are in the rig")
            })
            .collect();
        Ok(Self {
            names: joints
                .iter()
                .map(|&j| skeleton.joints[j].name.clone())
                .collect(),
            parents,
            subset: subset_in_rig,
            joints,
            folded,
        })
    }

    /// The rig with this clip's bone offsets (read on its first frame).
    pub fn rig(&self, motion: &Motion) -> Rig {
        let offsets = (0..self.joints.len())
            .map(|r| {
                if r == 0 || motion.frames() == 0 {
                    return [0.0; 3];
                }
                self.folded_transform(motion, 0, r).1.to_array()
            })
            .collect();
        Rig {
            names: self.names.clone(),
            parents: self.parents.clone(),
            offsets,
            subset: self.subset.clone(),
        }
    }

    /// The folded joints' rotation product above rig joint `r` on frame `f`, and the
    /// offset from the rig parent to `r` in the parent's frame.
    fn folded_transform(&self, motion: &Motion, f: usize, r: usize) -> (Quat, Vec3) {
        let (rots, trans) = (motion.frame_rotations(f), motion.frame_translations(f));
        let mut rot = Quat::IDENTITY;
        let mut off = Vec3::ZERO;
        for &b in &self.folded[r] {
            off += rot * trans[b];
            rot = (rot * rots[b]).normalize();
        }
        (rot, off + rot * trans[self.joints[r]])
    }

    /// Rotation features of a clip (see the module doc), resampled from the clip's
    /// rate to `fps` as `features::resample` resamples positions: the root's position
    /// linearly, rotations by slerp.
    pub fn encode(&self, skeleton: &Skeleton, motion: &Motion, fps: f32) -> Vec<f32> {
        let (n, r) = (skeleton.len(), self.joints.len());
        let frames = motion.frames();
        let mut world = vec![Vec3::ZERO; n];
        let mut world_rot = vec![Quat::IDENTITY; n];
        let mut roots = Vec::with_capacity(frames);
        let mut rots = Vec::with_capacity(frames * r);
        for f in 0..frames {
            let (local, trans) = (motion.frame_rotations(f), motion.frame_translations(f));
            forward_frame(skeleton, local, trans, &mut world, &mut world_rot);
            roots.push(world[self.joints[0]]);
            rots.push(world_rot[self.joints[0]]);
            for k in 1..r {
                let (above, _) = self.folded_transform(motion, f, k);
                rots.push((above * local[self.joints[k]]).normalize());
            }
        }
        let (roots, rots) = resample(&roots, &rots, r, motion.fps, fps);
        let frames = roots.len();
        let mut out = Vec::with_capacity(frames * (ROOT_VALUES + 6 * r));
        for f in 0..frames {
            let travel = if frames < 2 {
                Vec3::ZERO
            } else if f + 1 < frames {
                roots[f + 1] - roots[f]
            } else {
                roots[f] - roots[f - 1]
            };
            out.extend([roots[f].y, travel.x, travel.z]);
            for q in &rots[f * r..(f + 1) * r] {
                out.extend(rotation::to_6d(*q));
            }
        }
        out
    }
}

/// Root positions and `joints` rotations per frame, from `from` to `to` frames per
/// second on [`features::resample_grid`]: positions linearly, rotations by slerp.
fn resample(
    roots: &[Vec3],
    rots: &[Quat],
    joints: usize,
    from: f32,
    to: f32,
) -> (Vec<Vec3>, Vec<Quat>) {
    let Some(grid) = features::resample_grid(roots.len(), from, to) else {
        return (roots.to_vec(), rots.to_vec());
    };
    let mut out_roots = Vec::with_capacity(grid.len());
    let mut out_rots = Vec::with_capacity(grid.len() * joints);
    for (i, next, w) in grid {
        out_roots.push(roots[i].lerp(roots[next], w));
        for j in 0..joints {
            let (a, b) = (rots[i * joints + j], rots[next * joints + j]);
            out_rots.push(if w == 0.0 { a } else { a.slerp(b, w) });
        }
    }
    (out_roots, out_rots)
}

/// The mean of several clips' rigs (the same joints, each actor's bone offsets): the
/// one skeleton a model generates on.
pub fn mean_rig<'a>(rigs: impl IntoIterator<Item = &'a Rig>) -> Option<Rig> {
    let mut iter = rigs.into_iter();
    let first = iter.next()?.clone();
    let mut sum: Vec<glam::DVec3> = first
        .offsets
        .iter()
        .map(|o| Vec3::from_array(*o).as_dvec3())
        .collect();
    let mut count = 1.0;
    for rig in iter {
        for (s, o) in sum.iter_mut().zip(&rig.offsets) {
            *s += Vec3::from_array(*o).as_dvec3();
        }
        count += 1.0;
    }
    Some(Rig {
        offsets: sum
            .iter()
            .map(|s| (*s / count).as_vec3().to_array())
            .collect(),
        ..first
    })
}
