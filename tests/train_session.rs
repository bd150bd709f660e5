//! Training end to end on real HDM05 data: logs, checkpoints, exact resume,
//! determinism, and the thread the studio uses.

mod common;

use motion_studio::sample::Sampler;
use motion_studio::train::session::{self, Control, TrainEvent, TrainRequest, TrainingSession};
use std::time::Duration;

fn request(out: &std::path::Path) -> TrainRequest {
    TrainRequest {
        data: common::hdm05(),
        out: out.to_path_buf(),
        config: Some(common::fixture("tiny_train.toml")),
        steps: None,
        seed: Some(3),
        resume: false,
        device: None,
    }
}

fn sample_of(checkpoint: &std::path::Path) -> Vec<f32> {
    let s = Sampler::from_checkpoint(checkpoint).unwrap();
    let mut mix = vec![0.0; s.classes().len()];
    mix[2] = 0.5;
    mix[5] = 0.5;
    s.sample(&mix, 40, 11).unwrap().features
}

/// Runs `request`, cancelled once it reports step `cancel_at`, then resumes it to the
/// end: the step its checkpoint stopped at, and the final checkpoint.
fn stopped_and_resumed(mut request: TrainRequest, cancel_at: usize) -> (u64, std::path::PathBuf) {
    let control = Control::default();
    let _ = session::run(&request, &control, &mut |e| {
        if let TrainEvent::Progress { step, .. } = e
            && step >= cancel_at
        {
            control.cancel();
        }
    })
    .unwrap();
    let checkpoint = request.out.join("checkpoint.ckpt");
    let stopped = motion_studio::checkpoint::Checkpoint::read(&checkpoint).unwrap();
    request.resume = true;
    let last = session::run(&request, &Control::default(), &mut |_| {}).unwrap();
    (stopped.header.step, last)
}

