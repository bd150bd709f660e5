//! Real clips from a data set folder, to show beside generated ones, and which one
//! the player shows for the current mix.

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

/// The real clip beside the generated one: a loaded data set folder and the class
/// whose clip is shown, so a slider move reloads nothing.
#[derive(Default)]
pub struct RealClipPicker {
    source: Option<RealClips>,
    class: String,
}

impl RealClipPicker {
    /// Shows clips of `source` from now on (a folder just loaded).
    pub fn set_source(&mut self, source: RealClips) {
        self.source = Some(source);
        self.class.clear();
    }

    /// Puts the clip of `class` from `folder` in `shown` (none if the data set has
    /// no such class), unless it is already there. Loading parses (or reads the cache
    /// of) the whole data set, so it happens only when the folder changes, never on a
    /// slider move. A folder that does not load is an error, and the picker forgets it.
    pub fn update(
        &mut self,
        folder: &Path,
        class: &str,
        shown: &mut Option<Clip>,
    ) -> Result<(), String> {
        if self.source.as_ref().is_none_or(|s| s.folder != folder) {
            match RealClips::load(folder) {
                Ok(source) => self.set_source(source),
                Err(e) => {
                    self.source = None;
                    return Err(e);
                }
            }
        }
        if class != self.class {
            *shown = self.source.as_ref().and_then(|s| s.clip_for(class));
            self.class = class.to_string();
        }
        Ok(())
    }
}
