//! Checkpoints: generation from a checkpoint alone, exact resume, clear errors for
//! truncated files, other format versions and models of other sizes, and the last
//! good checkpoint surviving a writer killed mid-write or a step gone NaN.

mod model_common;

use model_common::{DIM, synthetic_set, tiny_model, tiny_train};
use motion_studio::checkpoint::{Checkpoint, CheckpointHeader, FORMAT_VERSION, write_checkpoint};
use motion_studio::device::training_device;
use motion_studio::model::ModelError;
use motion_studio::rng::seeded_rng;
use motion_studio::sample::Sampler;
use motion_studio::train::{Stage, Trainer, TrainingSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn trained(data: &TrainingSet) -> Trainer {
    let mut trainer = Trainer::new(tiny_model(), tiny_train(), &training_device()).unwrap();
    let mut rng = seeded_rng(3);
    trainer.stage1_iteration(data, &mut rng).unwrap();
    trainer.stage2_iteration(data, &mut rng).unwrap();
    trainer
}

/// `trained` one step further (step 3): the checkpoint written over its one.
fn later(data: &TrainingSet) -> Trainer {
    let mut trainer = trained(data);
    trainer.stage2_iteration(data, &mut seeded_rng(4)).unwrap();
    trainer
}

/// A checkpoint file with `header` in place of its own, checksum recomputed: what
/// another build (a newer format, a bug) could have written.
fn rewrite_header(bytes: &[u8], header: &serde_json::Value) -> Vec<u8> {
    let len = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let header = serde_json::to_vec(header).unwrap();
    let mut out = bytes[..8].to_vec();
    out.extend((header.len() as u64).to_le_bytes());
    out.extend(&header);
    out.extend(&bytes[16 + len..bytes.len() - 32]);
    let hash = *blake3::hash(&out).as_bytes();
    out.extend(hash);
    out
}

fn header_json(bytes: &[u8]) -> serde_json::Value {
    let len = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[16..16 + len]).unwrap()
}

fn message(result: Result<impl std::fmt::Debug, ModelError>) -> String {
    match result {
        Err(e @ ModelError::Checkpoint { .. }) => e.to_string(),
        other => panic!("expected a checkpoint error, got {other:?}"),
    }
}

#[test]
fn a_checkpoint_alone_generates_the_same_samples() {
    let data = synthetic_set(2);
    let trainer = trained(&data);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt");
    let info = data.info.clone();
    trainer.save_checkpoint(&path, &info).unwrap();

    let live = Sampler::from_generator(
        trainer.nets.generator.clone(),
        trainer.model.clone(),
        info.clone(),
    );
    let loaded = Sampler::from_checkpoint(&path).unwrap();
    assert_eq!(loaded.data, info);
    assert_eq!(loaded.model, trainer.model);
    for (mix, seed) in [(vec![1.0, 0.0, 0.0], 7u64), (vec![0.2, 0.3, 0.5], 8)] {
        let a = live.sample(&mix, 30, seed).unwrap();
        let b = loaded.sample(&mix, 30, seed).unwrap();
        assert_eq!(a, b, "bit-identical after save and load");
    }
    let header = &Checkpoint::read(&path).unwrap().header;
    assert_eq!(header.step, 2);
    // No temporary file left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn resuming_from_a_checkpoint_continues_exactly() {
    let data = synthetic_set(2);
    let mut trainer = trained(&data);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt");
    trainer.save_checkpoint(&path, &data.info).unwrap();
    let mut resumed =
        Trainer::resume(Checkpoint::read(&path).unwrap(), &training_device()).unwrap();
    assert_eq!(resumed.step, trainer.step);
    let rng = seeded_rng(11);
    let a = trainer.stage2_iteration(&data, &mut rng.clone()).unwrap();
    let b = resumed.stage2_iteration(&data, &mut rng.clone()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn the_schedule_runs_both_stages_and_resumes_exactly() {
    let data = synthetic_set(2);
    let config = tiny_train().with_stage1_steps(2).with_stage2_steps(2);
    let mut trainer = Trainer::new(tiny_model(), config, &training_device()).unwrap();
    let first = trainer.next_step(&data).unwrap();
    assert_eq!((first.stage, first.step), (Stage::One, 1));
    trainer.next_step(&data).unwrap();
    assert_eq!(trainer.stage(), Stage::Two);
    trainer.next_step(&data).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mid.ckpt");
    trainer.save_checkpoint(&path, &data.info).unwrap();
    let mut resumed =
        Trainer::resume(Checkpoint::read(&path).unwrap(), &training_device()).unwrap();
    let a = trainer.next_step(&data).unwrap();
    let b = resumed.next_step(&data).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.stage, Stage::Two);
    assert!(trainer.finished() && resumed.finished());
}

#[test]
fn a_truncated_checkpoint_is_a_clear_error_naming_the_file() {
    let data = synthetic_set(2);
    let trainer = trained(&data);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.ckpt");
    trainer.save_checkpoint(&path, &data.info).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    // Cut at every size, from nothing to one byte short (in memory: the same checks
    // `read` runs on a file's bytes).
    for keep in 0..bytes.len() {
        let text = message(Checkpoint::from_bytes(&path, &bytes[..keep]));
        assert!(
            text.contains("cut.ckpt") && text.contains("truncated"),
            "cut to {keep} of {} bytes: {text}",
            bytes.len()
        );
    }
    Checkpoint::from_bytes(&path, &bytes).unwrap();
    for keep in [0, 10, 200, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&path, &bytes[..keep]).unwrap();
        let text = message(Sampler::from_checkpoint(&path));
        assert!(text.contains("cut.ckpt"), "{text}");
        assert!(text.contains("truncated"), "{text}");
    }
    // A flipped byte is caught by the checksum.
    let mut corrupt = bytes.clone();
    let at = corrupt.len() - 100;
    corrupt[at] ^= 1;
    std::fs::write(&path, &corrupt).unwrap();
    assert!(message(Checkpoint::read(&path)).contains("checksum"));
    let missing = dir.path().join("absent.ckpt");
    assert!(message(Checkpoint::read(&missing)).contains("absent.ckpt"));
}