#[test]
fn a_run_logs_every_step_and_writes_a_checkpoint_that_generates() {
    let dir = tempfile::tempdir().unwrap();
    let mut events = Vec::new();
    let ckpt = session::run(&request(dir.path()), &Control::default(), &mut |e| {
        events.push(e)
    })
    .unwrap();
    assert!(ckpt.is_file());
    assert!(dir.path().join("config.toml").is_file());
    let log = std::fs::read_to_string(dir.path().join("log.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // Steps 1, 2, 4, 6, 8, 10, 12 (every 2nd, and the first).
    assert_eq!(lines.len(), 7, "{log}");
    assert_eq!(lines[0]["stage"], "stage1");
    assert_eq!(lines.last().unwrap()["stage"], "stage2");
    assert_eq!(lines.last().unwrap()["step"], 12);
    for line in &lines {
        assert!(line["seconds"].as_f64().unwrap() >= 0.0);
        for (k, v) in line.as_object().unwrap() {
            if let Some(x) = v.as_f64() {
                assert!(x.is_finite(), "{k} = {x}");
            }
        }
    }
    assert!(lines.last().unwrap()["g_total"].is_number() && lines.last().unwrap()["d"].is_number());
    assert!(
        events
            .iter()
            .any(|e| matches!(e, TrainEvent::Finished { .. }))
    );
    assert!(
        events
            .iter()
            .filter(|e| matches!(e, TrainEvent::Checkpoint { .. }))
            .count()
            >= 3
    );

    // The checkpoint alone generates, the same clip every time it is loaded.
    let s = Sampler::from_checkpoint(&ckpt).unwrap();
    assert_eq!(s.classes().len(), 11);
    assert_eq!(s.data.joint_names.len(), 17);
    assert_eq!(s.rest_offsets().unwrap().len(), 17);
    assert_eq!(sample_of(&ckpt), sample_of(&ckpt));
}

#[test]
fn resuming_continues_exactly_and_the_same_seed_repeats_the_run() {
    let straight = tempfile::tempdir().unwrap();
    let a = session::run(&request(straight.path()), &Control::default(), &mut |_| {}).unwrap();

    let again = tempfile::tempdir().unwrap();
    let b = session::run(&request(again.path()), &Control::default(), &mut |_| {}).unwrap();
    assert_eq!(
        sample_of(&a),
        sample_of(&b),
        "same seed, same data, same run"
    );

    // Stop after 5 of 12 steps (inside stage 1), then resume to the end.
    let split = tempfile::tempdir().unwrap();
    let (_, c) = stopped_and_resumed(request(split.path()), 4);
    assert_eq!(
        sample_of(&a),
        sample_of(&c),
        "a resumed run ends where an unbroken one does"
    );

    let other_seed = tempfile::tempdir().unwrap();
    let mut r = request(other_seed.path());
    r.seed = Some(4);
    let d = session::run(&r, &Control::default(), &mut |_| {}).unwrap();
    assert_ne!(sample_of(&a), sample_of(&d));
}

#[test]
fn the_training_thread_pauses_cancels_and_reports_failures() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = request(dir.path());
    r.steps = Some(400);
    let session = TrainingSession::start(r);
    // Wait until it trains, then pause: no progress while paused.
    let mut step = 0;
    while let Some(e) = session.next_event(Duration::from_secs(120)) {
        if let TrainEvent::Progress { step: s, .. } = e {
            step = s;
            break;
        }
    }
    assert!(step > 0, "training started");
    session.pause();
    std::thread::sleep(Duration::from_millis(300));
    let drained: Vec<TrainEvent> = session.events();
    let last = drained.iter().rev().find_map(|e| match e {
        TrainEvent::Progress { step, .. } => Some(*step),
        _ => None,
    });
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        session
            .events()
            .iter()
            .all(|e| !matches!(e, TrainEvent::Progress { .. })),
        "no steps while paused (last was {last:?})"
    );
    session.resume();
    session.cancel();
    let mut cancelled = false;
    while let Some(e) = session.next_event(Duration::from_secs(120)) {
        if matches!(e, TrainEvent::Cancelled) {
            cancelled = true;
            break;
        }
    }
    assert!(cancelled);
    assert!(
        dir.path().join("checkpoint.ckpt").is_file(),
        "cancelling keeps a checkpoint"
    );

    // A folder with no clips fails as an event, not a panic in the caller.
    let empty = tempfile::tempdir().unwrap();
    let mut bad = request(dir.path());
    bad.data = empty.path().to_path_buf();
    let session = TrainingSession::start(bad);
    let mut failure = None;
    while let Some(e) = session.next_event(Duration::from_secs(60)) {
        if let TrainEvent::Failed(m) = e {
            failure = Some(m);
            break;
        }
    }
    let failure = failure.expect("a Failed event");
    assert!(failure.contains("no .bvh or .amc clips"), "{failure}");
    std::thread::sleep(Duration::from_millis(100));
    assert!(session.is_finished());
}

#[test]
fn the_classifier_learns_real_hdm05_classes_in_a_short_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("short.toml");
    let tiny = std::fs::read_to_string(common::fixture("tiny_train.toml")).unwrap();
    let model = &tiny[..tiny.find("[train]").unwrap()];
    std::fs::write(
        &config,
        format!(
            "{model}[train]\nstage1_steps = 10\nstage2_steps = 120\nstage2_lr = 2e-3\nstage2_batch = 16\nwindow = 16\nlog_every = 10\ncheckpoint_every = 1000\n"
        ),
    )
    .unwrap();
    let mut r = request(dir.path());
    r.config = Some(config);
    session::run(&r, &Control::default(), &mut |_| {}).unwrap();
    let log = std::fs::read_to_string(dir.path().join("log.jsonl")).unwrap();
    let acc: Vec<f64> = log
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["c_acc"].as_f64())
        .collect();
    let last: f64 = acc.iter().rev().take(4).sum::<f64>() / 4.0;
    eprintln!("classifier train accuracy over the last logged steps: {last:.2}");
    // 11 classes: chance is 0.09.
    assert!(
        last > 0.3,
        "classifier train accuracy {last:.2} over the last logged steps ({acc:?})"
    );
}

