//! Generation without autodiff: a checkpoint's generator, a class mixture, a length and
//! a seed in; un-normalised features and the latent path out.
//!
//! h_0 and the noise are drawn on the CPU from a [`SeededRng`](crate::rng::SeededRng)
//! seeded with the request's seed (h_0 first, then the noise frame by frame), so the
//! same seed and mix give the same clip bit for bit, whatever burn's own RNG does. As
//! the generator is causal, a longer clip of the same seed and mix starts with the
//! frames of a shorter one.
//!
//! The ACTOR baseline's clips draw their latent from the seed instead and decode each
//! frame at its own time (`actor`).
//!
//! A rotation model's clips carry their joint rotations too (for exports); body parts
//! may follow mixtures of their own (`parts`) and the mixture may change over time
//! (`timeline`).

mod actor;
mod crossfade;
mod parts;
mod timeline;

pub use parts::ClipCache;
pub use timeline::{DEFAULT_TRANSITION, Fade, Key, Timeline};

use std::path::Path;

use burn::module::Module;
use burn::prelude::*;

use crate::checkpoint::{Checkpoint, DataInfo};
use crate::clip::Clip;
use crate::dataset::parts::BodyPart;
use crate::device::inference_device;
use crate::kinematics::Motion;
use crate::model::{Actor, Generator, InferenceGenerator, ModelConfig, ModelError};
use crate::rng::{seeded_rng, standard_normal, uniform};
use crate::skeleton::Skeleton;

/// The sampler holds a residual model's latent path in [-1, 1]^L, the box its decoder
/// was pretrained on (see [`Generator::forward_bounded`]): training windows are short
/// (16 frames for the shipped model) and past them the path can leave the box.
pub const LATENT_BOUND: f64 = 1.0;

/// The rate clips are made at unless asked otherwise (the command line's `--fps`,
/// the studio, `eval`'s long clips): the rate of the tools clips are exported to.
pub const CLIP_FPS: f32 = 30.0;

/// Shortest clip [`Sampler::sample`] makes.
pub const MIN_FRAMES: usize = 8;
/// Longest clip [`Sampler::sample`] makes.
pub const MAX_FRAMES: usize = 600;
/// The frame rates clips are made at (and the model's own, whatever it is): from a
/// frame a second up to motion capture's 120 (HDM05's own), past which a clip of
/// [`MAX_FRAMES`] lasts only seconds.
pub const FPS_RANGE: std::ops::RangeInclusive<f32> = 1.0..=120.0;

/// One generated clip.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleOutput {
    /// Frames.
    pub frames: usize,
    /// Frames per second: the model's own rate, or the one [`Sampler::sample_at`] was
    /// asked for.
    pub fps: f32,
    /// frames * D un-normalised features (the dataset's feature space), frame-major.
    pub features: Vec<f32>,
    /// frames * L latent path h_1..h_T, frame-major.
    pub latent: Vec<f32>,
    /// frames * (3 + 6R) rotation features (`dataset::rig`, un-normalised) that made
    /// `features`, from a rotation decoder: what exports write without a fit.
    pub rotations: Option<Vec<f32>>,
    /// The mixture used, after normalisation (sums to one).
    pub mix: Vec<f32>,
    /// Body parts that follow a mixture of their own (see
    /// [`Sampler::sample_parts`]), each normalised; empty when the whole body follows
    /// `mix`.
    pub parts: Vec<(BodyPart, Vec<f32>)>,
    /// The keys the clip followed ([`Sampler::sample_timeline`]); `None` for one
    /// mixture throughout.
    pub timeline: Option<Timeline>,
    /// The seed used.
    pub seed: u64,
}

/// What a clip's frames are decoded into.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Decoded {
    /// Poses (position features), with a rotation decoder's rotation features.
    Poses,
    /// A rotation decoder's rotation features alone: a part mix poses the rotations
    /// it takes from its clips itself, so their own poses would be thrown away. With
    /// column ranges, only those columns (the joints the mix reads from the clip).
    Rotations(Option<Vec<std::ops::Range<usize>>>),
}

/// One request of a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRequest {
    /// Class weights, see [`Sampler::normalise_mix`].
    pub mix: Vec<f32>,
    /// Seed of h_0 and the noise.
    pub seed: u64,
}

/// The network that makes the clips.
#[derive(Debug, Clone)]
enum Source {
    /// The paper's generator (or the pose-space baseline's).
    Gan(Box<Generator>),
    /// The ACTOR baseline's VAE.
    Actor(Box<Actor>),
}

