//! Data sets on the real files: layouts, splits, preprocessing, normalisation, cache.

mod common;

use motion_studio::dataset::{DataConfig, Dataset, LayoutKind, Normalisation, Split};
use motion_studio::eval::real::class_windows;
use motion_studio::train::TrainingSet;
use std::path::Path;

fn load(root: &Path, cache: &Path) -> Dataset {
    Dataset::load_with_cache(root, &DataConfig::default(), Some(cache))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn hdm05_counts() -> [(&'static str, usize, usize); 11] {
    // From ../shared/data/hdm05/README.md.
    [
        ("depositFloorR", 18, 14),
        ("elbowToKnee", 18, 9),
        ("grabHighR", 16, 13),
        ("hopBothLegs", 30, 6),
        ("jogLeftCircle", 10, 7),
        ("kickLFront", 18, 11),
        ("lieDownFloor", 14, 6),
        ("rotateArmsBackward", 10, 6),
        ("sneak", 9, 6),
        ("squat", 36, 16),
        ("throwBasketball", 9, 5),
    ]
}

#[test]
fn hdm05_preprocesses_into_17_joints_at_30_fps() {
    let cache = tempfile::tempdir().unwrap();
    let ds = load(&common::hdm05(), cache.path());
    assert_eq!(ds.layout, LayoutKind::SplitFolders);
    assert_eq!(ds.classes.len(), 11);
    for (c, (name, train, test)) in hdm05_counts().iter().enumerate() {
        assert_eq!(ds.classes[c], *name);
        let count = |s| ds.split(s).filter(|x| x.class == c).count();
        assert_eq!(
            (count(Split::Train), count(Split::Test)),
            (*train, *test),
            "{name}"
        );
    }
    // Cross-subject: train is actors bd, bk, dg; test is mm, tr.
    for s in &ds.samples {
        let name = s.source.file_name().unwrap().to_string_lossy().into_owned();
        let actor = &name[4..6];
        let expected = if ["bd", "bk", "dg"].contains(&actor) {
            Split::Train
        } else {
            Split::Test
        };
        assert_eq!(s.split, expected, "{name}");
    }
    assert_eq!(ds.joints.len(), 17);
    assert_eq!(ds.dim(), 51);
    assert_eq!(ds.source_fps, vec![120.0]);
    assert!(ds.skipped.is_empty());
    // 120 -> 30 fps keeps every 4th frame (and each clip's first): 70,996 source
    // frames over 287 clips give between 70,996 / 4 and that plus one per clip.
    let frames: usize = ds.samples.iter().map(|s| s.frames).sum();
    assert!((17_749..=17_749 + 287).contains(&frames), "{frames}");
}

#[test]
fn the_models_normalisation_comes_from_the_train_split_alone() {
    let cache = tempfile::tempdir().unwrap();
    let ds = load(&common::hdm05(), cache.path());
    let set = TrainingSet::from_dataset(&ds, 16).unwrap();
    // Test clips that move ten times as far leave the model's statistics unchanged.
    let mut shifted = ds.clone();
    for s in shifted
        .samples
        .iter_mut()
        .filter(|s| s.split == Split::Test)
    {
        s.features.iter_mut().for_each(|v| *v = *v * 10.0 + 1.0);
    }
    let again = TrainingSet::from_dataset(&shifted, 16).unwrap();
    assert_eq!(set.info.norm, again.info.norm);
    // ... and they are not what the whole data set would give.
    let d = ds.dim();
    let every_frame = ds.samples.iter().flat_map(|s| s.features.chunks(d));
    let all = Normalisation::fit(every_frame, d).unwrap();
    assert!(
        set.info
            .norm
            .mean
            .iter()
            .zip(&all.mean)
            .any(|(a, b)| (a - b).abs() > 1e-3)
    );
    // The clips the model trains on are z-scored with them.
    let values: Vec<f64> = set
        .clips
        .iter()
        .flat_map(|c| c.features.iter().map(|v| *v as f64))
        .collect();
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
    assert!(
        mean.abs() < 1e-3 && (var - 1.0).abs() < 0.05,
        "mean {mean} var {var}"
    );
    assert!(set.info.norm.std.iter().all(|s| *s > 0.0 && s.is_finite()));
}

#[test]
fn decoded_features_travel_for_locomotion_and_stay_for_squats() {
    let cache = tempfile::tempdir().unwrap();
    let ds = load(&common::hdm05(), cache.path());
    let path_length = |class: &str| {
        let c = ds.classes.iter().position(|n| n == class).unwrap();
        let lens: Vec<f32> = ds
            .split(Split::Train)
            .filter(|s| s.class == c)
            .map(|s| {
                let pos = ds.decode(&s.features);
                let n = ds.joints.len();
                (1..s.frames)
                    .map(|f| (pos[f * n] - pos[(f - 1) * n]).with_y(0.0).length())
                    .sum()
            })
            .collect();
        lens.iter().sum::<f32>() / lens.len() as f32
    };
    let jog = path_length("jogLeftCircle");
    let squat = path_length("squat");
    assert!(jog > 3.0, "jogging travels {jog} m");
    assert!(squat < 0.5, "squatting travels {squat} m");
}

#[test]
fn windows_cover_every_clip_and_evaluation_normalises_them_as_the_model_does() {
    let cache = tempfile::tempdir().unwrap();
    let ds = load(&common::hdm05(), cache.path());
    let t = 32;
    let (raw, labels) = ds.windows(Split::Train, t, 16);
    let d = ds.dim();
    assert_eq!(raw.len(), labels.len() * t * d);
    assert!(labels.len() >= ds.split(Split::Train).count());
    for c in 0..ds.classes.len() {
        assert!(labels.contains(&c), "class {c} has windows");
    }
    // The windows `eval` compares with are these, in the model's normalised space.
    let set = TrainingSet::from_dataset(&ds, t).unwrap();
    let per_class = class_windows(&ds, Split::Train, t, 16, &set.info);
    let data: Vec<f32> = per_class.concat();
    assert_eq!(data.len(), raw.len());
    let mut expected = raw.clone();
    set.info.norm.normalise(&mut expected);
    let sorted = |mut v: Vec<f32>| {
        v.sort_by(f32::total_cmp);
        v
    };
    assert_eq!(sorted(data.clone()), sorted(expected));
    let n = (data.len() / d) as f64;
    let mean: f64 = data.iter().map(|v| *v as f64).sum::<f64>() / data.len() as f64;
    let var: f64 = data.iter().map(|v| (*v as f64 - mean).powi(2)).sum::<f64>() / data.len() as f64;
    assert!(
        mean.abs() < 0.2 && (0.5..1.5).contains(&var),
        "mean {mean} var {var} over {n} frames"
    );
}

#[test]
fn bandai_splits_by_take_and_caches() {
    let cache = tempfile::tempdir().unwrap();
    let ds = load(&common::bandai2(), cache.path());
    assert_eq!(ds.layout, LayoutKind::FlatTakes);
    assert_eq!(ds.classes.len(), 10);
    for c in 0..10 {
        let count = |s| ds.split(s).filter(|x| x.class == c).count();
        assert_eq!(
            (count(Split::Train), count(Split::Test)),
            (28, 7),
            "{}",
            ds.classes[c]
        );
    }
    for s in ds.split(Split::Test) {
        assert!(s.source.to_string_lossy().ends_with("_005.bvh"));
    }
    assert_eq!(ds.joints[0], "Hips");

    // The second load comes from the cache file and is the same data set.
    let files = || std::fs::read_dir(cache.path()).unwrap().count();
    assert_eq!(files(), 1);
    let again = load(&common::bandai2(), cache.path());
    assert_eq!(again, ds);
    assert_eq!(files(), 1);
    // Another option is another key.
    let cfg = DataConfig {
        fps: 15.0,
        ..DataConfig::default()
    };
    let slow = Dataset::load_with_cache(&common::bandai2(), &cfg, Some(cache.path())).unwrap();
    assert_eq!(files(), 2);
    let frames = |d: &Dataset| d.samples.iter().map(|s| s.frames).sum::<usize>();
    assert!(frames(&slow) * 2 <= frames(&ds) + ds.samples.len());
    // A damaged cache file is rebuilt, not trusted.
    for e in std::fs::read_dir(cache.path()).unwrap() {
        std::fs::write(e.unwrap().path(), b"garbage").unwrap();
    }
    assert_eq!(load(&common::bandai2(), cache.path()), ds);
}

fn link(from: &Path, to: &Path) {
    std::os::unix::fs::symlink(from, to).unwrap();
}

#[test]
fn class_folders_hold_out_every_fifth_clip() {
    let dir = tempfile::tempdir().unwrap();
    for class in ["walk", "run"] {
        let d = dir.path().join(class);
        std::fs::create_dir(&d).unwrap();
        for take in 1..=5 {
            for style in ["normal", "active"] {
                let name = format!("dataset-2_{class}_{style}_00{take}.bvh");
                link(&common::bandai2().join(&name), &d.join(&name));
            }
        }
    }
    let ds = Dataset::load_with_cache(dir.path(), &DataConfig::default(), None).unwrap();
    assert_eq!(ds.layout, LayoutKind::ClassFolders);
    assert_eq!(ds.classes, ["run", "walk"]);
    assert_eq!(ds.split(Split::Train).count(), 16);
    assert_eq!(ds.split(Split::Test).count(), 4);
}

#[test]
fn bad_folders_are_clear_errors() {
    let err = |p: &Path| {
        Dataset::load_with_cache(p, &DataConfig::default(), None)
            .unwrap_err()
            .to_string()
    };
    let e = err(Path::new("/no/such/data"));
    assert!(
        e.contains("/no/such/data") && e.contains("no such folder"),
        "{e}"
    );
    let empty = tempfile::tempdir().unwrap();
    assert!(err(empty.path()).contains("no .bvh or .amc clips"));

    let mixed = tempfile::tempdir().unwrap();
    let d = mixed.path().join("walk");
    std::fs::create_dir(&d).unwrap();
    link(
        &common::bandai2().join("dataset-2_walk_normal_001.bvh"),
        &d.join("a.bvh"),
    );
    let tiny = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tiny.bvh");
    std::fs::copy(&tiny, d.join("b.bvh")).unwrap();
    let e = err(mixed.path());
    assert!(
        e.contains("mixed skeletons") || e.contains("has no joint"),
        "{e}"
    );

    let broken = tempfile::tempdir().unwrap();
    let d = broken.path().join("walk");
    std::fs::create_dir(&d).unwrap();
    let text = std::fs::read_to_string(&tiny).unwrap();
    std::fs::write(d.join("cut.bvh"), &text[..text.len() - 20]).unwrap();
    let e = err(broken.path());
    assert!(
        e.contains("cut.bvh:30:") && e.contains("frame 3 has 8 values"),
        "{e}"
    );
}
