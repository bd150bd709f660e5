//! Euler angles in any axis order, the way BVH and ASF spell rotations.
//!
//! An order `[a, b, c]` means the rotation `R_a(θ0) · R_b(θ1) · R_c(θ2)` acting on
//! column vectors: the BVH reading of `CHANNELS ... Zrotation Xrotation Yrotation`
//! is `Rz · Rx · Ry`. Decomposition works in f64 with the numerically stable
//! `atan2` form, so angles written out and read back rebuild the same rotation
//! even near gimbal lock.

use glam::{DMat3, DQuat, DVec3, Mat3, Quat, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    X,
    Y,
    Z,
}

/// The six orders of three distinct axes (Tait-Bryan angles), the ones BVH and ASF
/// files use.
pub const EULER_ORDERS: [[Axis; 3]; 6] = [
    [Axis::X, Axis::Y, Axis::Z],
    [Axis::X, Axis::Z, Axis::Y],
    [Axis::Y, Axis::X, Axis::Z],
    [Axis::Y, Axis::Z, Axis::X],
    [Axis::Z, Axis::X, Axis::Y],
    [Axis::Z, Axis::Y, Axis::X],
];

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    pub fn unit(self) -> DVec3 {
        match self {
            Axis::X => DVec3::X,
            Axis::Y => DVec3::Y,
            Axis::Z => DVec3::Z,
        }
    }

    pub fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
            Axis::Z => 'Z',
        }
    }

    pub fn from_letter(c: u8) -> Option<Axis> {
        match c.to_ascii_uppercase() {
            b'X' => Some(Axis::X),
            b'Y' => Some(Axis::Y),
            b'Z' => Some(Axis::Z),
            _ => None,
        }
    }
}

/// Rotation about one axis by an angle in degrees, in f64.
pub fn axis_rotation(axis: Axis, degrees: f64) -> DQuat {
    DQuat::from_axis_angle(axis.unit(), degrees.to_radians())
}

/// `R_order[0](angles[0]) · R_order[1](angles[1]) · ...`, degrees.
pub fn compose(order: &[Axis], degrees: &[f64]) -> DQuat {
    order
        .iter()
        .zip(degrees)
        .fold(DQuat::IDENTITY, |q, (&axis, &deg)| {
            q * axis_rotation(axis, deg)
        })
}

/// Checks that three axes are all different (a Tait-Bryan order, the only kind a
/// decomposition needs to produce).
pub fn is_tait_bryan(order: &[Axis; 3]) -> bool {
    order[0] != order[1] && order[1] != order[2] && order[0] != order[2]
}

/// Splits a rotation into angles (degrees) for a Tait-Bryan order.
pub fn decompose(q: DQuat, order: [Axis; 3]) -> [f64; 3] {
    debug_assert!(is_tait_bryan(&order));
    let m = DMat3::from_quat(q.normalize());
    // r(row, col); glam stores columns.
    let r = |row: usize, col: usize| m.col(col)[row];
    let (i, j, k) = (order[0].index(), order[1].index(), order[2].index());
    // +1 for an even permutation of (x, y, z), -1 for an odd one.
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let b = (s * r(i, k)).atan2((r(i, i).powi(2) + r(i, j).powi(2)).sqrt());
    let (a, c) = if b.cos() > 1e-9 {
        ((-s * r(j, k)).atan2(r(k, k)), (-s * r(i, j)).atan2(r(i, i)))
    } else {
        // Gimbal lock: only a ± c is defined; put it all into the first angle.
        let a = (s * r(k, j)).atan2(r(j, j));
        (a, 0.0)
    };
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// Decomposes `q` choosing, of the two equivalent Tait-Bryan solutions and all their
/// 360-degree turns, the angles nearest `previous`, so curves over time never jump.
pub fn decompose_continuous(q: DQuat, order: [Axis; 3], previous: Option<[f64; 3]>) -> [f64; 3] {
    let first = decompose(q, order);
    let Some(prev) = previous else {
        return first;
    };
    let second = [first[0] + 180.0, 180.0 - first[1], first[2] + 180.0];
    let unwrap = |mut angles: [f64; 3]| {
        for (a, p) in angles.iter_mut().zip(prev) {
            *a += 360.0 * ((p - *a) / 360.0).round();
        }
        angles
    };
    let (u1, u2) = (unwrap(first), unwrap(second));
    let dist = |u: &[f64; 3]| {
        u.iter()
            .zip(prev)
            .map(|(a, p)| (a - p).powi(2))
            .sum::<f64>()
    };
    if dist(&u1) <= dist(&u2) { u1 } else { u2 }
}

/// The continuous 6-D representation of a rotation (Zhou et al., CVPR 2019): the
/// first two columns of its matrix, `[c0.x, c0.y, c0.z, c1.x, c1.y, c1.z]`. Unlike
/// Euler angles or quaternions it has no jumps, so a network can output it.
pub fn to_6d(q: Quat) -> [f32; 6] {
    matrix_to_6d(Mat3::from_quat(q.normalize()))
}

/// [`to_6d`] of a rotation matrix.
pub fn matrix_to_6d(m: Mat3) -> [f32; 6] {
    let (a, b) = (m.x_axis, m.y_axis);
    [a.x, a.y, a.z, b.x, b.y, b.z]
}

/// The rotation matrix nearest in spirit to any 6 numbers: Gram-Schmidt on the two
/// columns, the third their cross product. Inverts [`to_6d`]; a degenerate input (a
/// zero or parallel column) still gives a rotation.
pub fn from_6d(v: [f32; 6]) -> Mat3 {
    let a = Vec3::new(v[0], v[1], v[2]);
    let b = Vec3::new(v[3], v[4], v[5]);
    let c0 = a.try_normalize().unwrap_or(Vec3::X);
    let c1 = (b - c0 * c0.dot(b))
        .try_normalize()
        .unwrap_or_else(|| c0.any_orthonormal_vector());
    Mat3::from_cols(c0, c1, c0.cross(c1))
}

pub fn to_f32(q: DQuat) -> Quat {
    Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32)
}