#[test]
fn a_model_of_another_size_is_a_clear_error() {
    let data = synthetic_set(2);
    let info = data.info.clone();
    let dir = tempfile::tempdir().unwrap();
    let small_path = dir.path().join("small.ckpt");
    trained(&data).save_checkpoint(&small_path, &info).unwrap();
    let small = Checkpoint::read(&small_path).unwrap();

    // The caller expects other sizes (say, a config given for --resume).
    let bigger = tiny_model().with_generator_hidden(40);
    let text = message(small.expect_model(&bigger));
    assert!(
        text.contains("small.ckpt") && text.contains("other sizes"),
        "{text}"
    );
    small.expect_model(&tiny_model()).unwrap();

    // Weights that do not fit the sizes in the header: burn's shape check, as an error.
    let mut header = small.header.clone();
    header.model = bigger;
    let mixed_path = dir.path().join("mixed.ckpt");
    write_checkpoint(&mixed_path, header, small.sections()).unwrap();
    let text = message(Sampler::from_checkpoint(&mixed_path));
    assert!(
        text.contains("mixed.ckpt") && text.contains("shape mismatch"),
        "{text}"
    );
}

#[test]
fn a_checkpoint_written_before_the_baseline_and_box_options_still_loads() {
    // Format 1 as first shipped: the header had no `pose_space`, `velocity_scale`,
    // `latent_box_weight` or `finetune_decoder`. Rebuild such a file from a current one.
    let data = synthetic_set(2);
    let info = data.info.clone();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("now.ckpt");
    trained(&data).save_checkpoint(&path, &info).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let len = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[16..16 + len]).unwrap();
    let model = header["model"].as_object_mut().unwrap();
    model.remove("pose_space").unwrap();
    model.remove("velocity_scale").unwrap();
    let train = header["train"].as_object_mut().unwrap();
    train.remove("latent_box_weight").unwrap();
    train.remove("finetune_decoder").unwrap();
    let header = serde_json::to_vec(&header).unwrap();
    let mut old = bytes[..8].to_vec();
    old.extend((header.len() as u64).to_le_bytes());
    old.extend(&header);
    old.extend(&bytes[16 + len..bytes.len() - 32]);
    let hash = *blake3::hash(&old).as_bytes();
    old.extend(hash);
    let old_path = dir.path().join("old.ckpt");
    std::fs::write(&old_path, old).unwrap();

    let c = Checkpoint::read(&old_path).unwrap();
    assert!(!c.header.model.pose_space);
    assert_eq!(
        c.header.model.velocity_scale, 1.0,
        "absent meant raw differences"
    );
    assert_eq!(
        c.header.train.latent_box_weight, 0.0,
        "absent meant no box term"
    );
    assert!(!c.header.train.finetune_decoder);
    let (a, b) = (
        Sampler::from_checkpoint(&old_path).unwrap(),
        Sampler::from_checkpoint(&path).unwrap(),
    );
    let mix = [1.0, 0.0, 0.0];
    assert_eq!(
        a.sample(&mix, 12, 4).unwrap(),
        b.sample(&mix, 12, 4).unwrap()
    );
}

