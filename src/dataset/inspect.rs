//! What a data set folder (or one clip file) holds, for `motion-studio data inspect`.

use super::features::JointSubset;
use super::layout::{self, Split};
use crate::error::Result;
use crate::formats;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ClassSummary {
    pub name: String,
    pub clips: usize,
    pub train_clips: usize,
    pub test_clips: usize,
    /// Frames at the files' own rate.
    pub frames: usize,
    pub seconds: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub path: String,
    pub layout: Option<layout::LayoutKind>,
    pub classes: Vec<ClassSummary>,
    pub clips: usize,
    pub frames: usize,
    pub fps: Vec<f32>,
    /// Joints of the file skeleton.
    pub joints: Vec<String>,
    /// The joints kept for learning (see `dataset::features`).
    pub learning_joints: Vec<String>,
}

/// Reads every clip of a folder (or the one file) and counts what is there.
pub fn inspect(path: &Path, test_take: &str) -> Result<Summary> {
    if path.is_file() {
        let m = formats::load_motion(path, None)?;
        let subset = JointSubset::for_skeleton(&m.skeleton)
            .map(|s| s.names)
            .unwrap_or_default();
        let frames = m.motion.frames();
        return Ok(Summary {
            path: path.display().to_string(),
            layout: None,
            classes: Vec::new(),
            clips: 1,
            frames,
            fps: vec![m.motion.fps],
            joints: m.skeleton.names(),
            learning_joints: subset,
        });
    }
    let layout = layout::discover(path, test_take)?;
    struct Facts {
        class: usize,
        split: Split,
        frames: usize,
        fps: f32,
        joints: Vec<String>,
        learning: Vec<String>,
    }
    let loaded: Vec<Result<Facts>> = layout
        .clips
        .par_iter()
        .map(|c| {
            let m = formats::load_motion(&c.path, None)?;
            let subset = JointSubset::for_skeleton(&m.skeleton)
                .map(|s| s.names)
                .unwrap_or_default();
            Ok(Facts {
                class: c.class,
                split: c.split,
                frames: m.motion.frames(),
                fps: m.motion.fps,
                joints: m.skeleton.names(),
                learning: subset,
            })
        })
        .collect();
    let mut classes: Vec<ClassSummary> = layout
        .classes
        .iter()
        .map(|n| ClassSummary {
            name: n.clone(),
            clips: 0,
            train_clips: 0,
            test_clips: 0,
            frames: 0,
            seconds: 0.0,
        })
        .collect();
    let mut fps: Vec<f32> = Vec::new();
    let mut joints = Vec::new();
    let mut learning = Vec::new();
    for item in loaded {
        let Facts {
            class,
            split,
            frames,
            fps: rate,
            joints: names,
            learning: subset,
        } = item?;
        let c = &mut classes[class];
        c.clips += 1;
        match split {
            Split::Train => c.train_clips += 1,
            Split::Test => c.test_clips += 1,
        }
        c.frames += frames;
        c.seconds += frames as f64 / rate as f64;
        if !fps.iter().any(|f| (f - rate).abs() < 1e-3) {
            fps.push(rate);
        }
        if joints.is_empty() {
            joints = names;
            learning = subset;
        }
    }
    Ok(Summary {
        path: path.display().to_string(),
        layout: Some(layout.kind),
        clips: classes.iter().map(|c| c.clips).sum(),
        frames: classes.iter().map(|c| c.frames).sum(),
        classes,
        fps,
        joints,
        learning_joints: learning,
    })
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.path)?;
        if let Some(kind) = self.layout {
            writeln!(
                f,
                "layout: {kind:?}, {} classes, {} clips, {} frames",
                self.classes.len(),
                self.clips,
                self.frames
            )?;
            writeln!(
                f,
                "{:<24} {:>5} {:>5} {:>5} {:>8} {:>8}",
                "class", "clips", "train", "test", "frames", "seconds"
            )?;
            for c in &self.classes {
                writeln!(
                    f,
                    "{:<24} {:>5} {:>5} {:>5} {:>8} {:>8.1}",
                    c.name, c.clips, c.train_clips, c.test_clips, c.frames, c.seconds
                )?;
            }
        } else {
            writeln!(f, "one clip, {} frames", self.frames)?;
        }
        let fps: Vec<String> = self.fps.iter().map(|r| format!("{r:.2}")).collect();
        writeln!(f, "fps: {}", fps.join(", "))?;
        writeln!(
            f,
            "joints ({}): {}",
            self.joints.len(),
            self.joints.join(" ")
        )?;
        write!(
            f,
            "learning joints ({}): {}",
            self.learning_joints.len(),
            self.learning_joints.join(" ")
        )
    }
}