pub fn to_f64(q: Quat) -> DQuat {
    DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_follows_column_vector_convention() {
        // Rz(90) · Rx(90) applied to +Y: Rx(90) takes Y to Z, Rz(90) leaves Z alone.
        let q = compose(&[Axis::Z, Axis::X], &[90.0, 90.0]);
        let v = q * DVec3::Y;
        assert!((v - DVec3::Z).length() < 1e-12, "{v}");
    }

    #[test]
    fn decompose_inverts_compose_in_every_order() {
        let mut seed = 12345u64;
        let mut rand = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for order in EULER_ORDERS {
            for _ in 0..500 {
                let angles = [rand() * 180.0, rand() * 89.0, rand() * 180.0];
                let q = compose(&order, &angles);
                let back = compose(&order, &decompose(q, order));
                assert!(q.dot(back).abs() > 1.0 - 1e-12, "{order:?} {angles:?}");
            }
            // Exactly at gimbal lock the rotation must still come back.
            let q = compose(&order, &[30.0, 90.0, 20.0]);
            let back = compose(&order, &decompose(q, order));
            assert!(q.dot(back).abs() > 1.0 - 1e-12, "{order:?} gimbal");
        }
    }

    #[test]
    fn continuous_decomposition_has_no_jumps() {
        let order = [Axis::Z, Axis::Y, Axis::X];
        let mut prev = None;
        for step in 0..720 {
            let z = step as f64; // spins twice around
            let q = compose(&order, &[z, 10.0, 5.0]);
            let angles = decompose_continuous(q, order, prev);
            if let Some(p) = prev {
                let jump: f64 = angles
                    .iter()
                    .zip(p)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(jump < 2.0, "step {step}: {p:?} -> {angles:?}");
            }
            let back = compose(&order, &angles);
            assert!(q.dot(back).abs() > 1.0 - 1e-12);
            prev = Some(angles);
        }
        assert!((prev.unwrap()[0] - 719.0).abs() < 1e-6);
    }

    #[test]
    fn six_d_round_trips_through_the_matrix() {
        let mut seed = 99u64;
        let mut rand = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..1000 {
            let angles = [rand() * 180.0, rand() * 89.0, rand() * 180.0];
            let q = to_f32(compose(&[Axis::Z, Axis::X, Axis::Y], &angles));
            let m = from_6d(to_6d(q));
            assert!(m.abs_diff_eq(Mat3::from_quat(q), 1e-6), "{angles:?}");
            let back = Quat::from_mat3(&m);
            assert!(back.dot(q).abs() > 1.0 - 1e-6);
        }
        // Any 6 numbers give a rotation: orthonormal, determinant +1.
        let m = from_6d([2.0, 0.1, -0.3, 0.5, 3.0, 0.2]);
        assert!((m.determinant() - 1.0).abs() < 1e-6);
        assert!((m.transpose() * m).abs_diff_eq(Mat3::IDENTITY, 1e-6));
        let m = from_6d([0.0; 6]);
        assert!((m.transpose() * m).abs_diff_eq(Mat3::IDENTITY, 1e-6));
    }
}
