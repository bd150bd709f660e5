//! The list of export formats, in one place: the command line reads a format from an
//! output path's extension, and the studio's Export menu lists them by label.
//! BVH and glTF carry rotations, and clip JSON carries them beside its positions
//! where the clip has them (`crate::clip`).

use std::path::Path;

use crate::error::{Error, Result};

/// A format a clip can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// BVH: a skeleton and joint rotations (Blender, MotionBuilder).
    Bvh,
    /// glTF 2.0 binary: joint nodes with rotation and translation channels (Blender,
    /// Godot, three.js).
    Glb,
    /// The clip JSON: world positions, skeleton and the generation's extras.
    Json,
    /// A NumPy array of world positions, frames x joints x 3.
    Npy,
    /// One row per frame, three columns per joint.
    Csv,
    /// An animated GIF of the skeleton.
    Gif,
    /// A PNG contact sheet of frames.
    Png,
}

impl Format {
    /// Every format, in the Export menu's order.
    pub const ALL: [Format; 7] = [
        Format::Bvh,
        Format::Glb,
        Format::Json,
        Format::Npy,
        Format::Csv,
        Format::Gif,
        Format::Png,
    ];

    /// The file extension (lower case, no dot).
    pub fn extension(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Glb => "glb",
            Format::Json => "json",
            Format::Npy => "npy",
            Format::Csv => "csv",
            Format::Gif => "gif",
            Format::Png => "png",
        }
    }

    /// What the Export menu calls it.
    pub fn label(self) -> &'static str {
        match self {
            Format::Bvh => "BVH (Blender, MotionBuilder)",
            Format::Glb => "glTF binary (Blender, Godot, three.js)",
            Format::Json => "Clip JSON",
            Format::Npy => "NumPy .npy",
            Format::Csv => "CSV",
            Format::Gif => "Animated GIF",
            Format::Png => "PNG contact sheet",
        }
    }

    /// The format a path's extension names, or an error listing the formats.
    pub fn of(path: &Path) -> Result<Format> {
        let ext = crate::formats::extension(path).unwrap_or_default();
        Self::ALL
            .into_iter()
            .find(|f| f.extension() == ext)
            .ok_or_else(|| {
                let all: Vec<&str> = Self::ALL.iter().map(|f| f.extension()).collect();
                Error::Invalid(format!(
                    "{}: unknown output format (expected .{})",
                    path.display(),
                    all.join(", .")
                ))
            })
    }
}