/// A generator ready to sample, on the inference device.
#[derive(Debug, Clone)]
pub struct Sampler {
    source: Source,
    /// The same weights as plain arrays, for the dedicated CPU path (latent models).
    fast: Option<InferenceGenerator>,
    /// The model's sizes.
    pub model: ModelConfig,
    /// Classes, normalisation, skeleton and fps of the data it learnt.
    pub data: DataInfo,
    device: Device,
}

impl Sampler {
    /// Loads only the generator of a checkpoint (the VAE of an ACTOR one).
    pub fn from_checkpoint(path: &Path) -> Result<Self, ModelError> {
        let checkpoint = Checkpoint::read(path)?;
        let device = inference_device();
        if checkpoint.header.model.actor {
            return Ok(Self::from_actor(
                checkpoint.actor(&device)?,
                checkpoint.header.model,
                checkpoint.header.data,
            ));
        }
        let generator = checkpoint.generator(&device)?;
        Ok(Self::from_generator(
            generator,
            checkpoint.header.model,
            checkpoint.header.data,
        ))
    }

    /// Wraps a generator (for example a training one: it is moved off autodiff and its
    /// BatchNorm switched to running statistics).
    pub fn from_generator(generator: Generator, model: ModelConfig, data: DataInfo) -> Self {
        let device = inference_device();
        let generator = generator.valid().to_device(&device);
        Sampler {
            fast: InferenceGenerator::from_generator(&generator),
            source: Source::Gan(Box::new(generator)),
            model,
            data,
            device,
        }
    }

    /// Wraps the ACTOR baseline's VAE (moved off autodiff: no dropout).
    pub fn from_actor(actor: Actor, model: ModelConfig, data: DataInfo) -> Self {
        let device = inference_device();
        Sampler {
            source: Source::Actor(Box::new(actor.valid().to_device(&device))),
            fast: None,
            model,
            data,
            device,
        }
    }

    /// A sampler for previews while a slider is dragged: the same model with its LSTM's
    /// recurrent matrix rounded to half precision, which stays in a 1 MB L2 cache
    /// where the full one streams from L3 (see `model::inference`). Its 10-second
    /// clips' poses stay within 0.2 mm of this sampler's on the shipped HDM05 model
    /// and 1.6 mm on the Bandai one (tests/model_sample.rs); the exact clip follows
    /// when the drag ends. `None` for a model without the
    /// dedicated CPU path, or a CPU that cannot read half-precision floats.
    pub fn preview(&self) -> Option<Sampler> {
        let fast = self.fast.as_ref()?.preview()?;
        Some(Sampler {
            fast: Some(fast),
            ..self.clone()
        })
    }

    /// Runs the latent path through the low-pass of pole `a` (0: none; see
    /// [`ModelConfig::latent_smoothing`]) from now on, instead of the checkpoint's.
    /// An error, and nothing changed, for the baselines, which have no latent path,
    /// or for `a` outside [0, 1).
    pub fn set_latent_smoothing(&mut self, a: f64) -> Result<(), ModelError> {
        let (Source::Gan(generator), Some(fast)) = (&mut self.source, &mut self.fast) else {
            return Err(ModelError::Sample(
                "the model has no latent path to smooth (a pose-space or ACTOR baseline)".into(),
            ));
        };
        let mut model = self.model.clone();
        model.latent_smoothing = a;
        model.validate().map_err(ModelError::Sample)?;
        self.model = model;
        generator.latent_smoothing = a;
        fast.set_latent_smoothing(a);
        Ok(())
    }

    /// Whether clips can follow a timeline of mixtures: the latent models' can, the
    /// baselines' (pose-space RNN, ACTOR: one class vector a clip) cannot.
    pub fn follows_timelines(&self) -> bool {
        self.fast.is_some()
    }

    /// The class names, in mix order.
    pub fn classes(&self) -> &[String] {
        &self.data.class_names
    }

