//! The project's one random number generator: every batch, noise and h_0 draw of
//! training, sampling and evaluation goes through [`SeededRng`], a seeded
//! xoshiro256++ generator from `rand`, so results never depend on burn's global RNG
//! and the same seed gives the same numbers on every platform.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Runs `run` holding the lock on burn's RNG. burn keeps one RNG per backend, global
/// to the process: module initialisers draw from it (even those whose weights a
/// checkpoint then overwrites) and so does ACTOR's dropout, whose training seeds it
/// (`train::with_burn_seed`) and draws inside this lock. Any draw made elsewhere
/// while such a run holds it would take numbers from that run's stream, so every
/// code path that draws from burn's RNG holds it too.
pub fn with_burn_rng<T>(run: impl FnOnce() -> T) -> T {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    run()
}

/// The seeded RNG behind every random draw (portable and reproducible).
pub type SeededRng = Xoshiro256PlusPlus;

/// A [`SeededRng`] from a seed.
pub fn seeded_rng(seed: u64) -> SeededRng {
    SeededRng::seed_from_u64(seed)
}

/// `n` draws of U(lo, hi).
pub fn uniform(rng: &mut SeededRng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// `n` draws of N(0, 1) (Box-Muller, so no extra crate and no version drift).
pub fn standard_normal(rng: &mut SeededRng, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        // u1 in (0, 1] so the log is finite.
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let theta = std::f64::consts::TAU * u2;
        out.push((r * theta.cos()) as f32);
        out.push((r * theta.sin()) as f32);
    }
    out.truncate(n);
    out
}
