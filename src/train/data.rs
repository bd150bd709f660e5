//! Training data as the model sees it: the train split's clips, normalised with
//! statistics fitted on them alone, and seeded random batches of windows and frames.

use burn::prelude::*;
use rand::RngExt;

use crate::checkpoint::{DataInfo, RotationInfo};
use crate::dataset::{Dataset, Normalisation, Split, features};
use crate::model::ModelError;
use crate::rng::SeededRng;

/// One clip of normalised features.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainClip {
    /// Class index into the set's `info.class_names`.
    pub class: usize,
    /// Number of frames.
    pub frames: usize,
    /// frames * dim values, frame-major, already normalised.
    pub features: Vec<f32>,
    /// frames * (3 + 6R) rotation features of the rig (`dataset::rig`), normalised
    /// with `info.rotations`; empty where the data have no rig. Only the ACTOR
    /// baseline trains on them: the paper's model sees positions.
    pub rotations: Vec<f32>,
}

/// Everything training needs: normalised clips, and the [`DataInfo`] (classes,
/// normalisation, skeleton, frame rate) a checkpoint keeps so that it alone can
/// generate.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// Normalised features, one clip each.
    pub clips: Vec<TrainClip>,
    /// What the model learns of the data; `info.norm` normalised `clips`.
    pub info: DataInfo,
}

/// A batch of windows.
#[derive(Debug, Clone)]
pub struct Batch {
    /// [B, T, D] normalised features.
    pub poses: Tensor<3>,
    /// Class of each window.
    pub labels: Vec<usize>,
}

/// A batch of single frames (stage 1).
#[derive(Debug, Clone)]
pub struct FrameBatch {
    /// [N, D] normalised features.
    pub poses: Tensor<2>,
    /// Class of each frame.
    pub labels: Vec<usize>,
}

impl TrainingSet {
    /// The training set of a data set's train split (the model's statistics come from
    /// it alone): clips shorter than the window held on their last pose (see
    /// [`features::pad_by_holding`]), the rest offsets from the data set's first train
    /// clip.
    pub fn from_dataset(ds: &Dataset, window: usize) -> Result<Self, ModelError> {
        let dim = ds.dim();
        let clips = ds
            .split(Split::Train)
            .map(|s| {
                let features = features::pad_by_holding(&s.features, dim, window);
                TrainClip {
                    class: s.class,
                    frames: features.len() / dim,
                    features,
                    rotations: features::pad_by_holding(&s.rotations, ds.rig.dim(), window),
                }
            })
            .collect();
        let mut set = Self::from_features(
            clips,
            dim,
            ds.classes.clone(),
            ds.config.fps,
            ds.joints.clone(),
            ds.parents.clone(),
        )?;
        set.info.rest_offsets = ds.rest_offsets().iter().map(|v| v.to_array()).collect();
        let rotation_dim = ds.rig.dim();
        let frames = ds
            .split(Split::Train)
            .flat_map(|s| s.rotations.chunks(rotation_dim));
        set.info.rotations = Normalisation::fit(frames, rotation_dim).map(|norm| RotationInfo {
            rig: ds.rig.clone(),
            norm,
        });
        match &set.info.rotations {
            Some(info) => {
                for clip in &mut set.clips {
                    info.norm.normalise(&mut clip.rotations);
                }
            }
            None => set.clips.iter_mut().for_each(|c| c.rotations.clear()),
        }
        Ok(set)
    }

    /// Builds a set from raw (not normalised) clips: fits the [`Normalisation`] over
    /// all their frames and normalises every clip with it.
    pub fn from_features(
        raw: Vec<TrainClip>,
        dim: usize,
        class_names: Vec<String>,
        fps: f32,
        joint_names: Vec<String>,
        joint_parents: Vec<i32>,
    ) -> Result<Self, ModelError> {
        if let Some(clip) = raw
            .iter()
            .find(|c| dim == 0 || c.features.len() != c.frames * dim)
        {
            return Err(ModelError::Data(format!(
                "a clip holds {} values, not frames ({}) * dim ({dim})",
                clip.features.len(),
                clip.frames
            )));
        }
        let frames = raw.iter().flat_map(|c| c.features.chunks(dim));
        let norm = Normalisation::fit(frames, dim)
            .ok_or_else(|| ModelError::Data("the training set has no frames".into()))?;
        let clips = raw
            .into_iter()
            .map(|mut clip| {
                norm.normalise(&mut clip.features);
                clip
            })
            .collect();
        let set = TrainingSet {
            clips,
            info: DataInfo {
                dim,
                class_names,
                norm,
                fps,
                joint_names,
                joint_parents,
                rest_offsets: Vec::new(),
                rotations: None,
                source: None,
                test_take: None,
            },
        };
        set.validate()?;
        Ok(set)
    }

    /// Pose feature size D.
    pub fn dim(&self) -> usize {
        self.info.dim
    }

    /// Number of classes K.
    pub fn classes(&self) -> usize {
        self.info.classes()
    }

    /// The root mean square of x_{t+1} - x_t over every pair of consecutive frames of
    /// every clip (normalised features).
    pub fn velocity_rms(&self) -> f64 {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for clip in &self.clips {
            let frames: Vec<&[f32]> = clip.features.chunks(self.dim()).collect();
            for pair in frames.windows(2) {
                for (a, b) in pair[0].iter().zip(pair[1]) {
                    sum += ((b - a) as f64).powi(2);
                    n += 1;
                }
            }
        }
        (sum / n.max(1) as f64).sqrt()
    }