#[test]
fn a_diverging_run_stops_with_a_clear_message_and_keeps_the_last_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let tiny = std::fs::read_to_string(common::fixture("tiny_train.toml")).unwrap();
    let model = &tiny[..tiny.find("[train]").unwrap()];
    let write = |name: &str, train: &str| {
        let path = dir.path().join(name);
        std::fs::write(
            &path,
            format!("{model}[train]\n{train}\ncritic_steps = 2\ncheckpoint_every = 4\n"),
        )
        .unwrap();
        path
    };
    // Four good steps and their checkpoint.
    let mut r = request(dir.path());
    r.config = Some(write(
        "calm.toml",
        "stage1_steps = 4\nstage2_steps = 0\nstage1_lr = 1e-3",
    ));
    let ckpt = session::run(&r, &Control::default(), &mut |_| {}).unwrap();
    let good = std::fs::read(&ckpt).unwrap();
    // Resumed with wild learning rates: at 1e12 the critic's loss is NaN at once; at
    // 1e6 every loss stays finite (near 1e29), which once ran to the end and wrote
    // the wreck over the good checkpoint.
    let cases = [
        (
            "stage1_steps = 20\nstage1_lr = 1e12",
            "stage1 step 5",
            "not finite",
        ),
        (
            "stage1_steps = 20\nstage1_lr = 1e6",
            "stage1 step 5",
            "diverged",
        ),
        (
            "stage1_steps = 4\nstage2_steps = 20\nstage2_lr = 1e6",
            "stage2 step",
            "diverged",
        ),
    ];
    for (train, step, what) in cases {
        r.config = Some(write("wild.toml", train));
        r.resume = true;
        let e = session::run(&r, &Control::default(), &mut |_| {}).unwrap_err();
        assert!(e.contains(step) && e.contains(what), "{train}: {e}");
        assert!(
            e.contains("last good checkpoint") && e.contains("checkpoint.ckpt"),
            "{e}"
        );
        assert_eq!(
            std::fs::read(&ckpt).unwrap(),
            good,
            "{train}: the good checkpoint is untouched"
        );
    }
    assert!(Sampler::from_checkpoint(&ckpt).is_ok());
}

#[test]
fn a_fresh_run_never_overwrites_the_model_in_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = request(dir.path());
    r.steps = Some(2);
    let ckpt = session::run(&r, &Control::default(), &mut |_| {}).unwrap();
    let (model, config) = (
        std::fs::read(&ckpt).unwrap(),
        std::fs::read(dir.path().join("config.toml")).unwrap(),
    );
    // The same command again (say, from the shell's history) without --resume.
    let e = session::run(&r, &Control::default(), &mut |_| {}).unwrap_err();
    assert!(
        e.contains("checkpoint.ckpt")
            && e.contains("already holds a model")
            && e.contains("resume"),
        "{e}"
    );
    assert_eq!(std::fs::read(&ckpt).unwrap(), model);
    assert_eq!(
        std::fs::read(dir.path().join("config.toml")).unwrap(),
        config
    );
}

