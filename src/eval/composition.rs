//! Composed clips, scored by recognisers of body parts: for every ordered pair of
//! classes (A, B), clips whose legs follow A and whose arms follow B
//! (`Sampler::sample_parts`). A legs recogniser (the recogniser's network on the
//! legs' joints alone, the root's height and travel with them) and an arms recogniser
//! (both arms' joints), each trained on real train clips, read them; each accuracy is
//! compared with the same recogniser's on pure generated clips of the class, and with
//! the paper's soft 50/50 mix of A and B.

use super::long::{LongReference, frame_accelerations};
use super::recogniser::{Recogniser, RecogniserConfig};
use super::report::{CompositionScores, TimelineScores};
use crate::dataset::features;
use crate::dataset::parts::BodyPart;
use crate::sample::{Key, Sampler, Timeline};
use crate::train::{TrainClip, TrainingSet};

/// Generated clips per ordered pair of classes (and per class for the pure ones).
const CLIPS: usize = 4;

/// A recogniser of some feature columns: the joints of one group of parts.
struct PartRecogniser {
    columns: Vec<usize>,
    set_norm: crate::dataset::Normalisation,
    net: Recogniser,
}

impl PartRecogniser {
    /// Trained on `set`'s clips (normalised), cut to the `columns`.
    fn train(set: &TrainingSet, columns: Vec<usize>, config: &RecogniserConfig) -> Option<Self> {
        let clips = (set.clips.iter())
            .map(|c| TrainClip {
                class: c.class,
                frames: c.frames,
                features: select(&c.features, set.dim(), &columns),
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
            set_norm: sub.info.norm.clone(),
            net: Recogniser::train(&sub, config, &mut |_, _| {}),
        })
    }

    /// The predicted class of each clip (`n * frames * dim`, the model's normalised
    /// features).
    fn predict(&self, clips: &[f32], frames: usize, dim: usize, classes: usize) -> Vec<usize> {
        let mut cut = select(clips, dim, &self.columns);
        self.set_norm.normalise(&mut cut);
        self.net
            .recognise(&cut, frames, self.columns.len())
            .predictions(classes)
    }
}

/// The `columns` of every frame of `dim` values.
fn select(frames: &[f32], dim: usize, columns: &[usize]) -> Vec<f32> {
    frames
        .chunks_exact(dim)
        .flat_map(|f| columns.iter().map(move |&c| f[c]))
        .collect()
}

/// The feature columns of the joints in `parts` (three a joint; the root's three are
/// its height and travel, and go with the legs).
fn columns_of(set: &TrainingSet, parts: &[BodyPart]) -> Vec<usize> {
    let of_joint = BodyPart::of_joints(&set.info.joint_names, &set.info.joint_parents);
    (of_joint.iter().enumerate())
        .filter(|(_, p)| parts.contains(p))
        .flat_map(|(j, _)| 3 * j..3 * j + 3)
        .collect()
}

/// The part recognisers, trained once per evaluation.
pub(super) struct PartRecognisers {
    legs: PartRecogniser,
    arms: PartRecogniser,
}