    /// A mix must have one finite, non-negative weight per class and a positive sum; it
    /// is then scaled to sum to one (so `[2, 2]` means half and half). Anything else is
    /// an error.
    pub fn normalise_mix(&self, mix: &[f32]) -> Result<Vec<f32>, ModelError> {
        let classes = self.model.classes;
        if mix.len() != classes {
            return Err(ModelError::Sample(format!(
                "the mix has {} weights, the model has {classes} classes ({})",
                mix.len(),
                self.classes().join(", ")
            )));
        }
        if let Some((i, w)) = (mix.iter().enumerate()).find(|(_, w)| !w.is_finite() || **w < 0.0) {
            return Err(ModelError::Sample(format!(
                "mix weights must be finite and non-negative, got {}={w}",
                self.classes()[i]
            )));
        }
        let sum: f32 = mix.iter().sum();
        if sum <= 0.0 {
            return Err(ModelError::Sample("the mix weights sum to zero".into()));
        }
        Ok(mix.iter().map(|w| w / sum).collect())
    }

    /// One clip of `frames` frames (MIN_FRAMES..=MAX_FRAMES).
    pub fn sample(
        &self,
        mix: &[f32],
        frames: usize,
        seed: u64,
    ) -> Result<SampleOutput, ModelError> {
        let request = SampleRequest {
            mix: mix.to_vec(),
            seed,
        };
        Ok(self.sample_batch(&[request], frames)?.remove(0))
    }

    /// Many clips of one length. Each clip depends only on its own request: a latent
    /// model's clips run one by one on the dedicated CPU path (in parallel), so a
    /// clip is the same bit for bit alone or in any batch. The pose-space baseline
    /// runs as one burn pass, where a batch may differ from single calls in the last
    /// bits (matmuls of other shapes sum in another order).
    pub fn sample_batch(
        &self,
        requests: &[SampleRequest],
        frames: usize,
    ) -> Result<Vec<SampleOutput>, ModelError> {
        let mut outputs = self.sample_batch_normalised(requests, frames)?;
        for out in &mut outputs {
            self.data.norm.denormalise(&mut out.features);
        }
        Ok(outputs)
    }

    /// The latent paths alone (frames x L each, frame-major) of the clips
    /// [`sample_batch`](Self::sample_batch) would make, without decoding them: what
    /// the latent plot draws. A latent model's clips step their LSTMs together; the
    /// baselines' paths come from their clips.
    pub fn latent_paths(
        &self,
        requests: &[SampleRequest],
        frames: usize,
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let Some(fast) = &self.fast else {
            let clips = self.sample_batch_normalised(requests, frames)?;
            return Ok(clips.into_iter().map(|c| c.latent).collect());
        };
        check_frames(frames)?;
        let mut draws = Vec::with_capacity(requests.len());
        for request in requests {
            let (h0, noise) = self.draws(request.seed, frames);
            draws.push((self.normalise_mix(&request.mix)?, h0, noise));
        }
        let inputs: Vec<_> = (draws.iter())
            .map(|(y, h0, noise)| (y.as_slice(), h0.as_slice(), noise.as_slice()))
            .collect();
        Ok(latent_paths_on_every_core(fast, &inputs))
    }

