//! Forward kinematics in burn: the rotation decoder's output turned into the position
//! features that C, D, the losses and the evaluation see, differentiably, so that the
//! gradients of all of them reach the decoder. Bones keep their length by
//! construction: every position is a chain of rotated rest offsets.
//!
//! On the CPU backend the kinematics run as one fused op (`fk_op`) whose forward is
//! [`PoseFk::positions`], the sampler's own code; `tests/model_fk.rs` checks it
//! against burn's ops and its gradients against finite differences.

use burn::prelude::*;
use glam::{Quat, Vec3};

use crate::dataset::Normalisation;
use crate::dataset::rig::{ROOT_VALUES, Rig};
use crate::rotation::{from_6d, to_6d};

/// The rig and the two normalisations between which the decoder's output is turned.
#[derive(Debug, Clone)]
pub struct PoseFk {
    pub rig: Rig,
    /// Of the rotation features (the decoder's output space).
    pub rotation: Normalisation,
    /// Of the position features (the space C, D and the losses work in).
    pub position: Normalisation,
    /// Whether each rig joint has children (a leaf's world rotation is never needed).
    has_children: Vec<bool>,
    /// The end joints (see [`output_rotations`](Self::output_rotations)).
    ends: Vec<EndJoint>,
}

/// A joint whose children are leaves along one bone.
#[derive(Debug, Clone)]
struct EndJoint {
    joint: usize,
    /// The bone's direction in the joint's frame (unit).
    bone: Vec3,
    /// The data's mean rotation of the joint, and where it points the bone.
    mean: Quat,
    mean_bone: Vec3,
}

impl PoseFk {
    /// Checks the sizes agree: the rig's, the two normalisations'.
    pub fn new(rig: Rig, rotation: Normalisation, position: Normalisation) -> Result<Self, String> {
        rig.check()?;
        if !rotation.is_usable(rig.dim()) || !position.is_usable(rig.position_dim()) {
            return Err(format!(
                "the rig makes {} rotation and {} position features; the normalisations have {} and {}",
                rig.dim(),
                rig.position_dim(),
                rotation.dim(),
                position.dim()
            ));
        }
        let mut has_children = vec![false; rig.len()];
        for &p in &rig.parents[1..] {
            has_children[p as usize] = true;
        }
        let ends = end_joints(&rig, &has_children)
            .into_iter()
            .map(|(joint, bone)| {
                let block = ROOT_VALUES + 6 * joint..ROOT_VALUES + 6 * joint + 6;
                let mean: [f32; 6] = rotation.mean[block].try_into().expect("6 values");
                let mean = Quat::from_mat3(&from_6d(mean)).normalize();
                EndJoint {
                    joint,
                    bone,
                    mean,
                    mean_bone: mean * bone,
                }
            })
            .collect();
        Ok(Self {
            rig,
            rotation,
            position,
            has_children,
            ends,
        })
    }

    /// Size of the decoder's output frame.
    pub fn rotation_dim(&self) -> usize {
        self.rig.dim()
    }

    /// The decoder's output frames, un-normalised: `frames * (3 + 6R)` rotation
    /// features. A leaf joint's rotation moves no kept joint, so nothing trains it:
    /// it is set to the data's mean rotation of that joint, not left to chance.
    pub fn rotation_features(&self, normalised: &[f32]) -> Vec<f32> {
        let mut raw = normalised.to_vec();
        self.rotation.denormalise(&mut raw);
        let dim = self.rig.dim();
        for frame in raw.chunks_exact_mut(dim) {
            for j in (0..self.rig.len()).filter(|&j| !self.has_children[j]) {
                let block = ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6;
                frame[block.clone()].copy_from_slice(&self.rotation.mean[block]);
            }
        }
        raw
    }

