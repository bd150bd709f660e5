//! Sequencing actions: walk, then wave, then walk on.
//!
//! A timeline is keys of (time, mixture) and a transition time. The class vector the
//! LSTM is fed moves from one key's mixture to the next over the transition, starting
//! at the key, while the LSTM runs on: no cut, no reset of the latent path, which is
//! what the paper's smooth latent transitions are for. The decoder meanwhile decodes
//! each frame of the transition under both keys' mixtures, and the two poses are
//! crossfaded (`crossfade`).

use super::{
    Decoded, LATENT_BOUND, SampleOutput, Sampler, interpolate, latent_paths_on_every_core,
};
use crate::model::ModelError;

/// The default transition between two keys, seconds.
pub const DEFAULT_TRANSITION: f32 = 0.5;

/// One key: from `seconds` on, the clip moves to `mix`.
#[derive(Debug, Clone, PartialEq)]
pub struct Key {
    pub seconds: f32,
    /// Class weights summing to one.
    pub mix: Vec<f32>,
}

/// Keys in time order, the first at 0, and the transition into each key.
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline {
    pub keys: Vec<Key>,
    /// Seconds the class vector takes to move from one key's mixture to the next.
    pub transition: f32,
}

impl Timeline {
    /// One mixture for the whole clip.
    pub fn constant(mix: Vec<f32>) -> Self {
        Timeline {
            keys: vec![Key { seconds: 0.0, mix }],
            transition: DEFAULT_TRANSITION,
        }
    }

    /// Checks the keys make a timeline for a clip of `duration` seconds: the first at
    /// 0, in order, each before the clip's end, each transition over before the next
    /// key; the error says what is valid.
    pub fn check(&self, duration: f32) -> Result<(), String> {
        let Some(first) = self.keys.first() else {
            return Err("a timeline needs at least one key".into());
        };
        if first.seconds != 0.0 {
            return Err(format!(
                "the first key is at {} s; the clip starts at 0 (give --mix or --at 0:MIX)",
                first.seconds
            ));
        }
        if !(self.transition.is_finite() && self.transition >= 0.0) {
            return Err(format!(
                "the transition must be 0 s or more, got {}",
                self.transition
            ));
        }
        for pair in self.keys.windows(2) {
            let (a, b) = (pair[0].seconds, pair[1].seconds);
            // (A NaN time is out of order too.)
            if b == a {
                return Err(format!(
                    "two keys at {a} s: keys must be in time order, one at each time"
                ));
            }
            if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
                return Err(format!(
                    "keys must be in time order: {b} s comes after {a} s"
                ));
            }
            if b - a < self.transition {
                return Err(format!(
                    "the {} s transition into the key at {a} s runs past the next key at {b} s; \
                     keys must be at least the transition apart",
                    self.transition
                ));
            }
        }
        let last = self.keys.last().expect("checked non-empty").seconds;
        if last >= duration {
            return Err(format!(
                "a key at {last} s is past the clip's end ({duration} s); keys must be before it"
            ));
        }
        Ok(())
    }

    /// The class vector at `seconds`: the last key's mixture, on its way from the key
    /// before during the transition (eased in and out, see [`Fade`]).
    pub fn mix_at(&self, seconds: f64) -> Vec<f32> {
        let fade = self.fade_at(seconds);
        match fade.to {
            None => fade.from.to_vec(),
            Some((to, w)) => (fade.from.iter())
                .zip(to)
                .map(|(a, b)| a + w * (b - a))
                .collect(),
        }
    }

    /// Where `seconds` stands between the keys: on one key's mixture, or in the
    /// transition from the key before to the key.
    pub fn fade_at(&self, seconds: f64) -> Fade<'_> {
        let k = self
            .keys
            .iter()
            .rposition(|key| key.seconds as f64 <= seconds)
            .unwrap_or(0);
        let key = &self.keys[k];
        let w = (seconds - key.seconds as f64) / self.transition as f64;
        // (A transition of 0 s is a cut: w is then NaN or infinite.)
        if k == 0 || w.is_nan() || w >= 1.0 {
            return Fade {
                from: &key.mix,
                to: None,
            };
        }
        let w = w.clamp(0.0, 1.0) as f32;
        Fade {
            from: &self.keys[k - 1].mix,
            to: Some((&key.mix, w * w * (3.0 - 2.0 * w))),
        }
    }
}

/// A moment of a timeline: a key's mixture `from`, and during a transition the next
/// key's mixture with its weight. The weight is smoothstep of the time into the
/// transition (0 at the key, 1 at the transition's end, with no jump of its rate at
/// either end, where a linear ramp's kink showed as a spike of acceleration: switch
/// peaks 2.4x real's 99th percentile on a linear ramp, 1.8x eased, in a scratch run
/// on HDM05 with the crossfade).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fade<'a> {
    pub from: &'a [f32],
    pub to: Option<(&'a [f32], f32)>,
}