    /// Checks the invariants the batch samplers rely on.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Data(m));
        let info = &self.info;
        if info.dim == 0 || self.clips.is_empty() || info.class_names.is_empty() {
            return bad("the training set needs clips, classes and dim >= 1".into());
        }
        if !info.norm.is_usable(info.dim) {
            return bad(format!(
                "the normalisation needs a finite mean and a positive std for each of the {} dimensions",
                info.dim
            ));
        }
        if !(info.fps.is_finite() && info.fps > 0.0) {
            return bad(format!("fps must be positive, got {}", info.fps));
        }
        if info.joint_names.len() != info.joint_parents.len() {
            return bad("joint names and parents differ in length".into());
        }
        for (i, clip) in self.clips.iter().enumerate() {
            if clip.class >= self.classes() {
                return bad(format!(
                    "clip {i} has class {} of {}",
                    clip.class,
                    self.classes()
                ));
            }
            if clip.frames == 0 || clip.features.len() != clip.frames * self.dim() {
                return bad(format!(
                    "clip {i}: {} values for {} frames",
                    clip.features.len(),
                    clip.frames
                ));
            }
            if clip.features.iter().any(|v| !v.is_finite()) {
                return bad(format!("clip {i} holds a NaN or infinite value"));
            }
        }
        Ok(())
    }

    /// `batch` windows of `window` frames: a random clip, a random start; a clip shorter
    /// than the window is padded by holding its last frame.
    pub fn sample_windows(
        &self,
        batch: usize,
        window: usize,
        rng: &mut SeededRng,
        device: &Device,
    ) -> Batch {
        self.windows(batch, window, rng, device, false).0
    }

    /// [`sample_windows`](Self::sample_windows) (the same draws), with the windows'
    /// rotation features [B, T, 3 + 6R] where every clip has them.
    pub fn sample_windows_with_rotations(
        &self,
        batch: usize,
        window: usize,
        rng: &mut SeededRng,
        device: &Device,
    ) -> (Batch, Option<Tensor<3>>) {
        self.windows(batch, window, rng, device, true)
    }

    fn windows(
        &self,
        batch: usize,
        window: usize,
        rng: &mut SeededRng,
        device: &Device,
        with_rotations: bool,
    ) -> (Batch, Option<Tensor<3>>) {
        let dim = self.dim();
        let rotation_dim = (self.info.rotations.as_ref()).map_or(0, |r| r.rig.dim());
        let with_rotations = with_rotations
            && rotation_dim > 0
            && (self.clips.iter()).all(|c| c.rotations.len() == c.frames * rotation_dim);
        let mut data = Vec::with_capacity(batch * window * dim);
        let mut rotations = Vec::new();
        let mut labels = Vec::with_capacity(batch);
        for _ in 0..batch {
            let clip = &self.clips[rng.random_range(0..self.clips.len())];
            let start = if clip.frames > window {
                rng.random_range(0..=clip.frames - window)
            } else {
                0
            };
            for t in 0..window {
                let frame = (start + t).min(clip.frames - 1);
                data.extend_from_slice(&clip.features[frame * dim..(frame + 1) * dim]);
                if with_rotations {
                    let block = frame * rotation_dim..(frame + 1) * rotation_dim;
                    rotations.extend_from_slice(&clip.rotations[block]);
                }
            }
            labels.push(clip.class);
        }
        let rotations = with_rotations.then(|| {
            Tensor::from_data(
                TensorData::new(rotations, [batch, window, rotation_dim]),
                device,
            )
        });
        let batch = Batch {
            poses: Tensor::from_data(TensorData::new(data, [batch, window, dim]), device),
            labels,
        };
        (batch, rotations)
    }

    /// Holds out every `every`-th clip of each class (in order): (the rest, the held
    /// out), both with this set's statistics. A class with fewer than `every` clips
    /// keeps them all.
    pub fn split_validation(&self, every: usize) -> (TrainingSet, TrainingSet) {
        let (mut kept, mut held) = (Vec::new(), Vec::new());
        let mut seen = vec![0usize; self.classes()];
        for clip in &self.clips {
            seen[clip.class] += 1;
            if every > 0 && seen[clip.class].is_multiple_of(every) {
                held.push(clip.clone());
            } else {
                kept.push(clip.clone());
            }
        }
        let set = |clips| TrainingSet {
            clips,
            info: self.info.clone(),
        };
        (set(kept), set(held))
    }

    /// `n` single frames, each from a random clip at a random time (stage 1).
    pub fn sample_frames(&self, n: usize, rng: &mut SeededRng, device: &Device) -> FrameBatch {
        let dim = self.dim();
        let mut data = Vec::with_capacity(n * dim);
        let mut labels = Vec::with_capacity(n);
        for _ in 0..n {
            let clip = &self.clips[rng.random_range(0..self.clips.len())];
            let frame = rng.random_range(0..clip.frames);
            data.extend_from_slice(&clip.features[frame * dim..(frame + 1) * dim]);
            labels.push(clip.class);
        }
        FrameBatch {
            poses: Tensor::from_data(TensorData::new(data, [n, dim]), device),
            labels,
        }
    }
}
