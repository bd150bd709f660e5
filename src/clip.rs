//! The clip: world-space joint positions over time, and its JSON file format.
//!
//! ```text
//! {"fps": 30.0, "joints": ["root", ...], "parents": [-1, 0, ...],
//!  "positions": [[[x, y, z], ...per joint], ...per frame]}
//! ```
//! Metres, Y up, world space. Further keys (`latent`, `mix`, `seed`, ...) may follow;
//! they are kept as they are when a clip is read and written again.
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

use crate::error::{Error, Result};
use crate::kinematics::{Motion, forward};
use crate::skeleton::{Joint, Skeleton};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    pub fps: f32,
    pub joints: Vec<String>,
    pub parents: Vec<i32>,
    /// `frames * joints` positions, frame after frame.
    pub positions: Vec<Vec3>,
    /// Extra keys of the JSON file, in order.
    pub extra: BTreeMap<String, serde_json::Value>,
}

#[derive(Serialize, Deserialize)]
struct ClipJson {
    fps: f32,
    joints: Vec<String>,
    parents: Vec<i32>,
    positions: Vec<Vec<[f32; 3]>>,
    #[serde(flatten)]
    extra: BTreeMap<String, serde_json::Value>,
}

/// The `rig` key's contents.
#[derive(Serialize, Deserialize)]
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
    pub fn new(fps: f32, skeleton: &Skeleton, positions: Vec<Vec3>) -> Self {
        Self {
            fps,
            joints: skeleton.names(),
            parents: skeleton.parent_indices(),
            positions,
            extra: BTreeMap::new(),
        }
    }

    pub fn frames(&self) -> usize {
        self.positions
            .len()
            .checked_div(self.joints.len())
            .unwrap_or(0)
    }

    pub fn frame(&self, f: usize) -> &[Vec3] {
        let n = self.joints.len();
        &self.positions[f * n..(f + 1) * n]
    }

    /// Checks the invariants a file must satisfy before anyone draws or trains on it.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let n = self.joints.len();
        if n == 0 {
            return Err("the clip has no joints".into());
        }
        if self.parents.len() != n {
            return Err(format!("{} joints but {} parents", n, self.parents.len()));
        }
        for (j, &p) in self.parents.iter().enumerate() {
            if p < -1 || p >= j as i32 {
                return Err(format!(
                    "joint {j} has parent {p}; parents must come before their children"
                ));
            }
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(format!("fps must be positive, found {}", self.fps));
        }
        if !self.positions.len().is_multiple_of(n) {
            return Err("positions do not fill whole frames".into());
        }
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!("frame {} joint {} is not finite", i / n, i % n));
        }
        Ok(())
    }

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
        if let Some((j, _)) = (rig.parents.iter().enumerate())
            .find(|&(j, &p)| p < -1 || p >= j as i32 || (j == 0) != (p == -1))
        {
            return Err(bad(format!(
                "gives joint {j} a parent that does not come before it"
            )));
        }
        let short = |path: &Vec<[f32; 3]>| path.len() != frames;
        if rig.rotations.len() != frames
            || rig.rotations.iter().any(|r| r.len() != n)
            || rig.translations.values().any(short)
        {
            return Err(bad("does not have the clip's frames".into()));
        }
        if let Some(name) = (rig.translations.keys()).find(|name| !rig.joints.contains(name)) {
            return Err(bad(format!("translates a joint `{name}` it does not have")));
        }
        let paths: Vec<Option<&Vec<[f32; 3]>>> = (rig.joints.iter())
            .map(|name| rig.translations.get(name))
            .collect();
        let of_clip_joint = (self.joints.iter())
            .map(|name| rig.joints.iter().position(|j| j == name))
            .collect::<Option<Vec<usize>>>()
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

    pub fn to_json(&self) -> String {
        let n = self.joints.len();
        let json = ClipJson {
            fps: self.fps,
            joints: self.joints.clone(),
            parents: self.parents.clone(),
            positions: self
                .positions
                .chunks(n.max(1))
                .map(|f| f.iter().map(|p| p.to_array()).collect())
                .collect(),
            extra: self.extra.clone(),
        };
        serde_json::to_string(&json).expect("a clip always serialises")
    }

    pub fn from_json(text: &str, path: &Path) -> Result<Self> {
        let json: ClipJson = serde_json::from_str(text).map_err(|e| {
            Error::Parse(crate::ParseError::new(
                path,
                Some(e.line()),
                format!("clip JSON: {e}"),
            ))
        })?;
        let n = json.joints.len();
        if let Some((f, frame)) = json
            .positions
            .iter()
            .enumerate()
            .find(|(_, f)| f.len() != n)
        {
            return Err(Error::Invalid(format!(
                "{}: frame {f} has {} positions for {n} joints",
                path.display(),
                frame.len()
            )));
        }
        let clip = Clip {
            fps: json.fps,
            joints: json.joints,
            parents: json.parents,
            positions: json
                .positions
                .iter()
                .flatten()
                .map(|&p| Vec3::from_array(p))
                .collect(),
            extra: json.extra,
        };
        clip.validate()
            .map_err(|m| Error::Invalid(format!("{}: {m}", path.display())))?;
        Ok(clip)
    }

    pub fn read(path: &Path) -> Result<Self> {
        let bytes = crate::fs::read_file(path)?;
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::Invalid(format!("{}: clip JSON is not UTF-8", path.display())))?;
        Self::from_json(&text, path)
    }

    /// Writes the clip JSON atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        self.validate()
            .map_err(|m| Error::Invalid(format!("{}: {m}", path.display())))?;
        crate::fs::write_atomic(path, self.to_json().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_joint_clip() -> Clip {
        Clip {
            fps: 30.0,
            joints: vec!["root".into(), "head".into()],
            parents: vec![-1, 0],
            positions: vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 1.7, 0.0)],
            extra: BTreeMap::new(),
        }
    }

    #[test]
    fn json_round_trip_keeps_extra_keys() {
        let mut clip = two_joint_clip();
        clip.extra.insert("seed".into(), serde_json::json!(7));
        clip.extra
            .insert("mix".into(), serde_json::json!({"walk": 0.5, "wave": 0.5}));
        let text = clip.to_json();
        assert!(text.starts_with(r#"{"fps":30.0,"joints":["root","head"],"parents":[-1,0],"positions":[[[0.0,1.0,0.0],[0.0,1.7,0.0]]]"#), "{text}");
        let back = Clip::from_json(&text, Path::new("c.json")).unwrap();
        assert_eq!(back, clip);
    }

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
        // A rig without one of the clip's joints is not recorded.
        let mut other = skeleton.clone();
        other.joints[2].name = "neck".into();
        let mut clip = two_joint_clip();
        assert_eq!(
            clip.set_rig(&other, &motion).unwrap_err(),
            "the rig has no joint `head`"
        );
        assert!(!clip.extra.contains_key("rig"));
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

    #[test]
    fn invalid_clips_are_rejected_with_the_file_name() {
        let p = Path::new("c.json");
        let e = Clip::from_json(
            r#"{"fps": 30, "joints": ["a"], "parents": [0], "positions": []}"#,
            p,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("c.json: joint 0 has parent 0"),
            "{e}"
        );
        let e = Clip::from_json(
            r#"{"fps": 30, "joints": ["a"], "parents": [-1], "positions": [[[1, 2]]]}"#,
            p,
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("c.json:1:"), "{e}");
        let e = Clip::from_json(
            r#"{"fps": 30, "joints": ["a", "b"], "parents": [-1, 0], "positions": [[[1, 2, 3]]]}"#,
            p,
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("frame 0 has 1 positions for 2 joints"),
            "{e}"
        );
        let mut clip = two_joint_clip();
        clip.positions[1].y = f32::NAN;
        assert!(clip.write(Path::new("/tmp/never-written.json")).is_err());
        assert!(!Path::new("/tmp/never-written.json").exists());
    }
}