impl PartRecognisers {
    /// `None` when the skeleton's joint names show no legs or no arms.
    pub fn train(set: &TrainingSet, config: &RecogniserConfig) -> Option<Self> {
        let legs = columns_of(set, &[BodyPart::Legs]);
        let arms = columns_of(set, &[BodyPart::LeftArm, BodyPart::RightArm]);
        if arms.is_empty() || legs.len() <= 3 {
            return None;
        }
        Some(PartRecognisers {
            legs: PartRecogniser::train(set, legs, config)?,
            arms: PartRecogniser::train(set, arms, config)?,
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
    let one_hot = |c: usize| {
        let mut m = vec![0.0f32; classes];
        m[c] = 1.0;
        m
    };
    let normalised = |mut features: Vec<f32>| {
        sampler.data.norm.normalise(&mut features);
        features
    };
    let seed_of =
        |a: usize, b: usize, i: usize| seed ^ 0xc0_0000_0000 ^ ((a * 64 + b) * 64 + i) as u64;
    let accuracy = |predicted: &[usize], class: usize| {
        predicted.iter().filter(|&&p| p == class).count() as f64 / predicted.len().max(1) as f64
    };
    // Pure clips of each class: what each part recogniser reads of them.
    let mut pure_legs = Vec::with_capacity(classes);
    let mut pure_arms = Vec::with_capacity(classes);
    for c in 0..classes {
        let mut clips = Vec::new();
        for i in 0..CLIPS {
            let out = sampler.sample_at(&one_hot(c), frames, fps, seed_of(c, c, i));
            clips.extend(normalised(out.map_err(|e| e.to_string())?.features));
        }
        pure_legs.push(accuracy(
            &recognisers.legs.predict(&clips, frames, dim, classes),
            c,
        ));
        pure_arms.push(accuracy(
            &recognisers.arms.predict(&clips, frames, dim, classes),
            c,
        ));
    }
    let (mut legs, mut arms, mut soft_legs, mut soft_arms) = (vec![], vec![], vec![], vec![]);
    let (mut legs_ratio, mut arms_ratio) = (vec![], vec![]);
    for a in 0..classes {
        for b in (0..classes).filter(|&b| b != a) {
            let (mut composed, mut soft) = (Vec::new(), Vec::new());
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
                composed.extend(normalised(out.map_err(|e| e.to_string())?.features));
                let out = sampler.sample_at(&half, frames, fps, s);
                soft.extend(normalised(out.map_err(|e| e.to_string())?.features));
            }
            let l = accuracy(
                &recognisers.legs.predict(&composed, frames, dim, classes),
                a,
            );
            let r = accuracy(
                &recognisers.arms.predict(&composed, frames, dim, classes),
                b,
            );
            legs.push(l);
            arms.push(r);
            soft_legs.push(accuracy(
                &recognisers.legs.predict(&soft, frames, dim, classes),
                a,
            ));
            soft_arms.push(accuracy(
                &recognisers.arms.predict(&soft, frames, dim, classes),
                b,
            ));
            if pure_legs[a] > 0.0 {
                legs_ratio.push(l / pure_legs[a]);
            }
            if pure_arms[b] > 0.0 {
                arms_ratio.push(r / pure_arms[b]);
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    Ok(Some(CompositionScores {
        clips_per_pair: CLIPS,
        legs_pure: mean(&pure_legs),
        arms_pure: mean(&pure_arms),
        legs_composed: mean(&legs),
        arms_composed: mean(&arms),
        legs_soft_mix: mean(&soft_legs),
        arms_soft_mix: mean(&soft_arms),
        legs_ratio: mean(&legs_ratio),
        arms_ratio: mean(&arms_ratio),
    }))
}

/// The timeline A -> B -> A of every ordered pair: keys at 0, 4 and 8 s of a 12-second
/// clip, the default transition.
const TIMELINE_KEYS: [f32; 3] = [0.0, 4.0, 8.0];
const TIMELINE_SECONDS: f32 = 12.0;

/// Timelines A -> B -> A, one clip a pair: the whole-body recogniser on a window in the
/// middle of each segment (from 1 s after its key), against its accuracy on pure
/// generated clips; and the peak acceleration in the second around each switch (at the
/// reference's rate) over real test clips' 99th percentile, beside the same seconds of
/// the same seed's clip of A alone.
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
    let (mut pure, mut pure_labels) = (Vec::new(), Vec::new());
    for c in 0..classes {
        let out = sampler.sample_at(&one_hot(c), frames, fps, seed ^ 0x7e_0000 ^ c as u64);
        pure.extend(normalised(out.map_err(|e| e.to_string())?.features));
        pure_labels.push(c);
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
            for (&key, c) in TIMELINE_KEYS.iter().zip([a, b, a]) {
                let start = ((key + 1.0) * fps).round() as usize;
                if (start + frames) * dim <= clip.len() {
                    windows.extend_from_slice(&clip[start * dim..(start + frames) * dim]);
                    labels.push(c);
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
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let worst = peaks.iter().fold(0.0f64, |m, v| m.max(*v));
    Ok(TimelineScores {
        segment_accuracy,
        pure_accuracy,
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
