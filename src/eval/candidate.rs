//! The models `eval` scores: each checkpoint's sampler and classifier, the clips it
//! generates for the comparison, and its 50/50 mixes.

use std::path::PathBuf;

use burn::prelude::*;

use super::recogniser::Recogniser;
use super::report::MixScore;
use crate::checkpoint::{Checkpoint, DataInfo};
use crate::device::inference_device;
use crate::model::Classifier;
use crate::sample::{SampleRequest, Sampler};

/// Clips per 50/50 mix.
const MIX_CLIPS: usize = 20;

/// One model to score.
pub(super) struct Candidate {
    /// Its name in the report: the file stem, made unique.
    pub name: String,
    pub path: PathBuf,
    pub sampler: Sampler,
    /// The classifier C trained with the model (the ACTOR baseline has none).
    pub classifier: Option<Classifier>,
}

/// Report names of the checkpoints: file stems, `-2`, `-3` ... where they repeat.
fn names_of(paths: &[PathBuf]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for p in paths {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        let mut name = stem.clone();
        let mut k = 2;
        while names.contains(&name) {
            name = format!("{stem}-{k}");
            k += 1;
        }
        names.push(name);
    }
    names
}

/// The checkpoints, which must share their data (classes, features, fps), with the
/// first one's data description and training window.
pub(super) fn load(paths: &[PathBuf]) -> Result<(Vec<Candidate>, DataInfo, usize), String> {
    let device = inference_device();
    let mut out: Vec<Candidate> = Vec::new();
    let mut first: Option<(DataInfo, usize, PathBuf)> = None;
    for (path, name) in paths.iter().zip(names_of(paths)) {
        let ckpt = Checkpoint::read(path).map_err(|e| e.to_string())?;
        let info = ckpt.header.data.clone();
        match &first {
            None => first = Some((info.clone(), ckpt.header.train.window, path.clone())),
            Some((f, _, fp)) => {
                if f.class_names != info.class_names || f.dim != info.dim || f.fps != info.fps {
                    return Err(format!(
                        "{} and {} were trained on different data (classes, features or fps differ); \
                         evaluate them separately",
                        fp.display(),
                        path.display()
                    ));
                }
            }
        }
        let model = ckpt.header.model.clone();
        let (sampler, classifier) = if model.actor {
            let actor = ckpt.actor(&device).map_err(|e| e.to_string())?;
            (Sampler::from_actor(actor, model, info), None)
        } else {
            let nets = ckpt.networks(&device).map_err(|e| e.to_string())?;
            // What a user samples: the generator's average where the run kept one.
            let generator = ckpt.generator(&device).map_err(|e| e.to_string())?;
            let sampler = Sampler::from_generator(generator, model, info);
            (sampler, Some(nets.classifier))
        };
        out.push(Candidate {
            name,
            path: path.clone(),
            sampler,
            classifier,
        });
    }
    let (info, window, _) = first.ok_or("no model to evaluate")?;
    Ok((out, info, window))
}

impl Candidate {
    /// The class its own classifier C picks for each normalised clip, in batches;
    /// `None` for a model trained without one.
    pub fn classify(&self, clips: &[f32], frames: usize) -> Option<Vec<usize>> {
        let classifier = self.classifier.as_ref()?;
        let dim = self.sampler.model.pose_dim;
        let device = inference_device();
        let mut out = Vec::new();
        for chunk in clips.chunks(256 * frames * dim) {
            let n = chunk.len() / (frames * dim);
            let x =
                Tensor::<3>::from_data(TensorData::new(chunk.to_vec(), [n, frames, dim]), &device);
            let picks = classifier.forward(x).argmax(1).into_data();
            out.extend(picks.iter::<i64>().map(|k| k as usize));
        }
        Some(out)
    }

    /// `counts[c]` one-hot clips of each class c, normalised (seeds derived from
    /// `seed`).
    pub fn generate(
        &self,
        counts: &[usize],
        frames: usize,
        seed: u64,
    ) -> Result<Vec<Vec<f32>>, String> {
        let classes = counts.len();
        let mut per_class = Vec::with_capacity(classes);
        for (c, &n) in counts.iter().enumerate() {
            let mut mix = vec![0.0f32; classes];
            mix[c] = 1.0;
            let requests: Vec<SampleRequest> = (0..n)
                .map(|i| SampleRequest {
                    mix: mix.clone(),
                    seed: seed
                        .wrapping_mul(1_000_003)
                        .wrapping_add((c * 100_000 + i) as u64),
                })
                .collect();
            let mut clips = Vec::new();
            for chunk in requests.chunks(256) {
                for out in self
                    .sampler
                    .sample_batch_normalised(chunk, frames)
                    .map_err(|e| e.to_string())?
                {
                    clips.extend(out.features);
                }
            }
            per_class.push(clips);
        }
        Ok(per_class)
    }

    /// Every pair of classes mixed 50/50: the recogniser's mean probability of each.
    pub fn mixes(
        &self,
        recogniser: &Recogniser,
        frames: usize,
        seed: u64,
        class_names: &[String],
    ) -> Result<Vec<MixScore>, String> {
        let classes = class_names.len();
        let dim = self.sampler.model.pose_dim;
        let mut out = Vec::new();
        for a in 0..classes {
            for b in a + 1..classes {
                let mut mix = vec![0.0f32; classes];
                mix[a] = 0.5;
                mix[b] = 0.5;
                let requests: Vec<SampleRequest> = (0..MIX_CLIPS)
                    .map(|i| SampleRequest {
                        mix: mix.clone(),
                        seed: seed.wrapping_add(((a * classes + b) * MIX_CLIPS + i) as u64),
                    })
                    .collect();
                let clips: Vec<f32> = self
                    .sampler
                    .sample_batch_normalised(&requests, frames)
                    .map_err(|err| err.to_string())?
                    .into_iter()
                    .flat_map(|o| o.features)
                    .collect();
                let rec = recogniser.recognise(&clips, frames, dim);
                let p = |k: usize| {
                    rec.probabilities
                        .chunks(classes)
                        .map(|row| row[k] as f64)
                        .sum::<f64>()
                        / MIX_CLIPS as f64
                };
                out.push(MixScore {
                    a: class_names[a].clone(),
                    b: class_names[b].clone(),
                    p_a: p(a),
                    p_b: p(b),
                });
            }
        }
        Ok(out)
    }
}
