//! The clip: world-space joint positions over time, and its JSON file format.
//!
//! ```text
//! {"fps": 30.0, "joints": ["root", ...], "parents": [-1, 0, ...],
//!  "positions": [[[x, y, z], ...per joint], ...per frame]}
//! ```
//! Metres, Y up, world space. Further keys (`latent`, `mix`, `seed`, ...) may follow;
//! they are kept as they are when a clip is read and written again.
//!
//! A clip made of joint rotations, or fitted on a rest pose, records them beside its
//! positions (`rig.rs`); a clip may be cut to a range of frames (`cut.rs`), made
//! in place, its travel taken away (`in_place.rs`), and made to loop (`looping.rs`).

mod cut;
mod in_place;
mod looping;
mod rig;

pub use rig::RIG_TOLERANCE_M;

use crate::error::{Error, Result};
use crate::skeleton::Skeleton;
use glam::Vec3;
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

    pub(super) fn two_joint_clip() -> Clip {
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
