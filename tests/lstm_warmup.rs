//! The LSTM's warm-up before a clip (`[model] lstm_warmup`), on the shipped HDM05
//! model, which samples with one: its clips' first second moves as their later ones
//! do, where from a zero LSTM state it lagged, and the latent path still starts at
//! h_0 of the clip's seed.

use std::path::Path;

use motion_studio::checkpoint::Checkpoint;
use motion_studio::device::inference_device;
use motion_studio::eval::long::{PerSecond, add_motion};
use motion_studio::sample::{CLIP_FPS, Sampler};

/// The shipped HDM05 sampler, and the same weights with `warmup` steps instead.
fn shipped_and_with(warmup: usize) -> (Sampler, Sampler) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let checkpoint = Checkpoint::read(&path).expect("the shipped model loads");
    let shipped = Sampler::from_checkpoint(&path).unwrap();
    let mut generator = checkpoint.generator(&inference_device()).unwrap();
    generator.lstm_warmup = warmup;
    let mut model = checkpoint.header.model.clone();
    model.lstm_warmup = warmup;
    let other = Sampler::from_generator(generator, model, checkpoint.header.data.clone());
    (shipped, other)
}

/// Root-relative joint speed (m/s) in each of a 3-second clip's seconds, summed over
/// every class and seeds 1-2, as `eval`'s long-clip table measures it; and the
/// clips' first latent frames.
fn speed_by_second(sampler: &Sampler) -> (Vec<f64>, Vec<f32>) {
    let seconds = 3;
    let (mut sums, mut starts) = (vec![0.0; seconds], Vec::new());
    for class in 0..sampler.model.classes {
        let mut mix = vec![0.0; sampler.model.classes];
        mix[class] = 1.0;
        for seed in 1..=2 {
            let out = sampler.sample_at(&mix, seconds * CLIP_FPS as usize, CLIP_FPS, seed);
            let out = out.unwrap();
            starts.extend_from_slice(&out.latent[..sampler.model.latent]);
            let clip = sampler.to_clip(&out);
            let (mut speed, mut acc) = (PerSecond::new(seconds), PerSecond::new(seconds));
            let joints = clip.joints.len();
            add_motion(&clip.positions, joints, CLIP_FPS, &mut speed, &mut acc);
            for (sum, mean) in sums.iter_mut().zip(speed.means()) {
                *sum += mean.expect("every second has frames");
            }
        }
    }
    (sums, starts)
}

#[test]
fn the_warmed_up_lstm_starts_the_shipped_models_clips_in_motion_from_h0() {
    let (shipped, cold) = shipped_and_with(0);
    assert!(
        shipped.model.lstm_warmup > 0,
        "the HDM05 model samples with a warm-up"
    );
    let (warm, warm_starts) = speed_by_second(&shipped);
    let (cold, cold_starts) = speed_by_second(&cold);
    assert_eq!(warm_starts, cold_starts, "both paths start at h_0");
    let (warm_ratio, cold_ratio) = (warm[0] / warm[1], cold[0] / cold[1]);
    eprintln!("first second / second: warmed up x{warm_ratio:.2}, from rest x{cold_ratio:.2}");
    // Measured (session 24): x0.89 warmed up, x0.54 from rest.
    assert!(warm_ratio > 0.8, "warmed up: x{warm_ratio:.2}");
    assert!(cold_ratio < warm_ratio - 0.1, "from rest: x{cold_ratio:.2}");
}