#[test]
fn a_run_killed_after_its_last_checkpoint_resumes_with_one_whole_log_line_per_step() {
    let dir = tempfile::tempdir().unwrap();
    let side = tempfile::tempdir().unwrap();
    let saved = side.path().join("step-8.ckpt");
    let mut r = request(dir.path());
    session::run(&r, &Control::default(), &mut |e| {
        if let TrainEvent::Checkpoint { path, step: 8 } = e {
            std::fs::copy(path, &saved).unwrap();
        }
    })
    .unwrap();
    // What a kill during step 11 leaves: the checkpoint of step 8, the log through
    // step 10, and half a line.
    std::fs::copy(&saved, dir.path().join("checkpoint.ckpt")).unwrap();
    let log_path = dir.path().join("log.jsonl");
    let log = std::fs::read_to_string(&log_path).unwrap();
    let mut cut: String = log
        .split_inclusive('\n')
        .take_while(|l| !l.contains("\"step\":12"))
        .collect();
    assert!(cut.contains("\"step\":10"), "{log}");
    cut.push_str("{\"step\":11,\"sta");
    std::fs::write(&log_path, cut).unwrap();

    r.resume = true;
    session::run(&r, &Control::default(), &mut |_| {}).unwrap();
    let log = std::fs::read_to_string(&log_path).unwrap();
    let steps: Vec<u64> = log
        .lines()
        .map(|l| {
            let v: serde_json::Value =
                serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"));
            v["step"].as_u64().unwrap()
        })
        .collect();
    assert_eq!(steps, [1, 2, 4, 6, 8, 10, 12], "{log}");
}

#[test]
fn the_generator_average_is_what_samples_and_resumes_exactly() {
    use motion_studio::checkpoint::{Checkpoint, GENERATOR_AVERAGE};
    use motion_studio::device::inference_device;
    let with_average = |out: &std::path::Path| TrainRequest {
        config: Some(common::fixture("tiny_ema.toml")),
        ..request(out)
    };
    let straight = tempfile::tempdir().unwrap();
    let a = session::run(
        &with_average(straight.path()),
        &Control::default(),
        &mut |_| {},
    )
    .unwrap();
    let checkpoint = Checkpoint::read(&a).unwrap();
    assert!(
        checkpoint
            .sections()
            .iter()
            .any(|(n, _)| n == GENERATOR_AVERAGE),
        "the run kept its average"
    );
    // The sampler reads the average, not the weights trained last.
    let online = checkpoint.networks(&inference_device()).unwrap().generator;
    let header = &checkpoint.header;
    let trained = Sampler::from_generator(online, header.model.clone(), header.data.clone());
    let mut mix = vec![0.0; trained.classes().len()];
    mix[2] = 0.5;
    mix[5] = 0.5;
    let trained = trained.sample(&mix, 40, 11).unwrap().features;
    assert_ne!(
        sample_of(&a),
        trained,
        "the average differs from the last weights"
    );

    // Stopped inside stage 2 and resumed, the average ends where an unbroken run's does.
    let split = tempfile::tempdir().unwrap();
    let (stopped, c) = stopped_and_resumed(with_average(split.path()), 8);
    assert!(
        (7..12).contains(&stopped),
        "stopped in stage 2, at {stopped}"
    );
    assert_eq!(
        sample_of(&a),
        sample_of(&c),
        "a resumed run ends where an unbroken one does"
    );

    // Without the key, no average is kept, and the weights trained are the same: the
    // average only watches.
    let plain = tempfile::tempdir().unwrap();
    let p = session::run(&request(plain.path()), &Control::default(), &mut |_| {}).unwrap();
    assert_eq!(sample_of(&p), trained, "the average leaves training alone");
    let plain = Checkpoint::read(&p).unwrap();
    assert!(!plain.sections().iter().any(|(n, _)| n == GENERATOR_AVERAGE));
}

#[test]
fn an_average_that_never_moves_is_a_one_line_error_before_training() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("ema.toml");
    let tiny = std::fs::read_to_string(common::fixture("tiny_ema.toml")).unwrap();
    std::fs::write(
        &config,
        tiny.replace("generator_ema = 0.9", "generator_ema = 1.0"),
    )
    .unwrap();
    let out = dir.path().join("run");
    let request = TrainRequest {
        config: Some(config),
        ..request(&out)
    };
    let err = session::run(&request, &Control::default(), &mut |_| {}).unwrap_err();
    assert!(
        err.contains("ema.toml") && err.contains("generator_ema must be"),
        "{err}"
    );
    assert!(!out.join("checkpoint.ckpt").exists(), "nothing trained");
}
