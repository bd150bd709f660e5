//! Loading and preprocessing both real data sets, cold (parse everything) and
//! cached (hash the files, read the cache).
//!
//! Run: `cargo bench --bench dataset`. Data from `$MOTION_STUDIO_DATA` or
//! `../shared/data`.

use criterion::{Criterion, criterion_group, criterion_main};
use motion_studio::dataset::{DataConfig, Dataset};
use std::time::Duration;

// The tests' data lookup: `$MOTION_STUDIO_DATA`, else `../shared/data`.
#[path = "../tests/common/mod.rs"]
mod common;
use common::data_dir;

fn bench(c: &mut Criterion) {
    let cache = tempfile::tempdir().unwrap();
    let config = DataConfig::default();
    let mut group = c.benchmark_group("dataset");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(20));
    for name in ["hdm05", "bandai2"] {
        let root = data_dir().join(name);
        group.bench_function(format!("{name}/cold"), |b| {
            b.iter(|| Dataset::load_with_cache(&root, &config, None).unwrap())
        });
        Dataset::load_with_cache(&root, &config, Some(cache.path())).unwrap();
        group.bench_function(format!("{name}/cached"), |b| {
            b.iter(|| Dataset::load_with_cache(&root, &config, Some(cache.path())).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
