//! Real clips from a data set folder, to show beside generated ones.

use crate::clip::Clip;
use crate::dataset::{DataConfig, Dataset, Split};
use std::path::{Path, PathBuf};

/// A loaded data set (from its cache after the first time).
pub struct RealClips {
    pub folder: PathBuf,
    dataset: Dataset,
}

impl RealClips {
    pub fn load(folder: &Path) -> Result<Self, String> {
        let dataset = Dataset::load(folder, &DataConfig::default()).map_err(|e| e.to_string())?;
        Ok(Self {
            folder: folder.to_path_buf(),
            dataset,
        })
    }

    /// The first test clip of a class, as world positions on the data set's joints.
    pub fn clip_for(&self, class: &str) -> Option<Clip> {
        let c = self.dataset.classes.iter().position(|n| n == class)?;
        let sample = self
            .dataset
            .split(Split::Test)
            .chain(self.dataset.split(Split::Train))
            .find(|s| s.class == c)?;
        Some(Clip {
            fps: self.dataset.config.fps,
            joints: self.dataset.joints.clone(),
            parents: self.dataset.parents.clone(),
            positions: self.dataset.decode(&sample.features),
            extra: Default::default(),
        })
    }
}
