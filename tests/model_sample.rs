//! The inference sampler: determinism, mixtures, lengths, batches.

mod model_common;

use model_common::{CLASSES, DIM, synthetic_set, tiny_model};
use motion_studio::device::inference_device;
use motion_studio::sample::{MAX_FRAMES, MIN_FRAMES, SampleRequest, Sampler};
use motion_studio::train::ModelError;
use motion_studio::train::checkpoint::DataInfo;

fn sampler() -> Sampler {
    let device = inference_device();
    device.seed(1);
    let model = tiny_model();
    let data = DataInfo::from_training_set(&synthetic_set(1));
    Sampler::from_generator(model.init_generator(&device), model, data)
}

#[test]
fn the_same_seed_and_mix_give_the_same_clip_bit_for_bit() {
    let s = sampler();
    let mix = [0.5, 0.5, 0.0];
    let a = s.sample(&mix, 64, 42).unwrap();
    let b = s.sample(&mix, 64, 42).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.features.len(), 64 * DIM);
    assert_eq!(a.latent.len(), 64 * s.model.latent);
    assert!(a.features.iter().all(|v| v.is_finite()));
    assert_ne!(
        a.features,
        s.sample(&mix, 64, 43).unwrap().features,
        "another seed, another clip"
    );
    assert_ne!(
        a.features,
        s.sample(&[0.0, 0.0, 1.0], 64, 42).unwrap().features,
        "another mix"
    );
}

#[test]
fn output_is_un_normalised_with_the_data_statistics() {
    let s = sampler();
    let out = s.sample(&[1.0, 0.0, 0.0], 16, 1).unwrap();
    // An untrained decoder outputs small values around 0 in normalised space, so the
    // raw features sit near the data mean: dimension j has mean about 0.3 j.
    for j in 0..DIM {
        let mean: f32 = out.features.iter().skip(j).step_by(DIM).sum::<f32>() / 16.0;
        assert!(
            (mean - s.data.norm_mean[j]).abs() < 0.5 * s.data.norm_std[j] + 1e-3,
            "dim {j}: {mean}"
        );
    }
    assert!(
        s.data.norm_mean[DIM - 1] > 1.0,
        "the statistics are not trivially zero"
    );
}

#[test]
fn mixes_are_normalised_or_rejected_as_documented() {
    let s = sampler();
    let half = s.sample(&[0.5, 0.5, 0.0], 12, 5).unwrap();
    let scaled = s.sample(&[3.0, 3.0, 0.0], 12, 5).unwrap();
    assert_eq!(scaled.mix, vec![0.5, 0.5, 0.0]);
    assert_eq!(
        half.features, scaled.features,
        "weights are scaled to sum to one"
    );
    for bad in [
        vec![1.0, 0.0],
        vec![-0.5, 1.0, 0.5],
        vec![0.0; 3],
        vec![f32::NAN, 1.0, 0.0],
    ] {
        assert!(
            matches!(s.sample(&bad, 12, 5), Err(ModelError::Sample(_))),
            "{bad:?}"
        );
    }
}

#[test]
fn lengths_from_8_to_600_frames_and_a_causal_prefix() {
    let s = sampler();
    assert!(s.sample(&[1.0, 0.0, 0.0], MIN_FRAMES - 1, 0).is_err());
    assert!(s.sample(&[1.0, 0.0, 0.0], MAX_FRAMES + 1, 0).is_err());
    let long = s.sample(&[0.0, 1.0, 0.0], MAX_FRAMES, 9).unwrap();
    let short = s.sample(&[0.0, 1.0, 0.0], MIN_FRAMES, 9).unwrap();
    assert_eq!(long.features.len(), MAX_FRAMES * DIM);
    // The generator is causal and draws the noise frame by frame: a short clip is the
    // start of a long one of the same seed (up to float summation order).
    for (a, b) in short.features.iter().zip(&long.features) {
        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    }
}

#[test]
fn batches_are_deterministic_and_match_single_samples() {
    let s = sampler();
    let requests: Vec<SampleRequest> = (0..4)
        .map(|i| SampleRequest {
            mix: (0..CLASSES)
                .map(|k| if k == i % CLASSES { 1.0 } else { 0.0 })
                .collect(),
            seed: 100 + i as u64,
        })
        .collect();
    let a = s.sample_batch(&requests, 20).unwrap();
    assert_eq!(a, s.sample_batch(&requests, 20).unwrap());
    for (request, out) in requests.iter().zip(&a) {
        // Clips run one by one on the fused path: alone or batched, the same bits.
        assert_eq!(&s.sample(&request.mix, 20, request.seed).unwrap(), out);
    }
}