    /// The rotation features a GAN's clip carries out to exports and compositions:
    /// those of [`rotation_features`](Self::rotation_features), with each end joint's
    /// twist about its bone set from the bone's direction. An end joint (a forearm, a
    /// shin, the upper neck) has only leaves below it, along one bone, so its twist
    /// about that bone moves no kept joint, and a decoder trained on positions alone
    /// has nothing to train it (ACTOR's, which learns the data's rotations, keeps its
    /// own): its twist there is noise, and it spun forearms half a turn between two
    /// frames (most of HDM05's turns over 60 degrees a frame were forearms), which a
    /// skinned mesh shows and the player's positions do not. Here the joint takes the
    /// data's mean rotation swung along the shortest arc to where the decoder points
    /// the bone: every position stays as it was, and a hinge (HDM05's elbows and
    /// knees, one axis in the data) comes out as the data has it.
    ///
    /// `frames * (3 + 6R)` normalised rotation features -> the same, un-normalised.
    pub fn output_rotations(&self, normalised: &[f32]) -> Vec<f32> {
        let mut raw = self.rotation_features(normalised);
        for frame in raw.chunks_exact_mut(self.rig.dim()) {
            for end in &self.ends {
                let block = &mut frame[ROOT_VALUES + 6 * end.joint..][..6];
                let decoded = Quat::from_mat3(&from_6d(block[..].try_into().expect("6 values")));
                let points = (decoded * end.bone).normalize();
                let swing = Quat::from_rotation_arc(end.mean_bone, points);
                block.copy_from_slice(&to_6d(swing * end.mean));
            }
        }
        raw
    }

    /// [`forward`](Self::forward) on plain `f32`: `frames * (3 + 6R)` normalised
    /// rotation features -> `frames * 3J` normalised position features.
    pub fn positions(&self, normalised: &[f32]) -> Vec<f32> {
        self.positions_of(&self.rotation_features(normalised))
    }

    /// `frames * (3 + 6R)` un-normalised rotation features (as
    /// [`output_rotations`](Self::output_rotations) gives them) -> `frames * 3J`
    /// normalised position features.
    pub fn positions_of(&self, rotations: &[f32]) -> Vec<f32> {
        let mut positions = self.rig.position_features(rotations);
        self.position.normalise(&mut positions);
        positions
    }

    /// Normalised rotation features to normalised position features, frame by frame.
    ///
    /// r: [N, 3 + 6R] -> [N, 3J]
    pub fn forward(&self, r: Tensor<2>) -> Tensor<2> {
        match super::fk_op::fused_fk(self, r.clone()) {
            Some(out) => out,
            None => self.forward_generic(r),
        }
    }

    /// How far the decoder's rotations are from rotations before Gram-Schmidt makes
    /// them so: `||M^T M - I||^2` of each joint's two un-normalised 6-D columns
    /// `M = [a b]`, averaged over frames and the joints whose rotation moves a kept
    /// joint (the root and every joint with children). Every real frame scores 0.
    /// Where a column shrinks towards zero, or the two turn parallel, Gram-Schmidt's
    /// output turns fast for a small change of input: a decoder that passes there
    /// flips a limb between two frames (seen in HDM05's shipped model: a forearm
    /// turning 120 degrees in one frame at 30 fps where its first column was 0.09 long).
    ///
    /// r: [N, 3 + 6R] -> [1]
    pub fn orthonormality(&self, r: Tensor<2>) -> Tensor<1> {
        let device = r.device();
        let [n, _] = r.dims();
        let joints = self.rig.len();
        let row = |v: &[f32]| {
            Tensor::<1>::from_data(TensorData::new(v.to_vec(), [v.len()]), &device)
                .unsqueeze_dim::<2>(0)
        };
        let raw = r * row(&self.rotation.std) + row(&self.rotation.mean);
        let six = raw
            .narrow(1, ROOT_VALUES, 6 * joints)
            .reshape([n, joints, 2, 3]); // [N, R, column, xyz]
        let a = six.clone().narrow(2, 0, 1);
        let b = six.narrow(2, 1, 1);
        let aa = (a.clone() * a.clone()).sum_dim(3) - 1.0; // [N, R, 1, 1]
        let bb = (b.clone() * b.clone()).sum_dim(3) - 1.0;
        let ab = (a * b).sum_dim(3);
        let error = aa.square() + bb.square() + ab.square().mul_scalar(2.0);
        let used: Vec<f32> = (0..joints)
            .map(|j| f32::from(j == 0 || self.has_children[j]))
            .collect();
        let count = used.iter().sum::<f32>().max(1.0) as f64;
        let mask = Tensor::<1>::from_data(TensorData::new(used, [joints]), &device)
            .reshape([1, joints, 1, 1]);
        (error * mask).sum().div_scalar(n as f64 * count)
    }

