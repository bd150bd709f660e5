//! Data sets of real motion capture, turned into training data.
//!
//! `Dataset::load(folder, &DataConfig)` finds the clips (`layout`), reads them with
//! their skeletons (`formats`), runs FK, keeps a fixed joint subset, resamples to
//! the target rate and encodes pose features (`features`). The result is cached
//! (`cache`), so the second load of the same files with the same options is fast.
//! Features stay raw here: the model's [`Normalisation`] is fitted on the train split
//! by the training set (`train::TrainingSet::from_dataset`) and travels in its
//! checkpoint.

pub mod cache;
pub mod features;
pub mod inspect;
pub mod layout;
pub mod normalisation;
pub mod parts;
pub mod rig;

use crate::error::{Error, Result};
use crate::formats;
use crate::kinematics;
use features::JointSubset;
pub use layout::{LayoutKind, Split};
pub use normalisation::Normalisation;
use rayon::prelude::*;
use rig::{Rig, RigMap};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Options of preprocessing. Every field is part of the cache key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DataConfig {
    /// Frames per second the clips are resampled to.
    pub fps: f32,
    /// Take id held out for test in flat take folders (Bandai: `005`).
    pub test_take: String,
    /// Joints to keep, by name, root first; empty: the fixed subset of the skeleton.
    pub joints: Vec<String>,
    /// Clips shorter than this many frames (after resampling) are skipped.
    pub min_frames: usize,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            fps: 30.0,
            test_take: "005".into(),
            joints: Vec::new(),
            min_frames: 8,
        }
    }
}

/// One preprocessed clip: un-normalised pose features at the data set's rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub class: usize,
    pub split: Split,
    /// Path relative to the data set folder.
    pub source: PathBuf,
    pub frames: usize,
    /// `frames * dim` features (see `features`).
    pub features: Vec<f32>,
    /// `frames * rig.dim()` rotation features of the same frames (see `rig`).
    pub rotations: Vec<f32>,
    /// This clip's bone offsets on the data set's rig (its actor's skeleton).
    pub rig_offsets: Vec<[f32; 3]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    pub root: PathBuf,
    pub layout: LayoutKind,
    pub classes: Vec<String>,
    pub config: DataConfig,
    /// The skeleton the features describe: the kept joints, root first.
    pub joints: Vec<String>,
    pub parents: Vec<i32>,
    /// The rigid skeleton the rotation features move, with the mean bone offsets of
    /// the train clips.
    pub rig: Rig,
    /// Frame rates of the source files, as found.
    pub source_fps: Vec<f32>,
    pub samples: Vec<Sample>,
    /// Clips left out, with the reason (too short).
    pub skipped: Vec<(PathBuf, String)>,
}

impl Dataset {
    /// Loads a data set folder, from the cache when nothing changed.
    pub fn load(root: &Path, config: &DataConfig) -> Result<Self> {
        Self::load_with_cache(root, config, Some(&cache::default_dir()))
    }

    /// `cache_dir: None` always parses and writes no cache.
    pub fn load_with_cache(
        root: &Path,
        config: &DataConfig,
        cache_dir: Option<&Path>,
    ) -> Result<Self> {
        let layout = layout::discover(root, &config.test_take)?;
        let skeletons = skeleton_files(&layout)?;
        let cache_path = match cache_dir {
            Some(dir) => {
                let mut files: Vec<PathBuf> = layout.clips.iter().map(|c| c.path.clone()).collect();
                files.extend(skeletons.values().cloned());
                files.sort();
                files.dedup();
                let options = serde_json::to_string(config).expect("config serialises");
                let key = cache::key(&files, &options)?;
                let path = cache::path_for(dir, &key);
                if let Some(ds) = cache::load(&path) {
                    return Ok(ds);
                }
                Some(path)
            }
            None => None,
        };
        let dataset = Self::build(root, &layout, &skeletons, config)?;
        if let Some(path) = cache_path {
            // A cache that cannot be written only costs time next run.
            if let Err(e) = cache::store(&path, &dataset) {
                eprintln!("warning: dataset cache not written: {e}");
            }
        }
        Ok(dataset)
    }

