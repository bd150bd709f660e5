//! What a clip JSON records beside its positions, so that the files written from it
//! later are the ones written from the clip itself.
//!
//! A clip made of joint rotations on a rigid skeleton (a generated clip of a rotation
//! model, or a BVH or AMC file converted) also carries them under `rig`, so that a
//! BVH or glTF written from the JSON later is the one written from the clip itself,
//! with no fit:
//!
//! ```text
//! "rig": {"joints": [...], "parents": [...], "offsets": [[x, y, z], ...per joint],
//!         "end_sites": [null or [x, y, z], ...per joint],
//!         "translations": {"<joint>": [[x, y, z], ...per frame], ...},
//!         "rotations": [[[x, y, z, w], ...per joint], ...per frame]}
//! ```
//! The rig's skeleton (it may have joints the positions leave out, a shoulder the
//! model folds into the arm) with each joint's rest offset from its parent; the
//! translation, frame by frame, of each joint that moves against its parent (the
//! root, and such joints as Bandai's hips over a placeholder root on the floor; the
//! others keep their offsets); and each joint's rotation relative to its parent
//! (unit quaternions), frame by frame.
//!
//! A generated clip of positions alone (the paper's position decoder) carries instead
//! the rest pose its BVH and glTF are fitted on, `"rest": [[x, y, z], ...per joint]`
//! (each joint's offset from its parent), so that they too come out the same from
//! the JSON as from the clip.

use super::Clip;
use crate::kinematics::{Motion, forward, offsets_from_positions};
use crate::skeleton::{Joint, Skeleton};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The `rig` key's contents.
#[derive(Serialize, Deserialize)]
#[serde(expecting = "an object of joints, parents, offsets, translations and rotations")]
struct RigJson {
    joints: Vec<String>,
    parents: Vec<i32>,
    offsets: Vec<[f32; 3]>,
    translations: BTreeMap<String, Vec<[f32; 3]>>,
    rotations: Vec<Vec<[f32; 4]>>,
    #[serde(default)]
    end_sites: Vec<Option<[f32; 3]>>,
}

const RIG_KEY: &str = "rig";
const REST_KEY: &str = "rest";

/// How far a rig's joints may lie from the clip's positions for the rig to be the
/// clip: an edit of the positions by another tool moves them further.
pub const RIG_TOLERANCE_M: f32 = 1e-3;

impl Clip {
    /// Records the clip's joint rotations under `rig` (see the module doc). The rig
    /// may have joints the clip leaves out (a shoulder the model folds into the arm);
    /// it must have all of the clip's, else the clip is left as it is and the error
    /// says why.
    pub fn set_rig(
        &mut self,
        skeleton: &Skeleton,
        motion: &Motion,
    ) -> std::result::Result<(), String> {
        let names = skeleton.names();
        if let Some(missing) = self.joints.iter().find(|j| !names.contains(j)) {
            return Err(format!("the rig has no joint `{missing}`"));
        }
        if motion.joints != skeleton.len() || motion.frames() != self.frames() {
            return Err("the rig's motion is not the clip's length".into());
        }
        let frames = 0..motion.frames();
        let translating = motion.translating_joints(skeleton);
        let rig = RigJson {
            joints: names,
            parents: skeleton.parent_indices(),
            offsets: (skeleton.joints.iter())
                .map(|j| j.offset.to_array())
                .collect(),
            translations: (skeleton.joints.iter().enumerate())
                .filter(|&(j, _)| translating[j])
                .map(|(j, joint)| {
                    let path = (frames.clone())
                        .map(|f| motion.frame_translations(f)[j].to_array())
                        .collect();
                    (joint.name.clone(), path)
                })
                .collect(),
            rotations: frames
                .map(|f| {
                    (motion.frame_rotations(f).iter())
                        .map(|q| q.to_array())
                        .collect()
                })
                .collect(),
            end_sites: (skeleton.joints.iter())
                .map(|j| j.end_site.map(|e| e.to_array()))
                .collect(),
        };
        let value = serde_json::to_value(rig).expect("a rig always serialises");
        self.extra.insert(RIG_KEY.into(), value);
        Ok(())
    }

