//! Checkpoints: one file that alone can generate, and that training can resume from.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! b"MSCKPT\r\n"            8-byte magic
//! header length            u64
//! header                   JSON: format version, ModelConfig, TrainConfig, step, the
//!                          data's normalisation, classes, skeleton and fps, and the
//!                          name and length of each section that follows
//! sections                 burnpack records of the four networks, then the five
//!                          optimizer states
//! checksum                 32-byte BLAKE3 of everything above
//! ```
//!
//! The file is written to a temporary name in the same folder and renamed, so a
//! reader never sees a half-written checkpoint. Every way a read can fail (missing,
//! truncated, corrupted, another format version, weights that do not fit the sizes
//! in the header, or a model of other sizes than the caller expects) is a
//! [`ModelError::Checkpoint`] naming the file, never a panic.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use super::{ModelError, Trainer, TrainingSet};
use crate::model::{Generator, ModelConfig, Networks, TrainConfig};

const MAGIC: &[u8; 8] = b"MSCKPT\r\n";
/// The format this code writes and reads.
pub const FORMAT_VERSION: u32 = 1;
const NETWORKS: [&str; 4] = ["generator", "classifier", "discriminator", "critic"];

/// What a checkpoint keeps of the training data, so that it alone can generate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataInfo {
    /// Pose feature size D.
    pub dim: usize,
    /// Class names, in the model's label order.
    pub class_names: Vec<String>,
    /// Per-dimension mean of the raw features.
    pub norm_mean: Vec<f32>,
    /// Per-dimension std of the raw features.
    pub norm_std: Vec<f32>,
    /// Frames per second.
    pub fps: f32,
    /// Joint names of the skeleton.
    pub joint_names: Vec<String>,
    /// Parent of each joint (-1 for the root).
    pub joint_parents: Vec<i32>,
    /// Rest offset of each joint from its parent (metres), the skeleton BVH export
    /// fits rotations to. Empty in checkpoints that predate it.
    #[serde(default)]
    pub rest_offsets: Vec<[f32; 3]>,
}

impl DataInfo {
    /// Everything of `set` but its clips.
    pub fn from_training_set(set: &TrainingSet) -> Self {
        DataInfo {
            dim: set.dim,
            class_names: set.class_names.clone(),
            norm_mean: set.norm_mean.clone(),
            norm_std: set.norm_std.clone(),
            fps: set.fps,
            joint_names: set.joint_names.clone(),
            joint_parents: set.joint_parents.clone(),
            rest_offsets: Vec::new(),
        }
    }
}

/// Name and byte length of one section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// e.g. "generator" or "optim.generator".
    pub name: String,
    /// Bytes.
    pub len: u64,
}

/// The JSON header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// Sizes.
    pub model: ModelConfig,
    /// Schedule the run used.
    pub train: TrainConfig,
    /// Completed training steps.
    pub step: u64,
    /// Whether stage 2 had begun (the decoder is frozen from then on).
    pub decoder_frozen: bool,
    /// The data's normalisation, classes and skeleton.
    pub data: DataInfo,
    /// The sections after the header, in order.
    pub sections: Vec<Section>,
}

/// A checkpoint read into memory and verified.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its header.
    pub header: CheckpointHeader,
    sections: Vec<(String, Vec<u8>)>,
}

