//! Joint positions -> joint rotations, so generated clips can be written as BVH.
//!
//! BVH stores a fixed skeleton and rotations; the model makes positions. For every
//! frame, joints are visited parent first. A joint's world position follows from its
//! parent's fitted rotation and its fixed rest offset; its world rotation is then
//! chosen to carry its rest bones onto the generated bones, measured from where the
//! joint actually ended up (so an error at one joint is not handed down the chain):
//! - several children: the rotation that best aligns all child directions (least
//!   squares, Davenport's q-method), which fixes the twist;
//! - one child: the shortest arc from where the joint's previous-frame rotation
//!   carries its rest bone to the target (on the first frame, from where the
//!   parent carries it), so the bone turns no more than it must and its twist never
//!   flips, even when a limb swings through the direction opposite its rest bone;
//! - no child: the parent's rotation.
//!
//! Positions are reproduced up to what a rigid skeleton cannot express: bones whose
//! generated length differs from the rest length, and children of one joint that
//! move relative to each other (the spine against the hips).

use crate::kinematics::Motion;
use crate::skeleton::{Joint, Skeleton};
use glam::{DMat3, DQuat, DVec3, Vec3};

/// The skeleton of a fit: names and parents of the clip, offsets from `rest`.
pub fn skeleton(names: &[String], parents: &[i32], rest: &[Vec3]) -> Skeleton {
    let children = |j: usize| parents.contains(&(j as i32));
    Skeleton {
        joints: names
            .iter()
            .enumerate()
            .map(|(j, name)| Joint {
                name: name.clone(),
                parent: (parents[j] >= 0).then_some(parents[j] as usize),
                offset: rest[j],
                // A short tip along the bone into the leaf, so viewers draw leaf bones.
                end_site: (!children(j)).then(|| {
                    let dir = rest[j].normalize_or_zero();
                    dir * 0.05
                }),
            })
            .collect(),
    }
}

/// Fits local rotations to `frames * joints` world positions. Root translation is
/// the generated root; every other joint keeps its rest offset.
pub fn fit(
    parents: &[i32],
    rest: &[Vec3],
    positions: &[Vec3],
    fps: f32,
    translating: &[bool],
) -> Motion {
    let n = parents.len();
    let frames = positions.len() / n;
    let kids: Vec<Vec<usize>> = (0..n)
        .map(|j| (0..n).filter(|&c| parents[c] == j as i32).collect())
        .collect();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut translations = Vec::with_capacity(frames * n);
    let mut world = vec![DQuat::IDENTITY; n];
    let mut pos = vec![DVec3::ZERO; n];
    let mut previous_world = vec![DQuat::IDENTITY; n];
    for f in 0..frames {
        let target = &positions[f * n..(f + 1) * n];
        for j in 0..n {
            let p = parents[j];
            let base = if p < 0 {
                previous_world[j]
            } else {
                world[p as usize]
            };
            pos[j] = if p < 0 || translating[j] {
                target[j].as_dvec3()
            } else {
                pos[p as usize] + world[p as usize] * rest[j].as_dvec3()
            };
            let pairs: Vec<(DVec3, DVec3)> = kids[j]
                .iter()
                .filter(|&&c| !translating[c])
                .map(|&c| (rest[c].as_dvec3(), target[c].as_dvec3() - pos[j]))
                .filter(|(r, t)| r.length() > 1e-9 && t.length() > 1e-9)
                .collect();
            world[j] = match pairs.len() {
                0 => base,
                1 => {
                    let (r, t) = pairs[0];
                    let from = if f == 0 { base } else { previous_world[j] };
                    let carried = from * r;
                    (DQuat::from_rotation_arc(carried.normalize(), t.normalize()) * from)
                        .normalize()
                }
                _ => best_rotation(&pairs, base),
            };
            let local = if p < 0 {
                world[j]
            } else {
                world[p as usize].inverse() * world[j]
            };
            rotations.push(crate::rotation::to_f32(local.normalize()));
            translations.push(if p < 0 {
                target[j]
            } else if translating[j] {
                (world[p as usize].inverse() * (target[j].as_dvec3() - pos[p as usize])).as_vec3()
            } else {
                rest[j]
            });
        }
        previous_world.copy_from_slice(&world);
    }
    Motion {
        fps,
        joints: n,
        rotations,
        translations,
    }
}