    /// The clip's joint rotations, when it carries them under `rig` and they still
    /// give its positions (within [`RIG_TOLERANCE_M`]); `Ok(None)` without a rig, and
    /// an error that says what is wrong with one that does not fit.
    pub fn rig(&self) -> std::result::Result<Option<(Skeleton, Motion)>, String> {
        let Some(value) = self.extra.get(RIG_KEY) else {
            return Ok(None);
        };
        let bad = |what: String| format!("its `{RIG_KEY}` {what}");
        let rig: RigJson =
            serde_json::from_value(value.clone()).map_err(|e| bad(format!("is not a rig: {e}")))?;
        let (n, frames) = (rig.joints.len(), self.frames());
        let end_sites_fit = rig.end_sites.is_empty() || rig.end_sites.len() == n;
        if rig.parents.len() != n || rig.offsets.len() != n || !end_sites_fit {
            return Err(bad("gives its joints' parents or offsets wrongly".into()));
        }
        if let Some(j) = parent_out_of_order(&rig.parents) {
            return Err(bad(format!(
                "gives joint {j} a parent that does not come before it"
            )));
        }
        let short = |path: &Vec<[f32; 3]>| path.len() != frames;
        if rig.rotations.len() != frames || rig.translations.values().any(short) {
            return Err(bad(format!("does not have the clip's {frames} frames")));
        }
        if let Some(f) = rig.rotations.iter().position(|r| r.len() != n) {
            return Err(bad(format!(
                "has {} rotations on frame {f} for its {n} joints",
                rig.rotations[f].len()
            )));
        }
        if let Some(name) = (rig.translations.keys()).find(|name| !rig.joints.contains(name)) {
            return Err(bad(format!("translates a joint `{name}` it does not have")));
        }
        let paths: Vec<Option<&Vec<[f32; 3]>>> = (rig.joints.iter())
            .map(|name| rig.translations.get(name))
            .collect();
        let of_clip_joint = (self.rig_joints_of(&rig))
            .ok_or_else(|| bad("lacks some of the clip's joints".into()))?;
        let joints = (rig.joints.iter().zip(&rig.parents).enumerate())
            .map(|(j, (name, &parent))| Joint {
                name: name.clone(),
                parent: (parent >= 0).then_some(parent as usize),
                offset: Vec3::from_array(rig.offsets[j]),
                end_site: rig
                    .end_sites
                    .get(j)
                    .copied()
                    .flatten()
                    .map(Vec3::from_array),
            })
            .collect();
        let skeleton = Skeleton { joints };
        let mut rotations = Vec::with_capacity(frames * n);
        let mut translations = Vec::with_capacity(frames * n);
        for (f, frame) in rig.rotations.iter().enumerate() {
            // As written: normalising again would move the last bits of a BVH angle.
            rotations.extend(frame.iter().map(|q| Quat::from_array(*q)));
            translations.extend(
                (paths.iter().zip(&rig.offsets))
                    .map(|(path, offset)| Vec3::from_array(path.map_or(*offset, |path| path[f]))),
            );
        }
        if rotations.iter().any(|q| !q.is_normalized()) {
            return Err(bad("has a rotation that is not a unit quaternion".into()));
        }
        let motion = Motion {
            fps: self.fps,
            joints: n,
            rotations,
            translations,
        };
        let fk = forward(&skeleton, &motion);
        let worst = (0..frames * self.joints.len())
            .map(|i| {
                let (f, j) = (i / self.joints.len(), i % self.joints.len());
                (i, fk[f * n + of_clip_joint[j]].distance(self.positions[i]))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, d)) = worst.filter(|(_, d)| d.is_nan() || *d > RIG_TOLERANCE_M) {
            let (f, j) = (i / self.joints.len(), i % self.joints.len());
            return Err(bad(format!(
                "puts joint {} of frame {f} {:.1} mm from the clip's position",
                self.joints[j],
                d * 1e3
            )));
        }
        Ok(Some((skeleton, motion)))
    }