fn error(path: &Path, message: impl Into<String>) -> ModelError {
    ModelError::Checkpoint {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

impl Trainer {
    /// Writes a checkpoint of the networks, optimizers and step, atomically.
    pub fn save_checkpoint(&self, path: &Path, data: &DataInfo) -> Result<(), ModelError> {
        let record = |m: ModuleRecord| m.into_bytes().map(|b| b.to_vec());
        let optim = |o: &ModuleOptimizer| o.into_bytes().map(|b| b.to_vec());
        let nets = &self.nets;
        // A step that failed (a NaN in its batch, say) has already applied its update:
        // never let such weights replace the last good checkpoint.
        if let Some(name) = non_finite_network(nets) {
            return Err(error(
                path,
                format!("not written: the {name}'s weights are not finite"),
            ));
        }
        nets.generator.decoder.sync_running_stats();
        let parts = [
            ("generator", record(nets.generator.clone().into_record())),
            ("classifier", record(nets.classifier.clone().into_record())),
            (
                "discriminator",
                record(nets.discriminator.clone().into_record()),
            ),
            ("critic", record(nets.critic.clone().into_record())),
            ("optim.decoder", optim(&self.decoder_optim)),
            ("optim.critic", optim(&self.critic_optim)),
            ("optim.generator", optim(&self.generator_optim)),
            ("optim.classifier", optim(&self.classifier_optim)),
            ("optim.discriminator", optim(&self.discriminator_optim)),
        ];
        let mut sections = Vec::with_capacity(parts.len());
        for (name, bytes) in parts {
            let bytes = bytes.map_err(|e| error(path, format!("encoding {name}: {e}")))?;
            sections.push((name.to_string(), bytes));
        }
        let header = CheckpointHeader {
            format_version: FORMAT_VERSION,
            model: self.model.clone(),
            train: self.config.clone(),
            step: self.step,
            decoder_frozen: self.decoder_frozen,
            data: data.clone(),
            sections: vec![],
        };
        write_checkpoint(path, header, &sections)
    }
}

/// Writes `header` (its section list filled in from `sections`) and the sections to
/// `path` atomically. [`Trainer::save_checkpoint`] is the usual way in.
pub fn write_checkpoint(
    path: &Path,
    mut header: CheckpointHeader,
    sections: &[(String, Vec<u8>)],
) -> Result<(), ModelError> {
    header.sections = sections
        .iter()
        .map(|(name, bytes)| Section {
            name: name.clone(),
            len: bytes.len() as u64,
        })
        .collect();
    let json = serde_json::to_vec(&header).map_err(|e| error(path, e.to_string()))?;
    let mut buf =
        Vec::with_capacity(json.len() + sections.iter().map(|s| s.1.len()).sum::<usize>() + 64);
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&(json.len() as u64).to_le_bytes());
    buf.extend_from_slice(&json);
    for (_, bytes) in sections {
        buf.extend_from_slice(bytes);
    }
    let checksum = blake3::hash(&buf);
    buf.extend_from_slice(checksum.as_bytes());
    crate::error::write_atomic(path, &buf).map_err(|e| match e {
        crate::Error::Io { source, .. } => error(path, format!("writing: {source}")),
        other => error(path, other.to_string()),
    })
}

/// The first network with a NaN or infinite parameter, if any.
fn non_finite_network(nets: &Networks) -> Option<&'static str> {
    struct AllFinite(bool);
    impl ModuleVisitor for AllFinite {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0 = self.0 && param.val().is_finite().all().into_scalar::<bool>();
        }
    }
    fn finite<M: Module>(module: &M) -> bool {
        let mut visitor = AllFinite(true);
        module.visit(&mut visitor);
        visitor.0
    }
    let checks = [
        finite(&nets.generator),
        finite(&nets.classifier),
        finite(&nets.discriminator),
        finite(&nets.critic),
    ];
    NETWORKS
        .into_iter()
        .zip(checks)
        .find(|(_, ok)| !ok)
        .map(|(name, _)| name)
}

/// Model and training keys added after format version 1 first shipped, with the value
/// that means what their absence meant, so that older checkpoints still load.
fn later_keys() -> [(&'static str, &'static str, serde_json::Value); 6] {
    [
        ("model", "pose_space", false.into()),
        ("train", "latent_box_weight", 0.0.into()),
        ("train", "finetune_decoder", false.into()),
        ("model", "velocity_scale", 1.0.into()),
        ("train", "mix_clips", 0.into()),
        ("train", "mix_weight", 0.1.into()),
    ]
}

/// A parsed header with the keys of [`later_keys`] filled in where missing.
fn with_later_keys(mut header: serde_json::Value) -> serde_json::Value {
    for (section, key, value) in later_keys() {
        if let Some(table) = header.get_mut(section).and_then(|s| s.as_object_mut()) {
            table.entry(key).or_insert(value);
        }
    }
    header
}