    /// [`forward`](Self::forward) in burn's own ops, for any backend.
    ///
    /// r: [N, 3 + 6R] -> [N, 3J]
    pub fn forward_generic(&self, r: Tensor<2>) -> Tensor<2> {
        let device = r.device();
        let [n, _] = r.dims();
        let row = |v: &[f32]| {
            Tensor::<1>::from_data(TensorData::new(v.to_vec(), [v.len()]), &device)
                .unsqueeze_dim::<2>(0)
        };
        let raw = r * row(&self.rotation.std) + row(&self.rotation.mean);
        let joints = self.rig.len();
        let mut rot: Vec<Tensor<3>> = Vec::with_capacity(joints);
        let mut pos: Vec<Tensor<2>> = Vec::with_capacity(joints);
        for j in 0..joints {
            let local = rotation_matrices(raw.clone().narrow(1, ROOT_VALUES + 6 * j, 6)); // [N, 3, 3]
            if j == 0 {
                rot.push(local);
                pos.push(Tensor::zeros([n, 3], &device));
                continue;
            }
            let p = self.rig.parents[j] as usize;
            let offset =
                Tensor::<1>::from_data(TensorData::new(self.rig.offsets[j].to_vec(), [3]), &device)
                    .reshape([1, 1, 3]);
            // The parent's world rotation times the offset: [N, 3, 3] . [3] -> [N, 3].
            let moved = (rot[p].clone() * offset).sum_dim(2).reshape([n, 3]);
            pos.push(pos[p].clone() + moved);
            rot.push(if self.has_children[j] {
                rot[p].clone().matmul(local)
            } else {
                local
            });
        }
        let mut columns = vec![raw.narrow(1, 0, ROOT_VALUES)];
        columns.extend(self.rig.subset[1..].iter().map(|&j| pos[j].clone()));
        (Tensor::cat(columns, 1) - row(&self.position.mean)) / row(&self.position.std)
    }
}

/// Gram-Schmidt on each row's two 3-vectors: six: [N, 6] -> matrices [N, 3, 3] whose
/// columns are the orthonormalised vectors and their cross product (`rotation::from_6d`).
fn rotation_matrices(six: Tensor<2>) -> Tensor<3> {
    let a = six.clone().narrow(1, 0, 3);
    let b = six.narrow(1, 3, 3);
    let c0 = unit(a);
    let along = (c0.clone() * b.clone()).sum_dim(1); // [N, 1]
    let c1 = unit(b - c0.clone() * along);
    let c2 = cross(c0.clone(), c1.clone());
    Tensor::stack(vec![c0, c1, c2], 2)
}

/// v: [N, 3] -> v / |v|, with a floor under |v| so the gradient stays finite.
fn unit(v: Tensor<2>) -> Tensor<2> {
    let norm = ((v.clone() * v.clone()).sum_dim(1) + 1e-12).sqrt(); // [N, 1]
    v / norm
}