    fn build(
        root: &Path,
        layout: &layout::Layout,
        skeletons: &HashMap<PathBuf, PathBuf>,
        config: &DataConfig,
    ) -> Result<Self> {
        if !(config.fps.is_finite() && config.fps > 0.0) {
            return Err(Error::Invalid(format!(
                "target fps must be positive, found {}",
                config.fps
            )));
        }
        // Parse ASF files once each, not once per clip.
        let mut asfs = HashMap::new();
        for asf_path in skeletons.values() {
            if !asfs.contains_key(asf_path) {
                asfs.insert(asf_path.clone(), formats::asf::read_asf(asf_path)?);
            }
        }
        let processed: Vec<Result<Processed>> = layout
            .clips
            .par_iter()
            .map(|clip| {
                let (skeleton, motion) = match skeletons.get(&clip.path) {
                    Some(asf_path) => {
                        let asf = &asfs[asf_path];
                        (asf.skeleton(), formats::amc::read_amc(&clip.path, asf)?)
                    }
                    None => {
                        let bvh =
                            formats::bvh::read_file(&clip.path, formats::bvh::BvhUnits::Auto)?;
                        (bvh.skeleton, bvh.motion)
                    }
                };
                let subset = if config.joints.is_empty() {
                    JointSubset::for_skeleton(&skeleton)
                } else {
                    JointSubset::from_names(&skeleton, &config.joints)
                }
                .map_err(|m| Error::Invalid(format!("{}: {m}", clip.path.display())))?;
                let rig_map = RigMap::new(&skeleton, &subset)
                    .map_err(|m| Error::Invalid(format!("{}: {m}", clip.path.display())))?;
                let world = kinematics::forward(&skeleton, &motion);
                let kept = subset.select(&world, skeleton.len());
                let resampled = features::resample(&kept, subset.len(), motion.fps, config.fps);
                let feats = features::encode(&resampled, subset.len());
                let rotations = rig_map.encode(&skeleton, &motion, config.fps);
                let rig = rig_map.rig(&motion);
                let source = clip
                    .path
                    .strip_prefix(root)
                    .unwrap_or(&clip.path)
                    .to_path_buf();
                Ok(Processed {
                    joints: subset.names.clone(),
                    parents: subset.parents.clone(),
                    fps: motion.fps,
                    sample: Sample {
                        class: clip.class,
                        split: clip.split,
                        source,
                        frames: resampled.len() / subset.len(),
                        features: feats,
                        rotations,
                        rig_offsets: rig.offsets.clone(),
                    },
                    rig,
                })
            })
            .collect();

        let mut joints: Option<(Vec<String>, Vec<i32>, PathBuf)> = None;
        let mut rigs: Vec<Rig> = Vec::new();
        let mut samples = Vec::new();
        let mut skipped = Vec::new();
        let mut source_fps: Vec<f32> = Vec::new();
        for item in processed {
            let Processed {
                joints: names,
                parents,
                fps,
                sample,
                rig,
            } = item?;
            match &joints {
                None => joints = Some((names, parents, sample.source.clone())),
                Some((n, _, first)) if *n != names => {
                    return Err(Error::Invalid(format!(
                        "{}: mixed skeletons: {} has joints {:?}, {} has {:?}",
                        root.display(),
                        first.display(),
                        n,
                        sample.source.display(),
                        names
                    )));
                }
                Some(_) => {}
            }
            if let Some(first) = rigs.first()
                && first.names != rig.names
            {
                return Err(Error::Invalid(format!(
                    "{}: mixed skeletons: {} moves the rig {:?}, {} moves {:?}",
                    root.display(),
                    joints.as_ref().expect("set with the first rig").2.display(),
                    first.names,
                    sample.source.display(),
                    rig.names
                )));
            }
            if !source_fps.iter().any(|f| (f - fps).abs() < 1e-3) {
                source_fps.push(fps);
            }
            if sample.frames < config.min_frames {
                skipped.push((
                    sample.source.clone(),
                    format!("{} frames, fewer than {}", sample.frames, config.min_frames),
                ));
                continue;
            }
            if sample.split == Split::Train {
                rigs.push(rig);
            }
            samples.push(sample);
        }
        let (joints, parents, _) = joints.expect("discover found clips");
        let Some(rig) = rig::mean_rig(&rigs) else {
            return Err(Error::Invalid(format!(
                "{}: no train clips (every clip is in the test split or too short)",
                root.display()
            )));
        };
        Ok(Dataset {
            root: root.to_path_buf(),
            layout: layout.kind,
            classes: layout.classes.clone(),
            config: config.clone(),
            joints,
            parents,
            rig,
            source_fps,
            samples,
            skipped,
        })
    }

