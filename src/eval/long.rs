//! Long clips as animators use them: 10-second clips of each class, measured second
//! by second against real clips of the class. Short windows (the rest of the report)
//! say nothing of what happens past the training length; these figures do.
//!
//! Every statistic here is pure math on world positions (frames x joints, metres),
//! root-relative where motion is meant (so travel does not count as limb speed).

use glam::Vec3;

use super::mmd;
use super::protocol::STRIDE;
use super::report::{ClassLongScores, LongScores, RealLongScores};
use crate::dataset::{Dataset, Split, features};
use crate::sample::{SampleRequest, Sampler};

/// Length of the long clips `eval` generates.
pub const LONG_SECONDS: usize = 10;
/// Long clips per class (more where the late windows need more).
pub const LONG_CLIPS: usize = 8;
/// The seconds whose windows the late MMD_seq compares: 5 ..= 10.
pub const LATE_FROM_SECOND: usize = 5;

/// Sums of a motion statistic per second of a clip, to average over clips.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PerSecond {
    /// (sum, count) per second.
    pub sums: Vec<(f64, usize)>,
}

impl PerSecond {
    pub fn new(seconds: usize) -> Self {
        PerSecond {
            sums: vec![(0.0, 0); seconds],
        }
    }

    fn add(&mut self, second: usize, value: f64) {
        if let Some(slot) = self.sums.get_mut(second) {
            slot.0 += value;
            slot.1 += 1;
        }
    }

    /// The mean of each second, `None` where no frame fell in it.
    pub fn means(&self) -> Vec<Option<f64>> {
        self.sums
            .iter()
            .map(|&(s, n)| (n > 0).then(|| s / n as f64))
            .collect()
    }

    /// The mean over every second.
    pub fn overall(&self) -> Option<f64> {
        let (s, n) = self
            .sums
            .iter()
            .fold((0.0, 0), |(s, n), &(a, b)| (s + a, n + b));
        (n > 0).then(|| s / n as f64)
    }
}

/// Root-relative joint speed (m/s) and acceleration (m/s^2) of one clip, averaged over
/// the non-root joints, added to `speed` and `acceleration` by the second each frame
/// falls in. Frame t's speed is |q_{t+1} - q_t| fps, its acceleration
/// |q_{t+1} - 2 q_t + q_{t-1}| fps^2, where q_t is a joint minus the root.
pub fn add_motion(
    positions: &[Vec3],
    joints: usize,
    fps: f32,
    speed: &mut PerSecond,
    acceleration: &mut PerSecond,
) {
    if joints < 2 {
        return;
    }
    let frames = positions.len() / joints;
    let fps = fps as f64;
    let relative = |t: usize, j: usize| positions[t * joints + j] - positions[t * joints];
    for t in 0..frames.saturating_sub(1) {
        let second = (t as f64 / fps) as usize;
        let mut v = 0.0;
        let mut a = 0.0;
        for j in 1..joints {
            v += (relative(t + 1, j) - relative(t, j)).length() as f64;
            if t > 0 {
                let d2 = relative(t + 1, j) - 2.0 * relative(t, j) + relative(t - 1, j);
                a += d2.length() as f64;
            }
        }
        let n = (joints - 1) as f64;
        speed.add(second, v / n * fps);
        if t > 0 {
            acceleration.add(second, a / n * fps * fps);
        }
    }
}

/// Each inner frame's root-relative joint acceleration (m/s^2), averaged over the
/// non-root joints, as [`add_motion`] measures it: frames 1 .. T-1.
pub fn frame_accelerations(positions: &[Vec3], joints: usize, fps: f32) -> Vec<f64> {
    if joints < 2 {
        return Vec::new();
    }
    let frames = positions.len() / joints;
    let relative = |t: usize, j: usize| positions[t * joints + j] - positions[t * joints];
    let fps2 = (fps as f64).powi(2);
    (1..frames.saturating_sub(1))
        .map(|t| {
            let sum: f64 = (1..joints)
                .map(|j| {
                    let d2 = relative(t + 1, j) - 2.0 * relative(t, j) + relative(t - 1, j);
                    d2.length() as f64
                })
                .sum();
            sum / (joints - 1) as f64 * fps2
        })
        .collect()
}

