//! The training thread: events, checkpoints, cancel, and failures that never take the
//! caller down.

mod model_common;

use std::sync::Arc;

use model_common::{synthetic_set, tiny_model, tiny_train};
use motion_studio::device::training_device;
use motion_studio::sample::Sampler;
use motion_studio::train::checkpoint::{Checkpoint, DataInfo};
use motion_studio::train::session::{SessionOptions, TrainEvent, TrainingSession};
use motion_studio::train::{ModelError, Stage, Trainer};

fn options(dir: &tempfile::TempDir, data: &motion_studio::train::TrainingSet) -> SessionOptions {
    SessionOptions {
        checkpoint: dir.path().join("run.ckpt"),
        data_info: DataInfo::from_training_set(data),
        sample_every: 2,
        sample_frames: 12,
    }
}

#[test]
fn a_session_runs_the_schedule_and_reports_it() {
    let data = Arc::new(synthetic_set(2));
    let dir = tempfile::tempdir().unwrap();
    let config = tiny_train()
        .with_stage1_steps(2)
        .with_stage2_steps(3)
        .with_log_every(1)
        .with_checkpoint_every(2);
    let session = TrainingSession::start(
        move || Trainer::new(tiny_model(), config, &training_device()),
        data.clone(),
        options(&dir, &data),
    );
    let events: Vec<TrainEvent> = session.events().iter().collect();
    session.join();
    assert_eq!(
        events[0],
        TrainEvent::Started {
            step: 0,
            total_steps: 5
        }
    );
    let steps: Vec<(Stage, u64)> = events
        .iter()
        .filter_map(|e| match e {
            TrainEvent::Step { report, .. } => Some((report.stage, report.step)),
            _ => None,
        })
        .collect();
    use Stage::{One, Two};
    assert_eq!(
        steps,
        vec![(One, 1), (One, 2), (Two, 3), (Two, 4), (Two, 5)]
    );
    let written: Vec<u64> = events
        .iter()
        .filter_map(|e| match e {
            TrainEvent::CheckpointWritten { step, .. } => Some(*step),
            _ => None,
        })
        .collect();
    assert_eq!(written, vec![2, 4, 5]);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, TrainEvent::Sample { step: 4, clip } if clip.frames == 12))
    );
    assert_eq!(events.last(), Some(&TrainEvent::Finished { step: 5 }));
    let checkpoint = Checkpoint::read(&dir.path().join("run.ckpt")).unwrap();
    assert_eq!(checkpoint.header.step, 5);
    Sampler::from_checkpoint(&dir.path().join("run.ckpt"))
        .unwrap()
        .sample(&[1.0, 0.0, 0.0], 20, 1)
        .unwrap();
}

#[test]
fn cancel_stops_a_paused_session() {
    let data = Arc::new(synthetic_set(2));
    let dir = tempfile::tempdir().unwrap();
    let config = tiny_train().with_stage1_steps(1_000_000);
    let session = TrainingSession::start(
        move || Trainer::new(tiny_model(), config, &training_device()),
        data.clone(),
        options(&dir, &data),
    );
    session.pause();
    session.cancel();
    let events: Vec<TrainEvent> = session.events().iter().collect();
    session.join();
    assert!(
        matches!(events.last(), Some(TrainEvent::Cancelled { .. })),
        "{events:?}"
    );
}

#[test]
fn errors_and_panics_become_failed_events() {
    let data = Arc::new(synthetic_set(1));
    let dir = tempfile::tempdir().unwrap();
    let session = TrainingSession::start(
        || Err(ModelError::Config("no such model".into())),
        data.clone(),
        options(&dir, &data),
    );
    let events: Vec<TrainEvent> = session.events().iter().collect();
    session.join();
    assert!(
        matches!(&events[..], [TrainEvent::Failed { message }] if message.contains("no such model"))
    );

    let session = TrainingSession::start(
        || -> Result<Trainer, ModelError> { panic!("boom") },
        data.clone(),
        options(&dir, &data),
    );
    let events: Vec<TrainEvent> = session.events().iter().collect();
    session.join();
    assert!(matches!(&events[..], [TrainEvent::Failed { message }] if message.contains("boom")));
    assert!(
        !dir.path().join("run.ckpt").exists(),
        "nothing written by a failed run"
    );
}
