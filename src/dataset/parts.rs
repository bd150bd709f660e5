//! The body's parts, for mixing actions by part (the legs walk while the right arm
//! waves): which part each joint of a rig belongs to, read from its name.
//!
//! `legs` holds the root (and with it the height, travel and heading), `torso` the
//! spine up to the neck, `head` the head, `left_arm` and `right_arm` the clavicle or
//! shoulder down. A joint whose name says nothing follows its parent.

use std::fmt;
use std::str::FromStr;

use crate::skeleton::{Side, side_of};

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum BodyPart {
    Legs,
    Torso,
    Head,
    LeftArm,
    RightArm,
}

impl BodyPart {
    pub const ALL: [BodyPart; 5] = [
        BodyPart::Legs,
        BodyPart::Torso,
        BodyPart::Head,
        BodyPart::LeftArm,
        BodyPart::RightArm,
    ];

    /// The name the command line and clip JSON use.
    pub fn name(self) -> &'static str {
        match self {
            BodyPart::Legs => "legs",
            BodyPart::Torso => "torso",
            BodyPart::Head => "head",
            BodyPart::LeftArm => "left_arm",
            BodyPart::RightArm => "right_arm",
        }
    }

    /// The name people read (the studio's part picker).
    pub fn label(self) -> &'static str {
        match self {
            BodyPart::Legs => "Legs",
            BodyPart::Torso => "Torso",
            BodyPart::Head => "Head",
            BodyPart::LeftArm => "Left arm",
            BodyPart::RightArm => "Right arm",
        }
    }

    /// The part of each joint of a skeleton (`parents[j] < j`, the root first).
    pub fn of_joints(names: &[String], parents: &[i32]) -> Vec<BodyPart> {
        let mut parts: Vec<BodyPart> = Vec::with_capacity(names.len());
        for (j, name) in names.iter().enumerate() {
            let inherited = match parents[j] {
                p if p >= 0 => parts[p as usize],
                _ => BodyPart::Legs,
            };
            parts.push(from_name(name).unwrap_or(inherited));
        }
        parts
    }
}

/// The part a joint's name says, if it says one.
fn from_name(name: &str) -> Option<BodyPart> {
    let lower = name.to_ascii_lowercase();
    let has = |words: &[&str]| words.iter().any(|w| lower.contains(w));
    if has(&[
        "clavicle", "shoulder", "humerus", "arm", "radius", "elbow", "wrist", "hand",
    ]) {
        return match side_of(name) {
            Side::Left => Some(BodyPart::LeftArm),
            Side::Right => Some(BodyPart::RightArm),
            Side::Centre => Some(BodyPart::Torso),
        };
    }
    if has(&[
        "hip", "femur", "leg", "knee", "tibia", "foot", "ankle", "toe",
    ]) {
        return Some(BodyPart::Legs);
    }
    if has(&["head"]) {
        return Some(BodyPart::Head);
    }
    if has(&["spine", "back", "thorax", "chest", "neck", "torso"]) {
        return Some(BodyPart::Torso);
    }
    None
}

impl fmt::Display for BodyPart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BodyPart {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BodyPart::ALL
            .into_iter()
            .find(|p| p.name() == s.trim())
            .ok_or_else(|| {
                let names: Vec<&str> = BodyPart::ALL.iter().map(|p| p.name()).collect();
                format!(
                    "unknown body part `{s}`; the parts are: {}",
                    names.join(", ")
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parts_of(names: &[&str], parents: &[i32]) -> Vec<&'static str> {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        BodyPart::of_joints(&names, parents)
            .into_iter()
            .map(BodyPart::name)
            .collect()
    }

    #[test]
    fn both_data_sets_rigs_split_into_their_parts() {
        // HDM05's rig.
        let cmu = [
            "root",
            "lfemur",
            "ltibia",
            "lfoot",
            "rfemur",
            "rtibia",
            "rfoot",
            "lowerback",
            "upperback",
            "thorax",
            "lowerneck",
            "upperneck",
            "head",
            "lclavicle",
            "lhumerus",
            "lradius",
            "lwrist",
            "rclavicle",
            "rhumerus",
            "rradius",
            "rwrist",
        ];
        let cmu_parents = [
            -1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 10, 11, 9, 13, 14, 15, 9, 17, 18, 19,
        ];
        let legs = ["legs"; 7];
        let arm = |side| [side; 4];
        let expected: Vec<&str> = [
            &legs[..],
            &["torso"; 5],
            &["head"],
            &arm("left_arm"),
            &arm("right_arm"),
        ]
        .concat();
        assert_eq!(parts_of(&cmu, &cmu_parents), expected);
        // Bandai's.
        let bandai = [
            "Hips",
            "Spine",
            "Chest",
            "Neck",
            "Head",
            "Shoulder_L",
            "UpperArm_L",
            "LowerArm_L",
            "Hand_L",
            "Shoulder_R",
            "UpperArm_R",
            "LowerArm_R",
            "Hand_R",
            "UpperLeg_L",
            "LowerLeg_L",
            "Foot_L",
            "UpperLeg_R",
            "LowerLeg_R",
            "Foot_R",
        ];
        let parents = [
            -1, 0, 1, 2, 3, 2, 5, 6, 7, 2, 9, 10, 11, 0, 13, 14, 0, 16, 17,
        ];
        let expected: Vec<&str> = [
            &["legs"][..],
            &["torso"; 3],
            &["head"],
            &arm("left_arm"),
            &arm("right_arm"),
            &["legs"; 6],
        ]
        .concat();
        assert_eq!(parts_of(&bandai, &parents), expected);
        // A name that says nothing follows its parent.
        assert_eq!(
            parts_of(&["root", "lhumerus", "thing"], &[-1, 0, 1]),
            ["legs", "left_arm", "left_arm"]
        );
    }

    #[test]
    fn names_parse_and_unknown_ones_list_the_parts() {
        assert_eq!("right_arm".parse::<BodyPart>(), Ok(BodyPart::RightArm));
        let e = "tail".parse::<BodyPart>().unwrap_err();
        assert!(e.contains("legs, torso, head, left_arm, right_arm"), "{e}");
    }
}
