//! What the studio remembers between runs ([`UiState`], saved by eframe), how it
//! starts ([`StudioOptions`]), its tabs, and the models shipped beside it.

use super::{key_strip::KeyStrip, mixer, player::Player};
use crate::dataset::parts::BodyPart;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What the studio remembers between runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default)]
pub struct UiState {
    pub model_path: Option<PathBuf>,
    pub mix: Vec<f32>,
    /// Body parts with a mixture of their own (the rest follows `mix`).
    pub parts: BTreeMap<BodyPart, Vec<f32>>,
    /// The part the sliders mix; `None`: the whole body.
    pub editing: Option<BodyPart>,
    /// The keys after 0 s and their transition (the key strip under the player).
    pub strip: KeyStrip,
    pub blend: mixer::BlendState,
    pub seed: u64,
    pub frames: usize,
    pub length_in_seconds: bool,
    pub player: Player,
    pub data_folder: Option<PathBuf>,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            model_path: None,
            mix: Vec::new(),
            parts: BTreeMap::new(),
            editing: None,
            strip: KeyStrip::default(),
            blend: mixer::BlendState { a: 0, b: 1, t: 0.5 },
            seed: 7,
            frames: 180,
            length_in_seconds: false,
            player: Player::default(),
            data_folder: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    Generate,
    Train,
}

/// How the studio starts.
#[derive(Debug, Clone, Default)]
pub struct StudioOptions {
    /// Open this checkpoint instead of the remembered or shipped one.
    pub model: Option<PathBuf>,
    /// Render a few frames, save a PNG of the window here and quit.
    pub screenshot: Option<PathBuf>,
    /// Ignore remembered state (tests, screenshots).
    pub fresh: bool,
}

/// Checkpoints shipped in `assets/`, the first the default.
pub fn shipped_models() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let mut found: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "ckpt"))
                .collect()
        })
        .unwrap_or_default();
    // hdm05 first: it is the default model.
    found.sort_by_key(|p| (!p.to_string_lossy().contains("hdm05"), p.clone()));
    found
}
