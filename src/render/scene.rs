//! Draw data for the skeleton view, built on the CPU from joint positions.

use super::palette;
use crate::skeleton::side_of;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// One bone (a prism from `a` to `b`) or one joint (a sphere, `a == b`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Instance {
    /// xyz start, w radius.
    pub a: [f32; 4],
    pub b: [f32; 4],
    pub colour: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub colour: [f32; 4],
}

/// Everything one picture of the view needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub view_proj: glam::Mat4,
    pub eye: Vec3,
    pub bones: Vec<Instance>,
    pub joints: Vec<Instance>,
    pub lines: Vec<LineVertex>,
    pub background: [f32; 4],
}

/// The centre of the body, light on the view's dark background.
const CENTRE: [u8; 3] = [199, 204, 214];

/// A joint's colour by its body side (see [`palette`]).
pub fn side_colour(name: &str) -> [f32; 4] {
    palette::rgba(palette::side_rgb(side_of(name), CENTRE))
}

/// Bone radius by the depth of its child joint below the root: the torso and thighs
/// thickest, the limbs' ends thinnest, as a body is.
fn bone_radius(depth: usize) -> f32 {
    match depth {
        0..=2 => 0.032,
        3 => 0.024,
        _ => 0.018,
    }
}

/// The head's sphere, larger than the other joints'.
const HEAD_RADIUS: f32 = 0.09;
const JOINT_RADIUS: f32 = 0.034;

/// Bones and joints of one pose. `tint` scales the colours (a dimmer figure for the
/// real clip shown for comparison, or for a ghost).
pub fn skeleton_instances(
    joints: &[String],
    parents: &[i32],
    pose: &[Vec3],
    offset: Vec3,
    tint: f32,
    bones: &mut Vec<Instance>,
    joints_out: &mut Vec<Instance>,
) {
    let dim = |c: [f32; 4]| [c[0] * tint, c[1] * tint, c[2] * tint, c[3]];
    // Parents come before their children, so one pass finds every joint's depth.
    let mut depth = vec![0usize; parents.len()];
    for (j, &p) in parents.iter().enumerate() {
        let colour = dim(side_colour(&joints[j]));
        let at = pose[j] + offset;
        if p >= 0 {
            depth[j] = depth[p as usize] + 1;
            let from = pose[p as usize] + offset;
            bones.push(Instance {
                a: [from.x, from.y, from.z, bone_radius(depth[j])],
                b: [at.x, at.y, at.z, 0.0],
                colour,
            });
        }
        let radius = match joints[j].to_ascii_lowercase().contains("head") {
            true => HEAD_RADIUS,
            false => JOINT_RADIUS,
        };
        joints_out.push(Instance {
            a: [at.x, at.y, at.z, radius],
            b: [at.x, at.y, at.z, 0.0],
            colour,
        });
    }
}

/// A ground grid of 1 m squares (every 5th line stronger) around `centre`.
pub fn ground_grid(centre: Vec3, half_extent: i32) -> Vec<LineVertex> {
    let (cx, cz) = (centre.x.round() as i32, centre.z.round() as i32);
    let colour = |line: i32| {
        if line.rem_euclid(5) == 0 {
            [0.55, 0.58, 0.64, 1.0]
        } else {
            [0.36, 0.38, 0.42, 1.0]
        }
    };
    let (lo, hi) = (-half_extent, half_extent);
    let mut out = Vec::with_capacity(4 * (2 * half_extent as usize + 1));
    let mut line = |a: [f32; 3], b: [f32; 3], colour: [f32; 4]| {
        out.push(LineVertex {
            position: a,
            colour,
        });
        out.push(LineVertex {
            position: b,
            colour,
        });
    };
    for k in lo..=hi {
        let (x, z) = ((cx + k) as f32, (cz + k) as f32);
        line(
            [x, 0.0, (cz + lo) as f32],
            [x, 0.0, (cz + hi) as f32],
            colour(cx + k),
        );
        line(
            [(cx + lo) as f32, 0.0, z],
            [(cx + hi) as f32, 0.0, z],
            colour(cz + k),
        );
    }
    out
}
