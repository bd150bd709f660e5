//! How often a rotation model's 6-D outputs come near the shapes where Gram-Schmidt
//! turns fast (a column under 0.3 long, or the two columns within 18 degrees of
//! parallel), and how far each joint's local rotation turns from one frame to the
//! next (quantiles, degrees), over 10-second clips at 30 fps of every class, seeds 1-4.
//! A limb that flips between two frames shows as a turn near 180 degrees; the turns
//! over 60 degrees a frame are counted, overall and by the second of the clip they
//! fall in.
//!
//! Run: `cargo run --release --example rotation_turns -- assets/hdm05.ckpt`.

use glam::{Quat, Vec3};
use motion_studio::rotation::from_6d;
use motion_studio::sample::Sampler;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: rotation_turns CHECKPOINT"))?;
    let sampler = Sampler::from_checkpoint(Path::new(&path))?;
    let rig = match &sampler.data.rotations {
        Some(info) if sampler.model.rotations => info.rig.clone(),
        _ => anyhow::bail!("{path}: not a model that decodes joint rotations"),
    };
    let dim = rig.dim();
    // The root and every joint with children: a leaf's rotation moves no kept joint.
    let mut used = vec![false; rig.len()];
    used[0] = true;
    for &p in &rig.parents[1..] {
        used[p as usize] = true;
    }
    let (mut count, mut short, mut parallel, mut turns) = (0usize, 0usize, 0usize, Vec::new());
    let (frames, fps) = (300, 30.0);
    let mut flips_by_second = vec![0usize; frames / fps as usize];
    for class in 0..sampler.model.classes {
        let mut mix = vec![0.0; sampler.model.classes];
        mix[class] = 1.0;
        for seed in 1..=4 {
            let clip = sampler.sample_at(&mix, frames, fps, seed)?;
            let rotations = clip.rotations.expect("a rotation model's clip");
            let columns = |f: usize, j: usize| {
                let s = &rotations[f * dim + 3 + 6 * j..f * dim + 9 + 6 * j];
                (Vec3::new(s[0], s[1], s[2]), Vec3::new(s[3], s[4], s[5]))
            };
            let matrix = |(a, b): (Vec3, Vec3)| from_6d([a.x, a.y, a.z, b.x, b.y, b.z]);
            for f in 0..clip.frames {
                for j in (0..rig.len()).filter(|&j| used[j]) {
                    let (a, b) = columns(f, j);
                    count += 1;
                    short += usize::from(a.length().min(b.length()) < 0.3);
                    parallel += usize::from(a.normalize().dot(b.normalize()).abs() > 0.95);
                    if f + 1 < clip.frames {
                        let turn = matrix(columns(f, j)).transpose() * matrix(columns(f + 1, j));
                        let angle = Quat::from_mat3(&turn).angle_between(Quat::IDENTITY);
                        turns.push(angle.to_degrees());
                        if angle.to_degrees() > 60.0 {
                            flips_by_second[(f + 1) / fps as usize] += 1;
                        }
                    }
                }
            }
        }
    }
    turns.sort_by(f32::total_cmp);
    let quantile = |q: f64| turns[((turns.len() - 1) as f64 * q) as usize];
    let flips = turns.iter().filter(|&&t| t > 60.0).count();
    println!(
        "{path}: {count} joint-frames; a column under 0.3 long in {:.3}%, columns within 18 \
         degrees of parallel in {:.3}%; turn per frame p50 {:.1}, p99 {:.1}, p99.9 {:.1}, \
         max {:.1} degrees; {flips} turns over 60 degrees, by second {:?}",
        100.0 * short as f64 / count as f64,
        100.0 * parallel as f64 / count as f64,
        quantile(0.5),
        quantile(0.99),
        quantile(0.999),
        quantile(1.0),
        flips_by_second,
    );
    Ok(())
}
