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
//!                          optimizer states, then G's moving average if the run
//!                          kept one (the ACTOR baseline: its VAE, then its
//!                          optimizer state)
//! checksum                 32-byte BLAKE3 of everything above
//! ```
//!
//! The file is written to a temporary name in the same folder and renamed, so a
//! reader never sees a half-written checkpoint. Every way a read can fail (missing,
//! truncated, corrupted, another format version, weights that do not fit the sizes
//! in the header, or a model of other sizes than the caller expects) is a
//! [`ModelError::Checkpoint`] naming the file, never a panic.
//!
//! This module owns the file format only; the trainer writes its state through
//! [`write_checkpoint`] and resumes from [`Checkpoint::section`]s (`train::save`), and
//! the sampler reads the generator alone, so inference never depends on training.

mod data_info;

pub use data_info::{DataInfo, RotationInfo};

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use crate::model::{Actor, Generator, ModelConfig, ModelError, Networks, TrainConfig};

const MAGIC: &[u8; 8] = b"MSCKPT\r\n";
/// The format this code writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// The network sections, in file order.
pub const NETWORKS: [&str; 4] = ["generator", "classifier", "discriminator", "critic"];
/// The ACTOR baseline's one network section (its optimizer's is `optim.actor`).
pub const ACTOR: &str = "actor";
/// The section of the generator's moving average over stage 2 (`generator_ema`), which
/// a sampler reads in place of `generator` where a checkpoint has it.
pub const GENERATOR_AVERAGE: &str = "generator.average";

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

/// A [`ModelError::Checkpoint`] naming `path`.
pub(crate) fn error(path: &Path, message: impl Into<String>) -> ModelError {
    ModelError::Checkpoint {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes `header` (its section list filled in from `sections`) and the sections to
/// `path` atomically. `Trainer::save_checkpoint` is the usual way in.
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
    crate::fs::write_atomic(path, &buf).map_err(|e| match e {
        crate::Error::Io { error: e, .. } => error(path, format!("writing: {e}")),
        other => error(path, other.to_string()),
    })
}

/// Model and training keys added after format version 1 first shipped, with the value
/// that means what their absence meant, so that older checkpoints still load.
fn later_keys() -> [(&'static str, &'static str, serde_json::Value); 23] {
    [
        ("model", "pose_space", false.into()),
        ("train", "latent_box_weight", 0.0.into()),
        ("train", "finetune_decoder", false.into()),
        ("model", "velocity_scale", 1.0.into()),
        ("train", "mix_clips", 0.into()),
        ("train", "mix_weight", 0.1.into()),
        ("model", "rotations", false.into()),
        ("model", "rotation_dim", 0.into()),
        ("model", "actor", false.into()),
        ("model", "actor_width", 128.into()),
        ("model", "actor_layers", 4.into()),
        ("model", "actor_heads", 4.into()),
        ("model", "actor_feed_forward", 512.into()),
        ("train", "kl_weight", 1e-5.into()),
        ("train", "validation_every", 0.into()),
        ("train", "rollout", 0.into()),
        ("model", "latent_leak", 0.0.into()),
        ("train", "pose_accel_weight", 0.0.into()),
        ("train", "rotation_norm_weight", 0.0.into()),
        ("model", "latent_smoothing", 0.0.into()),
        ("train", "decoder_gain_weight", 0.0.into()),
        ("train", "generator_ema", 0.0.into()),
        ("model", "lstm_warmup", 0.into()),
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
        header.data.check(&header.model).map_err(|e| {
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

    /// The bytes of the section `name`, or an error naming the file.
    pub fn section(&self, name: &str) -> Result<&[u8], ModelError> {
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

    /// An optimizer's state from the section `name`, into `optim` (an optimizer made
    /// the same way as the one saved), or an error naming the file.
    pub fn optimizer(
        &self,
        name: &str,
        optim: burn::optim::ModuleOptimizer,
    ) -> Result<burn::optim::ModuleOptimizer, ModelError> {
        let bytes = Bytes::from_bytes_vec(self.section(name)?.to_vec());
        (optim.from_bytes(bytes)).map_err(|e| error(&self.path, format!("loading `{name}`: {e}")))
    }

    /// The generator on `device` (what a sampler needs): its moving average where the
    /// checkpoint has one, the trained weights otherwise.
    pub fn generator(&self, device: &Device) -> Result<Generator, ModelError> {
        match self.generator_average(device)? {
            Some(average) => Ok(average),
            None => self.load_generator(NETWORKS[0], device),
        }
    }

    /// The generator's moving average on `device`, if the run kept one.
    pub fn generator_average(&self, device: &Device) -> Result<Option<Generator>, ModelError> {
        self.expect_gan()?;
        let kept = self.sections.iter().any(|(n, _)| n == GENERATOR_AVERAGE);
        (kept.then(|| self.load_generator(GENERATOR_AVERAGE, device))).transpose()
    }

    fn load_generator(&self, section: &str, device: &Device) -> Result<Generator, ModelError> {
        self.expect_gan()?;
        // Initialisers draw from burn's RNG: under its lock (see `rng::with_burn_rng`).
        let fresh = crate::rng::with_burn_rng(|| self.header.model.init_generator(device));
        let generator = self.load(section, fresh)?;
        Ok(generator.with_fk(self.pose_fk()?))
    }

    /// The rotation decoder's forward kinematics, from the file's data section.
    fn pose_fk(&self) -> Result<Option<crate::model::PoseFk>, ModelError> {
        (self.header.data.pose_fk(&self.header.model)).map_err(|m| error(&self.path, m))
    }

    /// The ACTOR baseline's VAE on `device`, from the section [`ACTOR`].
    pub fn actor(&self, device: &Device) -> Result<Actor, ModelError> {
        if !self.header.model.actor {
            return Err(error(&self.path, "holds the paper's GAN, not ACTOR"));
        }
        let fresh = crate::rng::with_burn_rng(|| self.header.model.init_actor(device));
        let actor = self.load(ACTOR, fresh)?;
        Ok(actor.with_fk(self.pose_fk()?))
    }

    fn expect_gan(&self) -> Result<(), ModelError> {
        match self.header.model.actor {
            true => Err(error(
                &self.path,
                "holds the ACTOR baseline, which has no generator, classifier or discriminator",
            )),
            false => Ok(()),
        }
    }

    /// All four networks on `device`.
    pub fn networks(&self, device: &Device) -> Result<Networks, ModelError> {
        self.expect_gan()?;
        let fresh = crate::rng::with_burn_rng(|| self.header.model.init(device));
        Ok(Networks {
            generator: self
                .load(NETWORKS[0], fresh.generator)?
                .with_fk(self.pose_fk()?),
            classifier: self.load(NETWORKS[1], fresh.classifier)?,
            discriminator: self.load(NETWORKS[2], fresh.discriminator)?,
            critic: self.load(NETWORKS[3], fresh.critic)?,
        })
    }
}