    /// [`sample_batch`](Self::sample_batch) with `features` left in the model's
    /// normalised space, where evaluation measures.
    pub fn sample_batch_normalised(
        &self,
        requests: &[SampleRequest],
        frames: usize,
    ) -> Result<Vec<SampleOutput>, ModelError> {
        check_frames(frames)?;
        if requests.is_empty() {
            return Ok(vec![]);
        }
        let generator = match &self.source {
            Source::Gan(generator) => generator,
            Source::Actor(actor) => {
                return (requests.iter())
                    .map(|r| self.actor_clip(actor, &r.mix, r.seed, frames, self.data.fps))
                    .collect();
            }
        };
        let (batch, latent, noise, classes) = (
            requests.len(),
            self.model.latent,
            self.model.noise,
            self.model.classes,
        );
        let mut mixes = Vec::with_capacity(batch);
        let (mut y, mut h0, mut xi) = (vec![], vec![], vec![]);
        for request in requests {
            let mix = self.normalise_mix(&request.mix)?;
            y.extend_from_slice(&mix);
            mixes.push(mix);
            let (clip_h0, clip_noise) = self.draws(request.seed, frames);
            h0.extend(clip_h0);
            xi.extend(clip_noise);
        }
        if let Some(fast) = &self.fast {
            use rayon::prelude::*;
            let steps = (self.model.lstm_warmup + frames - 1) * noise;
            let clip = |i: usize| {
                let out = fast.generate(
                    &y[i * classes..(i + 1) * classes],
                    &h0[i * latent..(i + 1) * latent],
                    &xi[i * steps..(i + 1) * steps],
                    Some(LATENT_BOUND as f32),
                );
                SampleOutput {
                    frames,
                    fps: self.data.fps,
                    features: out.poses,
                    latent: out.latents,
                    rotations: out.rotations,
                    mix: mixes[i].clone(),
                    parts: Vec::new(),
                    timeline: None,
                    seed: requests[i].seed,
                }
            };
            // One clip (a slider move) stays on the calling thread, where the studio's
            // last clip left the weights in cache; handed to rayon's pool it would also
            // wait for a worker to wake. (Not measurable here: the VM's two vCPUs
            // differ by 20% from one run to the next.)
            if batch == 1 {
                return Ok(vec![clip(0)]);
            }
            return Ok((0..batch).into_par_iter().map(clip).collect());
        }
        let device = &self.device;
        let out = generator.forward_bounded(
            Tensor::from_data(TensorData::new(y, [batch, classes]), device),
            Tensor::from_data(TensorData::new(h0, [batch, latent]), device),
            Tensor::from_data(
                TensorData::new(xi, [batch, self.model.lstm_warmup + frames - 1, noise]),
                device,
            ),
            Some(LATENT_BOUND),
        );
        // L, or D for the pose-space baseline (its path is its poses).
        let latent = out.latents.dims()[2];
        let poses = to_vec(out.poses);
        let latents = to_vec(out.latents);
        let dim = self.model.pose_dim;
        Ok(mixes
            .into_iter()
            .zip(requests)
            .enumerate()
            .map(|(i, (mix, request))| SampleOutput {
                frames,
                fps: self.data.fps,
                features: poses[i * frames * dim..(i + 1) * frames * dim].to_vec(),
                latent: latents[i * frames * latent..(i + 1) * frames * latent].to_vec(),
                rotations: None,
                mix,
                parts: Vec::new(),
                timeline: None,
                seed: request.seed,
            })
            .collect())
    }
}

impl Sampler {
    /// The model's own frame rate, the rate of the data it learnt.
    pub fn fps(&self) -> f32 {
        self.data.fps
    }

    /// How many of the model's own frames `frames` frames at `fps` span (at least
    /// [`MIN_FRAMES`]); an error past [`MAX_FRAMES`].
    pub fn span(&self, frames: usize, fps: f32) -> Result<usize, ModelError> {
        let step = self.data.fps as f64 / fps as f64;
        let span = ((frames.max(1) - 1) as f64 * step - 1e-9).ceil() as usize + 1;
        let span = span.max(MIN_FRAMES);
        if span > MAX_FRAMES {
            return Err(ModelError::Sample(format!(
                "{frames} frames at {fps} fps span {span} of the model's frames at {} fps, \
                 more than {MAX_FRAMES}",
                self.data.fps
            )));
        }
        Ok(span)
    }

    /// One clip of `frames` frames at `fps` frames per second, whatever the model's own
    /// rate: the generator runs at its rate over the clip's span, and each output frame
    /// is decoded from the latent path at its time, on a cubic through the model's
    /// frames (see [`interpolate`]; a pose-space model, whose path is its poses,
    /// interpolates poses). No frame is repeated; the root's travel per frame is
    /// rescaled to the new rate. At the model's own rate this is [`sample`](Self::sample); at a whole
    /// multiple of it every k-th frame is decoded from the model's own latent (the
    /// same pose to within float rounding: the decoder's products run over another
    /// number of rows).
    pub fn sample_at(
        &self,
        mix: &[f32],
        frames: usize,
        fps: f32,
        seed: u64,
    ) -> Result<SampleOutput, ModelError> {
        check_fps(fps, self.data.fps)?;
        if fps == self.data.fps {
            return self.sample(mix, frames, seed);
        }
        check_frames(frames)?;
        // Model frames per output frame, and the model frames the clip spans.
        let step = self.data.fps as f64 / fps as f64;
        let span = self.span(frames, fps)?;
        let request = SampleRequest {
            mix: mix.to_vec(),
            seed,
        };
        let times: Vec<f64> = (0..frames).map(|i| i as f64 * step).collect();
        if let Source::Actor(actor) = &self.source {
            // ACTOR's decoder is queried by time: each frame is decoded at its own.
            let mut out = self.actor_clip(actor, mix, seed, frames, fps)?;
            (out.features, out.rotations) = self.at_rate((out.features, out.rotations), step);
            return Ok(out);
        }
        let bound = Some(LATENT_BOUND as f32);
        let (latent, decoded, mix) = match &self.fast {
            Some(fast) => {
                // Only the points between the model's frames are decoded: decoding and
                // posing the model's own frames as well, to throw them away, made a
                // 64-frame clip at 30 fps 1.2x as long (BENCHMARKS.md, session 19).
                let mix = self.normalise_mix(mix)?;
                let path = self.latent_paths(&[request], span)?.remove(0);
                let latent = interpolate(&path, self.model.latent, &times, bound);
                let decoded = fast.decode_frames(&mix, &latent);
                (latent, decoded, mix)
            }
            None => {
                let base = self.sample_batch_normalised(&[request], span)?.remove(0);
                let latent_dim = base.latent.len() / span;
                let latent = interpolate(&base.latent, latent_dim, &times, bound);
                let poses = interpolate(&base.features, self.model.pose_dim, &times, None);
                (latent, (poses, None), base.mix)
            }
        };
        let (features, rotations) = self.at_rate(decoded, step);
        Ok(SampleOutput {
            frames,
            fps,
            features,
            latent,
            rotations,
            mix,
            parts: Vec::new(),
            timeline: None,
            seed,
        })
    }

