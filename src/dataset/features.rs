//! From world positions to the pose features the model learns, and back.
//!
//! Choices, and why:
//! - **Joint subset.** Minor joints (fingers, thumbs, toes, clavicles, dummy roots)
//!   carry little of an action and much noise, so, as the paper drops minor joints,
//!   both known skeletons keep the same 17 body points: pelvis, hips, knees, ankles,
//!   spine, chest, neck, head, shoulders, elbows, wrists. Other skeletons keep every
//!   joint whose name does not look like a finger, thumb, toe or end.
//! - **Root-relative with root motion.** Feature frame (D = 3·J):
//!   `[root height, root dx, root dz, (joint - root) xyz for each other joint]`.
//!   dx, dz is the root's travel over the ground to the next frame (metres per
//!   frame; the last frame repeats the one before), so walking and jogging travel
//!   when decoded, while a clip's start position and heading-free pose stay apart.
//! - **Resampling** is linear interpolation of positions at the target rate.

use crate::skeleton::Skeleton;
use glam::Vec3;

/// HDM05 / CMU bone names: each joint sits at its bone's start (see `formats::asf`).
const CMU_SUBSET: [&str; 17] = [
    "root",
    "lfemur",
    "ltibia",
    "lfoot",
    "rfemur",
    "rtibia",
    "rfoot",
    "upperback",
    "thorax",
    "lowerneck",
    "head",
    "lhumerus",
    "lradius",
    "lwrist",
    "rhumerus",
    "rradius",
    "rwrist",
];

/// Bandai-Namco dataset 2.
const BANDAI_SUBSET: [&str; 17] = [
    "Hips",
    "UpperLeg_L",
    "LowerLeg_L",
    "Foot_L",
    "UpperLeg_R",
    "LowerLeg_R",
    "Foot_R",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "UpperArm_L",
    "LowerArm_L",
    "Hand_L",
    "UpperArm_R",
    "LowerArm_R",
    "Hand_R",
];

const MINOR: [&str; 12] = [
    "finger", "thumb", "toe", "index", "middle", "ring", "pinky", "end", "site", "nub", "hand_end",
    "head_end",
];

/// The joints kept for learning: indices into the source skeleton, the root first.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSubset {
    pub indices: Vec<usize>,
    pub names: Vec<String>,
    /// Parent within the subset (the nearest kept ancestor), -1 for the root.
    pub parents: Vec<i32>,
}

impl JointSubset {
    /// The fixed subset for a skeleton: by name for the known skeletons, by rule for
    /// others. Errors when a named subset's joint is missing.
    pub fn for_skeleton(skeleton: &Skeleton) -> Result<Self, String> {
        let has = |n: &str| skeleton.index_of(n).is_some();
        let names: Vec<String> = if has("lfemur") && has("rhumerus") && has("root") {
            CMU_SUBSET.iter().map(|s| s.to_string()).collect()
        } else if has("UpperLeg_L") && has("Hips") && has("Hand_R") {
            BANDAI_SUBSET.iter().map(|s| s.to_string()).collect()
        } else {
            skeleton
                .joints
                .iter()
                .filter(|j| {
                    let l = j.name.to_ascii_lowercase();
                    !MINOR.iter().any(|m| l.contains(m))
                })
                .map(|j| j.name.clone())
                .collect()
        };
        Self::from_names(skeleton, &names)
    }

    pub fn from_names(skeleton: &Skeleton, names: &[String]) -> Result<Self, String> {
        let indices: Vec<usize> = names
            .iter()
            .map(|n| {
                skeleton
                    .index_of(n)
                    .ok_or_else(|| format!("the skeleton has no joint `{n}`"))
            })
            .collect::<Result<_, _>>()?;
        if indices.is_empty() {
            return Err("no joints left to learn from".into());
        }
        let parents = indices
            .iter()
            .enumerate()
            .map(|(k, &j)| {
                if k == 0 {
                    return -1;
                }
                let mut a = skeleton.joints[j].parent;
                while let Some(p) = a {
                    if let Some(pos) = indices.iter().position(|&i| i == p) {
                        return pos as i32;
                    }
                    a = skeleton.joints[p].parent;
                }
                0
            })
            .collect();
        Ok(Self {
            indices,
            names: names.to_vec(),
            parents,
        })
    }

