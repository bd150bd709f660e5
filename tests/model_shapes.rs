//! Shapes at several lengths, and the residual-latent property.

mod model_common;

use burn::prelude::*;
use model_common::{CLASSES, DIM, tiny_model};
use motion_studio::device::inference_device;
use motion_studio::model::one_hot;
use motion_studio::rng::{seeded_rng, standard_normal, uniform};

fn inputs(
    batch: usize,
    frames: usize,
    latent: usize,
    noise: usize,
    seed: u64,
) -> (Tensor<2>, Tensor<2>, Tensor<3>) {
    let device = inference_device();
    let mut rng = seeded_rng(seed);
    let labels: Vec<usize> = (0..batch).map(|i| i % CLASSES).collect();
    let h0 = uniform(&mut rng, batch * latent, -1.0, 1.0);
    let xi = standard_normal(&mut rng, batch * (frames - 1) * noise);
    (
        one_hot(&labels, CLASSES, &device),
        Tensor::from_data(TensorData::new(h0, [batch, latent]), &device),
        Tensor::from_data(TensorData::new(xi, [batch, frames - 1, noise]), &device),
    )
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

#[test]
fn generator_classifier_and_discriminator_shapes_at_several_lengths() {
    let device = inference_device();
    for residual in [true, false] {
        let cfg = tiny_model().with_residual(residual);
        let nets = cfg.init(&device);
        for frames in [2, 5, 33] {
            let (y, h0, xi) = inputs(3, frames, cfg.latent, cfg.noise, 1);
            let out = nets.generator.forward(y.clone(), h0, xi);
            assert_eq!(out.poses.dims(), [3, frames, DIM]);
            assert_eq!(out.latents.dims(), [3, frames, cfg.latent]);
            assert_eq!(out.velocities.dims(), [3, frames - 1, cfg.latent]);
            assert_eq!(
                nets.classifier.forward(out.poses.clone()).dims(),
                [3, CLASSES]
            );
            assert_eq!(nets.discriminator.forward(out.poses, y).dims(), [3, 1]);
        }
    }
}

#[test]
fn the_pose_space_baseline_emits_poses_of_any_length() {
    let device = inference_device();
    let cfg = tiny_model().with_pose_space(true);
    let generator = cfg.init_generator(&device);
    for frames in [2, 9, 40] {
        let (y, h0, xi) = inputs(2, frames, cfg.latent, cfg.noise, 3);
        let out = generator.forward(y, h0, xi);
        assert_eq!(out.poses.dims(), [2, frames, DIM]);
        // No latent: its path is its poses, and steps are pose differences.
        assert_eq!(values(out.latents.clone()), values(out.poses.clone()));
        let poses = values(out.poses);
        let v = values(out.velocities);
        assert_eq!(v.len(), 2 * (frames - 1) * DIM);
        let (t, k) = ((frames - 1) / 2, 1);
        let expected = poses[(t + 1) * DIM + k] - poses[t * DIM + k];
        assert!((v[t * DIM + k] - expected).abs() < 1e-6);
    }
}

#[test]
fn residual_latents_step_by_clipped_velocities_from_h0() {
    let device = inference_device();
    let cfg = tiny_model().with_v_clip(0.05);
    let mut generator = cfg.init_generator(&device);
    // Large head weights so some steps must hit the clip.
    generator.head.weight =
        burn::module::Param::from_tensor(generator.head.weight.val().mul_scalar(50.0));
    let (frames, latent) = (20, cfg.latent);
    let (y, h0, xi) = inputs(2, frames, latent, cfg.noise, 3);
    let h0_values = values(h0.clone());
    let out = generator.forward(y, h0, xi);
    let h = values(out.latents);
    let v = values(out.velocities);
    let mut clipped = 0;
    for b in 0..2 {
        for l in 0..latent {
            assert_eq!(
                h[(b * frames) * latent + l],
                h0_values[b * latent + l],
                "h_1 is h_0"
            );
        }
        for t in 0..frames - 1 {
            for l in 0..latent {
                let step = v[(b * (frames - 1) + t) * latent + l];
                let dh = h[(b * frames + t + 1) * latent + l] - h[(b * frames + t) * latent + l];
                assert!(
                    (dh - step).abs() < 1e-5,
                    "h_(t+1) - h_t = {dh}, v_t = {step}"
                );
                assert!(step.abs() <= 0.05 + 1e-7, "|v| = {step} beyond the clip");
                if (step.abs() - 0.05).abs() < 1e-7 {
                    clipped += 1;
                }
            }
        }
    }
    assert!(clipped > 0, "the test should exercise the clip");
}

#[test]
fn a_bounded_path_stays_in_the_box_and_matches_the_free_one_inside_it() {
    let device = inference_device();
    let cfg = tiny_model(); // v_clip 1: a free path of 60 steps leaves [-1, 1]
    let mut generator = cfg.init_generator(&device);
    generator.head.weight =
        burn::module::Param::from_tensor(generator.head.weight.val().mul_scalar(50.0));
    let (y, h0, xi) = inputs(2, 60, cfg.latent, cfg.noise, 8);
    let free = generator.forward(y.clone(), h0.clone(), xi.clone());
    let bounded = generator.forward_bounded(y, h0, xi, Some(1.0));
    let (hf, hb) = (values(free.latents), values(bounded.latents));
    assert!(
        hf.iter().any(|v| v.abs() > 1.0),
        "the free path must leave the box"
    );
    assert!(
        hb.iter().all(|v| v.abs() <= 1.0),
        "the bounded path stays in it"
    );
    // Until the free path first leaves the box, both paths (and poses) agree.
    let latent = cfg.latent;
    let first_out = (0..60)
        .find(|&t| (0..latent).any(|l| hf[t * latent + l].abs() > 1.0))
        .unwrap();
    assert!(first_out > 0);
    let (pf, pb) = (values(free.poses), values(bounded.poses));
    for t in 0..first_out {
        for k in 0..DIM {
            assert!(
                (pf[t * DIM + k] - pb[t * DIM + k]).abs() < 1e-5,
                "frame {t}"
            );
        }
    }
}

/// A leaky residual path, h_{t+1} = (1 - lambda) h_t + v_t, steps by the same v_t as
/// eq. 3's path of the same weights, free or held in the box.
#[test]
fn a_leaky_latent_forgets_its_past_at_the_rate_asked() {
    let device = inference_device();
    let cfg = tiny_model();
    let mut generator = cfg.init_generator(&device);
    generator.head.weight =
        burn::module::Param::from_tensor(generator.head.weight.val().mul_scalar(20.0));
    let (frames, latent, leak) = (50, cfg.latent, 0.1);
    let (y, h0, xi) = inputs(2, frames, latent, cfg.noise, 5);
    let steps = values(
        generator
            .forward(y.clone(), h0.clone(), xi.clone())
            .velocities,
    );
    generator.latent_leak = leak;
    let free = generator.forward(y.clone(), h0.clone(), xi.clone());
    let bounded = generator.forward_bounded(y, h0.clone(), xi, Some(1.0));
    let (h, hb) = (values(free.latents), values(bounded.latents));
    let (v, h0) = (values(free.velocities), values(h0));
    for b in 0..2 {
        for l in 0..latent {
            assert_eq!(h[b * frames * latent + l], h0[b * latent + l], "h_1 is h_0");
        }
        for t in 0..frames - 1 {
            for l in 0..latent {
                let at = |t: usize| h[(b * frames + t) * latent + l];
                let step = steps[(b * (frames - 1) + t) * latent + l];
                let expected = (1.0 - leak as f32) * at(t) + step;
                assert!(
                    (at(t + 1) - expected).abs() < 1e-4,
                    "clip {b}, frame {t}: {} against {expected}",
                    at(t + 1)
                );
                // The reported velocities are the steps the path took.
                let taken = v[(b * (frames - 1) + t) * latent + l];
                assert!((taken - (at(t + 1) - at(t))).abs() < 1e-5);
                let inside = (0..=t + 1).all(|s| at(s).abs() <= 1.0);
                if inside {
                    let bounded = hb[(b * frames + t + 1) * latent + l];
                    assert!((bounded - at(t + 1)).abs() < 1e-4, "bounded = free inside");
                }
            }
        }
    }
}

/// Stage 2's long rollouts show C and D windows cut from longer clips: each must be
/// exactly that stretch of the whole clip, in every representation.
#[test]
fn rollout_windows_are_the_stretches_of_the_whole_clip() {
    let device = inference_device();
    for (residual, pose_space) in [(true, false), (false, false), (false, true)] {
        let cfg = tiny_model()
            .with_residual(residual)
            .with_pose_space(pose_space);
        let generator = cfg.init_generator(&device);
        let (frames, window) = (40, 7);
        let (y, h0, xi) = inputs(3, frames, cfg.latent, cfg.noise, 12);
        let whole = generator.forward(y.clone(), h0.clone(), xi.clone());
        let starts = [0, 33, 14];
        let cut = generator.forward_windows(y, h0, xi, &starts, window);
        let pairs = [
            (whole.poses, cut.poses, window),
            (whole.latents, cut.latents, window),
            (whole.velocities, cut.velocities, window - 1),
        ];
        for (full, part, len) in pairs {
            let [_, full_len, width] = full.dims();
            assert_eq!(part.dims(), [3, len, width]);
            let (full, part) = (values(full), values(part));
            for (b, &s) in starts.iter().enumerate() {
                for t in 0..len {
                    for k in 0..width {
                        let a = full[(b * full_len + s + t) * width + k];
                        let c = part[(b * len + t) * width + k];
                        assert!(
                            (a - c).abs() < 1e-5,
                            "residual {residual}, pose space {pose_space}: clip {b}, frame {t}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn plain_latents_report_their_differences_as_velocities() {
    let device = inference_device();
    let cfg = tiny_model().with_residual(false);
    let generator = cfg.init_generator(&device);
    let frames = 9;
    let (y, h0, xi) = inputs(2, frames, cfg.latent, cfg.noise, 4);
    let out = generator.forward(y, h0, xi);
    let h = values(out.latents);
    let v = values(out.velocities);
    let l = cfg.latent;
    for b in 0..2 {
        for t in 0..frames - 1 {
            for k in 0..l {
                let dh = h[(b * frames + t + 1) * l + k] - h[(b * frames + t) * l + k];
                assert!((dh - v[(b * (frames - 1) + t) * l + k]).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn sequence_nets_accept_any_length_and_differ_by_content() {
    let device = inference_device();
    let nets = tiny_model().init(&device);
    let a = Tensor::<3>::zeros([1, 12, DIM], &device);
    let b = Tensor::<3>::ones([1, 12, DIM], &device);
    let la = values(nets.classifier.forward(a));
    let lb = values(nets.classifier.forward(b));
    assert_ne!(la, lb);
}
