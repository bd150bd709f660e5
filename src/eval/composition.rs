//! Composed clips, scored by recognisers of body parts: for every ordered pair of
//! classes (A, B), clips whose legs follow A and whose arms follow B
//! (`Sampler::sample_parts`). A legs recogniser (the recogniser's network on the
//! legs' joints alone, the root's height and travel with them) and three arms
//! recognisers read them, each trained on real train clips. The arms' joints are read
//! relative to the root, as every feature is; relative to the chest joint they hang
//! from in the positions; and, below each arm's shoulder, relative to that shoulder.
//! The last two are turned to the body's own facing, so which way it faces does not
//! count. Only the shoulder reading leaves out where the torso carries the arms: the
//! joint sets drop the clavicles (HDM05's) or shoulder girdles (Bandai's), so the chest
//! joint sits 13-14 cm below the point the arms hang from, and the chest's pitch in A
//! moves every arm joint read from it. Each accuracy is compared with the same
//! recogniser's on pure generated clips of the class, and with the paper's soft 50/50
//! mix of A and B.

use super::long::{LongReference, frame_accelerations};
use super::recogniser::{Recogniser, RecogniserConfig};
use super::report::{CompositionScores, PartScores, TimelineScores};
use crate::dataset::parts::BodyPart;
use crate::dataset::{Normalisation, features};
use crate::sample::{Key, Sampler, Timeline};
use crate::train::{TrainClip, TrainingSet};

/// Generated clips per ordered pair of classes. The pure clips each pair's figure is
/// divided by are [`PURE_CLIPS`] a class: with 4 a class, a class's pure accuracy
/// moved in quarters, and the mean of the pairs' ratios with it.
const CLIPS: usize = 8;

/// Where a part recogniser reads its joints from.
#[derive(Debug, Clone, PartialEq)]
enum Origin {
    /// The features as they are: positions relative to the root.
    Root,
    /// Each joint's position relative to the joint of index `of` (its part's
    /// attachment, one a selected joint), turned about the vertical so that the line
    /// from the right hip to the left (`hips`, joint indices) lies along X: the part's
    /// pose in the body's own facing, whichever way the body faces.
    Attachment {
        of: Vec<usize>,
        hips: Option<(usize, usize)>,
    },
}

/// A recogniser of some feature columns: the joints of one group of parts.
struct PartRecogniser {
    columns: Vec<usize>,
    origin: Origin,
    set_norm: Normalisation,
    net: Recogniser,
}

impl PartRecogniser {
    /// Trained on `set`'s clips (normalised), cut to the `columns`.
    fn train(
        set: &TrainingSet,
        columns: Vec<usize>,
        origin: Origin,
        config: &RecogniserConfig,
    ) -> Option<Self> {
        let clips = (set.clips.iter())
            .map(|c| TrainClip {
                class: c.class,
                frames: c.frames,
                features: cut(&c.features, set.dim(), &columns, &origin, &set.info.norm),
                rotations: Vec::new(),
            })
            .collect();
        let info = &set.info;
        let sub = TrainingSet::from_features(
            clips,
            columns.len(),
            info.class_names.clone(),
            info.fps,
            info.joint_names.clone(),
            info.joint_parents.clone(),
        )
        .ok()?;
        Some(PartRecogniser {
            columns,
            origin,
            set_norm: sub.info.norm.clone(),
            net: Recogniser::train(&sub, config, &mut |_, _| {}),
        })
    }

    /// The predicted class of each clip (`n * frames * dim`, the model's features
    /// normalised by `norm`).
    fn predict(
        &self,
        clips: &[f32],
        frames: usize,
        dim: usize,
        classes: usize,
        norm: &Normalisation,
    ) -> Vec<usize> {
        let mut cut = cut(clips, dim, &self.columns, &self.origin, norm);
        self.set_norm.normalise(&mut cut);
        self.net
            .recognise(&cut, frames, self.columns.len())
            .predictions(classes)
    }
}

