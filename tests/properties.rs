//! Property tests (proptest): the shipped model gives finite poses for any mixture on
//! the simplex, any seed and any length the sampler takes (64 cases: each costs a few
//! milliseconds to a tenth of a second); the MMD is symmetric and exactly zero on
//! identical sets (256 cases).

use motion_studio::eval::{EvalError, mmd};
use motion_studio::sample::{LATENT_BOUND, MAX_FRAMES, MIN_FRAMES, Sampler};
use proptest::prelude::*;
use std::path::Path;

thread_local! {
    /// The shipped HDM05 model, loaded once per test thread.
    static SHIPPED: Sampler = Sampler::from_checkpoint(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hdm05.ckpt"),
    )
    .expect("the shipped model loads");
}

/// A point of the simplex over `classes` classes. Each weight is 0, 1, tiny or
/// anything between before they are scaled to sum to one, so vertices, edges, faces
/// and the inside all come up; all zero becomes the vertex `fallback`.
fn simplex(classes: usize) -> impl Strategy<Value = Vec<f32>> {
    let weight = prop_oneof![Just(0.0f32), Just(1.0), Just(1e-30), 0.0f32..=1.0];
    (prop::collection::vec(weight, classes), 0..classes).prop_map(|(mut w, fallback)| {
        if w.iter().sum::<f32>() <= 0.0 {
            w[fallback] = 1.0;
        }
        let sum: f32 = w.iter().sum();
        w.iter().map(|x| x / sum).collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_shipped_model_gives_finite_poses_for_any_mix_seed_and_length(
        mix in simplex(11),
        seed in any::<u64>(),
        frames in MIN_FRAMES..=MAX_FRAMES,
    ) {
        SHIPPED.with(|s| -> Result<(), TestCaseError> {
            prop_assert_eq!(s.classes().len(), mix.len());
            let out = s
                .sample(&mix, frames, seed)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(out.frames, frames);
            let bad = out.features.iter().position(|v| !v.is_finite());
            prop_assert!(bad.is_none(), "feature {:?} is not finite", bad);
            // The path stays in the box the decoder was trained on.
            let bound = LATENT_BOUND as f32 + 1e-6;
            prop_assert!(out.latent.iter().all(|v| v.abs() <= bound));
            // World positions (what the player draws and every exporter writes).
            prop_assert_eq!(s.to_clip(&out).validate(), Ok(()));
            Ok(())
        })?;
    }
}

/// Two sets of `m` sequences of `frames` x `dim` values at one scale (1e-20 to 1e15
/// across cases), where `y` repeats some of `x`'s values so distances of zero occur.
fn two_sets() -> impl Strategy<Value = (usize, usize, Vec<f32>, Vec<f32>)> {
    (
        2usize..24,
        1usize..4,
        1usize..6,
        prop::sample::select(vec![1e-20f32, 1e-3, 1.0, 1e3, 1e15]),
    )
        .prop_flat_map(|(m, frames, dim, scale)| {
            let n = m * frames * dim;
            let value = (-1.0f32..1.0).prop_map(move |v| v * scale);
            (
                Just((frames, dim)),
                prop::collection::vec(value.clone(), n),
                prop::collection::vec(prop::option::of(value), n),
            )
        })
        .prop_map(|((frames, dim), x, y)| {
            let y = y
                .iter()
                .zip(&x)
                .map(|(v, &same)| v.unwrap_or(same))
                .collect();
            (frames, dim, x, y)
        })
}

/// `mmd_seq` or `mmd_avg`: (x, y, frames, dim) -> MMD.
type Mmd = fn(&[f32], &[f32], usize, usize) -> Result<f64, EvalError>;

/// |a - b| within 1e-12 of the larger (the sums run in the same order either way, so
/// in practice the two are bit-identical).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn the_mmd_is_symmetric_and_zero_on_identical_sets((frames, dim, x, y) in two_sets()) {
        let both = |f: Mmd| {
            (f(&x, &y, frames, dim).unwrap(), f(&y, &x, frames, dim).unwrap())
        };
        for (xy, yx) in [both(mmd::mmd_seq), both(mmd::mmd_avg)] {
            prop_assert!(xy.is_finite() && xy >= 0.0, "{}", xy);
            prop_assert!(close(xy, yx), "{} vs {}", xy, yx);
        }
        let per_bandwidth = mmd::mmd2_per_bandwidth(&x, &x, frames * dim).unwrap();
        prop_assert_eq!(per_bandwidth, [0.0; mmd::BANDWIDTHS.len()]);
        prop_assert_eq!(mmd::mmd_seq(&x, &x, frames, dim).unwrap(), 0.0);
        prop_assert_eq!(mmd::mmd_avg(&y, &y, frames, dim).unwrap(), 0.0);
    }
}