/// The coefficient of variation (std / mean over frames) of each bone's length,
/// averaged over the bones: 0 for a rigid skeleton.
pub fn bone_length_cv(positions: &[Vec3], parents: &[i32]) -> f64 {
    let joints = parents.len();
    if joints == 0 {
        return 0.0;
    }
    let frames = positions.len() / joints;
    let mut cvs = Vec::new();
    for (j, &p) in parents.iter().enumerate() {
        if p < 0 || frames == 0 {
            continue;
        }
        let lengths: Vec<f64> = (0..frames)
            .map(|t| positions[t * joints + j].distance(positions[t * joints + p as usize]) as f64)
            .collect();
        let mean = lengths.iter().sum::<f64>() / frames as f64;
        if mean <= 1e-9 {
            continue;
        }
        let var = lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / frames as f64;
        cvs.push(var.sqrt() / mean);
    }
    cvs.iter().sum::<f64>() / cvs.len().max(1) as f64
}

/// The joints a body bends at: a parent above and exactly one child below (an elbow, a
/// knee, the neck), as (parent, joint, child).
pub fn hinges(parents: &[i32]) -> Vec<(usize, usize, usize)> {
    (0..parents.len())
        .filter_map(|j| {
            let p = usize::try_from(parents[j]).ok()?;
            let mut children = (0..parents.len()).filter(|&c| parents[c] == j as i32);
            let c = children.next()?;
            children.next().is_none().then_some((p, j, c))
        })
        .collect()
}

/// The angle at a hinge between its two bones, in degrees (180 straight, 0 folded
/// flat), of frame t.
fn hinge_angle(
    positions: &[Vec3],
    joints: usize,
    t: usize,
    (p, j, c): (usize, usize, usize),
) -> f32 {
    let at = |k: usize| positions[t * joints + k];
    (at(p) - at(j)).angle_between(at(c) - at(j)).to_degrees()
}

/// Quantiles of real clips' hinge angles that a generated clip's are held to.
const ANGLE_QUANTILES: (f64, f64) = (0.001, 0.999);

/// How far each hinge bends in real clips: its angle's 0.1st to 99.9th percentile.
/// A generated frame outside that range bends a joint further than the data does
/// (an elbow folded flat, a knee bent backwards), which the positions' statistics
/// above average away.
#[derive(Debug, Clone, PartialEq)]
pub struct AngleRange {
    joints: usize,
    hinges: Vec<(usize, usize, usize)>,
    /// Per hinge: (lowest, highest) angle, degrees.
    range: Vec<(f32, f32)>,
}

impl AngleRange {
    /// The range over every frame of `clips` (positions, frames x joints each).
    pub fn of_clips(clips: &[&[Vec3]], parents: &[i32]) -> Self {
        let joints = parents.len();
        let hinges = hinges(parents);
        let range = hinges
            .iter()
            .map(|&h| {
                let mut angles: Vec<f32> = clips
                    .iter()
                    .flat_map(|clip| {
                        (0..clip.len() / joints).map(move |t| hinge_angle(clip, joints, t, h))
                    })
                    .collect();
                angles.sort_by(f32::total_cmp);
                let at = |q: f64| {
                    let i =
                        ((angles.len() as f64 * q) as usize).min(angles.len().saturating_sub(1));
                    angles.get(i).copied().unwrap_or(0.0)
                };
                (at(ANGLE_QUANTILES.0), at(ANGLE_QUANTILES.1))
            })
            .collect();
        AngleRange {
            joints,
            hinges,
            range,
        }
    }

    /// (hinge-frames outside the range, hinge-frames) of one clip.
    pub fn outside(&self, positions: &[Vec3]) -> (usize, usize) {
        let frames = positions.len() / self.joints.max(1);
        let mut out = 0;
        for (&h, &(low, high)) in self.hinges.iter().zip(&self.range) {
            for t in 0..frames {
                let a = hinge_angle(positions, self.joints, t, h);
                out += usize::from(a < low || a > high);
            }
        }
        (out, frames * self.hinges.len())
    }
}

/// The share of hinge-frames outside `range` over several clips' (outside, total).
fn share(counts: &[(usize, usize)]) -> f64 {
    let (out, total) = counts.iter().fold((0, 0), |(o, n), &(a, b)| (o + a, n + b));
    out as f64 / total.max(1) as f64
}

/// Windows of `window` frames (each `window * dim` values) starting every `stride`
/// frames within frames `from..` of a clip of `frames * dim` values.
pub fn windows_from(
    clip: &[f32],
    dim: usize,
    from: usize,
    window: usize,
    stride: usize,
) -> Vec<f32> {
    let frames = clip.len() / dim.max(1);
    let mut out = Vec::new();
    let mut start = from;
    while start + window <= frames {
        out.extend_from_slice(&clip[start * dim..(start + window) * dim]);
        start += stride.max(1);
    }
    out
}