/// The `columns` of every frame of `dim` normalised values (by `norm`): as they are
/// from the root, or, from an attachment, each joint's raw position less its
/// attachment's (the columns three a joint).
fn cut(
    frames: &[f32],
    dim: usize,
    columns: &[usize],
    origin: &Origin,
    norm: &Normalisation,
) -> Vec<f32> {
    let Origin::Attachment { of, hips } = origin else {
        return select(frames, dim, columns);
    };
    let mut raw = frames.to_vec();
    norm.denormalise(&mut raw);
    // Column 3j + axis is joint j's offset from the root (j >= 1); the root's own
    // columns are height and travel, its position zero.
    let at = |f: &[f32], j: usize| match j {
        0 => [0.0; 3],
        j => [f[3 * j], f[3 * j + 1], f[3 * j + 2]],
    };
    let mut out = Vec::with_capacity(raw.len() / dim * columns.len());
    for f in raw.chunks_exact(dim) {
        // The turn taking the hips' line over the ground onto X.
        let (cos, sin) = match hips {
            Some((left, right)) => {
                let (l, r) = (at(f, *left), at(f, *right));
                let (x, z) = (l[0] - r[0], l[2] - r[2]);
                let length = x.hypot(z);
                if length > 1e-6 {
                    (x / length, z / length)
                } else {
                    (1.0, 0.0)
                }
            }
            None => (1.0, 0.0),
        };
        for (joint, &a) in columns.chunks_exact(3).zip(of) {
            let (p, o) = (at(f, joint[0] / 3), at(f, a));
            let v = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
            out.extend([v[0] * cos + v[2] * sin, v[1], v[2] * cos - v[0] * sin]);
        }
    }
    out
}

/// The `columns` of every frame of `dim` values.
fn select(frames: &[f32], dim: usize, columns: &[usize]) -> Vec<f32> {
    frames
        .chunks_exact(dim)
        .flat_map(|f| columns.iter().map(move |&c| f[c]))
        .collect()
}

/// The joints in `parts` (the root's three columns are its height and travel, and go
/// with the legs).
fn joints_of(set: &TrainingSet, parts: &[BodyPart]) -> Vec<usize> {
    let of_joint = BodyPart::of_joints(&set.info.joint_names, &set.info.joint_parents);
    (of_joint.iter().enumerate())
        .filter(|(_, p)| parts.contains(p))
        .map(|(j, _)| j)
        .collect()
}

/// The feature columns of `joints`, three a joint.
fn columns_of(joints: &[usize]) -> Vec<usize> {
    joints.iter().flat_map(|&j| 3 * j..3 * j + 3).collect()
}

/// For each of `joints`, its nearest ancestor outside them: the joint its part hangs
/// from (the chest, for an arm).
fn attachments_of(parents: &[i32], joints: &[usize]) -> Vec<usize> {
    (joints.iter())
        .map(|&j| {
            let mut a = j;
            while joints.contains(&a) && parents[a] >= 0 {
                a = parents[a] as usize;
            }
            a
        })
        .collect()
}

/// For each of `joints`, the first joint of its part's chain: its furthest ancestor
/// still among them (a shoulder, for an arm's joints).
fn chain_starts_of(parents: &[i32], joints: &[usize]) -> Vec<usize> {
    (joints.iter())
        .map(|&j| {
            let mut a = j;
            while parents[a] >= 0 && joints.contains(&(parents[a] as usize)) {
                a = parents[a] as usize;
            }
            a
        })
        .collect()
}

/// The part recognisers, trained once per evaluation.
pub(super) struct PartRecognisers {
    legs: PartRecogniser,
    arms: PartRecogniser,
    arms_attached: PartRecogniser,
    arms_from_shoulders: PartRecogniser,
}

