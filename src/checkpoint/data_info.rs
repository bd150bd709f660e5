//! What a model knows of the data it learnt: feature size, classes, normalisation,
//! skeleton and frame rate. The training set carries one, the checkpoint stores it,
//! and the sampler and evaluation read it back, so it alone can generate.

use serde::{Deserialize, Serialize};

use crate::dataset::Normalisation;
use crate::dataset::rig::Rig;
use crate::model::{ModelConfig, PoseFk};

/// What the rotation decoder needs of the data: the rigid skeleton and the statistics
/// of its rotation features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationInfo {
    pub rig: Rig,
    /// Serialised as `norm_mean` and `norm_std` inside `rotations`.
    #[serde(flatten)]
    pub norm: Normalisation,
}

/// What a checkpoint keeps of the training data, so that it alone can generate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataInfo {
    /// Pose feature size D.
    pub dim: usize,
    /// Class names, in the model's label order.
    pub class_names: Vec<String>,
    /// The statistics the model's features are normalised with (stored as the keys
    /// `norm_mean` and `norm_std`).
    #[serde(flatten)]
    pub norm: Normalisation,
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
    /// The rig and rotation statistics; absent in checkpoints that predate them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotations: Option<RotationInfo>,
    /// The data set folder the model was trained on, as the run was given it (the
    /// studio's Train tab starts there when it exists); absent in older checkpoints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// The take the run held out for test in a flat take folder (Bandai's `005`, or
    /// `004` for a validation split), so that `eval` scores the model on it; absent
    /// in older checkpoints (which held out `005`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_take: Option<String>,
}

impl DataInfo {
    /// Number of classes K.
    pub fn classes(&self) -> usize {
        self.class_names.len()
    }

    /// The skeleton's rest offsets, when there are some for every joint.
    pub fn rest_offsets(&self) -> Option<Vec<glam::Vec3>> {
        let r = &self.rest_offsets;
        (r.len() == self.joint_names.len() && !r.is_empty())
            .then(|| r.iter().map(|&v| glam::Vec3::from_array(v)).collect())
    }

    /// The forward kinematics a rotation decoder runs through (`None` for a position
    /// decoder), or why this file cannot give it.
    pub fn pose_fk(&self, model: &ModelConfig) -> Result<Option<PoseFk>, String> {
        if !model.rotations {
            return Ok(None);
        }
        let info = (self.rotations.as_ref())
            .ok_or("the model decodes rotations but the file has no rig")?;
        if info.rig.dim() != model.rotation_dim || info.rig.position_dim() != self.dim {
            return Err(format!(
                "the rig makes {} rotation and {} position features, the model {} and {}",
                info.rig.dim(),
                info.rig.position_dim(),
                model.rotation_dim,
                self.dim
            ));
        }
        PoseFk::new(info.rig.clone(), info.norm.clone(), self.norm.clone()).map(Some)
    }

    /// What sampling and playing a clip rely on: a skeleton whose features fill the
    /// model's pose (3 per joint), parents before children, and usable statistics. A
    /// file that passes the checksum but breaks these would otherwise panic far from
    /// here.
    pub fn check(&self, model: &ModelConfig) -> Result<(), String> {
        let joints = self.joint_names.len();
        if self.dim != model.pose_dim || 3 * joints != self.dim {
            return Err(format!(
                "{} features for {joints} joints, the model makes {}",
                self.dim, model.pose_dim
            ));
        }
        if self.class_names.len() != model.classes {
            return Err(format!(
                "{} class names for {} classes",
                self.class_names.len(),
                model.classes
            ));
        }
        let parents_ok = self.joint_parents.len() == joints
            && (self.joint_parents.iter().enumerate()).all(|(j, &p)| p >= -1 && p < j as i32);
        if !parents_ok {
            return Err("the joint parents do not form a skeleton".into());
        }
        if !self.rest_offsets.is_empty() && self.rest_offsets.len() != joints {
            return Err(format!(
                "{} rest offsets for {joints} joints",
                self.rest_offsets.len()
            ));
        }
        if !(self.norm.is_usable(self.dim) && self.fps.is_finite() && self.fps > 0.0) {
            return Err("the normalisation or the frame rate is unusable".into());
        }
        self.pose_fk(model).map(|_| ())
    }
}
