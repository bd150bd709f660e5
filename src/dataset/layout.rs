//! Finding the clips of a data set folder, their classes and their split.
//!
//! Three layouts are understood, tried in this order:
//! 1. split folders: `<root>/train/<class>/*` and `<root>/test/<class>/*` (HDM05);
//! 2. a flat folder of `<prefix>_<class>_<style>_<take>.bvh` files (Bandai-Namco
//!    dataset 2): the take named by `test_take` (default `005`) is the test split;
//! 3. class folders: `<root>/<class>/*` with no split folders: in each class, with the
//!    files sorted by name, every fifth clip (the 5th, 10th, ...) is held out for test.
//!
//! Files are `.bvh` or `.amc` (whose ASF is found as `formats::amc::find_skeleton`
//! describes). Everything else is ignored.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Split {
    Train,
    Test,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LayoutKind {
    SplitFolders,
    FlatTakes,
    ClassFolders,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceClip {
    pub path: PathBuf,
    pub class: usize,
    pub split: Split,
}

#[derive(Debug, Clone)]
pub struct Layout {
    pub root: PathBuf,
    pub kind: LayoutKind,
    /// Sorted class names; `SourceClip::class` indexes this.
    pub classes: Vec<String>,
    /// Sorted by path.
    pub clips: Vec<SourceClip>,
}

fn is_motion_file(path: &Path) -> bool {
    matches!(
        crate::formats::extension(path).as_deref(),
        Some("bvh") | Some("amc")
    )
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    out.sort();
    Ok(out)
}

fn subdirs(dir: &Path) -> Result<Vec<PathBuf>> {
    Ok(sorted_entries(dir)?
        .into_iter()
        .filter(|p| p.is_dir())
        .collect())
}

fn motion_files(dir: &Path) -> Result<Vec<PathBuf>> {
    Ok(sorted_entries(dir)?
        .into_iter()
        .filter(|p| p.is_file() && is_motion_file(p))
        .collect())
}

fn name_of(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The class of a flat-folder take, `<prefix>_<class>_<style>_<take>.bvh`, and its take.
pub fn parse_take_name(path: &Path) -> Option<(String, String)> {
    let stem = path.file_stem()?.to_string_lossy().into_owned();
    let parts: Vec<&str> = stem.split('_').collect();
    if parts.len() < 4 {
        return None;
    }
    let take = parts[parts.len() - 1].to_string();
    let class = parts[1..parts.len() - 2].join("_");
    Some((class, take))
}

pub fn discover(root: &Path, test_take: &str) -> Result<Layout> {
    if !root.exists() {
        return Err(Error::Invalid(format!(
            "{}: no such folder",
            root.display()
        )));
    }
    if !root.is_dir() {
        return Err(Error::Invalid(format!(
            "{}: is not a folder",
            root.display()
        )));
    }
    let train = root.join("train");
    let test = root.join("test");
    let mut classes: Vec<String> = Vec::new();
    let mut found: Vec<(PathBuf, String, Split)> = Vec::new();
    let kind = if train.is_dir() || test.is_dir() {
        for (dir, split) in [(train, Split::Train), (test, Split::Test)] {
            if !dir.is_dir() {
                continue;
            }
            for class_dir in subdirs(&dir)? {
                let class = name_of(&class_dir);
                for f in motion_files(&class_dir)? {
                    found.push((f, class.clone(), split));
                }
            }
        }
        LayoutKind::SplitFolders
    } else {
        let flat = motion_files(root)?;
        if !flat.is_empty() {
            for f in flat {
                let (class, take) = parse_take_name(&f).ok_or_else(|| {
                    Error::Invalid(format!(
                        "{}: cannot tell the class from the name; name flat files <prefix>_<class>_<style>_<take>.bvh or put clips in class folders",
                        f.display()
                    ))
                })?;
                let split = if take == test_take {
                    Split::Test
                } else {
                    Split::Train
                };
                found.push((f, class, split));
            }
            LayoutKind::FlatTakes
        } else {
            for class_dir in subdirs(root)? {
                let class = name_of(&class_dir);
                for (i, f) in motion_files(&class_dir)?.into_iter().enumerate() {
                    let split = if i % 5 == 4 {
                        Split::Test
                    } else {
                        Split::Train
                    };
                    found.push((f, class.clone(), split));
                }
            }
            LayoutKind::ClassFolders
        }
    };
    if found.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no .bvh or .amc clips found (expected train/<class>/, <class>/ folders, or <prefix>_<class>_<style>_<take>.bvh files)",
            root.display()
        )));
    }
    for (_, c, _) in &found {
        if !classes.contains(c) {
            classes.push(c.clone());
        }
    }
    classes.sort();
    let mut clips: Vec<SourceClip> = found
        .into_iter()
        .map(|(path, class, split)| SourceClip {
            class: classes.binary_search(&class).expect("class was collected"),
            path,
            split,
        })
        .collect();
    clips.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(Layout {
        root: root.to_path_buf(),
        kind,
        classes,
        clips,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn take_names() {
        let p = Path::new("dataset-2_walk-turn-left_active_005.bvh");
        assert_eq!(
            parse_take_name(p),
            Some(("walk-turn-left".into(), "005".into()))
        );
        assert_eq!(parse_take_name(Path::new("walk.bvh")), None);
    }
}
