//! The evaluation protocol on real HDM05 data: the recogniser learns the actions, and
//! `eval` writes the report a user reads, with the real floor beside the model.

mod common;

use motion_studio::dataset::{DataConfig, Dataset, Split};
use motion_studio::eval::protocol::{EvalRequest, STRIDE, run};
use motion_studio::eval::real::class_windows;
use motion_studio::eval::recogniser::{Recogniser, RecogniserConfig};
use motion_studio::train::TrainingSet;

#[test]
fn recogniser_trained_briefly_on_hdm05_train_beats_chance_on_test() {
    let config = DataConfig {
        fps: 15.0,
        ..DataConfig::default()
    };
    let ds = Dataset::load(&common::hdm05(), &config).unwrap();
    let frames = 32;
    let set = TrainingSet::from_dataset(&ds, frames).unwrap();
    let info = set.info.clone();
    let recogniser = Recogniser::train(
        &set,
        &RecogniserConfig {
            steps: 250,
            window: frames,
            ..RecogniserConfig::default()
        },
        &mut |_, loss| assert!(loss.is_finite()),
    );
    let (mut clips, mut labels) = (Vec::new(), Vec::new());
    for (c, w) in class_windows(&ds, Split::Test, frames, STRIDE, &info)
        .into_iter()
        .enumerate()
    {
        labels.extend(std::iter::repeat_n(c, w.len() / (frames * ds.dim())));
        clips.extend(w);
    }
    let predicted = recogniser
        .recognise(&clips, frames, ds.dim())
        .predictions(ds.classes.len());
    let hits = predicted
        .iter()
        .zip(&labels)
        .filter(|(p, l)| p == l)
        .count();
    let accuracy = hits as f64 / labels.len() as f64;
    let chance = 1.0 / ds.classes.len() as f64;
    assert!(
        accuracy > 4.0 * chance,
        "test accuracy {accuracy:.3} over {} windows of other actors (chance {chance:.3})",
        labels.len()
    );
}