/// The rotation R that best maps each rest direction onto its target direction
/// (Wahba's problem, unit weights), by Davenport's q-method: the quaternion is the
/// eigenvector of the largest eigenvalue of a symmetric 4x4 matrix. `hint` picks
/// the sign (and breaks ties) so consecutive frames stay close.
fn best_rotation(pairs: &[(DVec3, DVec3)], hint: DQuat) -> DQuat {
    // B = sum t r^T; we want max over R of sum t . (R r) = tr(R^T B).
    let mut b = DMat3::ZERO;
    for (r, t) in pairs {
        let (r, t) = (r.normalize(), t.normalize());
        b += DMat3::from_cols(t * r.x, t * r.y, t * r.z);
    }
    let e = |row: usize, col: usize| b.col(col)[row];
    let sigma = e(0, 0) + e(1, 1) + e(2, 2);
    let z = [e(2, 1) - e(1, 2), e(0, 2) - e(2, 0), e(1, 0) - e(0, 1)];
    // K in the order (w, x, y, z).
    let mut k = [[0.0f64; 4]; 4];
    k[0][0] = sigma;
    for i in 0..3 {
        k[0][i + 1] = z[i];
        k[i + 1][0] = z[i];
        for j in 0..3 {
            k[i + 1][j + 1] = e(i, j) + e(j, i) - if i == j { sigma } else { 0.0 };
        }
    }
    // A 4x4 symmetric eigenproblem: nalgebra's solver, as for FID and the latent plot.
    let eigen = nalgebra::Matrix4::from_fn(|r, c| k[r][c]).symmetric_eigen();
    let best = eigen.eigenvalues.imax();
    let v = eigen.eigenvectors.column(best);
    let q = DQuat::from_xyzw(v[1], v[2], v[3], v[0]).normalize();
    if q.dot(hint) < 0.0 { -q } else { q }
}

/// Joints that move against their parent rather than turn about it: their distance
/// to the parent varies by more than 10 cm and a quarter of its mean over the clip
/// (a placeholder root on the floor with the hips travelling away from it). BVH
/// gives them position channels, as such files do; every other bone keeps its length.
pub fn translating_joints(parents: &[i32], positions: &[Vec3]) -> Vec<bool> {
    let n = parents.len();
    let frames = positions.len() / n.max(1);
    (0..n)
        .map(|j| {
            let p = parents[j];
            if p < 0 || frames == 0 {
                return false;
            }
            let lengths: Vec<f32> = (0..frames)
                .map(|f| positions[f * n + j].distance(positions[f * n + p as usize]))
                .collect();
            let (lo, hi) = lengths
                .iter()
                .fold((f32::MAX, f32::MIN), |(a, b), &l| (a.min(l), b.max(l)));
            let mean = lengths.iter().sum::<f32>() / frames as f32;
            hi - lo > 0.1 && hi - lo > 0.25 * mean
        })
        .collect()
}

/// Mean and largest distance (metres) between two position sets of equal size.
pub fn position_error(a: &[Vec3], b: &[Vec3]) -> (f32, f32) {
    let d: Vec<f32> = a.iter().zip(b).map(|(p, q)| p.distance(*q)).collect();
    let mean = d.iter().sum::<f32>() / d.len().max(1) as f32;
    (mean, d.iter().copied().fold(0.0, f32::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_method_recovers_a_known_rotation() {
        let truth = DQuat::from_euler(glam::EulerRot::ZYX, 0.7, -0.4, 1.9);
        let rest = [
            DVec3::new(1.0, 0.2, 0.0),
            DVec3::new(-0.3, 1.0, 0.5),
            DVec3::new(0.0, -0.2, 1.0),
        ];
        let pairs: Vec<_> = rest.iter().map(|r| (*r, truth * *r)).collect();
        let q = best_rotation(&pairs, DQuat::IDENTITY);
        assert!(q.dot(truth).abs() > 1.0 - 1e-10, "{q:?} vs {truth:?}");
        // Two directions are enough to fix the twist.
        let q = best_rotation(&pairs[..2], DQuat::IDENTITY);
        assert!(q.dot(truth).abs() > 1.0 - 1e-10);
    }

    #[test]
    fn a_rigid_chain_is_reproduced_exactly() {
        // root -> (hip_l, hip_r, spine), spine -> head: a rigid body turning and moving.
        let parents = [-1, 0, 0, 0, 3];
        let rest = [
            Vec3::ZERO,
            Vec3::new(0.1, -0.05, 0.0),
            Vec3::new(-0.1, -0.05, 0.0),
            Vec3::new(0.0, 0.3, 0.0),
            Vec3::new(0.0, 0.25, 0.05),
        ];
        let mut positions = Vec::new();
        for f in 0..20 {
            let spin =
                glam::Quat::from_rotation_y(f as f32 * 0.3) * glam::Quat::from_rotation_x(0.2);
            let bend = glam::Quat::from_rotation_z(0.05 * f as f32);
            let root = Vec3::new(0.05 * f as f32, 0.9, 0.0);
            let spine = root + spin * rest[3];
            positions.extend([
                root,
                root + spin * rest[1],
                root + spin * rest[2],
                spine,
                spine + spin * bend * rest[4],
            ]);
        }
        let motion = fit(&parents, &rest, &positions, 30.0, &[false; 5]);
        let names: Vec<String> = (0..5).map(|i| format!("j{i}")).collect();
        let s = skeleton(&names, &parents, &rest);
        let back = crate::kinematics::forward(&s, &motion);
        let (mean, max) = position_error(&positions, &back);
        assert!(max < 1e-5, "mean {mean} max {max}");
    }
}
