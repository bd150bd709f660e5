//! Forward kinematics: local joint transforms to world positions.

use crate::skeleton::Skeleton;
use glam::{Quat, Vec3};

/// A clip as joint transforms: per frame and joint, the local rotation and the local
/// translation (the rest offset, unless the file animates it; for a root, its
/// position in the world). Frames are stored one after another, `joints` per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    pub fps: f32,
    pub joints: usize,
    pub rotations: Vec<Quat>,
    pub translations: Vec<Vec3>,
}

impl Motion {
    pub fn frames(&self) -> usize {
        self.rotations.len().checked_div(self.joints).unwrap_or(0)
    }

    pub fn frame_rotations(&self, frame: usize) -> &[Quat] {
        &self.rotations[frame * self.joints..(frame + 1) * self.joints]
    }

    pub fn frame_translations(&self, frame: usize) -> &[Vec3] {
        &self.translations[frame * self.joints..(frame + 1) * self.joints]
    }
}

/// World positions of one frame's joints (and their world rotations into `world_rot`).
pub fn forward_frame(
    skeleton: &Skeleton,
    rotations: &[Quat],
    translations: &[Vec3],
    positions: &mut [Vec3],
    world_rot: &mut [Quat],
) {
    for (j, joint) in skeleton.joints.iter().enumerate() {
        match joint.parent {
            Some(p) => {
                positions[j] = positions[p] + world_rot[p] * translations[j];
                // Renormalise: long chains of f32 products drift off unit length.
                world_rot[j] = (world_rot[p] * rotations[j]).normalize();
            }
            None => {
                positions[j] = translations[j];
                world_rot[j] = rotations[j].normalize();
            }
        }
    }
}

/// World positions of every joint on every frame, `frames * joints`, metres.
pub fn forward(skeleton: &Skeleton, motion: &Motion) -> Vec<Vec3> {
    let n = skeleton.len();
    assert_eq!(n, motion.joints, "motion and skeleton disagree on joints");
    let mut out = vec![Vec3::ZERO; motion.frames() * n];
    let mut world_rot = vec![Quat::IDENTITY; n];
    for f in 0..motion.frames() {
        forward_frame(
            skeleton,
            motion.frame_rotations(f),
            motion.frame_translations(f),
            &mut out[f * n..(f + 1) * n],
            &mut world_rot,
        );
    }
    out
}

/// World positions of the skeleton's End Sites on one frame, given that frame's
/// world transforms. Returned as (joint index, position).
pub fn end_site_positions(
    skeleton: &Skeleton,
    positions: &[Vec3],
    world_rot: &[Quat],
) -> Vec<(usize, Vec3)> {
    skeleton
        .joints
        .iter()
        .enumerate()
        .filter_map(|(j, joint)| joint.end_site.map(|e| (j, positions[j] + world_rot[j] * e)))
        .collect()
}
