//! Crossfading the decoder's output over a timeline's transition.
//!
//! The decoder was trained on the classes' own labels (and the mixtures stage 2
//! draws), and a rotation decoder fed the in-between class vectors of a transition
//! turns joints abruptly there: the 6-D output passes near the shapes where
//! Gram-Schmidt turns fast, and forward kinematics carries a hip's or a spine's turn
//! to every joint below it. So during a transition each frame's latent is decoded
//! under both keys' mixtures, and the two poses are crossfaded with the transition's
//! eased weight: every joint's rotation along an arc between the two (slerp), the
//! root's height and travel linearly, and the positions then by forward kinematics
//! on the rig, so bones stay rigid. A position decoder's poses are crossfaded
//! linearly. The LSTM's class vector still moves from key to key (`timeline`), so
//! the latent path is the paper's smooth transition.
//!
//! The arc is the shortest at the transition's first frame and then follows the two
//! rotations continuously ([`ArcFollower`]), even past half a turn. Both poses move
//! while they fade, and the shortest arc between a walking arm and one waving above
//! the head changes sides when their angle crosses 180 degrees: the crossfaded arm
//! then swung across in one frame (Bandai's walk, wave-right-hand at 4 s, walk at 8 s,
//! seeds 1-8: the upper arm turned 156 degrees between two frames, and 3 of the 16
//! switches peaked at 6.8-16.7x real walking's 99th percentile of acceleration).
//!
//! Measured by `eval`'s timeline table (A, then B at 4 s, then A at 8 s, every
//! ordered pair; the mean peak acceleration in the second around a switch over real
//! test clips' 99th percentile), against decoding the in-between class vector on a
//! linear ramp: HDM05 4.41x to 2.16x (the same seconds without a switch: 0.99x),
//! Bandai 3.43x to 2.66x (1.81x), the HDM05 position decoder 1.37x to 0.71x; the
//! segments read as their key's class as before. Crossfading the raw 6-D outputs
//! linearly instead of slerping measured 3.1x on HDM05 in a scratch run: the lerp
//! of two rotations far apart passes near a zero column, where Gram-Schmidt flips.
//! Following the arc instead of taking the shortest at every frame (session 20, the
//! shipped models): HDM05 1.54x to 1.15x (worst 24x to 7.8x), Bandai 1.65x to 0.82x
//! (worst 17x to 3.8x), every other figure of the reports the same.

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
        let mut arcs = ArcFollower::default();
        for (n, &(i, mix, w)) in fading.iter().enumerate() {
            // A transition's frames are consecutive and fade to one mixture; a gap or
            // another mixture starts the next one (keys may be a transition apart).
            if n == 0 || fading[n - 1].0 + 1 != i || fading[n - 1].1 != mix {
                arcs.restart();
            }
            let pose = &mut poses[i * pose_dim..(i + 1) * pose_dim];
            match (&mut rotations, &to_rotations, &self.data.rotations) {
                (Some(rotations), Some(to_rotations), Some(info)) => {
                    let dim = info.rig.dim();
                    let frame = &mut rotations[i * dim..(i + 1) * dim];
                    arcs.slerp_frame(frame, &to_rotations[n * dim..(n + 1) * dim], w);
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

/// Each joint's rotation from one key's pose to the other's over a transition: slerp
/// from q_a to q_b (glam's `slerp_long`, which keeps q_b's sign), the sign of
/// r = q_a^-1 q_b (q and -q are one rotation, turned the two ways round) chosen at
/// each frame nearest the last frame's, the shortest at the first. So the blend moves
/// on as the two poses do; past half a turn it goes the long way round rather than
/// jump to the other side.
#[derive(Debug, Default)]
struct ArcFollower {
    /// Each joint's r at the last frame; empty at a transition's start.
    last: Vec<Quat>,
}

impl ArcFollower {
    /// The next frame starts a transition.
    fn restart(&mut self) {
        self.last.clear();
    }

    /// One frame of rotation features (root values, then a 6-D block a joint) moved
    /// `w` of the way to `to`: the root's values linearly, each joint along its arc.
    fn slerp_frame(&mut self, frame: &mut [f32], to: &[f32], w: f32) {
        for (a, b) in frame[..ROOT_VALUES].iter_mut().zip(&to[..ROOT_VALUES]) {
            *a += w * (b - *a);
        }
        let quat =
            |s: &[f32]| Quat::from_mat3(&rotation::from_6d([s[0], s[1], s[2], s[3], s[4], s[5]]));
        let start = self.last.is_empty();
        let blocks = frame[ROOT_VALUES..].chunks_exact_mut(6);
        for (j, (a, b)) in blocks.zip(to[ROOT_VALUES..].chunks_exact(6)).enumerate() {
            let (qa, mut qb) = (quat(a), quat(b));
            let mut r = qa.inverse() * qb;
            let sign_from = if start { Quat::IDENTITY } else { self.last[j] };
            if r.dot(sign_from) < 0.0 {
                (r, qb) = (-r, -qb);
            }
            match start {
                true => self.last.push(r),
                false => self.last[j] = r,
            }
            // A whole turn round (q_b = -q_a) is no turn; slerp_long would halve the
            // zero chord between them there.
            if qa.dot(qb) < -1.0 + 1e-6 {
                qb = -qb;
            }
            // The way round q_b's sign says: at a transition's first frame the shortest,
            // as `slerp` takes it, the same numbers.
            let turned = qa.slerp_long(qb, w);
            a.copy_from_slice(&rotation::matrix_to_6d(Mat3::from_quat(turned)));
        }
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
        ArcFollower::default().slerp_frame(&mut frame, &to, 0.25);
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

    /// Two poses that turn apart past half a turn while they fade: the blend must
    /// turn smoothly frame to frame, where the shortest arc swaps sides at 180
    /// degrees and the blend jumps across.
    #[test]
    fn the_blend_follows_two_rotations_past_half_a_turn_without_a_jump() {
        let six = |q: Quat| rotation::matrix_to_6d(Mat3::from_quat(q));
        let frame_of = |q: Quat| {
            let mut f = vec![0.0; ROOT_VALUES];
            f.extend(six(q));
            f
        };
        let read = |f: &[f32]| Quat::from_mat3(&rotation::from_6d(f[3..9].try_into().unwrap()));
        let a = Quat::from_rotation_x(0.3);
        let mut arcs = ArcFollower::default();
        let (mut last, mut largest) = (None::<Quat>, 0.0f32);
        // b turns from 150 to 210 degrees away from a about y, at a constant weight.
        for k in 0..=60 {
            let b = a * Quat::from_rotation_y((150.0 + k as f32).to_radians());
            let mut frame = frame_of(a);
            arcs.slerp_frame(&mut frame, &frame_of(b), 0.5);
            let q = read(&frame);
            if let Some(p) = last {
                largest = largest.max(p.angle_between(q).to_degrees());
            }
            last = Some(q);
        }
        // Half of one degree a frame; the swap would turn the blend 180 degrees.
        assert!(
            largest < 1.0,
            "the blend turned {largest} degrees in a frame"
        );
        // The first frame is the shortest arc, as slerp gives it.
        let mut arcs = ArcFollower::default();
        let b = a * Quat::from_rotation_y(150f32.to_radians());
        let mut frame = frame_of(a);
        arcs.slerp_frame(&mut frame, &frame_of(b), 0.5);
        let expected = a.slerp(b, 0.5);
        let got = read(&frame);
        let off = (got - expected).length().min((got + expected).length());
        assert!(off < 1e-4, "{got:?} vs {expected:?}");
    }
}
