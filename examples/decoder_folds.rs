//! Whether a long clip's acceleration spikes are folds of the frame decoder: for each
//! clip, the frame pair with the largest root-relative joint acceleration, and the
//! decoder run on 64 evenly spaced latents between the two frames' latents; a fold
//! shows as most of the pose's change falling in a small share of that straight
//! step. Printed beside the same measure at the clip's median frame pair.
//!
//! Run: `cargo run --release --example decoder_folds -- assets/bandai2.ckpt walk`.

use glam::Vec3;
use motion_studio::checkpoint::Checkpoint;
use motion_studio::dataset::features;
use motion_studio::device::inference_device;
use motion_studio::eval::long::frame_accelerations;
use motion_studio::model::InferenceGenerator;
use motion_studio::sample::Sampler;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, class] = args.as_slice() else {
        anyhow::bail!("usage: decoder_folds CHECKPOINT CLASS");
    };
    let sampler = Sampler::from_checkpoint(Path::new(path))?;
    let generator = Checkpoint::read(Path::new(path))?.generator(&inference_device())?;
    let fast = InferenceGenerator::from_generator(&generator)
        .ok_or_else(|| anyhow::anyhow!("{path}: no latent path"))?;
    let mix = sampler.parse_mix(class)?;
    let (joints, l) = (sampler.data.joint_names.len(), sampler.model.latent);
    let positions = |latents: &[f32]| -> Vec<Vec3> {
        let (mut f, _) = fast.decode_frames(&mix, latents);
        sampler.data.norm.denormalise(&mut f);
        features::decode(&f, joints)
    };
    for seed in 1..=8 {
        let out = sampler.sample_at(&mix, 300, 30.0, seed)?;
        let pos = features::decode(&out.features, joints);
        // `eval`'s long-clip measure; its entry k is frame k + 1's.
        let mut frames_by_acceleration: Vec<(f64, usize)> =
            (frame_accelerations(&pos, joints, out.fps).into_iter())
                .zip(1..)
                .collect();
        frames_by_acceleration.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (_, spike) = frames_by_acceleration[frames_by_acceleration.len() - 1];
        let (_, median) = frames_by_acceleration[frames_by_acceleration.len() / 2];
        let share = |t: usize| {
            // The straight latent step from frame t to t + 1, decoded at 65 points.
            let (a, b) = (
                &out.latent[t * l..(t + 1) * l],
                &out.latent[(t + 1) * l..(t + 2) * l],
            );
            let steps = 64;
            let line: Vec<f32> = (0..=steps)
                .flat_map(|i| {
                    let w = i as f32 / steps as f32;
                    a.iter().zip(b).map(move |(x, y)| x + w * (y - x))
                })
                .collect();
            let p = positions(&line);
            // Root-relative: the decoded points are poses, not a clip (no travel).
            let r = |i: usize, j: usize| p[i * joints + j] - p[i * joints];
            let moves: Vec<f32> = (0..steps)
                .map(|i| (1..joints).map(|j| (r(i + 1, j) - r(i, j)).length()).sum())
                .collect();
            let total: f32 = moves.iter().sum();
            let mut m = moves.clone();
            m.sort_by(|x, y| y.total_cmp(x));
            // The share of the pose's change in the busiest eighth of the step.
            let length: f32 = a
                .iter()
                .zip(b)
                .map(|(x, y)| (y - x).powi(2))
                .sum::<f32>()
                .sqrt();
            (m[..steps / 8].iter().sum::<f32>() / total, total, length)
        };
        // The jump is on one of the spike frame's two steps: the one the pose moves more on.
        let (s_spike, d_spike, l_spike) = [share(spike - 1), share(spike)]
            .into_iter()
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .expect("two steps");
        let (s_median, d_median, l_median) = share(median);
        println!(
            "seed {seed}: spike at frame {spike}: joints' summed travel over the latent step \
             {d_spike:.2} m for a step {l_spike:.3} long, {:.0}% of it in an eighth of the step; \
             median frame {median}: {d_median:.2} m for {l_median:.3}, {:.0}%",
            100.0 * s_spike,
            100.0 * s_median
        );
    }
    Ok(())
}