/// What generated long clips are compared with: per class, the real test clips' mean
/// root-relative joint speed and acceleration.
pub(super) struct LongReference {
    joints: usize,
    parents: Vec<i32>,
    fps: f32,
    /// Per class: (speed, acceleration) of real test clips; `None` without any.
    per_class: Vec<Option<(f64, f64)>>,
    /// The 99th percentile of real test clips' per-frame acceleration.
    acceleration_p99: f64,
    /// How far real train clips bend each hinge.
    angles: AngleRange,
}

impl LongReference {
    /// The reference from a data set's test clips, and the real clips' own figures.
    pub fn new(ds: &Dataset) -> (Self, RealLongScores) {
        let joints = ds.joints.len();
        let fps = ds.config.fps;
        let classes = ds.classes.len();
        // Each split's clips as positions, decoded once for every figure below.
        let decoded = |split: Split| -> Vec<(usize, Vec<Vec3>)> {
            (ds.split(split))
                .map(|s| (s.class, ds.decode(&s.features)))
                .collect()
        };
        let (train, test) = (decoded(Split::Train), decoded(Split::Test));
        let motion_of = |clips: &[(usize, Vec<Vec3>)], c: usize, seconds: usize| {
            let (mut v, mut a) = (PerSecond::new(seconds), PerSecond::new(seconds));
            for (_, positions) in clips.iter().filter(|(class, _)| *class == c) {
                add_motion(positions, joints, fps, &mut v, &mut a);
            }
            (v, a)
        };
        // Test clips: one bucket per whole second of the longest clip.
        let longest = ds.samples.iter().map(|s| s.frames).max().unwrap_or(0);
        let buckets = (longest as f32 / fps).ceil() as usize + 1;
        let per_class: Vec<Option<(f64, f64)>> = (0..classes)
            .map(|c| {
                let (v, a) = motion_of(&test, c, buckets);
                v.overall().zip(a.overall())
            })
            .collect();
        let mut accelerations: Vec<f64> = (test.iter())
            .flat_map(|(_, positions)| frame_accelerations(positions, joints, fps))
            .collect();
        accelerations.sort_by(f64::total_cmp);
        let acceleration_p99 = accelerations
            .get((accelerations.len() as f64 * 0.99) as usize)
            .copied()
            .unwrap_or(0.0);
        let train_clips: Vec<&[Vec3]> = train.iter().map(|(_, p)| p.as_slice()).collect();
        let angles = AngleRange::of_clips(&train_clips, &ds.parents);
        let test_angles: Vec<(usize, usize)> =
            test.iter().map(|(_, p)| angles.outside(p)).collect();
        let reference = LongReference {
            joints,
            parents: ds.parents.clone(),
            fps,
            per_class,
            acceleration_p99,
            angles,
        };
        // Real train clips, second by second where they last that long.
        let (mut speed, mut acc) = (Vec::new(), Vec::new());
        let mut per_class_train = Vec::new();
        for c in 0..classes {
            per_class_train.push(motion_of(&train, c, LONG_SECONDS));
        }
        // The mean over classes of a train figure over the class's test figure.
        let ratio = |train: &dyn Fn(usize) -> Option<f64>, test: &dyn Fn(usize) -> Option<f64>| {
            let r: Vec<f64> = (0..classes)
                .filter_map(|c| Some(train(c)? / test(c).filter(|v| *v > 0.0)?))
                .collect();
            (!r.is_empty()).then(|| r.iter().sum::<f64>() / r.len() as f64)
        };
        for second in 0..LONG_SECONDS {
            let test_speed = |c: usize| reference.per_class[c].map(|r| r.0);
            let test_acc = |c: usize| reference.per_class[c].map(|r| r.1);
            speed.push(ratio(
                &|c| per_class_train[c].0.means()[second],
                &test_speed,
            ));
            acc.push(ratio(&|c| per_class_train[c].1.means()[second], &test_acc));
        }
        let test_cv: Vec<f64> = (test.iter())
            .map(|(_, positions)| bone_length_cv(positions, &ds.parents))
            .collect();
        let class_clip_seconds = (0..classes)
            .map(|c| {
                let seconds = (test.iter().filter(|(class, _)| *class == c))
                    .map(|(_, p)| (p.len() / joints.max(1)) as f64 / fps as f64);
                seconds.fold(None, |range: Option<(f64, f64)>, s| {
                    Some(range.map_or((s, s), |(a, b)| (a.min(s), b.max(s))))
                })
            })
            .collect();
        let real = RealLongScores {
            class_clip_seconds,
            bone_length_cv: test_cv.iter().sum::<f64>() / test_cv.len().max(1) as f64,
            joint_angles_outside: share(&test_angles),
            train_acceleration_ratio: acc,
            train_speed_ratio: speed,
            longest_clip_seconds: longest as f64 / fps as f64,
        };
        (reference, real)
    }

