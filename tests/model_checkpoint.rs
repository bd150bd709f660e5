//! Checkpoints: generation from a checkpoint alone, exact resume, and clear errors for
//! truncated files and models of other sizes.

mod model_common;

use model_common::{synthetic_set, tiny_model, tiny_train};
use motion_studio::device::training_device;
use motion_studio::sample::Sampler;
use motion_studio::train::checkpoint::{Checkpoint, DataInfo, write_checkpoint};
use motion_studio::train::{ModelError, Stage, Trainer, TrainingSet, seeded_rng};

fn trained(data: &TrainingSet) -> Trainer {
    let mut trainer = Trainer::new(tiny_model(), tiny_train(), &training_device()).unwrap();
    let mut rng = seeded_rng(3);
    trainer.stage1_iteration(data, &mut rng).unwrap();
    trainer.stage2_iteration(data, &mut rng).unwrap();
    trainer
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
    let info = DataInfo::from_training_set(&data);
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
    trainer
        .save_checkpoint(&path, &DataInfo::from_training_set(&data))
        .unwrap();
    let mut resumed = Checkpoint::read(&path)
        .unwrap()
        .into_trainer(&training_device())
        .unwrap();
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
    trainer
        .save_checkpoint(&path, &DataInfo::from_training_set(&data))
        .unwrap();
    let mut resumed = Checkpoint::read(&path)
        .unwrap()
        .into_trainer(&training_device())
        .unwrap();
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
    trainer
        .save_checkpoint(&path, &DataInfo::from_training_set(&data))
        .unwrap();
    let bytes = std::fs::read(&path).unwrap();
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
    let info = DataInfo::from_training_set(&data);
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
    let info = DataInfo::from_training_set(&data);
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
