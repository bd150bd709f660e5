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

/// A joint other than a root counts as translating only where, on some frame, its
/// translation is further than this from its offset on some axis (metres: one
/// micrometre, far below any capture's precision; readers that scale offsets and
/// positions separately leave rounding noise).
pub const STILL_TRANSLATION_M: f32 = 1e-6;

impl Motion {
    /// For each joint of `skeleton`, whether the motion moves it against its parent:
    /// every root, and any other joint whose translation leaves its rest offset on
    /// some frame (Bandai's hips over the placeholder root on the floor). Writers give
    /// those joints position channels.
    pub fn translating_joints(&self, skeleton: &Skeleton) -> Vec<bool> {
        (skeleton.joints.iter().enumerate())
            .map(|(j, joint)| {
                joint.parent.is_none()
                    || (0..self.frames()).any(|f| {
                        (self.translations[f * self.joints + j] - joint.offset)
                            .abs()
                            .max_element()
                            > STILL_TRANSLATION_M
                    })
            })
            .collect()
    }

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

/// Each joint's offset from its parent in one frame of world positions,
/// `frame[j] - frame[parent]`, in world axes; a root's (a negative parent) is zero.
/// On a frame in the rest pose these are the skeleton's rest offsets.
///
/// `parents[j]` is joint `j`'s parent index, or a negative number for a root.
pub fn offsets_from_positions(parents: &[i32], frame: &[Vec3]) -> Vec<Vec3> {
    parents
        .iter()
        .enumerate()
        .map(|(j, &p)| {
            if p < 0 {
                Vec3::ZERO
            } else {
                frame[j] - frame[p as usize]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn offsets_from_positions_gives_back_the_rest_offsets() {
        let skeleton = Skeleton {
            joints: vec![
                Joint::new("hips", None, Vec3::new(0.1, 0.9, -0.2)),
                Joint::new("spine", Some(0), Vec3::new(0.0, 0.25, 0.01)),
                Joint::new("head", Some(1), Vec3::new(0.0, 0.3, 0.05)),
                Joint::new("left_leg", Some(0), Vec3::new(0.1, -0.45, 0.0)),
                Joint::new("right_leg", Some(0), Vec3::new(-0.1, -0.45, 0.0)),
            ],
        };
        let n = skeleton.len();
        let rest: Vec<Vec3> = skeleton.joints.iter().map(|j| j.offset).collect();
        let mut positions = vec![Vec3::ZERO; n];
        let mut world_rot = vec![Quat::IDENTITY; n];
        forward_frame(
            &skeleton,
            &vec![Quat::IDENTITY; n],
            &rest,
            &mut positions,
            &mut world_rot,
        );
        let parents: Vec<i32> = skeleton
            .joints
            .iter()
            .map(|j| j.parent.map_or(-1, |p| p as i32))
            .collect();
        let offsets = offsets_from_positions(&parents, &positions);
        assert_eq!(offsets.len(), n);
        assert_eq!(offsets[0], Vec3::ZERO, "a root's offset is zero");
        for (j, joint) in skeleton.joints.iter().enumerate().skip(1) {
            assert!(
                offsets[j].abs_diff_eq(joint.offset, 1e-6),
                "{}: {} != {}",
                joint.name,
                offsets[j],
                joint.offset
            );
        }
    }
}
