//! Mixing actions by body part: the legs walk while the right arm waves.
//!
//! A soft class vector gives the average of two actions, not both at once. Here each
//! distinct mixture (the whole body's, and each part's that has its own) makes a clip
//! with the same seed and length, and each joint of the rig takes its local rotation
//! from its part's clip; the root (height, travel, heading) comes with the legs. The
//! result is put together by forward kinematics on the rig, so bones stay rigid and
//! the joints where parts meet (a shoulder on the chest) stay attached.

use super::{SampleOutput, Sampler, Timeline};
use crate::dataset::parts::BodyPart;
use crate::dataset::rig::ROOT_VALUES;
use crate::model::ModelError;

impl Sampler {
    /// A clip of `frames` frames at `fps` in which the `parts` named follow their own
    /// class mixtures and the rest of the body follows `body` (one mixture, or keys
    /// over time). Needs a model that decodes joint rotations; with no parts this is
    /// [`sample_timeline`](Self::sample_timeline).
    pub fn sample_parts(
        &self,
        body: &Timeline,
        parts: &[(BodyPart, Vec<f32>)],
        frames: usize,
        fps: f32,
        seed: u64,
    ) -> Result<SampleOutput, ModelError> {
        if parts.is_empty() {
            return self.sample_timeline(body, frames, fps, seed);
        }
        let Some(info) = self
            .data
            .rotations
            .as_ref()
            .filter(|_| self.model.rotations)
        else {
            return Err(ModelError::Sample(
                "mixing by body part needs a model that decodes joint rotations; this one \
                 decodes positions"
                    .into(),
            ));
        };
        for (k, (part, _)) in parts.iter().enumerate() {
            if parts[..k].iter().any(|(p, _)| p == part) {
                return Err(ModelError::Sample(format!(
                    "the part `{part}` is given twice"
                )));
            }
        }
        let rig = &info.rig;
        let body = self.sample_timeline(body, frames, fps, seed)?;
        let mut rotations = body.rotations.clone().expect("a rotation model's clip");
        let mut own = Vec::with_capacity(parts.len());
        let joint_parts = BodyPart::of_joints(&rig.names, &rig.parents);
        for (part, part_mix) in parts {
            let clip = self.sample_at(part_mix, frames, fps, seed)?;
            let theirs = clip.rotations.as_ref().expect("a rotation model's clip");
            for (ours, theirs) in rotations
                .chunks_exact_mut(rig.dim())
                .zip(theirs.chunks_exact(rig.dim()))
            {
                if *part == BodyPart::Legs {
                    ours[..ROOT_VALUES].copy_from_slice(&theirs[..ROOT_VALUES]);
                }
                for j in (0..rig.len()).filter(|&j| joint_parts[j] == *part) {
                    let block = ROOT_VALUES + 6 * j..ROOT_VALUES + 6 * j + 6;
                    ours[block.clone()].copy_from_slice(&theirs[block]);
                }
            }
            own.push((*part, clip.mix));
        }
        Ok(SampleOutput {
            features: rig.position_features(&rotations),
            rotations: Some(rotations),
            parts: own,
            ..body
        })
    }
}
