//! A clip in place: its travel over the ground taken away, as game engines want a walk
//! cycle and as the player's *In place* shows it. Every frame moves back by how far the
//! clip's root has travelled horizontally since the first frame; its height, its turns
//! and every joint's motion relative to the root stay as they were. The root here is
//! the first joint that moves: a file's placeholder root that stays on the floor
//! (Bandai's) is passed over for the hips below it.
//!
//! A clip's joint rotations (its rig) move with it: the travel comes off the
//! translation of the joint that carries it, so that a BVH or glTF written from the rig
//! is still the clip.

use super::Clip;
use crate::kinematics::{Motion, STILL_TRANSLATION_M, forward_frame};
use crate::skeleton::Skeleton;
use glam::{Quat, Vec3};

/// The JSON key a clip made in place carries (`true`).
const IN_PLACE_KEY: &str = "in_place";

impl Clip {
    /// The joint that carries the body over the ground: the first whose horizontal
    /// position changes during the clip (the first joint when none does).
    pub fn travelling_joint(&self) -> usize {
        let (n, frames) = (self.joints.len(), self.frames());
        let moves = |j: usize| {
            let start = self.positions[j];
            (1..frames).any(|f| {
                let p = self.positions[f * n + j];
                (p.x - start.x).abs().max((p.z - start.z).abs()) > STILL_TRANSLATION_M
            })
        };
        (0..n).find(|&j| moves(j)).unwrap_or(0)
    }

    /// How far frame `f`'s [travelling joint](Self::travelling_joint) has gone over
    /// the ground since the first frame: the horizontal part, its Y (up) zero.
    pub fn ground_travel(&self, f: usize) -> Vec3 {
        self.ground_travel_of(self.travelling_joint(), f)
    }

    /// For each joint, whether it is `joint` or below it.
    pub(super) fn carried_by(&self, joint: usize) -> Vec<bool> {
        let mut carried = vec![false; self.joints.len()];
        for (j, &parent) in self.parents.iter().enumerate() {
            carried[j] = j == joint || (parent >= 0 && carried[parent as usize]);
        }
        carried
    }

    pub(super) fn ground_travel_of(&self, joint: usize, f: usize) -> Vec3 {
        if self.frames() == 0 {
            return Vec3::ZERO;
        }
        let moved = self.frame(f)[joint] - self.frame(0)[joint];
        Vec3::new(moved.x, 0.0, moved.z)
    }

    /// The clip in place, and `rig` (the clip's joint rotations, when it has them)
    /// moved the same way.
    pub fn in_place(&self, rig: Option<&(Skeleton, Motion)>) -> (Clip, Option<(Skeleton, Motion)>) {
        let (n, joint) = (self.joints.len(), self.travelling_joint());
        let travel: Vec<Vec3> = (0..self.frames())
            .map(|f| self.ground_travel_of(joint, f))
            .collect();
        // A placeholder root above the travelling joint stays on the floor, as it
        // does in the rig.
        let carried = self.carried_by(joint);
        let mut clip = self.clone();
        for (frame, t) in clip.positions.chunks_mut(n.max(1)).zip(&travel) {
            for (p, _) in frame.iter_mut().zip(&carried).filter(|(_, c)| **c) {
                *p -= *t;
            }
        }
        clip.extra.insert(IN_PLACE_KEY.into(), true.into());
        let rig = rig.map(|(skeleton, motion)| {
            let root = self.joints.get(joint).map_or("", String::as_str);
            (
                skeleton.clone(),
                rig_in_place(skeleton, motion, root, &travel),
            )
        });
        (clip, rig)
    }
}

/// `motion` with `travel` (world axes, one a frame) taken off the joint that carries
/// it: the highest joint on the path from the rig's root to `root` (the clip's
/// travelling joint, by name) whose translation changes (HDM05's root; Bandai's hips, under a
/// placeholder root that stays on the floor), else the rig's root. Moving that joint
/// moves everything below it, so the rig's joints land where the clip's did less the
/// travel.
fn rig_in_place(skeleton: &Skeleton, motion: &Motion, root: &str, travel: &[Vec3]) -> Motion {
    let mut out = motion.clone();
    let Some(carrier) = carrier(skeleton, motion, root) else {
        return out;
    };
    let n = motion.joints;
    let parent = skeleton.joints[carrier].parent;
    let (mut positions, mut world) = (vec![Vec3::ZERO; n], vec![Quat::IDENTITY; n]);
    for (f, t) in travel.iter().enumerate().take(motion.frames()) {
        // The translation is in the parent's axes; the travel is in the world's.
        let parent_turn = match parent {
            Some(p) => {
                let (rotations, translations) =
                    (motion.frame_rotations(f), motion.frame_translations(f));
                forward_frame(
                    skeleton,
                    rotations,
                    translations,
                    &mut positions,
                    &mut world,
                );
                world[p]
            }
            None => Quat::IDENTITY,
        };
        out.translations[f * n + carrier] -= parent_turn.inverse() * *t;
    }
    out
}

