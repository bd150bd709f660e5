//! Writing the studio's clip in any format `export` writes, for the status line (the
//! Export dialog, `export_dialog`, says which file, rate and range).

use crate::clip::Clip;
use crate::export::{self, ExportOptions};
use std::path::Path;

/// Writes `clip` to `path` in the format its extension names, for the status line.
pub fn write(path: &Path, clip: &Clip, options: &ExportOptions) -> Result<String, String> {
    export::write_clip(path, clip, options)
        .map(|frames| match options.looped {
            true => format!("Exported {} (a loop of {frames} frames)", path.display()),
            false => format!("Exported {}", path.display()),
        })
        .map_err(|e| format!("Export failed: {e}"))
}