    /// The rest pose of the clip's `rig`, as one offset a clip joint from its parent
    /// (with the rig's joints between them, such as a shoulder the clip leaves out,
    /// folded in), whatever its rotations say; `None` without a rig whose joints,
    /// parents and offsets hold the clip's. A clip whose positions were edited since
    /// is fitted on it, so that its BVH and glTF keep the rig's skeleton.
    pub fn rig_rest(&self) -> Option<Vec<Vec3>> {
        let rig: RigJson = serde_json::from_value(self.extra.get(RIG_KEY)?.clone()).ok()?;
        let n = rig.joints.len();
        let finite = rig.offsets.iter().flatten().all(|v| v.is_finite());
        let ordered = parent_out_of_order(&rig.parents).is_none();
        if rig.parents.len() != n || rig.offsets.len() != n || !ordered || !finite {
            return None;
        }
        let of_clip_joint = self.rig_joints_of(&rig)?;
        // Each rig joint where the rest pose (no joint turned) puts it.
        let mut at = vec![Vec3::ZERO; n];
        for j in 1..n {
            at[j] = at[rig.parents[j] as usize] + Vec3::from_array(rig.offsets[j]);
        }
        let is_ancestor = |a: usize, mut j: usize| {
            while j != a && rig.parents[j] >= 0 {
                j = rig.parents[j] as usize;
            }
            j == a
        };
        // Each clip joint's parent must be one of its ancestors in the rig.
        let holds = (self.parents.iter().enumerate()).all(|(j, &p)| {
            let Some(&rp) = usize::try_from(p).ok().and_then(|p| of_clip_joint.get(p)) else {
                return p < 0;
            };
            rp != of_clip_joint[j] && is_ancestor(rp, of_clip_joint[j])
        });
        let rest: Vec<Vec3> = of_clip_joint.iter().map(|&r| at[r]).collect();
        holds.then(|| offsets_from_positions(&self.parents, &rest))
    }

    /// The rig's index of each of the clip's joints, found by name; `None` when the rig
    /// lacks one.
    fn rig_joints_of(&self, rig: &RigJson) -> Option<Vec<usize>> {
        (self.joints.iter())
            .map(|name| rig.joints.iter().position(|j| j == name))
            .collect()
    }

    /// Records the rest pose a positions-only clip's BVH and glTF are fitted on (see
    /// the module doc): each joint's offset from its parent.
    pub fn set_rest(&mut self, rest: &[Vec3]) {
        let rest: Vec<[f32; 3]> = rest.iter().map(|o| o.to_array()).collect();
        self.extra.insert(REST_KEY.into(), serde_json::json!(rest));
    }

    /// The rest pose [`set_rest`](Self::set_rest) recorded, one offset a joint.
    pub fn rest(&self) -> std::result::Result<Option<Vec<Vec3>>, String> {
        let Some(value) = self.extra.get(REST_KEY) else {
            return Ok(None);
        };
        let rest: Vec<[f32; 3]> = serde_json::from_value(value.clone())
            .map_err(|e| format!("its `{REST_KEY}` is not one [x, y, z] a joint: {e}"))?;
        if rest.len() != self.joints.len() || rest.iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!(
                "its `{REST_KEY}` is not one finite [x, y, z] a joint"
            ));
        }
        Ok(Some(rest.into_iter().map(Vec3::from_array).collect()))
    }

    /// Drops the `rest` key (see [`Clip::rest`]).
    pub fn drop_rest(&mut self) {
        self.extra.remove(REST_KEY);
    }

    /// Drops the `rig` key (see [`Clip::rig`]).
    pub fn drop_rig(&mut self) {
        self.extra.remove(RIG_KEY);
    }
}

/// The first joint whose parent does not come before it (the root's is -1), if any.
fn parent_out_of_order(parents: &[i32]) -> Option<usize> {
    (parents.iter().enumerate())
        .position(|(j, &p)| p < -1 || p >= j as i32 || (j == 0) != (p == -1))
}

#[cfg(test)]
mod tests {
    use super::super::tests::two_joint_clip;
    use super::*;
    use std::path::Path;

    /// The two-joint clip's rig: a head 0.7 m above a root that stands 1 m up, and
    /// a hand beside the head that the clip's positions leave out.
    fn two_joint_rig() -> (Skeleton, Motion) {
        let skeleton = Skeleton {
            joints: vec![
                Joint::new("root", None, Vec3::ZERO),
                Joint::new("hand", Some(0), Vec3::new(0.3, 0.2, 0.0)),
                Joint::new("head", Some(0), Vec3::new(0.0, 0.7, 0.0)),
            ],
        };
        let motion = Motion {
            fps: 30.0,
            joints: 3,
            rotations: vec![Quat::IDENTITY; 3],
            translations: vec![Vec3::Y, Vec3::new(0.3, 0.2, 0.0), Vec3::new(0.0, 0.7, 0.0)],
        };
        (skeleton, motion)
    }

