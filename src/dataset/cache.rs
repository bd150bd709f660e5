//! A cache of preprocessed data sets, keyed by a hash of every input byte and option.
//!
//! The key covers the cache format version, the options, and the path and contents
//! of every clip and skeleton file: editing, adding or removing any file, or changing
//! an option, is a miss. Hashing 130 MB with BLAKE3 takes a fraction of the parse.
//! A damaged cache file is ignored and rebuilt, never trusted.

use super::Dataset;
use crate::error::Result;
use crate::fs::{read_file, write_atomic};
use std::path::{Path, PathBuf};

const CACHE_VERSION: u32 = 2;

/// Where caches go: `$MOTION_STUDIO_CACHE`, else `$XDG_CACHE_HOME/motion-studio`,
/// else `~/.cache/motion-studio`, else the system temp folder.
pub fn default_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("MOTION_STUDIO_CACHE") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("motion-studio");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache").join("motion-studio");
    }
    std::env::temp_dir().join("motion-studio")
}

pub struct Key(pub String);

pub fn key(files: &[PathBuf], options: &str) -> Result<Key> {
    let mut h = blake3::Hasher::new();
    h.update(&CACHE_VERSION.to_le_bytes());
    h.update(options.as_bytes());
    for f in files {
        let bytes = read_file(f)?;
        h.update(f.to_string_lossy().as_bytes());
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(Key(h.finalize().to_hex()[..32].to_string()))
}

pub fn path_for(dir: &Path, key: &Key) -> PathBuf {
    dir.join(format!("dataset-{}.bin", key.0))
}

pub fn load(path: &Path) -> Option<Dataset> {
    let bytes = std::fs::read(path).ok()?;
    postcard::from_bytes::<Dataset>(&bytes).ok()
}

pub fn store(path: &Path, dataset: &Dataset) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, e))?;
    }
    let bytes = postcard::to_stdvec(dataset)
        .map_err(|e| crate::Error::Invalid(format!("cannot encode the dataset cache: {e}")))?;
    write_atomic(path, &bytes)
}
