//! Clips of the ACTOR baseline: a latent drawn from N(0, I) with the clip's seed,
//! decoded at the frames' times with the mixture's class tokens.

use burn::prelude::*;

use super::{SampleOutput, Sampler, to_vec};
use crate::model::{Actor, ModelError};
use crate::rng::{seeded_rng, standard_normal};

impl Sampler {
    /// One clip of `frames` frames at `fps`, each decoded at its own time (no
    /// interpolation): `features` normalised, as `sample_batch_normalised` gives them,
    /// the rotation features (of a rotation model) un-normalised, and the clip's
    /// latent repeated at every frame (ACTOR's clip is one point of its latent space;
    /// the studio plots it so).
    pub(super) fn actor_clip(
        &self,
        actor: &Actor,
        mix: &[f32],
        seed: u64,
        frames: usize,
        fps: f32,
    ) -> Result<SampleOutput, ModelError> {
        let mix = self.normalise_mix(mix)?;
        let step = self.data.fps as f64 / fps as f64;
        let times: Vec<f64> = (0..frames).map(|i| i as f64 * step).collect();
        let width = actor.width;
        let z = standard_normal(&mut seeded_rng(seed), width);
        let device = &self.device;
        let raw = actor.decode_raw(
            Tensor::from_data(TensorData::new(z.clone(), [1, width]), device),
            Tensor::from_data(
                TensorData::new(mix.clone(), [1, self.model.classes]),
                device,
            ),
            &times,
        );
        let raw = to_vec(raw);
        let (features, rotations) = match &actor.fk {
            Some(fk) => (fk.positions(&raw), Some(fk.rotation_features(&raw))),
            None => (raw, None),
        };
        Ok(SampleOutput {
            frames,
            fps,
            features,
            latent: z.repeat(frames),
            rotations,
            mix,
            parts: Vec::new(),
            timeline: None,
            seed,
        })
    }
}
