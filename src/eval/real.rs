//! Real clips cut into the windows evaluation compares generated clips with, in a
//! model's normalised space.

use rand::seq::SliceRandom;

use crate::dataset::{Dataset, Split, features};
use crate::train::TrainRng;
use crate::train::checkpoint::DataInfo;

/// Every window of `frames` frames of `class` in `split`, starting every `stride`
/// frames (the clip's end always included; a shorter clip padded by holding its last
/// pose), normalised with the model's statistics: `windows * frames * dim` values.
pub fn class_windows(
    ds: &Dataset,
    split: Split,
    class: usize,
    frames: usize,
    stride: usize,
    info: &DataInfo,
) -> Vec<f32> {
    let dim = ds.dim();
    let mut out = Vec::new();
    for sample in ds.split(split).filter(|s| s.class == class) {
        let padded = features::pad_by_holding(&sample.features, dim, frames);
        let have = padded.len() / dim;
        if have < frames {
            continue; // an empty clip
        }
        let mut starts: Vec<usize> = (0..=have - frames).step_by(stride.max(1)).collect();
        if starts.last() != Some(&(have - frames)) {
            starts.push(have - frames);
        }
        for start in starts {
            out.extend(
                padded[start * dim..(start + frames) * dim]
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (v - info.norm_mean[i % dim]) / info.norm_std[i % dim]),
            );
        }
    }
    out
}

/// `n` of the windows in `windows` (each `per_window` values), drawn without
/// replacement while there are enough, then with replacement.
pub fn subset(windows: &[f32], per_window: usize, n: usize, rng: &mut TrainRng) -> Vec<f32> {
    let have = windows.len() / per_window.max(1);
    if have == 0 {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..have).collect();
    order.shuffle(rng);
    let mut out = Vec::with_capacity(n * per_window);
    for i in 0..n {
        let w = order[i % have];
        out.extend_from_slice(&windows[w * per_window..(w + 1) * per_window]);
    }
    out
}
