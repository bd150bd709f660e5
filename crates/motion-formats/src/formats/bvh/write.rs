//! The BVH writer: a skeleton, its channel layout and a motion to BVH text, Y up, in
//! centimetres, with Euler angles kept continuous over time.

use super::Channel;
use crate::kinematics::Motion;
use crate::rotation::{self, Axis};
use crate::skeleton::Skeleton;
use glam::Vec3;
use std::fmt::Write as _;

/// The layout the writer uses when none is given: the root gets positions plus
/// Z-Y-X rotations, every other joint Z-Y-X rotations (the `amc2bvh` convention,
/// which Blender and MotionBuilder read).
pub fn standard_channels(skeleton: &Skeleton) -> Vec<Vec<Channel>> {
    use Axis::*;
    let rot = [
        Channel::Rotation(Z),
        Channel::Rotation(Y),
        Channel::Rotation(X),
    ];
    skeleton
        .joints
        .iter()
        .map(|j| {
            let mut c = Vec::new();
            if j.parent.is_none() {
                c.extend([
                    Channel::Position(X),
                    Channel::Position(Y),
                    Channel::Position(Z),
                ]);
            }
            c.extend(rot);
            c
        })
        .collect()
}

/// [`standard_channels`], with position channels also on every other joint marked
/// in `translating`, which the standard layout would pin to its offset.
pub fn channels_translating(skeleton: &Skeleton, translating: &[bool]) -> Vec<Vec<Channel>> {
    use Axis::*;
    let mut channels = standard_channels(skeleton);
    for ((chans, joint), &translates) in channels.iter_mut().zip(&skeleton.joints).zip(translating)
    {
        if translates && joint.parent.is_some() {
            let positions = [
                Channel::Position(X),
                Channel::Position(Y),
                Channel::Position(Z),
            ];
            chans.splice(0..0, positions);
        }
    }
    channels
}

/// The layout for writing `motion` as it is: position channels on every joint it
/// translates (`Motion::translating_joints`), see [`channels_translating`].
pub fn motion_channels(skeleton: &Skeleton, motion: &Motion) -> Vec<Vec<Channel>> {
    channels_translating(skeleton, &motion.translating_joints(skeleton))
}

/// Writes a BVH file, Y up, in centimetres, with each joint's channels in the given
/// order and the frame time `1 / fps`. Euler angles are kept continuous over time.
///
/// Every joint's rotation channels must be three different axes, or none (then the
/// joint must not rotate).
pub fn write(
    skeleton: &Skeleton,
    channels: &[Vec<Channel>],
    motion: &Motion,
) -> crate::error::Result<String> {
    const CM: f32 = 100.0;
    let invalid = |m: String| crate::error::Error::Invalid(m);
    if skeleton.is_empty() {
        return Err(invalid("cannot write a BVH file without joints".into()));
    }
    if channels.len() != skeleton.len() || motion.joints != skeleton.len() {
        return Err(invalid(
            "skeleton, channels and motion disagree on the joint count".into(),
        ));
    }
    let mut orders: Vec<Option<[Axis; 3]>> = Vec::with_capacity(skeleton.len());
    for (joint, chans) in skeleton.joints.iter().zip(channels) {
        let axes: Vec<Axis> = chans
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(*a),
                Channel::Position(_) => None,
            })
            .collect();
        match axes.as_slice() {
            [] => orders.push(None),
            &[a, b, c] if rotation::is_tait_bryan(&[a, b, c]) => orders.push(Some([a, b, c])),
            _ => {
                return Err(invalid(format!(
                    "joint `{}`: the writer needs three different rotation axes, got {:?}",
                    joint.name, axes
                )));
            }
        }
    }

    let mut out = String::from("HIERARCHY\n");
    write_joint_tree(skeleton, channels, &mut out, CM);
    let _ = writeln!(out, "MOTION\nFrames: {}", motion.frames());
    let _ = writeln!(out, "Frame Time: {:.10}", 1.0 / motion.fps as f64);

    // Values follow the hierarchy as written: depth first.
    let order = depth_first(skeleton);
    let mut previous: Vec<Option<[f64; 3]>> = vec![None; skeleton.len()];
    for f in 0..motion.frames() {
        let rots = motion.frame_rotations(f);
        let trans = motion.frame_translations(f);
        let mut first = true;
        for &j in &order {
            let angles = orders[j].map(|order| {
                let a =
                    rotation::decompose_continuous(rotation::to_f64(rots[j]), order, previous[j]);
                previous[j] = Some(a);
                a
            });
            let mut rot_index = 0;
            for ch in &channels[j] {
                let v = match ch {
                    Channel::Position(a) => (trans[j] * CM)[a.index()] as f64,
                    Channel::Rotation(_) => {
                        let v = angles.expect("rotation channels have an order")[rot_index];
                        rot_index += 1;
                        v
                    }
                };
                if !first {
                    out.push(' ');
                }
                first = false;
                let _ = write!(out, "{}", Fixed(v));
            }
        }
        out.push('\n');
    }
    Ok(out)
}

/// Six decimals, no `-0.000000`.
struct Fixed(f64);

impl std::fmt::Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = if self.0.abs() < 5e-7 { 0.0 } else { self.0 };
        write!(f, "{v:.6}")
    }
}

fn write_joint_tree(skeleton: &Skeleton, channels: &[Vec<Channel>], out: &mut String, cm: f32) {
    fn offset(out: &mut String, indent: &str, v: Vec3) {
        let v = v.as_dvec3();
        let _ = writeln!(
            out,
            "{indent}OFFSET {} {} {}",
            Fixed(v.x),
            Fixed(v.y),
            Fixed(v.z)
        );
    }
    fn recurse(
        s: &Skeleton,
        ch: &[Vec<Channel>],
        j: usize,
        depth: usize,
        out: &mut String,
        cm: f32,
    ) {
        let indent = "\t".repeat(depth);
        let joint = &s.joints[j];
        let kind = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = writeln!(out, "{indent}{kind} {}\n{indent}{{", joint.name);
        let inner = format!("{indent}\t");
        offset(out, &inner, joint.offset * cm);
        let names: Vec<String> = ch[j].iter().map(|c| c.name()).collect();
        let _ = writeln!(out, "{inner}CHANNELS {} {}", names.len(), names.join(" "));
        let children: Vec<usize> = s.children(j).collect();
        for c in &children {
            recurse(s, ch, *c, depth + 1, out, cm);
        }
        if children.is_empty() {
            let _ = writeln!(out, "{inner}End Site\n{inner}{{");
            offset(
                out,
                &format!("{inner}\t"),
                joint.end_site.unwrap_or(Vec3::ZERO) * cm,
            );
            let _ = writeln!(out, "{inner}}}");
        }
        let _ = writeln!(out, "{indent}}}");
    }
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if joint.parent.is_none() {
            recurse(skeleton, channels, j, 0, out, cm);
        }
    }
}

/// Joint indices in depth-first pre-order, roots in index order: the order in which
/// BVH lists joints and their channel values.
pub fn depth_first(skeleton: &Skeleton) -> Vec<usize> {
    fn visit(s: &Skeleton, j: usize, out: &mut Vec<usize>) {
        out.push(j);
        for c in s.children(j) {
            visit(s, c, out);
        }
    }
    let mut out = Vec::with_capacity(skeleton.len());
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if joint.parent.is_none() {
            visit(skeleton, j, &mut out);
        }
    }
    out
}
