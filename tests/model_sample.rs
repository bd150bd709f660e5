//! The inference sampler: determinism, mixtures, lengths, batches.

mod model_common;

use model_common::{CLASSES, DIM, synthetic_set, tiny_model};
use motion_studio::device::inference_device;
use motion_studio::model::ModelError;
use motion_studio::sample::{MAX_FRAMES, MIN_FRAMES, SampleRequest, Sampler};

fn sampler() -> Sampler {
    let device = inference_device();
    device.seed(1);
    let model = tiny_model();
    let data = synthetic_set(1).info.clone();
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
            (mean - s.data.norm.mean[j]).abs() < 0.5 * s.data.norm.std[j] + 1e-3,
            "dim {j}: {mean}"
        );
    }
    assert!(
        s.data.norm.mean[DIM - 1] > 1.0,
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
    // The latent plot's paths, made without decoding (five: groups on every core),
    // are the clips' paths; an unnormalised mix is normalised as for a clip.
    let mut more = requests.clone();
    more.push(SampleRequest {
        mix: vec![2.0, 2.0, 0.0],
        seed: 7,
    });
    let paths = s.latent_paths(&more, 20).unwrap();
    let clips = s.sample_batch(&more, 20).unwrap();
    assert_eq!(
        paths,
        clips.into_iter().map(|c| c.latent).collect::<Vec<_>>()
    );
    assert!(s.latent_paths(&more, MAX_FRAMES + 1).is_err());
}

#[test]
fn a_clip_at_twice_the_models_rate_interleaves_its_frames_with_decoded_ones() {
    // The shipped model (15 fps) asked for 30 fps: every other frame is the model's.
    let ckpt = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt");
    let s = Sampler::from_checkpoint(&ckpt).unwrap();
    assert_eq!(s.fps(), 15.0);
    let jog = s.parse_mix("jogLeftCircle").unwrap();
    let slow = s.sample(&jog, 60, 5).unwrap();
    let fast = s.sample_at(&jog, 119, 30.0, 5).unwrap();
    assert_eq!((fast.frames, fast.fps), (119, 30.0));
    let (d, l) = (s.model.pose_dim, s.model.latent);
    for t in 0..60 {
        assert_eq!(
            fast.latent[2 * t * l..][..l],
            slow.latent[t * l..][..l],
            "latent {t}"
        );
        let (a, b) = (
            &fast.features[2 * t * d..][..d],
            &slow.features[t * d..][..d],
        );
        for k in 0..d {
            // The root's travel is per frame: half as far at twice the rate.
            let expected = if k == 1 || k == 2 { b[k] / 2.0 } else { b[k] };
            assert!(
                (a[k] - expected).abs() < 1e-4,
                "frame {t} dim {k}: {} {expected}",
                a[k]
            );
        }
    }
    // Between them, decoded poses, not repeats; the clip covers the same ground.
    for t in 1..119 {
        assert_ne!(
            fast.features[t * d..][..d],
            fast.features[(t - 1) * d..][..d],
            "frame {t}"
        );
    }
    let (a, b) = (s.to_clip(&fast), s.to_clip(&slow));
    assert_eq!(a.fps, 30.0);
    let end = |c: &motion_studio::clip::Clip| c.frame(c.frames() - 1)[0];
    let travel = end(&b).with_y(0.0).length();
    assert!(travel > 1.0, "jogging travels: {travel} m");
    assert!(
        end(&a).distance(end(&b)) < 0.05 * travel,
        "{} vs {}",
        end(&a),
        end(&b)
    );
    // Bad rates and spans are errors.
    assert!(s.sample_at(&jog, 60, 0.0, 5).is_err());
    assert!(s.sample_at(&jog, 60, f32::NAN, 5).is_err());
    assert!(
        s.sample_at(&jog, MAX_FRAMES, 1.0, 5).is_err(),
        "9,000 model frames"
    );
    assert_eq!(s.sample_at(&jog, 60, 15.0, 5).unwrap(), slow);
}

#[test]
fn a_drag_preview_stays_within_a_few_millimetres_of_the_exact_clip() {
    use motion_studio::dataset::parts::BodyPart;
    use motion_studio::sample::{Key, Timeline};
    for name in ["assets/hdm05.ckpt", "assets/bandai2.ckpt"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(name);
        let exact = Sampler::from_checkpoint(&path).unwrap();
        let Some(preview) = exact.preview() else {
            // Only a CPU without half-precision loads has no preview.
            #[cfg(target_arch = "x86_64")]
            assert!(!std::is_x86_feature_detected!("f16c"), "{name}: no preview");
            return;
        };
        // The studio's drag benchmark: 10 s at 30 fps, two parts, three keys.
        let one = |c: usize| {
            let mut m = vec![0.0f32; exact.model.classes];
            m[c] = 1.0;
            m
        };
        let body = Timeline {
            keys: [(0.0, 0), (4.0, 1), (8.0, 0)]
                .map(|(seconds, c)| Key {
                    seconds,
                    mix: one(c),
                })
                .to_vec(),
            transition: 0.5,
        };
        let parts = [(BodyPart::Legs, one(3)), (BodyPart::RightArm, one(5))];
        for seed in [7, 8] {
            let clip = |s: &Sampler| {
                let out = s.sample_parts(&body, &parts, 300, 30.0, seed).unwrap();
                s.to_clip(&out).positions
            };
            let (a, b) = (clip(&exact), clip(&preview));
            let joints = exact.data.joint_names.len();
            let (mut pose, mut root) = (0.0f32, 0.0f32);
            for (fa, fb) in a.chunks(joints).zip(b.chunks(joints)) {
                root = root.max(fa[0].distance(fb[0]));
                for (p, q) in fa.iter().zip(fb) {
                    pose = pose.max((*p - fa[0]).distance(*q - fb[0]));
                }
            }
            eprintln!(
                "{name}, seed {seed}: the preview's poses within {:.3} mm, its root within {:.3} mm",
                pose * 1e3,
                root * 1e3
            );
            assert!(pose < 5e-3, "{name}, seed {seed}: poses {pose} m off");
            assert!(root < 1e-2, "{name}, seed {seed}: the root {root} m off");
            assert!(pose > 0.0, "{name}: the preview is the exact clip");
        }
    }
}