/// Where `write_a_later_checkpoint` writes; set only by the test that runs it.
const CHILD_TARGET: &str = "MOTION_STUDIO_TEST_CHECKPOINT";

/// The child process of the next test: writes `later`'s checkpoint over the one at
/// `$MOTION_STUDIO_TEST_CHECKPOINT`. Without the variable it does nothing.
#[test]
#[ignore = "a helper: a_writer_killed_mid_write_leaves_the_previous_checkpoint runs it"]
fn write_a_later_checkpoint() {
    let Some(path) = std::env::var_os(CHILD_TARGET) else {
        return;
    };
    let data = synthetic_set(2);
    later(&data)
        .save_checkpoint(Path::new(&path), &data.info)
        .unwrap();
}

/// Runs `write_a_later_checkpoint` on `path` in a child process, under a file-size
/// limit of `blocks` if given.
fn write_in_child(path: &Path, blocks: Option<u64>) -> std::process::ExitStatus {
    let limit = blocks.map_or(String::new(), |b| format!("ulimit -f {b} && "));
    Command::new("sh")
        .arg("-c")
        .arg(format!("{limit}exec \"$0\" \"$@\""))
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", "write_a_later_checkpoint", "--ignored"])
        .env(CHILD_TARGET, path)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap()
}

#[test]
fn a_writer_killed_mid_write_leaves_the_previous_checkpoint() {
    use std::os::unix::process::ExitStatusExt;
    let data = synthetic_set(2);
    let info = data.info.clone();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt");
    trained(&data).save_checkpoint(&path, &info).unwrap();
    let before = std::fs::read(&path).unwrap();
    let sized = dir.path().join("sized.ckpt");
    later(&data).save_checkpoint(&sized, &info).unwrap();
    let full = std::fs::metadata(&sized).unwrap().len();
    std::fs::remove_file(&sized).unwrap();

    // The kernel kills a process (SIGXFSZ) that writes past its file-size limit: here,
    // at 1/5 to 4/5 of the way through the new checkpoint. `ulimit -f` counts blocks
    // of 512 bytes (dash) or 1024 (bash): each limit falls inside the file either way.
    for fifths in 1..=4 {
        let blocks = full * fifths / 5 / 1024;
        let status = write_in_child(&path, Some(blocks));
        assert_eq!(status.signal(), Some(25), "killed by SIGXFSZ: {status:?}");
        assert_eq!(std::fs::read(&path).unwrap(), before, "untouched");
        assert_eq!(Checkpoint::read(&path).unwrap().header.step, 2);
        // What the child left behind is its temporary file, cut short, which never
        // loads.
        let partial: Vec<PathBuf> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p != &path)
            .collect();
        assert_eq!(partial.len(), 1, "{partial:?}");
        let cut = std::fs::metadata(&partial[0]).unwrap().len();
        assert!(
            cut > 0 && cut < full,
            "killed mid-write: {cut} of {full} bytes"
        );
        assert!(message(Checkpoint::read(&partial[0])).contains("truncated"));
        std::fs::remove_file(&partial[0]).unwrap();
    }
    // Unlimited, the same child does replace the checkpoint: the kills struck a real
    // write over it.
    assert!(write_in_child(&path, None).success());
    assert_eq!(Checkpoint::read(&path).unwrap().header.step, 3);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_newer_format_version_is_a_clear_error_naming_both_versions() {
    let data = synthetic_set(2);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("now.ckpt");
    trained(&data).save_checkpoint(&path, &data.info).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let newer = FORMAT_VERSION + 1;
    // A newer format may rename or restructure the header: the version must still be
    // what the error says (not `missing field`).
    let mut header = header_json(&bytes);
    header["format_version"] = newer.into();
    let model = header.as_object_mut().unwrap().remove("model").unwrap();
    header["networks"] = serde_json::json!({ "sizes": model });
    let future = dir.path().join("future.ckpt");
    std::fs::write(&future, rewrite_header(&bytes, &header)).unwrap();
    let text = message(Sampler::from_checkpoint(&future));
    assert!(
        text.contains("future.ckpt")
            && text.contains(&format!("format version {newer}"))
            && text.contains(&format!("reads format version {FORMAT_VERSION}"))
            && text.contains("newer"),
        "{text}"
    );
    // The header otherwise as today's: the same error.
    let mut header = header_json(&bytes);
    header["format_version"] = newer.into();
    std::fs::write(&future, rewrite_header(&bytes, &header)).unwrap();
    let text = message(Checkpoint::read(&future));
    assert!(text.contains(&format!("format version {newer}")), "{text}");
}