    /// Joints of the clips, their rate, and the real clips' 99th percentile of per-frame
    /// acceleration.
    pub fn motion_reference(&self) -> (usize, f32, f64) {
        (self.joints, self.fps, self.acceleration_p99)
    }

    /// Frames of a long clip at the reference's rate.
    pub fn frames(&self) -> usize {
        (LONG_SECONDS as f32 * self.fps).round() as usize
    }
}

/// Long clips of one model: `clips` 10-second clips a class (more where the late
/// windows need them to match `counts[c]`), made at the reference's rate (see
/// [`Sampler::sample_at`]) and measured against it; the late windows, cut from the
/// same clips at the model's own rate, against `real_test[c]` (normalised, `window`
/// frames each, as in the short-window tables).
pub(super) fn score(
    sampler: &Sampler,
    reference: &LongReference,
    real_test: &[Vec<f32>],
    counts: &[usize],
    window: usize,
    clips: usize,
    seed: u64,
) -> Result<LongScores, String> {
    let frames = reference.frames();
    let dim = sampler.model.pose_dim;
    let model_frames = (LONG_SECONDS as f32 * sampler.fps()).round() as usize;
    let late_from = (LATE_FROM_SECOND as f32 * sampler.fps()).round() as usize;
    let per_clip_windows = (model_frames.saturating_sub(late_from + window)) / STRIDE + 1;
    let classes = counts.len();
    let (mut speed, mut acc) = (
        vec![Vec::new(); LONG_SECONDS],
        vec![Vec::new(); LONG_SECONDS],
    );
    let (mut cvs, mut late, mut angles) = (Vec::new(), Vec::new(), Vec::new());
    let mut per_class = Vec::with_capacity(classes);
    for c in 0..classes {
        let needed = counts[c].div_ceil(per_clip_windows.max(1));
        let n = clips.max(needed);
        let mut mix = vec![0.0f32; classes];
        mix[c] = 1.0;
        let requests: Vec<SampleRequest> = (0..n)
            .map(|i| SampleRequest {
                mix: mix.clone(),
                seed: seed ^ 0x1096_0000_0000 ^ (((c as u64) << 20) | i as u64),
            })
            .collect();
        let at_model_rate = sampler
            .sample_batch_normalised(&requests, model_frames)
            .map_err(|e| e.to_string())?;
        let mut windows = Vec::new();
        for out in &at_model_rate {
            windows.extend(windows_from(&out.features, dim, late_from, window, STRIDE));
        }
        let (mut v, mut a) = (PerSecond::new(LONG_SECONDS), PerSecond::new(LONG_SECONDS));
        for request in &requests {
            let out = (sampler.sample_at(&request.mix, frames, reference.fps, request.seed))
                .map_err(|e| e.to_string())?;
            let positions = features::decode(&out.features, reference.joints);
            add_motion(&positions, reference.joints, reference.fps, &mut v, &mut a);
            cvs.push(bone_length_cv(&positions, &reference.parents));
            angles.push(reference.angles.outside(&positions));
        }
        let mut class = ClassLongScores {
            acceleration_ratio: Vec::new(),
            speed_ratio: Vec::new(),
        };
        if let Some((real_speed, real_acc)) = reference.per_class[c] {
            for (s, (vs, as_)) in v.means().into_iter().zip(a.means()).enumerate() {
                if let Some(ratio) = vs.filter(|_| real_speed > 0.0).map(|v| v / real_speed) {
                    speed[s].push(ratio);
                    class.speed_ratio.push(ratio);
                }
                if let Some(ratio) = as_.filter(|_| real_acc > 0.0).map(|a| a / real_acc) {
                    acc[s].push(ratio);
                    class.acceleration_ratio.push(ratio);
                }
            }
        }
        let scored = class.speed_ratio.len() == LONG_SECONDS
            && class.acceleration_ratio.len() == LONG_SECONDS;
        per_class.push(scored.then_some(class));
        if counts[c] >= 2 {
            windows.truncate(counts[c] * window * dim);
            let seq = mmd::mmd_seq(&windows, &real_test[c], window, dim);
            late.push(seq.map_err(|e| e.to_string())?);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    Ok(LongScores {
        clips_per_class: clips,
        frames,
        acceleration_ratio: acc.iter().map(|v| mean(v)).collect(),
        speed_ratio: speed.iter().map(|v| mean(v)).collect(),
        bone_length_cv: mean(&cvs),
        joint_angles_outside: share(&angles),
        mmd_seq_late: mean(&late),
        per_class,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two joints: a root at rest and a joint circling it at radius r, omega rad/s.
    fn circle(frames: usize, fps: f32, r: f32, omega: f32) -> Vec<Vec3> {
        (0..frames)
            .flat_map(|t| {
                let a = omega * t as f32 / fps;
                [Vec3::ZERO, Vec3::new(r * a.cos(), 1.0, r * a.sin())]
            })
            .collect()
    }

    #[test]
    fn circular_motion_has_its_speed_and_acceleration_every_second() {
        let (fps, r, omega) = (30.0, 0.5, 2.0);
        let clip = circle(300, fps, r, omega);
        let (mut v, mut a) = (PerSecond::new(LONG_SECONDS), PerSecond::new(LONG_SECONDS));
        add_motion(&clip, 2, fps, &mut v, &mut a);
        for (s, (speed, acc)) in v.means().iter().zip(a.means()).enumerate() {
            let (speed, acc) = (speed.unwrap(), acc.unwrap());
            assert!(
                (speed - (r * omega) as f64).abs() < 1e-3,
                "second {s}: {speed}"
            );
            assert!(
                (acc - (r * omega * omega) as f64).abs() < 1e-2,
                "second {s}: {acc}"
            );
        }
        // Moving the whole figure (travel) changes nothing: the root is subtracted.
        let travelled: Vec<Vec3> = clip
            .chunks(2)
            .enumerate()
            .flat_map(|(t, f)| f.iter().map(move |p| *p + Vec3::X * t as f32 * 0.05))
            .collect();
        let (mut v2, mut a2) = (PerSecond::new(LONG_SECONDS), PerSecond::new(LONG_SECONDS));
        add_motion(&travelled, 2, fps, &mut v2, &mut a2);
        assert!((v2.overall().unwrap() - v.overall().unwrap()).abs() < 1e-4);
    }

    #[test]
    fn a_rigid_bone_has_no_length_variation_and_a_stretching_one_has() {
        let rigid = circle(60, 30.0, 0.5, 2.0);
        assert!(bone_length_cv(&rigid, &[-1, 0]) < 1e-6);
        let stretching: Vec<Vec3> = (0..60)
            .flat_map(|t| [Vec3::ZERO, Vec3::Y * (1.0 + 0.1 * (t % 2) as f32)])
            .collect();
        let cv = bone_length_cv(&stretching, &[-1, 0]);
        assert!((cv - 0.05 / 1.05).abs() < 1e-3, "{cv}");
    }

    #[test]
    fn a_joint_bent_further_than_the_real_clips_bend_it_is_counted() {
        // root - hip - knee - ankle: the knee is a hinge, so is the hip.
        let parents = [-1, 0, 1, 2];
        assert_eq!(hinges(&parents), vec![(0, 1, 2), (1, 2, 3)]);
        assert!(hinges(&[-1, 0, 0]).is_empty(), "a joint with two children");
        // A leg whose knee bends between 90 and 180 degrees.
        let leg = |knee: f32| {
            let (s, c) = knee.to_radians().sin_cos();
            vec![Vec3::Y * 2.0, Vec3::Y, Vec3::ZERO, Vec3::new(s, -c, 0.0)]
        };
        let real: Vec<Vec3> = (0..=90).flat_map(|k| leg(90.0 + k as f32)).collect();
        let range = AngleRange::of_clips(&[&real], &parents);
        assert_eq!(range.outside(&real).0, 0);
        // Folded to 30 degrees in 2 of 4 frames: the knee is out there, the hip not.
        let folded: Vec<Vec3> = [120.0, 30.0, 30.0, 150.0]
            .into_iter()
            .flat_map(leg)
            .collect();
        assert_eq!(range.outside(&folded), (2, 8));
    }

    #[test]
    fn late_windows_start_at_their_frame() {
        let clip: Vec<f32> = (0..20).map(|v| v as f32).collect(); // 20 frames, dim 1
        let w = windows_from(&clip, 1, 10, 4, 3);
        assert_eq!(
            w,
            vec![10., 11., 12., 13., 13., 14., 15., 16., 16., 17., 18., 19.]
        );
    }
}