    /// Feature size of one frame.
    pub fn dim(&self) -> usize {
        3 * self.joints.len()
    }

    pub fn split(&self, split: Split) -> impl Iterator<Item = &Sample> {
        self.samples.iter().filter(move |s| s.split == split)
    }

    /// Every window of `frames` frames of a split, raw (not normalised), starting
    /// every `stride` frames and always including the clip's end; clips shorter than
    /// `frames` give one window, padded by holding their last pose; empty clips give
    /// none. Returns `(windows * frames * dim values, class of each window)`.
    pub fn windows(&self, split: Split, frames: usize, stride: usize) -> (Vec<f32>, Vec<usize>) {
        let dim = self.dim();
        let stride = stride.max(1);
        let mut data = Vec::new();
        let mut labels = Vec::new();
        for s in self.split(split) {
            let padded = features::pad_by_holding(&s.features, dim, frames);
            let have = padded.len() / dim;
            if have < frames {
                continue;
            }
            let mut starts: Vec<usize> = (0..=have - frames).step_by(stride).collect();
            if starts.last() != Some(&(have - frames)) {
                starts.push(have - frames);
            }
            for start in starts {
                data.extend_from_slice(&padded[start * dim..(start + frames) * dim]);
                labels.push(s.class);
            }
        }
        (data, labels)
    }

    /// Rest offsets of the kept joints (from each joint's parent, metres): the pose
    /// of the first frame of the first train clip, a real standing pose with one
    /// actor's bone lengths. BVH export of generated clips uses it as the skeleton.
    pub fn rest_offsets(&self) -> Vec<glam::Vec3> {
        let Some(sample) = self.split(Split::Train).next() else {
            return vec![glam::Vec3::ZERO; self.joints.len()];
        };
        let first = self.decode(&sample.features[..self.dim()]);
        crate::kinematics::offsets_from_positions(&self.parents, &first)
    }

    /// World positions (metres, Y up) of the kept joints from un-normalised features.
    pub fn decode(&self, features: &[f32]) -> Vec<glam::Vec3> {
        features::decode(features, self.joints.len())
    }
}

/// One clip after preprocessing, with the skeleton it was kept on.
struct Processed {
    joints: Vec<String>,
    parents: Vec<i32>,
    fps: f32,
    sample: Sample,
    rig: Rig,
}

/// The ASF file of every AMC clip of a layout.
fn skeleton_files(layout: &layout::Layout) -> Result<HashMap<PathBuf, PathBuf>> {
    let mut out = HashMap::new();
    for clip in &layout.clips {
        if formats::extension(&clip.path).as_deref() == Some("amc") {
            let asf = formats::amc::find_skeleton(&clip.path).ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: no ASF skeleton found for this AMC file (looked for HDM_<actor>.asf or <subject>.asf beside it and in skeletons/ folders above it)",
                    clip.path.display()
                ))
            })?;
            out.insert(clip.path.clone(), asf);
        }
    }
    Ok(out)
}
