//! The sampler's low-pass on the latent path (`[model] latent_smoothing`), on the
//! shipped models: their clips shake less than the same weights' unfiltered clips and
//! still move, the path stays in the decoder's box, and a clip is still the start of
//! a longer one of the same seed.

use std::path::{Path, PathBuf};

use motion_studio::checkpoint::Checkpoint;
use motion_studio::device::inference_device;
use motion_studio::eval::long::{PerSecond, add_motion};
use motion_studio::sample::{CLIP_FPS, LATENT_BOUND, MIN_FRAMES, Sampler};

const SHIPPED: [&str; 2] = ["assets/hdm05.ckpt", "assets/bandai2.ckpt"];

fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

/// The shipped sampler, and the same weights without the low-pass.
fn smoothed_and_raw(name: &str) -> (Sampler, Sampler) {
    let checkpoint = Checkpoint::read(&path(name)).expect("the shipped model loads");
    let smoothed = Sampler::from_checkpoint(&path(name)).unwrap();
    let mut generator = checkpoint.generator(&inference_device()).unwrap();
    generator.latent_smoothing = 0.0;
    let mut model = checkpoint.header.model.clone();
    model.latent_smoothing = 0.0;
    let raw = Sampler::from_generator(generator, model, checkpoint.header.data.clone());
    (smoothed, raw)
}

/// Mean root-relative joint speed (m/s) and acceleration (m/s^2) of a clip, as
/// `eval`'s long-clip table measures them.
fn motion(sampler: &Sampler, class: usize, seed: u64) -> (f64, f64) {
    let mut mix = vec![0.0; sampler.model.classes];
    mix[class] = 1.0;
    let seconds = 10;
    let frames = seconds * CLIP_FPS as usize;
    let out = sampler.sample_at(&mix, frames, CLIP_FPS, seed).unwrap();
    let clip = sampler.to_clip(&out);
    let (mut speed, mut acc) = (PerSecond::new(seconds), PerSecond::new(seconds));
    add_motion(
        &clip.positions,
        clip.joints.len(),
        CLIP_FPS,
        &mut speed,
        &mut acc,
    );
    (speed.overall().unwrap(), acc.overall().unwrap())
}

#[test]
fn the_shipped_models_ten_second_clips_shake_less_and_still_move() {
    for name in SHIPPED {
        let (smoothed, raw) = smoothed_and_raw(name);
        assert!(
            smoothed.model.latent_smoothing > 0.0,
            "{name} ships with a low-pass"
        );
        let (mut speed, mut acc) = ([0.0; 2], [0.0; 2]);
        for class in 0..smoothed.model.classes {
            for seed in 1..=2 {
                for (k, sampler) in [&smoothed, &raw].into_iter().enumerate() {
                    let (v, a) = motion(sampler, class, seed);
                    speed[k] += v;
                    acc[k] += a;
                }
            }
        }
        let (acc_ratio, speed_ratio) = (acc[0] / acc[1], speed[0] / speed[1]);
        eprintln!("{name}: acceleration x{acc_ratio:.2}, speed x{speed_ratio:.2}");
        // Measured (session 17): HDM05 acceleration x0.70, speed x0.84; Bandai x0.41,
        // x0.60. An unfiltered clip fails the first bound, a frozen one the second.
        assert!(acc_ratio < 0.8, "{name}: acceleration x{acc_ratio:.2}");
        assert!(speed_ratio > 0.5, "{name}: speed x{speed_ratio:.2}");
    }
}

#[test]
fn a_smoothed_path_stays_in_the_box_and_a_clip_starts_a_longer_one() {
    for name in SHIPPED {
        let sampler = Sampler::from_checkpoint(&path(name)).unwrap();
        let mut mix = vec![0.0; sampler.model.classes];
        mix[0] = 0.5;
        mix[1] = 0.5;
        let long = sampler.sample(&mix, 300, 5).unwrap();
        assert!(
            long.latent.iter().all(|v| v.abs() <= LATENT_BOUND as f32),
            "{name}: the path left the box"
        );
        let short = sampler.sample(&mix, MIN_FRAMES, 5).unwrap();
        let latent = short.latent.len();
        assert_eq!(short.latent, long.latent[..latent], "{name}: latent prefix");
        for (a, b) in short.features.iter().zip(&long.features) {
            assert!((a - b).abs() < 1e-4, "{name}: {a} vs {b}");
        }
    }
}