    /// A clip's h_0 and noise for `frames` frames, drawn from its seed in the one order
    /// every path uses: h_0 first, then the noise step by step, from the LSTM's
    /// warm-up steps (`lstm_warmup`) to the clip's last, so that a longer clip still
    /// starts with a shorter one's frames.
    fn draws(&self, seed: u64, frames: usize) -> (Vec<f32>, Vec<f32>) {
        let mut rng = seeded_rng(seed);
        let h0 = uniform(&mut rng, self.model.latent, -1.0, 1.0);
        let steps = self.model.lstm_warmup + frames - 1;
        let noise = standard_normal(&mut rng, steps * self.model.noise);
        (h0, noise)
    }

    /// Decoded frames (normalised poses, and a rotation decoder's rotation features)
    /// made at `step` model frames a frame: the poses un-normalised, and the root's
    /// travel per frame in both scaled to match.
    fn at_rate(
        &self,
        (mut features, mut rotations): (Vec<f32>, Option<Vec<f32>>),
        step: f64,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        self.data.norm.denormalise(&mut features);
        let rescale = |rows: &mut [f32], dim: usize| {
            for frame in rows.chunks_mut(dim) {
                for k in crate::dataset::features::TRAVEL {
                    frame[k] *= step as f32;
                }
            }
        };
        rescale(&mut features, self.model.pose_dim);
        if let Some(r) = &mut rotations {
            rescale(r, self.model.rotation_dim);
        }
        (features, rotations)
    }

    /// A generated clip as world positions on the model's skeleton, with its
    /// `latent` path (frames x L), `mix` (class name -> weight), `seed`, and the
    /// `parts` and `keys` / `transition` it followed, as the clip JSON's extra keys.
    pub fn to_clip(&self, out: &SampleOutput) -> Clip {
        let joints = self.data.joint_names.len();
        let positions = crate::dataset::features::decode(&out.features, joints);
        let mut clip = Clip {
            fps: out.fps,
            joints: self.data.joint_names.clone(),
            parents: self.data.joint_parents.clone(),
            positions,
            extra: Default::default(),
        };
        let latent_dim = out.latent.len() / out.frames.max(1);
        let latent: Vec<Vec<f32>> = out
            .latent
            .chunks(latent_dim.max(1))
            .map(<[f32]>::to_vec)
            .collect();
        let named = |mix: &[f32]| -> serde_json::Value {
            let named: serde_json::Map<String, serde_json::Value> = (self.classes().iter())
                .zip(mix)
                .filter(|(_, w)| **w > 0.0)
                .map(|(c, w)| (c.clone(), serde_json::json!(w)))
                .collect();
            serde_json::Value::Object(named)
        };
        clip.extra
            .insert("latent".into(), serde_json::json!(latent));
        clip.extra.insert("mix".into(), named(&out.mix));
        if let Some(timeline) = &out.timeline {
            let keys: Vec<serde_json::Value> = (timeline.keys.iter())
                .map(|k| serde_json::json!({"at": k.seconds, "mix": named(&k.mix)}))
                .collect();
            clip.extra.insert("keys".into(), serde_json::json!(keys));
            clip.extra
                .insert("transition".into(), serde_json::json!(timeline.transition));
        }
        if !out.parts.is_empty() {
            let parts: serde_json::Map<String, serde_json::Value> = (out.parts.iter())
                .map(|(part, mix)| (part.name().to_string(), named(mix)))
                .collect();
            clip.extra
                .insert("parts".into(), serde_json::Value::Object(parts));
        }
        clip.extra
            .insert("seed".into(), serde_json::json!(out.seed));
        if self.fast.is_some() {
            clip.extra.insert(
                "latent_smoothing".into(),
                serde_json::json!(self.model.latent_smoothing),
            );
            clip.extra.insert(
                "lstm_warmup".into(),
                serde_json::json!(self.model.lstm_warmup),
            );
        }
        clip
    }

