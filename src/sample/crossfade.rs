//! Crossfading the decoder's output over a timeline's transition.
//!
//! The decoder was trained on the classes' own labels (and the mixtures stage 2
//! draws), and a rotation decoder fed the in-between class vectors of a transition
//! turns joints abruptly there: the 6-D output passes near the shapes where
//! Gram-Schmidt turns fast, and forward kinematics carries a hip's or a spine's turn
//! to every joint below it. So during a transition each frame's latent is decoded
//! under both keys' mixtures, and the two poses are crossfaded with the transition's
//! eased weight: every joint's rotation along the shortest arc between the two
//! (slerp), the root's height and travel linearly, and the positions then by forward
//! kinematics on the rig, so bones stay rigid. A position decoder's poses are
//! crossfaded linearly. The LSTM's class vector still moves from key to key
//! (`timeline`), so the latent path is the paper's smooth transition.
//!
//! Measured by `eval`'s timeline table (A, then B at 4 s, then A at 8 s, every
//! ordered pair; the mean peak acceleration in the second around a switch over real
//! test clips' 99th percentile), against decoding the in-between class vector on a
//! linear ramp: HDM05 4.41x to 2.16x (the same seconds without a switch: 0.99x),
//! Bandai 3.43x to 2.66x (1.81x), the HDM05 position decoder 1.37x to 0.71x; the
//! segments read as their key's class as before. Crossfading the raw 6-D outputs
//! linearly instead of slerping measured 3.1x on HDM05 in a scratch run: the lerp
//! of two rotations far apart passes near a zero column, where Gram-Schmidt flips.

use glam::{Mat3, Quat};

use super::{Decoded, Sampler, Timeline};
use crate::dataset::rig::ROOT_VALUES;
use crate::model::InferenceGenerator;
use crate::rotation;

impl Sampler {
    /// Decodes `latent` (frames x L, one frame every 1 / `fps` seconds from 0) under
    /// the timeline's mixtures, crossfading over its transitions: normalised poses,
    /// and a rotation decoder's rotation features, as
    /// [`InferenceGenerator::decode_frames`] returns them (no poses, an empty
    /// vector, where `what` asks for the rotations alone).
    pub(super) fn decode_crossfaded(
        &self,
        fast: &InferenceGenerator,
        timeline: &Timeline,
        latent: &[f32],
        fps: f32,
        what: &Decoded,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        let decode = |y: &[f32], latent: &[f32]| match what {
            Decoded::Poses => fast.decode_frames(y, latent),
            Decoded::Rotations(columns) => (
                Vec::new(),
                fast.decode_rotation_frames(y, latent, columns.as_deref()),
            ),
        };
        if let [key] = timeline.keys.as_slice() {
            return decode(&key.mix, latent);
        }
        let l = self.model.latent;
        let frames = latent.len() / l;
        let fades: Vec<_> = (0..frames)
            .map(|i| timeline.fade_at(i as f64 / fps as f64))
            .collect();
        let from: Vec<f32> = fades.iter().flat_map(|f| f.from.iter().copied()).collect();
        let (mut poses, mut rotations) = decode(&from, latent);
        let fading: Vec<(usize, &[f32], f32)> = (fades.iter().enumerate())
            .filter_map(|(i, f)| f.to.map(|(to, w)| (i, to, w)))
            .collect();
        if fading.is_empty() {
            return (poses, rotations);
        }
        let to: Vec<f32> = fading
            .iter()
            .flat_map(|(_, to, _)| to.iter().copied())
            .collect();
        let to_latent: Vec<f32> = (fading.iter())
            .flat_map(|&(i, _, _)| latent[i * l..(i + 1) * l].iter().copied())
            .collect();
        let (to_poses, to_rotations) = decode(&to, &to_latent);
        let pose_dim = poses.len() / frames;
        for (n, &(i, _, w)) in fading.iter().enumerate() {
            let pose = &mut poses[i * pose_dim..(i + 1) * pose_dim];
            match (&mut rotations, &to_rotations, &self.data.rotations) {
                (Some(rotations), Some(to_rotations), Some(info)) => {
                    let dim = info.rig.dim();
                    let frame = &mut rotations[i * dim..(i + 1) * dim];
                    slerp_frame(frame, &to_rotations[n * dim..(n + 1) * dim], w);
                    if *what == Decoded::Poses {
                        let mut positions = info.rig.position_features(frame);
                        self.data.norm.normalise(&mut positions);
                        pose.copy_from_slice(&positions);
                    }
                }
                _ => {
                    let target = &to_poses[n * pose_dim..(n + 1) * pose_dim];
                    for (a, b) in pose.iter_mut().zip(target) {
                        *a += w * (b - *a);
                    }
                }
            }
        }
        (poses, rotations)
    }
}

/// One frame of rotation features (root values, then a 6-D block a joint) moved `w`
/// of the way to `to`: the root's values linearly, each joint along the shortest arc.
fn slerp_frame(frame: &mut [f32], to: &[f32], w: f32) {
    for (a, b) in frame[..ROOT_VALUES].iter_mut().zip(&to[..ROOT_VALUES]) {
        *a += w * (b - *a);
    }
    let quat =
        |s: &[f32]| Quat::from_mat3(&rotation::from_6d([s[0], s[1], s[2], s[3], s[4], s[5]]));
    let blocks = frame[ROOT_VALUES..].chunks_exact_mut(6);
    for (a, b) in blocks.zip(to[ROOT_VALUES..].chunks_exact(6)) {
        let turned = quat(a).slerp(quat(b), w);
        a.copy_from_slice(&rotation::matrix_to_6d(Mat3::from_quat(turned)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_turns_along_the_shortest_arc_and_the_root_moves_linearly() {
        let six = |q: Quat| rotation::matrix_to_6d(Mat3::from_quat(q));
        let (a, b) = (Quat::from_rotation_y(0.2), Quat::from_rotation_x(1.4));
        let mut frame: Vec<f32> = vec![0.0, 1.0, 2.0];
        frame.extend(six(a));
        let mut to: Vec<f32> = vec![1.0, 3.0, 2.0];
        // The same rotation as b, its 6-D columns scaled as a decoder's may be.
        to.extend(six(b).map(|v| v * 2.5));
        slerp_frame(&mut frame, &to, 0.25);
        assert_eq!(frame[..ROOT_VALUES], [0.25, 1.5, 2.0]);
        let turned = Quat::from_mat3(&rotation::from_6d(frame[3..9].try_into().unwrap()));
        let expected = a.slerp(b, 0.25);
        // (q and -q are one rotation; `angle_between` is acos near 1, too coarse.)
        let off = (turned - expected)
            .length()
            .min((turned + expected).length());
        assert!(off < 1e-5, "{turned:?} vs {expected:?}");
        // A quarter of the way: a quarter of the angle from a, three quarters to b.
        let whole = a.angle_between(b);
        assert!((a.angle_between(turned) - 0.25 * whole).abs() < 1e-4);
    }
}