/// What sampling and playing a clip rely on: a skeleton whose features fill the
/// model's pose (3 per joint), parents before children, and usable statistics. A file
/// that passes the checksum but breaks these would otherwise panic far from here.
fn check_data(data: &DataInfo, model: &ModelConfig) -> Result<(), String> {
    let joints = data.joint_names.len();
    if data.dim != model.pose_dim || 3 * joints != data.dim {
        return Err(format!(
            "{} features for {joints} joints, the model makes {}",
            data.dim, model.pose_dim
        ));
    }
    if data.class_names.len() != model.classes {
        return Err(format!(
            "{} class names for {} classes",
            data.class_names.len(),
            model.classes
        ));
    }
    let parents_ok = data.joint_parents.len() == joints
        && (data.joint_parents.iter().enumerate()).all(|(j, &p)| p >= -1 && p < j as i32);
    if !parents_ok {
        return Err("the joint parents do not form a skeleton".into());
    }
    if !data.rest_offsets.is_empty() && data.rest_offsets.len() != joints {
        return Err(format!(
            "{} rest offsets for {joints} joints",
            data.rest_offsets.len()
        ));
    }
    let usable = data.norm_mean.len() == data.dim
        && data.norm_std.len() == data.dim
        && data.norm_mean.iter().all(|v| v.is_finite())
        && data.norm_std.iter().all(|v| v.is_finite() && *v > 0.0)
        && data.fps.is_finite()
        && data.fps > 0.0;
    if !usable {
        return Err("the normalisation or the frame rate is unusable".into());
    }
    Ok(())
}

