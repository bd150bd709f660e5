//! File access: whole-file reads whose errors name the file, and atomic writes that
//! never leave a half-written file behind.

use crate::error::{Error, Result};
use std::path::Path;

/// Reads a whole file, naming it in the error.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    if path.is_dir() {
        return Err(Error::Invalid(format!(
            "{}: is a directory, expected a file",
            path.display()
        )));
    }
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Writes a file atomically: the bytes go to a temporary file beside the target,
/// which is renamed over it only once complete, so a crash or a failed write never
/// leaves a half-written file where a good one was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        let why = match dir.exists() {
            true => format!("{} is not a folder", dir.display()),
            false => format!("the folder {} does not exist", dir.display()),
        };
        return Err(Error::Invalid(format!(
            "{}: {why}; nothing written",
            path.display()
        )));
    }
    let name = path
        .file_name()
        .ok_or_else(|| Error::Invalid(format!("{}: not a file path", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}
