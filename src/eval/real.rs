//! Real clips cut into the windows evaluation compares generated clips with, in a
//! model's normalised space.

use rand::seq::SliceRandom;

use crate::checkpoint::DataInfo;
use crate::dataset::{Dataset, Split};
use crate::rng::SeededRng;

/// Per class, every window of `frames` frames of `split` ([`Dataset::windows`]:
/// starting every `stride` frames, the clip's end included, a shorter clip padded by
/// holding its last pose), normalised with the model's statistics:
/// `windows * frames * dim` values each.
pub fn class_windows(
    ds: &Dataset,
    split: Split,
    frames: usize,
    stride: usize,
    info: &DataInfo,
) -> Vec<Vec<f32>> {
    let dim = ds.dim();
    let per_window = frames * dim;
    let (mut windows, labels) = ds.windows(split, frames, stride);
    info.norm.normalise(&mut windows);
    let mut out = vec![Vec::new(); ds.classes.len()];
    for (window, &class) in windows.chunks(per_window).zip(&labels) {
        out[class].extend_from_slice(window);
    }
    out
}

/// `n` of the windows in `windows` (each `per_window` values), drawn without
/// replacement while there are enough, then with replacement.
pub fn subset(windows: &[f32], per_window: usize, n: usize, rng: &mut SeededRng) -> Vec<f32> {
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
