#![allow(dead_code)]
use std::path::PathBuf;

/// The real data sets: `$MOTION_STUDIO_DATA`, else `../shared/data` beside the repo.
pub fn data_dir() -> PathBuf {
    let dir = std::env::var_os("MOTION_STUDIO_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    assert!(
        dir.join("hdm05").is_dir() && dir.join("bandai2").is_dir(),
        "real data not found at {} (set MOTION_STUDIO_DATA)",
        dir.display()
    );
    dir
}

pub fn hdm05() -> PathBuf {
    data_dir().join("hdm05")
}

pub fn bandai2() -> PathBuf {
    data_dir().join("bandai2")
}

/// Every file under `dir` with the extension, sorted.
pub fn files_with_ext(dir: &std::path::Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext)) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Trains the tiny test model on HDM05 into `out` (a few seconds) and returns its
/// checkpoint.
pub fn train_tiny(out: &std::path::Path, steps: Option<usize>) -> PathBuf {
    train_tiny_with(out, steps, "tiny_train.toml")
}

/// [`train_tiny`] with another config of `tests/fixtures`.
pub fn train_tiny_with(out: &std::path::Path, steps: Option<usize>, config: &str) -> PathBuf {
    use motion_studio::train::session::{self, Control, TrainRequest};
    let request = TrainRequest {
        data: hdm05(),
        out: out.to_path_buf(),
        config: Some(fixture(config)),
        steps,
        seed: Some(3),
        resume: false,
    };
    session::run(&request, &Control::default(), &mut |_| {}).unwrap_or_else(|e| panic!("{e}"))
}