impl Checkpoint {
    /// Reads and verifies a checkpoint (magic, version, lengths, checksum, header).
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path).map_err(|e| error(path, format!("reading: {e}")))?;
        Self::from_bytes(path, &bytes)
    }

    /// Verifies and parses the bytes of a checkpoint file; `path` names it in errors.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, ModelError> {
        let truncated = || {
            error(
                path,
                "the file is truncated or not a motion-studio checkpoint",
            )
        };
        if bytes.len() < MAGIC.len() + 8 + 32 || &bytes[..8] != MAGIC {
            return Err(truncated());
        }
        let (body, checksum) = bytes.split_at(bytes.len() - 32);
        let header_len = u64::from_le_bytes(body[8..16].try_into().expect("8 bytes"));
        let header_end = 16u64
            .checked_add(header_len)
            .filter(|&e| e <= body.len() as u64);
        let header_end = header_end.ok_or_else(truncated)? as usize;
        let json = serde_json::from_slice::<serde_json::Value>(&body[16..header_end]);
        // The version before anything else: a newer format may change the header's
        // fields and what follows it, and only the version says so clearly.
        let version = json
            .as_ref()
            .ok()
            .and_then(|v| v["format_version"].as_u64());
        if let Some(version) = version.filter(|&v| v != u64::from(FORMAT_VERSION)) {
            let newer = if version > u64::from(FORMAT_VERSION) {
                ": it was written by a newer motion-studio"
            } else {
                ""
            };
            let reads = format!("this build reads format version {FORMAT_VERSION}");
            return Err(error(
                path,
                format!("format version {version}, but {reads}{newer}"),
            ));
        }
        // A header that parses tells the truncated file apart from a corrupted one.
        let header: Result<CheckpointHeader, _> =
            json.and_then(|v| serde_json::from_value(with_later_keys(v)));
        // Checked: lengths that overflow (a crafted header) once wrapped round to the
        // file's size and then sliced past its end.
        let expected: Option<u64> = header.as_ref().ok().map_or(Some(0), |h| {
            (h.sections.iter()).try_fold(header_end as u64, |at, s| at.checked_add(s.len))
        });
        if header.is_ok() && expected != Some(body.len() as u64) {
            return Err(truncated());
        }
        if blake3::hash(body).as_bytes() != checksum {
            return Err(error(
                path,
                "checksum mismatch: the file is truncated or corrupted",
            ));
        }
        let header = header.map_err(|e| error(path, format!("bad header: {e}")))?;
        header
            .model
            .validate()
            .map_err(|e| error(path, format!("header: {e}")))?;
        check_data(&header.data, &header.model).map_err(|e| {
            error(
                path,
                format!("header: the data description does not fit the model: {e}"),
            )
        })?;
        let mut sections = Vec::with_capacity(header.sections.len());
        let mut at = header_end;
        for section in &header.sections {
            let end = at + section.len as usize;
            sections.push((section.name.clone(), body[at..end].to_vec()));
            at = end;
        }
        Ok(Checkpoint {
            path: path.to_path_buf(),
            header,
            sections,
        })
    }

    /// Errors unless the checkpoint's model has exactly the sizes of `expected`.
    pub fn expect_model(&self, expected: &ModelConfig) -> Result<(), ModelError> {
        if &self.header.model == expected {
            return Ok(());
        }
        let have = serde_json::to_string(&self.header.model).unwrap_or_default();
        let want = serde_json::to_string(expected).unwrap_or_default();
        Err(error(
            &self.path,
            format!("the model has other sizes: it holds {have}, expected {want}"),
        ))
    }

    /// The raw sections, (name, bytes), in file order.
    pub fn sections(&self) -> &[(String, Vec<u8>)] {
        &self.sections
    }

    fn section(&self, name: &str) -> Result<&[u8], ModelError> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| error(&self.path, format!("no `{name}` section")))
    }

    /// Applies a section's weights to `module`; a shape mismatch (weights of another
    /// model size) is an error naming the file. burn reports it as an `Err`; the
    /// `catch_unwind` is a guard in case a future version panics instead.
    fn load<M: Module>(&self, name: &str, module: M) -> Result<M, ModelError> {
        let bytes = Bytes::from_bytes_vec(self.section(name)?.to_vec());
        let loaded = catch_unwind(AssertUnwindSafe(|| {
            ModuleRecord::from_bytes(bytes).and_then(|record| module.try_load_record(record))
        }));
        match loaded {
            Ok(Ok(module)) => Ok(module),
            Ok(Err(e)) => Err(error(&self.path, format!("loading `{name}`: {e}"))),
            Err(_) => Err(error(&self.path, format!("loading `{name}` panicked"))),
        }
    }

    /// The generator on `device` (what a sampler needs).
    pub fn generator(&self, device: &Device) -> Result<Generator, ModelError> {
        self.load("generator", self.header.model.init_generator(device))
    }

    /// All four networks on `device`.
    pub fn networks(&self, device: &Device) -> Result<Networks, ModelError> {
        let fresh = self.header.model.init(device);
        Ok(Networks {
            generator: self.load(NETWORKS[0], fresh.generator)?,
            classifier: self.load(NETWORKS[1], fresh.classifier)?,
            discriminator: self.load(NETWORKS[2], fresh.discriminator)?,
            critic: self.load(NETWORKS[3], fresh.critic)?,
        })
    }

    /// A trainer that continues where this checkpoint stopped: networks, optimizer
    /// states, step counter and stage. `device` must have autodiff.
    pub fn into_trainer(self, device: &Device) -> Result<Trainer, ModelError> {
        let nets = self.networks(device)?;
        let mut trainer = Trainer::from_networks(
            self.header.model.clone(),
            self.header.train.clone(),
            nets,
            self.header.step,
            device,
        );
        let optim = |name: &str, o: ModuleOptimizer| -> Result<ModuleOptimizer, ModelError> {
            let bytes = Bytes::from_bytes_vec(self.section(name)?.to_vec());
            o.from_bytes(bytes)
                .map_err(|e| error(&self.path, format!("loading `{name}`: {e}")))
        };
        trainer.decoder_optim = optim("optim.decoder", trainer.decoder_optim)?;
        trainer.critic_optim = optim("optim.critic", trainer.critic_optim)?;
        trainer.generator_optim = optim("optim.generator", trainer.generator_optim)?;
        trainer.classifier_optim = optim("optim.classifier", trainer.classifier_optim)?;
        trainer.discriminator_optim = optim("optim.discriminator", trainer.discriminator_optim)?;
        if self.header.decoder_frozen {
            trainer.nets.generator.decoder = trainer.nets.generator.decoder.freeze();
            trainer.decoder_frozen = true;
        }
        Ok(trainer)
    }
}