    pub fn len(&self) -> usize {
        self.indices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Feature size of one frame.
    pub fn dim(&self) -> usize {
        3 * self.len()
    }

    /// Picks the subset's joints out of `frames * skeleton_joints` positions.
    pub fn select(&self, positions: &[Vec3], skeleton_joints: usize) -> Vec<Vec3> {
        positions
            .chunks(skeleton_joints)
            .flat_map(|f| self.indices.iter().map(move |&i| f[i]))
            .collect()
    }
}

/// The time grid of resampling `frames` frames from `from` to `to` frames per second:
/// for each output frame, the source frames either side and the weight of the later
/// one. `None` when the rates are within 0.1% of each other (taken as equal).
pub fn resample_grid(frames: usize, from: f32, to: f32) -> Option<Vec<(usize, usize, f32)>> {
    if frames == 0 || ((from - to) / to).abs() < 1e-3 {
        return None;
    }
    let duration = (frames - 1) as f64 / from as f64;
    let out_frames = (duration * to as f64 + 1e-9).floor() as usize + 1;
    let grid = (0..out_frames)
        .map(|k| {
            let t = k as f64 / to as f64 * from as f64;
            let i = (t.floor() as usize).min(frames - 1);
            (i, (i + 1).min(frames - 1), (t - i as f64) as f32)
        })
        .collect();
    Some(grid)
}

/// Resamples `frames * joints` positions from `from` to `to` frames per second by
/// linear interpolation on [`resample_grid`].
pub fn resample(positions: &[Vec3], joints: usize, from: f32, to: f32) -> Vec<Vec3> {
    let Some(grid) = resample_grid(positions.len() / joints, from, to) else {
        return positions.to_vec();
    };
    let mut out = Vec::with_capacity(grid.len() * joints);
    for (i, next, w) in grid {
        for j in 0..joints {
            let a = positions[i * joints + j];
            let b = positions[next * joints + j];
            out.push(a.lerp(b, w));
        }
    }
    out
}

/// Where a frame's features hold the root's travel over the ground to the next frame
/// (x and z, metres per frame): the values a change of frame rate rescales.
pub const TRAVEL: [usize; 2] = [1, 2];

/// Pose features of `frames * joints` subset positions (root first), `frames * 3J`:
/// per frame the root's height, its travel to the next frame ([`TRAVEL`]), and every
/// other joint relative to the root.
pub fn encode(positions: &[Vec3], joints: usize) -> Vec<f32> {
    let frames = positions.len() / joints;
    let mut out = Vec::with_capacity(frames * 3 * joints);
    for f in 0..frames {
        let frame = &positions[f * joints..(f + 1) * joints];
        let root = frame[0];
        let travel = if frames < 2 {
            Vec3::ZERO
        } else if f + 1 < frames {
            positions[(f + 1) * joints] - root
        } else {
            root - positions[(f - 1) * joints]
        };
        out.extend([root.y, travel.x, travel.z]);
        for p in &frame[1..] {
            out.extend((*p - root).to_array());
        }
    }
    out
}

/// World positions from pose features, the root starting at the origin of the ground.
pub fn decode(features: &[f32], joints: usize) -> Vec<Vec3> {
    let dim = 3 * joints;
    let frames = features.len() / dim;
    let mut out = Vec::with_capacity(frames * joints);
    let (mut x, mut z) = (0.0f32, 0.0f32);
    for f in 0..frames {
        let v = &features[f * dim..(f + 1) * dim];
        let root = Vec3::new(x, v[0], z);
        out.push(root);
        for j in 1..joints {
            out.push(root + Vec3::new(v[3 * j], v[3 * j + 1], v[3 * j + 2]));
        }
        x += v[1];
        z += v[2];
    }
    out
}

/// Holds the last pose until the clip has `frames` frames (no travel while held).
pub fn pad_by_holding(features: &[f32], dim: usize, frames: usize) -> Vec<f32> {
    let have = features.len() / dim;
    let mut out = features.to_vec();
    if have == 0 || have >= frames {
        return out;
    }
    let last = features[(have - 1) * dim..have * dim].to_vec();
    for _ in have..frames {
        out.extend_from_slice(&last);
        let n = out.len();
        out[n - dim + 1] = 0.0;
        out[n - dim + 2] = 0.0;
    }
    // The last real frame now leads into a held pose: it travels no further either.
    let i = (have - 1) * dim;
    out[i + 1] = 0.0;
    out[i + 2] = 0.0;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_round_trip_keeps_travel() {
        let joints = 3;
        let mut pos = Vec::new();
        for f in 0..10 {
            let root = Vec3::new(0.1 * f as f32, 0.9, -0.05 * f as f32);
            pos.extend([
                root,
                root + Vec3::new(0.2, 0.5, 0.0),
                root + Vec3::new(-0.2, -0.8, 0.1),
            ]);
        }
        let feats = encode(&pos, joints);
        assert_eq!(feats.len(), 10 * 9);
        let back = decode(&feats, joints);
        // Decoding starts at the ground origin: compare after removing the start.
        let start = Vec3::new(pos[0].x, 0.0, pos[0].z);
        for (a, b) in pos.iter().zip(&back) {
            assert!((*a - start - *b).length() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn resample_quarter_rate_picks_every_fourth_frame() {
        let pos: Vec<Vec3> = (0..9).map(|i| Vec3::splat(i as f32)).collect();
        let out = resample(&pos, 1, 120.0, 30.0);
        assert_eq!(
            out,
            vec![Vec3::splat(0.0), Vec3::splat(4.0), Vec3::splat(8.0)]
        );
        let out = resample(&pos, 1, 120.0, 80.0);
        assert_eq!(out.len(), 6);
        assert!((out[1].x - 1.5).abs() < 1e-6);
    }

    #[test]
    fn padding_holds_the_last_pose() {
        let feats = vec![1.0, 0.1, 0.2, 5.0, 2.0, 0.3, 0.4, 6.0];
        let padded = pad_by_holding(&feats, 4, 4);
        assert_eq!(padded.len(), 16);
        assert_eq!(&padded[12..], &[2.0, 0.0, 0.0, 6.0]);
        assert_eq!(&padded[4..8], &[2.0, 0.0, 0.0, 6.0]);
    }
}