impl PartRecognisers {
    /// `None` when the skeleton's joint names show no legs or no arms.
    pub fn train(set: &TrainingSet, config: &RecogniserConfig) -> Option<Self> {
        let legs = joints_of(set, &[BodyPart::Legs]);
        let arms = joints_of(set, &[BodyPart::LeftArm, BodyPart::RightArm]);
        if arms.is_empty() || legs.len() <= 1 {
            return None;
        }
        let info = &set.info;
        let hips = crate::skeleton::hips(&info.joint_names, &info.joint_parents);
        let attached = Origin::Attachment {
            of: attachments_of(&info.joint_parents, &arms),
            hips,
        };
        // Every arm joint below a shoulder, from that shoulder (whose own columns would
        // read zero).
        let starts = chain_starts_of(&info.joint_parents, &arms);
        let (below, shoulders): (Vec<usize>, Vec<usize>) = (arms.iter().zip(&starts))
            .filter(|(j, start)| j != start)
            .map(|(&j, &start)| (j, start))
            .unzip();
        if below.is_empty() {
            return None;
        }
        let from_shoulders = Origin::Attachment {
            of: shoulders,
            hips,
        };
        let train = |joints: &[usize], origin| {
            PartRecogniser::train(set, columns_of(joints), origin, config)
        };
        Some(PartRecognisers {
            legs: train(&legs, Origin::Root)?,
            arms: train(&arms, Origin::Root)?,
            arms_attached: train(&arms, attached)?,
            arms_from_shoulders: train(&below, from_shoulders)?,
        })
    }
}