    #[test]
    fn a_rigs_rest_pose_folds_the_joints_the_clip_leaves_out_into_its_offsets() {
        // A neck between the root and the head, which the clip leaves out.
        let skeleton = Skeleton {
            joints: vec![
                Joint::new("root", None, Vec3::ZERO),
                Joint::new("neck", Some(0), Vec3::new(0.0, 0.4, 0.1)),
                Joint::new("head", Some(1), Vec3::new(0.0, 0.3, -0.1)),
            ],
        };
        let motion = Motion {
            fps: 30.0,
            joints: 3,
            rotations: vec![Quat::IDENTITY; 3],
            translations: vec![Vec3::Y, Vec3::new(0.0, 0.4, 0.1), Vec3::new(0.0, 0.3, -0.1)],
        };
        let mut clip = two_joint_clip();
        clip.set_rig(&skeleton, &motion).unwrap();
        let rest = clip.rig_rest().unwrap();
        assert_eq!(rest[0], Vec3::ZERO);
        assert!(
            rest[1].distance(Vec3::new(0.0, 0.7, 0.0)) < 1e-6,
            "{rest:?}"
        );
        // A clip whose head hangs from a joint the rig puts beside it has no rest pose
        // from the rig.
        let mut crossed = clip.clone();
        crossed.joints = vec!["neck".into(), "head".into()];
        crossed.extra.get_mut("rig").unwrap()["parents"] = serde_json::json!([-1, 0, 0]);
        assert_eq!(crossed.rig_rest(), None);
        let mut broken = clip.clone();
        broken.extra.get_mut("rig").unwrap()["offsets"][1] = serde_json::json!([0.0, 1e39, 0.0]);
        assert_eq!(broken.rig_rest(), None, "an offset past f32's range");
        assert_eq!(two_joint_clip().rig_rest(), None);
    }

    #[test]
    fn a_rig_round_trips_and_a_stale_or_broken_one_says_why() {
        let (skeleton, motion) = two_joint_rig();
        let mut clip = two_joint_clip();
        assert_eq!(clip.rig(), Ok(None));
        clip.set_rig(&skeleton, &motion).unwrap();
        let back = Clip::from_json(&clip.to_json(), Path::new("c.json")).unwrap();
        assert_eq!(back.rig(), Ok(Some((skeleton.clone(), motion.clone()))));
        // The positions moved since: the rig no longer gives them.
        let mut moved = back.clone();
        moved.positions[1].y += 0.01;
        let e = moved.rig().unwrap_err();
        assert!(e.contains("joint head of frame 0 10.0 mm"), "{e}");
        // Its rest pose is still the rig's, for the rotations to be fitted on.
        assert_eq!(
            moved.rig_rest(),
            Some(vec![Vec3::ZERO, Vec3::new(0.0, 0.7, 0.0)])
        );
        // A rig without one of the clip's joints is not recorded.
        let mut other = skeleton.clone();
        other.joints[2].name = "neck".into();
        let mut clip = two_joint_clip();
        assert_eq!(
            clip.set_rig(&other, &motion).unwrap_err(),
            "the rig has no joint `head`"
        );
        assert!(!clip.extra.contains_key("rig"));
        // A hand-made rig that lost a joint's rotation on a frame.
        let mut short = back.clone();
        short.extra.get_mut("rig").unwrap()["rotations"][0] = serde_json::json!([[0, 0, 0, 1]]);
        let e = short.rig().unwrap_err();
        assert!(
            e.contains("has 1 rotations on frame 0 for its 3 joints"),
            "{e}"
        );
        // A hand-made rig whose parents come after their children.
        let mut broken = back;
        broken.extra.get_mut("rig").unwrap()["parents"] = serde_json::json!([-1, 2, 0]);
        let e = broken.rig().unwrap_err();
        assert!(
            e.contains("joint 1 a parent that does not come before it"),
            "{e}"
        );
    }

    #[test]
    fn a_rest_pose_round_trips_and_one_of_other_joints_is_refused() {
        let mut clip = two_joint_clip();
        assert_eq!(clip.rest(), Ok(None));
        clip.set_rest(&[Vec3::ZERO, Vec3::new(0.0, 0.7, 0.0)]);
        let back = Clip::from_json(&clip.to_json(), Path::new("c.json")).unwrap();
        assert_eq!(
            back.rest(),
            Ok(Some(vec![Vec3::ZERO, Vec3::new(0.0, 0.7, 0.0)]))
        );
        clip.set_rest(&[Vec3::ZERO]);
        assert!(
            clip.rest()
                .unwrap_err()
                .contains("one finite [x, y, z] a joint")
        );
    }
}