#[test]
fn eval_writes_report_json_md_and_plots_with_the_real_floor() {
    let dir = tempfile::tempdir().unwrap();
    let model = common::train_tiny(&dir.path().join("run"), None);
    let baseline = dir.path().join("baseline.ckpt");
    std::fs::copy(&model, &baseline).unwrap();
    // A model of joint rotations, which mixes by body part.
    let rotations = dir.path().join("rotations.ckpt");
    let trained = common::train_tiny_with(&dir.path().join("rot"), None, "tiny_rotation.toml");
    std::fs::copy(trained, &rotations).unwrap();
    // The ACTOR baseline, scored on the same clips.
    let actor = dir.path().join("actor.ckpt");
    let trained = common::train_tiny_with(&dir.path().join("actor"), None, "tiny_actor.toml");
    std::fs::copy(trained, &actor).unwrap();
    let out = dir.path().join("eval");
    let request = EvalRequest {
        models: vec![model, baseline, rotations, actor],
        data: common::hdm05(),
        test_take: None,
        out: out.clone(),
        samples: 12,
        seed: 1,
        repeats: 3,
        recogniser_steps: 30,
    };
    let mut lines = Vec::new();
    let report = run(&request, &mut |l| lines.push(l.to_string())).unwrap();
    assert!(
        lines.iter().any(|l| l.starts_with("real floor")),
        "{lines:?}"
    );

    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["classes"].as_array().unwrap().len(), 11);
    for key in ["mmd_avg", "mmd_seq", "fid"] {
        let v = json["real_floor"][key].as_f64().unwrap();
        assert!(v.is_finite() && v > 0.0, "floor {key} = {v}");
    }
    // The same weights under two names score identically: the generated sets depend
    // on the seed only, not on the order of the models.
    let (a, b) = (&json["models"]["checkpoint"], &json["models"]["baseline"]);
    for key in [
        "mmd_avg",
        "mmd_seq",
        "fid",
        "accuracy",
        "diversity",
        "multimodality",
    ] {
        let v = a[key].as_f64().unwrap_or(f64::NAN);
        assert!(v.is_finite(), "{key} = {v}");
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(a["per_class"].as_object().unwrap().len(), 11);
    assert_eq!(
        a["mixes"].as_array().unwrap().len(),
        55,
        "every pair of 11 classes"
    );
    assert_eq!(
        report.model_order,
        ["checkpoint", "baseline", "rotations", "actor"]
    );
    // ACTOR: every metric of the field's protocol, no classifier C of its own, no
    // timelines (one class vector a clip), and the composition of a rotation model.
    let actor = &json["models"]["actor"];
    for key in ["mmd_avg", "mmd_seq", "fid", "accuracy", "diversity"] {
        let v = actor[key].as_f64().unwrap_or(f64::NAN);
        assert!(v.is_finite(), "ACTOR's {key} = {v}");
    }
    assert!(actor["classifier_accuracy_real"].is_null());
    assert!(actor["timelines"].is_null());
    assert!(actor["composition"]["legs"]["composed"].as_f64().is_some());
    // Timelines A -> B -> A: every latent model.
    let timelines = &a["timelines"];
    for key in [
        "segment_accuracy",
        "pure_accuracy",
        "switched_accuracy",
        "alone_accuracy",
    ] {
        let v = timelines[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    assert!(timelines["switch_peak_over_p99"].as_f64().unwrap() > 0.0);
    // Beside it, the same seconds without a switch (the same seeds, A alone).
    assert!(timelines["no_switch_peak_over_p99"].as_f64().unwrap() > 0.0);
    assert!(timelines["real_acceleration_p99"].as_f64().unwrap() > 0.0);
    // Composition: scored for the rotation model, absent for the position models.
    assert!(a["composition"].is_null());
    let composition = &json["models"]["rotations"]["composition"];
    for part in ["legs", "arms", "arms_attached", "arms_from_shoulders"] {
        for key in ["pure", "composed", "soft_mix"] {
            let v = composition[part][key].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{part}.{key} = {v}");
        }
        assert!(
            composition[part]["ratio"].as_f64().unwrap() >= 0.0,
            "{part}"
        );
        // Class by class, the overall figures their mean.
        let classes = json["classes"].as_array().unwrap().len();
        for key in ["pure", "composed"] {
            let by_class: Vec<f64> = (composition[part][format!("{key}_by_class")])
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(by_class.len(), classes, "{part}.{key}_by_class");
            let mean = by_class.iter().sum::<f64>() / classes as f64;
            let overall = composition[part][key].as_f64().unwrap();
            assert!(
                (mean - overall).abs() < 1e-9,
                "{part}.{key}: {mean} vs {overall}"
            );
        }
    }
    // Long clips: 10 seconds at the rate clips are played and exported at, every
    // second scored.
    let long = &a["long"];
    assert_eq!(long["frames"], 300, "10 s at 30 fps");
    for key in ["acceleration_ratio", "speed_ratio"] {
        let per_second = long[key].as_array().unwrap();
        assert_eq!(per_second.len(), 10, "{key}");
        assert!(
            per_second
                .iter()
                .all(|v| v.as_f64().unwrap().is_finite() && v.as_f64().unwrap() > 0.0)
        );
    }
    assert_eq!(a["long"], b["long"]);
    // Class by class, every class has real test clips here: the mean of the classes'
    // figures is the row's, second by second.
    let per_class = long["per_class"].as_array().unwrap();
    assert_eq!(per_class.len(), 11);
    for key in ["acceleration_ratio", "speed_ratio"] {
        for second in 0..10 {
            let of_class = |c: &serde_json::Value| c[key][second].as_f64().unwrap();
            let mean = per_class.iter().map(of_class).sum::<f64>() / 11.0;
            let row = long[key][second].as_f64().unwrap();
            assert!(
                (mean - row).abs() < 1e-9,
                "{key}, second {second}: {mean} against {row}"
            );
        }
    }
    for range in json["real_long"]["class_clip_seconds"].as_array().unwrap() {
        let (shortest, longest) = (range[0].as_f64().unwrap(), range[1].as_f64().unwrap());
        assert!(0.0 < shortest && shortest <= longest, "{range}");
    }
    // Joints bent further than real clips bend them: a share of the frames, and real
    // test clips (other actors) seldom leave the train clips' range.
    let outside = long["joint_angles_outside"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&outside), "{outside}");
    let real_outside = json["real_long"]["joint_angles_outside"].as_f64().unwrap();
    assert!(real_outside < 0.05, "real test clips: {real_outside}");

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "Table 1",
        "Table 2",
        "real train vs test (floor)",
        "| checkpoint |",
        "| baseline |",
        "squat",
        "## Long clips: 10 seconds",
        "Clips at 30 fps",
        "### checkpoint, class by class",
        "| squat | ",
        "## Composition: the legs of A, the arms of B",
        "## Timelines: A, then B at 4 s, then A at 8 s",
        "| rotations |",
        "| actor | — | — |",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}:\n{md}");
    }
    let png = image::open(out.join("diversity_checkpoint.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(png.width(), 1280);
    let inked = png.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        inked > 10_000,
        "the diversity plot is nearly blank ({inked} pixels)"
    );
}