/// Composition scores of one model, or `None` for a model that cannot mix by part.
pub(super) fn score(
    sampler: &Sampler,
    recognisers: &PartRecognisers,
    frames: usize,
    seed: u64,
) -> Result<Option<CompositionScores>, String> {
    if !sampler.model.rotations {
        return Ok(None);
    }
    let (classes, dim, fps) = (sampler.model.classes, sampler.model.pose_dim, sampler.fps());
    let norm = &sampler.data.norm;
    let one_hot = |c: usize| {
        let mut m = vec![0.0f32; classes];
        m[c] = 1.0;
        m
    };
    let normalised = |mut features: Vec<f32>| {
        norm.normalise(&mut features);
        features
    };
    let seed_of =
        |a: usize, b: usize, i: usize| seed ^ 0xc0_0000_0000 ^ ((a * 64 + b) * 64 + i) as u64;
    // Each recogniser, and whether it should read B (the arms' class) in a composed
    // clip of (A, B), or A (the legs').
    let readers = [
        (&recognisers.legs, false),
        (&recognisers.arms, true),
        (&recognisers.arms_attached, true),
        (&recognisers.arms_from_shoulders, true),
    ];
    let accuracy = |r: &PartRecogniser, clips: &[f32], class: usize| {
        let predicted = r.predict(clips, frames, dim, classes, norm);
        predicted.iter().filter(|&&p| p == class).count() as f64 / predicted.len().max(1) as f64
    };
    // Pure clips of each class: what each part recogniser reads of them.
    let mut pure = vec![Vec::with_capacity(classes); readers.len()];
    for c in 0..classes {
        let mut clips = Vec::new();
        for i in 0..PURE_CLIPS {
            let out = sampler.sample_at(&one_hot(c), frames, fps, seed_of(c, c, i));
            clips.extend(normalised(out.map_err(|e| e.to_string())?.features));
        }
        for (pure, (r, _)) in pure.iter_mut().zip(&readers) {
            pure.push(accuracy(r, &clips, c));
        }
    }
    let mut composed = vec![Vec::new(); readers.len()];
    let mut soft = vec![Vec::new(); readers.len()];
    let mut ratio = vec![Vec::new(); readers.len()];
    // Each reader's composed accuracies, by the class it reads.
    let mut composed_of = vec![vec![Vec::new(); classes]; readers.len()];
    for a in 0..classes {
        for b in (0..classes).filter(|&b| b != a) {
            let (mut composed_clips, mut soft_clips) = (Vec::new(), Vec::new());
            let arms_b = [
                (BodyPart::LeftArm, one_hot(b)),
                (BodyPart::RightArm, one_hot(b)),
            ];
            let mut half = vec![0.0f32; classes];
            half[a] = 0.5;
            half[b] = 0.5;
            for i in 0..CLIPS {
                let s = seed_of(a, b, i);
                let body = Timeline::constant(one_hot(a));
                let out = sampler.sample_parts(&body, &arms_b, frames, fps, s);
                composed_clips.extend(normalised(out.map_err(|e| e.to_string())?.features));
                let out = sampler.sample_at(&half, frames, fps, s);
                soft_clips.extend(normalised(out.map_err(|e| e.to_string())?.features));
            }
            for (k, &(r, reads_b)) in readers.iter().enumerate() {
                let class = if reads_b { b } else { a };
                let read = accuracy(r, &composed_clips, class);
                composed[k].push(read);
                composed_of[k][class].push(read);
                soft[k].push(accuracy(r, &soft_clips, class));
                if pure[k][class] > 0.0 {
                    ratio[k].push(read / pure[k][class]);
                }
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let part = |k: usize| PartScores {
        pure: mean(&pure[k]),
        composed: mean(&composed[k]),
        soft_mix: mean(&soft[k]),
        ratio: mean(&ratio[k]),
        pure_by_class: pure[k].clone(),
        composed_by_class: composed_of[k].iter().map(|v| mean(v)).collect(),
    };
    Ok(Some(CompositionScores {
        clips_per_pair: CLIPS,
        pure_clips_per_class: PURE_CLIPS,
        legs: part(0),
        arms: part(1),
        arms_attached: part(2),
        arms_from_shoulders: part(3),
    }))
}

/// The timeline A -> B -> A of every ordered pair: keys at 0, 4 and 8 s of a 12-second
/// clip, the default transition.
const TIMELINE_KEYS: [f32; 3] = [0.0, 4.0, 8.0];
const TIMELINE_SECONDS: f32 = 12.0;
/// Pure clips a class that the timeline segments are read against: with one a class,
/// each clip moved the figure by a tenth.
pub(super) const PURE_CLIPS: usize = 20;

/// Timelines A -> B -> A, one clip a pair: the whole-body recogniser on a window in the
/// middle of each segment (from 1 s after its key), against its accuracy on pure
/// generated clips ([`PURE_CLIPS`] a class, their first window); the segments after a switch
/// (the second and third) also against the same windows of the same seed's clip of
/// the key's class alone (as many, and as late in the clip: late windows read worse
/// with no switch at all; the first segment, before any switch, is its own clip
/// alone, bit for bit, so it is left out of that comparison); and the peak acceleration
/// in the second around each switch (at the reference's rate) over real test clips'
/// 99th percentile, beside the same seconds of the same seed's clip of A alone.
pub(super) fn timelines(
    sampler: &Sampler,
    recogniser: &Recogniser,
    reference: &LongReference,
    frames: usize,
    seed: u64,
) -> Result<TimelineScores, String> {
    let (classes, dim, fps) = (sampler.model.classes, sampler.model.pose_dim, sampler.fps());
    let (joints, clip_fps, p99) = reference.motion_reference();
    let one_hot = |c: usize| {
        let mut m = vec![0.0f32; classes];
        m[c] = 1.0;
        m
    };
    let normalised = |mut f: Vec<f32>| {
        sampler.data.norm.normalise(&mut f);
        f
    };
    let (mut windows, mut labels) = (Vec::new(), Vec::new());
    // The segments after a switch, and the same windows of their key's class alone.
    let (mut switched_windows, mut alone_windows, mut switched_labels) =
        (Vec::new(), Vec::new(), Vec::new());
    let (mut pure, mut pure_labels) = (Vec::new(), Vec::new());
    for c in 0..classes {
        for i in 0..PURE_CLIPS as u64 {
            let s = seed ^ 0x7e_0000 ^ c as u64 ^ (i << 32);
            let out = sampler.sample_at(&one_hot(c), frames, fps, s);
            pure.extend(normalised(out.map_err(|e| e.to_string())?.features));
            pure_labels.push(c);
        }
    }
    let (mut peaks, mut no_switch_peaks) = (Vec::new(), Vec::new());
    for a in 0..classes {
        for b in (0..classes).filter(|&b| b != a) {
            let timeline = Timeline {
                keys: TIMELINE_KEYS
                    .iter()
                    .zip([a, b, a])
                    .map(|(&seconds, c)| Key {
                        seconds,
                        mix: one_hot(c),
                    })
                    .collect(),
                transition: crate::sample::DEFAULT_TRANSITION,
            };
            let s = seed ^ 0x7e_1000_0000 ^ (a * 64 + b) as u64;
            let model_frames = (TIMELINE_SECONDS * fps).round() as usize;
            let out = sampler
                .sample_timeline(&timeline, model_frames, fps, s)
                .map_err(|e| e.to_string())?;
            let clip = normalised(out.features);
            let mut alone_clips = Vec::with_capacity(2);
            for c in [a, b] {
                let out = sampler.sample_at(&one_hot(c), model_frames, fps, s);
                alone_clips.push(normalised(out.map_err(|e| e.to_string())?.features));
            }
            for (k, (&key, c)) in TIMELINE_KEYS.iter().zip([a, b, a]).enumerate() {
                let start = ((key + 1.0) * fps).round() as usize;
                let window = start * dim..(start + frames) * dim;
                if window.end <= clip.len() {
                    windows.extend_from_slice(&clip[window.clone()]);
                    labels.push(c);
                    if k > 0 {
                        let alone = &alone_clips[usize::from(c == b)];
                        switched_windows.extend_from_slice(&clip[window.clone()]);
                        alone_windows.extend_from_slice(&alone[window]);
                        switched_labels.push(c);
                    }
                }
            }
            let frames_at = (TIMELINE_SECONDS * clip_fps).round() as usize;
            let out = sampler
                .sample_timeline(&timeline, frames_at, clip_fps, s)
                .map_err(|e| e.to_string())?;
            let acc = |features: &[f32]| {
                frame_accelerations(&features::decode(features, joints), joints, clip_fps)
            };
            let switched = acc(&out.features);
            // The same seed's clip of A alone: the seconds around the switches, no switch.
            let alone = sampler
                .sample_at(&one_hot(a), frames_at, clip_fps, s)
                .map_err(|e| e.to_string())?;
            let alone = acc(&alone.features);
            let peak = |acc: &[f64], switch: f32| {
                // Frame t of `acc` is the clip's frame t + 1.
                let lo = ((switch - 0.5) * clip_fps).round() as usize;
                let hi = (((switch + 0.5) * clip_fps).round() as usize).min(acc.len());
                acc[lo.saturating_sub(1)..hi.saturating_sub(1)]
                    .iter()
                    .fold(0.0f64, |m, v| m.max(*v))
            };
            for &switch in &TIMELINE_KEYS[1..] {
                peaks.push(peak(&switched, switch));
                no_switch_peaks.push(peak(&alone, switch));
            }
        }
    }
    let read = |clips: &[f32], labels: &[usize]| {
        let predicted = recogniser
            .recognise(clips, frames, dim)
            .predictions(classes);
        let right = predicted.iter().zip(labels).filter(|(p, l)| p == l).count();
        right as f64 / labels.len().max(1) as f64
    };
    let segment_accuracy = read(&windows, &labels);
    let pure_accuracy = read(&pure, &pure_labels);
    let switched_accuracy = read(&switched_windows, &switched_labels);
    let alone_accuracy = read(&alone_windows, &switched_labels);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let worst = peaks.iter().fold(0.0f64, |m, v| m.max(*v));
    Ok(TimelineScores {
        segment_accuracy,
        pure_accuracy,
        switched_accuracy,
        alone_accuracy,
        switch_peak_over_p99: if p99 > 0.0 { mean(&peaks) / p99 } else { 0.0 },
        worst_switch_peak_over_p99: if p99 > 0.0 { worst / p99 } else { 0.0 },
        no_switch_peak_over_p99: if p99 > 0.0 {
            mean(&no_switch_peaks) / p99
        } else {
            0.0
        },
        real_acceleration_p99: p99,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attached_joints_are_read_from_the_joint_their_part_hangs_from() {
        // Root (height, travel), chest at (0, 0.5, 0) from the root, then an arm of
        // shoulder and hand: every value raw, through a normalisation that moves them.
        let dim = 4 * 3;
        let frame = [
            1.0, 0.1, 0.0, // root: height and travel
            0.0, 0.5, 0.0, // chest
            0.2, 0.5, 0.0, // shoulder
            0.2, 0.1, 0.3, // hand
        ];
        let norm = Normalisation {
            mean: (0..dim).map(|i| i as f32 * 0.1).collect(),
            std: (0..dim).map(|i| 1.0 + i as f32).collect(),
        };
        let mut normalised = frame.to_vec();
        norm.normalise(&mut normalised);
        let columns = columns_of(&[2, 3]);
        let attached = Origin::Attachment {
            of: vec![1, 1],
            hips: None,
        };
        let cut_frame = cut(&normalised, dim, &columns, &attached, &norm);
        let want = [0.2, 0.0, 0.0, 0.2, -0.4, 0.3];
        for (got, want) in cut_frame.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{cut_frame:?}");
        }
        // Hips at joints 1 (left) and 2 (right) of a body facing +Z, then the same
        // body turned a quarter about the vertical: the same part features.
        let body = [
            1.0, 0.1, 0.0, // root
            0.1, -0.1, 0.0, // left hip
            -0.1, -0.1, 0.0, // right hip
            0.0, 0.5, 0.0, // chest
            0.3, 0.4, 0.2, // hand
        ];
        let turned: Vec<f32> = (body.chunks(3).enumerate())
            .flat_map(|(j, v)| match j {
                0 => v.to_vec(),
                _ => vec![v[2], v[1], -v[0]],
            })
            .collect();
        let identity = Normalisation {
            mean: vec![0.0; 15],
            std: vec![1.0; 15],
        };
        let facing = Origin::Attachment {
            of: vec![3],
            hips: Some((1, 2)),
        };
        let hand = columns_of(&[4]);
        let a = cut(&body, 15, &hand, &facing, &identity);
        let b = cut(&turned, 15, &hand, &facing, &identity);
        for (a, b) in a.iter().zip(&b) {
            assert!((a - b).abs() < 1e-6, "{a:?} vs {b:?}");
        }
        assert!(
            (a[0] - 0.3).abs() < 1e-6 && (a[2] - 0.2).abs() < 1e-6,
            "{a:?}"
        );
        // An arm of three joints under the chest (1), itself under the root.
        assert_eq!(attachments_of(&[-1, 0, 1, 2, 3], &[2, 3, 4]), [1, 1, 1]);
        // The same arm, hanging the same way, on a chest pitched forward a quarter
        // (the shoulder, 0.14 above the chest and 0.2 to its side, now ahead of it):
        // read from the shoulder, the hand has not moved; read from the chest, it has.
        let arm = |shoulder: [f32; 3]| {
            let hand = [shoulder[0], shoulder[1] - 0.4, shoulder[2] + 0.1];
            [[1.0, 0.1, 0.0], [0.0, 0.5, 0.0], shoulder, hand].concat()
        };
        let (upright, pitched) = (arm([0.2, 0.64, 0.0]), arm([0.2, 0.5, 0.14]));
        let identity = |n: usize| Normalisation {
            mean: vec![0.0; n],
            std: vec![1.0; n],
        };
        let read = |frame: &[f32], of: usize| {
            let origin = Origin::Attachment {
                of: vec![of],
                hips: None,
            };
            cut(frame, 12, &columns_of(&[3]), &origin, &identity(12))
        };
        let moved = |of: usize| {
            let (a, b) = (read(&upright, of), read(&pitched, of));
            a.iter()
                .zip(&b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max)
        };
        assert!(moved(2) < 1e-6, "from the shoulder: {}", moved(2));
        assert!(moved(1) > 0.1, "from the chest: {}", moved(1));
        // Two arms on the chest: each joint's chain starts at its own shoulder.
        let parents = [-1, 0, 1, 2, 1, 4];
        assert_eq!(chain_starts_of(&parents, &[2, 3, 4, 5]), [2, 2, 4, 4]);
        // From the root, the columns are the features as they are.
        let from_root = cut(&normalised, dim, &columns, &Origin::Root, &norm);
        assert_eq!(from_root, normalised[6..12].to_vec());
    }
}