impl Sampler {
    /// A clip of `frames` frames at `fps` that follows a timeline (see the module doc);
    /// with one key this is [`sample_at`](Self::sample_at)'s clip. Needs a latent
    /// model (the baselines, pose-space RNN and ACTOR, have no timeline).
    pub fn sample_timeline(
        &self,
        timeline: &Timeline,
        frames: usize,
        fps: f32,
        seed: u64,
    ) -> Result<SampleOutput, ModelError> {
        let timeline = self.checked(timeline, frames, fps)?;
        if timeline.keys.len() == 1 {
            return self.sample_at(&timeline.keys[0].mix, frames, fps, seed);
        }
        if self.fast.is_none() {
            return Err(ModelError::Sample(
                "timelines need the paper's latent model; this baseline (pose-space RNN or ACTOR) \
                 conditions a whole clip on one class vector"
                    .into(),
            ));
        }
        Ok(self
            .latent_clips(&[(timeline, Decoded::Poses)], frames, fps, seed)?
            .remove(0))
    }

    /// The timeline with its mixtures normalised, once checked against a clip of
    /// `frames` frames at `fps`.
    pub(super) fn checked(
        &self,
        timeline: &Timeline,
        frames: usize,
        fps: f32,
    ) -> Result<Timeline, ModelError> {
        super::check_fps(fps, self.data.fps)?;
        super::check_frames(frames)?;
        let mut timeline = timeline.clone();
        for key in &mut timeline.keys {
            key.mix = self.normalise_mix(&key.mix)?;
        }
        timeline
            .check(frames as f32 / fps)
            .map_err(ModelError::Sample)?;
        Ok(timeline)
    }

    /// One clip of a latent model for each of the `timelines` (checked), all of one
    /// seed, length and rate: their LSTMs step together (each step's recurrent
    /// weights read once for all, see [`latent_paths_on_every_core`]), then each
    /// clip is decoded on a core of its own, crossfaded over its transitions
    /// (`crossfade`). A clip is the same bit for bit as [`sample_at`](Self::sample_at)'s
    /// (one key) or `sample_timeline`'s alone, decoded as each asks; with
    /// [`Decoded::Rotations`] its `features` are left empty.
    pub(super) fn latent_clips(
        &self,
        clips: &[(Timeline, Decoded)],
        frames: usize,
        fps: f32,
        seed: u64,
    ) -> Result<Vec<SampleOutput>, ModelError> {
        use rayon::prelude::*;
        let fast = self.fast.as_ref().expect("a latent model");
        // The model's own frames over the clip's span, each with its class vector (one
        // for the clip where it has one key).
        let model_fps = self.data.fps as f64;
        let span = self.span(frames, fps)?;
        let labels = |timeline: &Timeline, times: &mut dyn Iterator<Item = f64>| -> Vec<f32> {
            match timeline.keys.as_slice() {
                [key] => key.mix.clone(),
                _ => times.flat_map(|t| timeline.mix_at(t)).collect(),
            }
        };
        let model_labels: Vec<Vec<f32>> = (clips.iter())
            .map(|(t, _)| labels(t, &mut (0..span).map(|k| k as f64 / model_fps)))
            .collect();
        let (h0, noise) = self.draws(seed, span);
        let inputs: Vec<_> = (model_labels.iter())
            .map(|y| (y.as_slice(), h0.as_slice(), noise.as_slice()))
            .collect();
        let paths = latent_paths_on_every_core(fast, &inputs);
        // Each output frame decoded from the latent path at its time, under its key's
        // mixture (both keys' during a transition).
        let step = model_fps / fps as f64;
        let times: Vec<f64> = (0..frames).map(|i| i as f64 * step).collect();
        let clip = |((timeline, what), path): (&(Timeline, Decoded), &Vec<f32>)| {
            let latent = interpolate(path, self.model.latent, &times, Some(LATENT_BOUND as f32));
            let decoded = self.decode_crossfaded(fast, timeline, &latent, fps, what);
            let (features, rotations) = self.at_rate(decoded, step);
            SampleOutput {
                frames,
                fps,
                features,
                latent,
                rotations,
                mix: timeline.keys[0].mix.clone(),
                parts: Vec::new(),
                timeline: (timeline.keys.len() > 1).then(|| timeline.clone()),
                seed,
            }
        };
        if clips.len() == 1 {
            return Ok(vec![clip((&clips[0], &paths[0]))]);
        }
        Ok(clips.par_iter().zip(&paths).map(clip).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_class_vector_moves_over_the_transition_from_each_key() {
        let t = Timeline {
            keys: vec![
                Key {
                    seconds: 0.0,
                    mix: vec![1.0, 0.0],
                },
                Key {
                    seconds: 2.0,
                    mix: vec![0.0, 1.0],
                },
            ],
            transition: 0.5,
        };
        assert_eq!(t.mix_at(0.0), vec![1.0, 0.0]);
        assert_eq!(t.mix_at(1.99), vec![1.0, 0.0]);
        assert_eq!(t.mix_at(2.0), vec![1.0, 0.0]);
        assert_eq!(t.mix_at(2.25), vec![0.5, 0.5]);
        assert_eq!(t.mix_at(2.5), vec![0.0, 1.0]);
        assert_eq!(t.mix_at(9.0), vec![0.0, 1.0]);
        let cut = Timeline {
            transition: 0.0,
            ..t
        };
        assert_eq!(cut.mix_at(2.0), vec![0.0, 1.0]);
    }
}
