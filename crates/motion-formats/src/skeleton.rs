//! The joint tree shared by every format: names, parents and rest offsets.
//!
//! Conventions, the same for BVH and ASF/AMC: metres, Y up, right-handed. Each joint
//! sits at the start of its bone; its rest offset is measured from its parent's
//! position in the parent's rest frame, and every rest orientation is the identity
//! (both formats describe the rest pose that way once ASF axes are folded into the
//! local rotations, see `formats::amc`).

use glam::Vec3;

#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    /// Index of the parent joint; always smaller than the joint's own index.
    pub parent: Option<usize>,
    /// Rest offset from the parent, metres.
    pub offset: Vec3,
    /// A BVH `End Site` (or an ASF leaf bone's tip) below this joint, metres.
    pub end_site: Option<Vec3>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Skeleton {
    pub joints: Vec<Joint>,
}

/// Which side of the body a joint is on, read from its name (for colouring and for
/// mirroring).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
    Centre,
}

impl Joint {
    /// A joint with no End Site below it.
    pub fn new(name: impl Into<String>, parent: Option<usize>, offset: Vec3) -> Self {
        Joint {
            name: name.into(),
            parent,
            offset,
            end_site: None,
        }
    }
}

impl Skeleton {
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    pub fn names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Parents as the clip JSON stores them: an index, or -1 for a root.
    pub fn parent_indices(&self) -> Vec<i32> {
        self.joints
            .iter()
            .map(|j| j.parent.map_or(-1, |p| p as i32))
            .collect()
    }

    pub fn children(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints
            .iter()
            .enumerate()
            .filter(move |(_, j)| j.parent == Some(joint))
            .map(|(i, _)| i)
    }
}

/// Reads the body side from a joint name: `Hand_L`, `LeftArm`, `lhumerus`, `l_knee`...
pub fn side_of(name: &str) -> Side {
    let lower = name.to_ascii_lowercase();
    let has = |s: &str| lower.contains(s);
    if has("left") || lower.ends_with("_l") || lower.ends_with(".l") || lower.starts_with("l_") {
        return Side::Left;
    }
    if has("right") || lower.ends_with("_r") || lower.ends_with(".r") || lower.starts_with("r_") {
        return Side::Right;
    }
    // CMU / HDM05 bone names: a leading `l` or `r` before a known body part.
    const PARTS: [&str; 12] = [
        "hipjoint", "femur", "tibia", "foot", "toes", "clavicle", "humerus", "radius", "wrist",
        "hand", "fingers", "thumb",
    ];
    for part in PARTS {
        if lower.len() == part.len() + 1 && lower.ends_with(part) {
            match lower.as_bytes()[0] {
                b'l' => return Side::Left,
                b'r' => return Side::Right,
                _ => {}
            }
        }
    }
    Side::Centre
}

/// The root's children on the left and on the right (the hips), by name, of joints
/// given with their parents (-1 for the root, which is joint 0).
pub fn hips(names: &[String], parents: &[i32]) -> Option<(usize, usize)> {
    let child =
        |side: Side| (1..names.len()).find(|&j| parents[j] == 0 && side_of(&names[j]) == side);
    Some((child(Side::Left)?, child(Side::Right)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_from_names() {
        assert_eq!(side_of("Hand_L"), Side::Left);
        assert_eq!(side_of("UpperLeg_R"), Side::Right);
        assert_eq!(side_of("lhumerus"), Side::Left);
        assert_eq!(side_of("rfoot"), Side::Right);
        assert_eq!(side_of("LeftArm"), Side::Left);
        assert_eq!(side_of("root"), Side::Centre);
        assert_eq!(side_of("lowerback"), Side::Centre);
        assert_eq!(side_of("Head"), Side::Centre);
    }

    #[test]
    fn the_hips_are_the_roots_children_on_each_side() {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        // HDM05's order (left first) and Bandai's names.
        let hdm05 = names(&["root", "lfemur", "ltibia", "rfemur", "lowerback"]);
        assert_eq!(hips(&hdm05, &[-1, 0, 1, 0, 0]), Some((1, 3)));
        let bandai = names(&["Hips", "Spine", "RightUpLeg", "LeftUpLeg"]);
        assert_eq!(hips(&bandai, &[-1, 0, 0, 0]), Some((3, 2)));
        // The right femur hung from the left one: no hip on the right, no pair.
        assert_eq!(hips(&hdm05, &[-1, 0, 0, 1, 0]), None);
    }
}