#[test]
fn eval_on_another_data_set_names_both_class_lists() {
    let dir = tempfile::tempdir().unwrap();
    let model = common::train_tiny(&dir.path().join("run"), Some(2));
    let request = quick_bandai_request(model, dir.path());
    let err = run(&request, &mut |_| {}).unwrap_err();
    assert!(
        err.contains("bandai2") && err.contains("squat"),
        "unclear error: {err}"
    );
    assert!(!dir.path().join("eval/report.json").exists());
}

/// The smallest evaluation of `model` on Bandai, writing under `dir`.
fn quick_bandai_request(model: std::path::PathBuf, dir: &std::path::Path) -> EvalRequest {
    EvalRequest {
        models: vec![model],
        data: common::bandai2(),
        test_take: None,
        out: dir.join("eval"),
        samples: 4,
        seed: 0,
        repeats: 1,
        recogniser_steps: 1,
    }
}

/// A run trained holding out another take (a validation split of Bandai's takes)
/// records it, and `eval` scores the model on that take unless told another.
#[test]
fn eval_holds_out_the_take_the_run_held_out() {
    use motion_studio::checkpoint::Checkpoint;
    use motion_studio::eval::protocol::data_config;
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("take4.toml");
    let tiny = std::fs::read_to_string(common::fixture("tiny_train.toml")).unwrap();
    std::fs::write(&config, format!("{tiny}\n[data]\ntest_take = \"004\"\n")).unwrap();
    let run_dir = dir.path().join("run");
    let ckpt = common::train_tiny_on(&common::bandai2(), &run_dir, Some(2), &config);
    let info = Checkpoint::read(&ckpt).unwrap().header.data;
    assert_eq!(info.test_take.as_deref(), Some("004"));

    let mut eval = quick_bandai_request(ckpt, dir.path());
    let held_out = |c: &DataConfig| {
        let ds = Dataset::load(&common::bandai2(), c).unwrap();
        let test = ds.samples.iter().filter(|s| s.split == Split::Test);
        test.map(|s| s.source.clone()).collect::<Vec<_>>()
    };
    let recorded = held_out(&data_config(&eval, &info));
    assert!(!recorded.is_empty());
    assert!(
        (recorded.iter()).all(|p| p.to_string_lossy().ends_with("_004.bvh")),
        "{recorded:?}"
    );
    eval.test_take = Some("005".into());
    let told = held_out(&data_config(&eval, &info));
    assert!(
        told.iter()
            .all(|p| p.to_string_lossy().ends_with("_005.bvh"))
    );
}