    /// A rotation model's clip as joint rotations on its rig: the skeleton and motion
    /// BVH and glTF export write as they are (`None` for a position model).
    pub fn rig_motion(&self, out: &SampleOutput) -> Option<(Skeleton, Motion)> {
        let rig = &self.data.rotations.as_ref()?.rig;
        Some(rig.motion(out.rotations.as_ref()?, out.fps))
    }

    /// The skeleton's rest offsets, when the checkpoint has them.
    pub fn rest_offsets(&self) -> Option<Vec<glam::Vec3>> {
        self.data.rest_offsets()
    }

    /// Parses `walk=0.5,wave-right-hand=0.5` (or one class name, a one-hot mix) into
    /// weights in class order. Unknown names are an error that lists the classes.
    pub fn parse_mix(&self, text: &str) -> Result<Vec<f32>, ModelError> {
        let classes = self.classes();
        let mut mix = vec![0.0f32; classes.len()];
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, weight) = match part.split_once('=') {
                Some((n, w)) => {
                    let w: f32 = w.trim().parse().map_err(|_| {
                        ModelError::Sample(format!("`{part}`: the weight is not a number"))
                    })?;
                    (n.trim(), w)
                }
                None => (part, 1.0),
            };
            let i = classes.iter().position(|c| c == name).ok_or_else(|| {
                ModelError::Sample(format!(
                    "unknown class `{name}`; the model's classes are: {}",
                    classes.join(", ")
                ))
            })?;
            mix[i] += weight;
        }
        self.normalise_mix(&mix)
    }
}

/// An error unless `fps` is in [`FPS_RANGE`] or is `model_fps`, the model's own rate
/// (whatever rate it was trained at).
pub(super) fn check_fps(fps: f32, model_fps: f32) -> Result<(), ModelError> {
    if !(FPS_RANGE.contains(&fps) || fps == model_fps) {
        return Err(ModelError::Sample(format!(
            "the frame rate must be in {}..={} fps, got {fps}",
            FPS_RANGE.start(),
            FPS_RANGE.end()
        )));
    }
    Ok(())
}

/// An error unless a clip of `frames` frames is one the sampler makes.
pub(super) fn check_frames(frames: usize) -> Result<(), ModelError> {
    if !(MIN_FRAMES..=MAX_FRAMES).contains(&frames) {
        return Err(ModelError::Sample(format!(
            "frames must be in {MIN_FRAMES}..={MAX_FRAMES}, got {frames}"
        )));
    }
    Ok(())
}

/// The latent paths of clips of one length ([`InferenceGenerator::latent_paths`]'s
/// inputs), batched four at most and in as many groups as there are cores: each
/// core's cache carries its own share of the weight traffic. Three 10-second clips
/// of the shipped HDM05 model on two cores: 12.7 ms as 2 + 1, 14.5 ms one clip a
/// core, 16.8 ms all three batched on one (one run). One clip stays on the calling
/// thread (see [`Sampler::sample_batch`]).
fn latent_paths_on_every_core(
    fast: &InferenceGenerator,
    inputs: &[(&[f32], &[f32], &[f32])],
) -> Vec<Vec<f32>> {
    use rayon::prelude::*;
    let bound = Some(LATENT_BOUND as f32);
    if inputs.len() <= 1 {
        return fast.latent_paths(inputs, bound);
    }
    let group = inputs.len().div_ceil(rayon::current_num_threads()).min(4);
    (inputs.par_chunks(group))
        .flat_map_iter(|clips| fast.latent_paths(clips, bound))
        .collect()
}