/// a, b: [N, 3] -> a x b [N, 3]
fn cross(a: Tensor<2>, b: Tensor<2>) -> Tensor<2> {
    let c = |t: &Tensor<2>, k: usize| t.clone().narrow(1, k, 1);
    let (ax, ay, az) = (c(&a, 0), c(&a, 1), c(&a, 2));
    let (bx, by, bz) = (c(&b, 0), c(&b, 1), c(&b, 2));
    Tensor::cat(
        vec![
            ay.clone() * bz.clone() - az.clone() * by.clone(),
            az * bx.clone() - ax.clone() * bz,
            ax * by - ay * bx,
        ],
        1,
    )
}

/// Rig joints but the root with children, all of them leaves whose rest offsets lie
/// along one direction: their twist about it moves no kept joint. Each with that
/// direction (unit, in the joint's frame).
fn end_joints(rig: &Rig, has_children: &[bool]) -> Vec<(usize, Vec3)> {
    (0..rig.len())
        .filter(|&j| j > 0 && has_children[j])
        .filter_map(|j| {
            let children: Vec<usize> = (0..rig.len())
                .filter(|&c| rig.parents[c] == j as i32)
                .collect();
            if children.iter().any(|&c| has_children[c]) {
                return None;
            }
            let bone = Vec3::from(rig.offsets[children[0]]).try_normalize()?;
            let along = |c: &usize| {
                (Vec3::from(rig.offsets[*c]).try_normalize())
                    .is_some_and(|d| d.dot(bone) > 1.0 - 1e-6)
            };
            children.iter().all(along).then_some((j, bone))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Root, elbow 0.3 m up, hand (a leaf) 0.25 m further along the forearm, the
    /// hand's position kept; the elbow's mean rotation a bend of 0.5 rad about x.
    fn arm() -> PoseFk {
        let rig = Rig {
            names: ["root", "elbow", "hand"].map(String::from).to_vec(),
            parents: vec![-1, 0, 1],
            offsets: vec![[0.0; 3], [0.0, 0.3, 0.0], [0.0, 0.25, 0.0]],
            subset: vec![0, 2],
        };
        let mut mean = vec![0.0; rig.dim()];
        for j in 0..3 {
            let q = if j == 1 {
                Quat::from_rotation_x(0.5)
            } else {
                Quat::IDENTITY
            };
            mean[ROOT_VALUES + 6 * j..][..6].copy_from_slice(&to_6d(q));
        }
        let rotation = Normalisation {
            std: vec![1.0; mean.len()],
            mean,
        };
        let position = Normalisation {
            mean: vec![0.0; rig.position_dim()],
            std: vec![1.0; rig.position_dim()],
        };
        PoseFk::new(rig, rotation, position).unwrap()
    }

    #[test]
    fn an_end_joints_twist_goes_and_its_hinge_and_every_position_stay() {
        let fk = arm();
        let dim = fk.rig.dim();
        for (bend, twist) in [(1.2f32, 2.9f32), (-0.4, -1.7), (0.5, 0.0)] {
            let mut frame = fk.rotation.mean.clone();
            let elbow = Quat::from_rotation_x(bend) * Quat::from_rotation_y(twist);
            frame[ROOT_VALUES + 6..][..6].copy_from_slice(&to_6d(elbow));
            let mut normalised = frame.clone();
            fk.rotation.normalise(&mut normalised);
            let out = fk.output_rotations(&normalised);
            let got = from_6d(out[ROOT_VALUES + 6..][..6].try_into().unwrap());
            // The bend about x is the data's hinge; the twist about the bone is gone.
            let want = glam::Mat3::from_quat(Quat::from_rotation_x(bend));
            let off = (got - want)
                .abs()
                .to_cols_array()
                .into_iter()
                .fold(0.0, f32::max);
            assert!(
                off < 1e-5,
                "bend {bend}, twist {twist}: {off} off the hinge"
            );
            let before = fk.rig.position_features(&frame);
            let after = fk.rig.position_features(&out);
            for (a, b) in before.iter().zip(&after) {
                assert!(
                    (a - b).abs() < 1e-6,
                    "a position moved: {before:?} {after:?}"
                );
            }
            assert_eq!(out.len(), dim);
        }
    }
}
