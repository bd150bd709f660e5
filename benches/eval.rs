//! MMD between 1,000 and 1,000 sequences of 32 frames x 57 features (about HDM05's
//! feature size, 51), random normals like z-scored features, under both protocols: whole sequences
//! (`mmd_seq`, vectors of 1,824 values) and per frame (`mmd_avg`, 32 sets of 57 values).
//!
//! `cargo bench --bench eval`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use motion_studio::eval::mmd::{mmd_avg, mmd_seq};
use motion_studio::rng::{seeded_rng, standard_normal};

const SEQUENCES: usize = 1000;
const FRAMES: usize = 32;
const DIM: usize = 57;

fn benches(c: &mut Criterion) {
    let mut rng = seeded_rng(0);
    let x = standard_normal(&mut rng, SEQUENCES * FRAMES * DIM);
    let y: Vec<f32> = standard_normal(&mut rng, SEQUENCES * FRAMES * DIM)
        .iter()
        .map(|v| v + 0.1)
        .collect();
    // Each call takes around a second: 10 samples keep a run under a minute.
    let mut group = c.benchmark_group("mmd_1000x32x57");
    group.sample_size(10);
    group.bench_function("mmd_seq", |b| {
        b.iter(|| black_box(mmd_seq(black_box(&x), black_box(&y), FRAMES, DIM).unwrap()))
    });
    group.bench_function("mmd_avg", |b| {
        b.iter(|| black_box(mmd_avg(black_box(&x), black_box(&y), FRAMES, DIM).unwrap()))
    });
    group.finish();
}

criterion_group!(eval, benches);
criterion_main!(eval);