#[test]
fn a_header_that_does_not_fit_its_file_or_model_is_refused_not_a_panic_later() {
    let data = synthetic_set(2);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.ckpt");
    trained(&data).save_checkpoint(&path, &data.info).unwrap();
    let good = Checkpoint::read(&path).unwrap();
    // Each passes the checksum; sampling or drawing would then divide by zero joints,
    // index past the parents or flip a feature.
    type Break = fn(&mut CheckpointHeader);
    let breaks: [(&str, Break); 4] = [
        ("no joints", |h| h.data.joint_names.clear()),
        ("a parent after its child", |h| h.data.joint_parents[0] = 1),
        ("a negative std", |h| h.data.norm.std[0] = -1.0),
        ("no frame rate", |h| h.data.fps = 0.0),
    ];
    for (what, bad) in breaks {
        let mut header = good.header.clone();
        bad(&mut header);
        let broken = dir.path().join("broken.ckpt");
        write_checkpoint(&broken, header, good.sections()).unwrap();
        let text = message(Sampler::from_checkpoint(&broken));
        assert!(
            text.contains("broken.ckpt") && text.contains("does not fit the model"),
            "{what}: {text}"
        );
    }
    // Section lengths that overflow to the file's own size.
    let bytes = std::fs::read(&path).unwrap();
    let mut header = header_json(&bytes);
    let sections = header["sections"].as_array_mut().unwrap();
    let len = |k: usize| sections[k]["len"].as_u64().unwrap();
    // u64::MAX + (l0 + l1 + 1) wraps round to l0 + l1: the same total.
    let second = len(0) + len(1) + 1;
    sections[0]["len"] = u64::MAX.into();
    sections[1]["len"] = second.into();
    let overflow = dir.path().join("overflow.ckpt");
    std::fs::write(&overflow, rewrite_header(&bytes, &header)).unwrap();
    let text = message(Checkpoint::read(&overflow));
    assert!(text.contains("overflow.ckpt"), "{text}");
}

#[test]
fn a_nan_in_a_batch_stops_training_and_the_last_good_checkpoint_stays() {
    let mut data = synthetic_set(2);
    let info = data.info.clone();
    let mut trainer = Trainer::new(tiny_model(), tiny_train(), &training_device()).unwrap();
    trainer.next_step(&data).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.ckpt");
    trainer.save_checkpoint(&path, &info).unwrap();
    let good = std::fs::read(&path).unwrap();

    // A NaN in every frame, so whatever the next batch draws holds one.
    for clip in &mut data.clips {
        for v in clip.features.iter_mut().step_by(DIM) {
            *v = f32::NAN;
        }
    }
    let e = trainer.next_step(&data).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, ModelError::NonFinite { .. }) && text.contains("stage1 step 2"),
        "{text}"
    );
    // The failed step had applied its update already: a checkpoint of these weights
    // (a periodic one, or Stop's) is refused, and the good one stays as it was.
    let text = message(trainer.save_checkpoint(&path, &info));
    assert!(
        text.contains("run.ckpt") && text.contains("not finite"),
        "{text}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), good);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    assert!(Sampler::from_checkpoint(&path).is_ok());
}