/// Rows of `dim` values at fractional row positions `times` on the Catmull-Rom cubic
/// through the rows (the end rows repeated past the ends; the last row past the end),
/// each value clamped to `bound` where one is given. A row position that is a whole
/// number gives that row as it is.
///
/// Why a cubic: between the model's frames a straight line has a constant velocity
/// that jumps at every frame, so at twice the model's rate every other frame took
/// all the acceleration (twice the motion's own) and the frames between none: the
/// clip moved in jolts at the model's rate. The cubic keeps the velocity continuous and gives a smooth motion's acceleration
/// at every frame. It can overshoot the rows by a little, hence the clamp for a latent
/// path, which must stay in the box its decoder was trained on.
fn interpolate(rows: &[f32], dim: usize, times: &[f64], bound: Option<f32>) -> Vec<f32> {
    let last = rows.len() / dim - 1;
    let row = |k: usize| &rows[k.min(last) * dim..][..dim];
    let mut out = Vec::with_capacity(times.len() * dim);
    for &t in times {
        let at = (t.floor().max(0.0) as usize).min(last);
        let u = (t - at as f64).clamp(0.0, 1.0);
        if u == 0.0 || at == last {
            out.extend_from_slice(row(at));
            continue;
        }
        let (u2, u3) = (u * u, u * u * u);
        let w = [
            (-u3 + 2.0 * u2 - u) / 2.0,
            (3.0 * u3 - 5.0 * u2 + 2.0) / 2.0,
            (-3.0 * u3 + 4.0 * u2 + u) / 2.0,
            (u3 - u2) / 2.0,
        ]
        .map(|w| w as f32);
        let (p0, p1, p2, p3) = (row(at.saturating_sub(1)), row(at), row(at + 1), row(at + 2));
        for (((a, b), c), d) in p0.iter().zip(p1).zip(p2).zip(p3) {
            let v = w[0] * a + w[1] * b + w[2] * c + w[3] * d;
            out.push(bound.map_or(v, |b| v.clamp(-b, b)));
        }
    }
    out
}

fn to_vec(tensor: Tensor<3>) -> Vec<f32> {
    tensor
        .into_data()
        .try_into_vec::<f32>()
        .expect("the generator outputs f32")
}

#[cfg(test)]
mod tests {
    use super::interpolate;

    /// Second differences at `fps` of rows of one value.
    fn accelerations(rows: &[f32], fps: f64) -> Vec<f64> {
        (rows.windows(3))
            .map(|w| (w[2] - 2.0 * w[1] + w[0]) as f64 * fps * fps)
            .collect()
    }

    #[test]
    fn a_smooth_path_at_twice_its_rate_has_its_own_acceleration_at_every_frame() {
        // sin(2 pi f t) at 15 fps, read at 30 fps: its acceleration is
        // -(2 pi f)^2 sin(...) at every frame. A straight line between the rows put
        // twice that on every other frame and none between.
        let (f, model_fps) = (1.0, 15.0);
        let omega = 2.0 * std::f64::consts::PI * f;
        let rows: Vec<f32> = (0..46)
            .map(|k| (omega * k as f64 / model_fps).sin() as f32)
            .collect();
        let times: Vec<f64> = (0..90).map(|i| i as f64 / 2.0).collect();
        let out = interpolate(&rows, 1, &times, None);
        // The rows themselves where a time is a whole row.
        for k in 0..45 {
            assert_eq!(out[2 * k], rows[k]);
        }
        let acc = accelerations(&out, 30.0);
        let peak = omega * omega;
        for (i, a) in acc.iter().enumerate().skip(2).take(84) {
            let t = (i + 1) as f64 / 30.0;
            let want = -peak * (omega * t).sin();
            assert!(
                (a - want).abs() < 0.05 * peak,
                "frame {}: acceleration {a:.3}, the motion's {want:.3}",
                i + 1
            );
        }
    }

    #[test]
    fn an_interpolated_latent_stays_in_its_box() {
        // A path that runs into the box's wall and back overshoots on a cubic.
        let rows = [0.0f32, 0.9, 1.0, 1.0, 0.2, -1.0, -1.0];
        let times: Vec<f64> = (0..28).map(|i| i as f64 / 4.0).collect();
        let free = interpolate(&rows, 1, &times, None);
        assert!(
            free.iter().any(|v| v.abs() > 1.0),
            "the test must overshoot"
        );
        let held = interpolate(&rows, 1, &times, Some(1.0));
        assert!(held.iter().all(|v| v.abs() <= 1.0));
    }
}