/// The joint [`rig_in_place`] moves; `None` when the rig has no joint named `root`.
pub(super) fn carrier(skeleton: &Skeleton, motion: &Motion, root: &str) -> Option<usize> {
    let n = motion.joints;
    let moves = |j: usize| {
        let first = motion.translations[j];
        (1..motion.frames()).any(|f| {
            (motion.translations[f * n + j] - first).abs().max_element() > STILL_TRANSLATION_M
        })
    };
    let mut joint = skeleton.joints.iter().position(|j| j.name == root)?;
    let mut highest_moving = None;
    loop {
        if moves(joint) {
            highest_moving = Some(joint);
        }
        match skeleton.joints[joint].parent {
            Some(p) => joint = p,
            None => return Some(highest_moving.unwrap_or(joint)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward;
    use crate::skeleton::Joint;

    fn joint(name: &str, parent: Option<usize>, offset: Vec3) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset,
            end_site: None,
        }
    }

    /// A placeholder root on the floor, turned a quarter about Y, with hips that walk
    /// away from it along its own X and a leg below: Bandai's layout.
    fn walking_rig(frames: usize) -> (Skeleton, Motion) {
        let skeleton = Skeleton {
            joints: vec![
                joint("root", None, Vec3::ZERO),
                joint("hips", Some(0), Vec3::new(0.0, 1.0, 0.0)),
                joint("knee", Some(1), Vec3::new(0.1, -0.5, 0.0)),
            ],
        };
        let turn = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let mut motion = Motion {
            fps: 30.0,
            joints: 3,
            rotations: Vec::new(),
            translations: Vec::new(),
        };
        for f in 0..frames {
            let bend = Quat::from_rotation_x(0.1 * f as f32);
            motion.rotations.extend([turn, bend, bend]);
            let stride = Vec3::new(0.05 * f as f32, 1.0 + 0.01 * f as f32, 0.02 * f as f32);
            motion
                .translations
                .extend([Vec3::ZERO, stride, skeleton.joints[2].offset]);
        }
        (skeleton, motion)
    }

    #[test]
    fn the_root_stays_over_its_start_and_the_rig_stays_the_clip() {
        let (skeleton, motion) = walking_rig(12);
        let positions = forward(&skeleton, &motion);
        // The clip leaves the placeholder root out, as the data's joint sets do.
        let clip_positions: Vec<Vec3> = positions
            .chunks(3)
            .flat_map(|frame| [frame[1], frame[2]])
            .collect();
        let clip = Clip {
            fps: 30.0,
            joints: vec!["hips".into(), "knee".into()],
            parents: vec![-1, 0],
            positions: clip_positions,
            extra: Default::default(),
        };
        assert!(clip.ground_travel(11).length() > 0.5, "the hips walk");
        // With the floor root in the clip too, the hips still carry the travel.
        let whole = Clip {
            joints: vec!["root".into(), "hips".into(), "knee".into()],
            parents: vec![-1, 0, 1],
            positions: positions.clone(),
            ..clip.clone()
        };
        assert_eq!((clip.travelling_joint(), whole.travelling_joint()), (0, 1));
        assert_eq!(whole.ground_travel(11), clip.ground_travel(11));
        let (whole_placed, _) = whole.in_place(None);
        for f in 0..12 {
            assert_eq!(whole_placed.frame(f)[0], Vec3::ZERO, "the floor root stays");
            assert!(whole_placed.frame(f)[1].distance(clip.in_place(None).0.frame(f)[0]) < 1e-6);
        }

        let (placed, rig) = clip.in_place(Some(&(skeleton.clone(), motion.clone())));
        let (placed_skeleton, placed_motion) = rig.unwrap();
        let refk = forward(&placed_skeleton, &placed_motion);
        for f in 0..12 {
            let (before, after) = (clip.frame(f), placed.frame(f));
            let start = clip.frame(0)[0];
            assert!((after[0].x - start.x).abs() < 1e-6 && (after[0].z - start.z).abs() < 1e-6);
            assert_eq!(after[0].y, before[0].y, "the height is kept");
            assert!(((after[1] - after[0]) - (before[1] - before[0])).length() < 1e-6);
            // The rig's hips and knee land on the clip's; its floor root stays put.
            assert!(refk[f * 3 + 1].distance(after[0]) < 1e-5, "frame {f}");
            assert!(refk[f * 3 + 2].distance(after[1]) < 1e-5, "frame {f}");
            assert_eq!(refk[f * 3], Vec3::ZERO);
        }
        assert_eq!(placed.extra.get(IN_PLACE_KEY), Some(&true.into()));
    }

    #[test]
    fn the_carrier_is_the_highest_joint_above_the_root_that_moves() {
        let (skeleton, motion) = walking_rig(4);
        assert_eq!(carrier(&skeleton, &motion, "hips"), Some(1));
        assert_eq!(carrier(&skeleton, &motion, "knee"), Some(1));
        assert_eq!(carrier(&skeleton, &motion, "tail"), None);
        let still = Motion {
            translations: (0..4)
                .flat_map(|_| [Vec3::ZERO, Vec3::Y, skeleton.joints[2].offset])
                .collect(),
            ..motion
        };
        assert_eq!(
            carrier(&skeleton, &still, "knee"),
            Some(0),
            "the rig's root"
        );
    }
}
