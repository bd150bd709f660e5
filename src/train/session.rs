//! A training run on its own thread: events out through a channel, pause and cancel
//! in, and no failure (error or panic) can take the caller down.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::checkpoint::DataInfo;
use super::{ModelError, StepReport, Trainer, TrainingSet};
use crate::sample::SampleOutput;

/// What a session reports, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// The trainer is built; `step` of `total_steps` are already done (a resume).
    Started {
        /// Completed steps.
        step: u64,
        /// Steps of the whole schedule.
        total_steps: u64,
    },
    /// A logged step (every `log_every` steps, and the last).
    Step {
        /// The step, its stage and losses.
        report: StepReport,
        /// Wall time of the step.
        seconds: f64,
    },
    /// A preview clip of the current generator (every `sample_every` steps).
    Sample {
        /// The step after which it was drawn.
        step: u64,
        /// The clip.
        clip: SampleOutput,
    },
    /// A checkpoint was written.
    CheckpointWritten {
        /// Its file.
        path: PathBuf,
        /// The step it holds.
        step: u64,
    },
    /// The schedule is complete; the final checkpoint is written.
    Finished {
        /// The final step.
        step: u64,
    },
    /// Cancelled on request; nothing is written after the last checkpoint.
    Cancelled {
        /// The last completed step.
        step: u64,
    },
    /// Training stopped on an error or a panic; the last checkpoint written is the
    /// last good one.
    Failed {
        /// What happened.
        message: String,
    },
}

/// Where and how often a session writes and reports.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    /// The checkpoint file, rewritten atomically every `checkpoint_every` steps of the
    /// trainer's config and at the end.
    pub checkpoint: PathBuf,
    /// What the checkpoint keeps of the data.
    pub data_info: DataInfo,
    /// Draw a preview every this many steps (0: never).
    pub sample_every: u64,
    /// Frames of a preview.
    pub sample_frames: usize,
}

/// A running (or finished) training thread.
pub struct TrainingSession {
    events: Receiver<TrainEvent>,
    paused: Arc<AtomicBool>,
    cancelled: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl TrainingSession {
    /// Starts a thread that builds the trainer with `make` (a fresh one, or one from a
    /// checkpoint for a resume) and runs the schedule to its end.
    pub fn start<F>(make: F, data: Arc<TrainingSet>, options: SessionOptions) -> Self
    where
        F: FnOnce() -> Result<Trainer, ModelError> + Send + 'static,
    {
        let (tx, events) = channel();
        let paused = Arc::new(AtomicBool::new(false));
        let cancelled = Arc::new(AtomicBool::new(false));
        let (p, c) = (paused.clone(), cancelled.clone());
        let handle = std::thread::spawn(move || {
            let failed = tx.clone();
            let run = catch_unwind(AssertUnwindSafe(|| run(make, &data, &options, &tx, &p, &c)));
            let message = match run {
                Ok(Ok(())) => return,
                Ok(Err(e)) => e.to_string(),
                Err(panic) => format!("training panicked: {}", panic_message(&*panic)),
            };
            let _ = failed.send(TrainEvent::Failed { message });
        });
        TrainingSession {
            events,
            paused,
            cancelled,
            handle: Some(handle),
        }
    }

    /// The event stream; it ends when the thread does.
    pub fn events(&self) -> &Receiver<TrainEvent> {
        &self.events
    }

    /// Holds training before the next step.
    pub fn pause(&self) {
        self.paused.store(true, Ordering::SeqCst);
    }

    /// Continues after [`pause`](Self::pause).
    pub fn resume(&self) {
        self.paused.store(false, Ordering::SeqCst);
    }

    /// Stops before the next step (also when paused).
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::SeqCst);
    }

    /// Waits for the thread to end.
    pub fn join(mut self) {
        if let Some(handle) = self.handle.take() {
            // The thread catches its own panics, so this cannot fail.
            let _ = handle.join();
        }
    }
}

fn run<F>(
    make: F,
    data: &TrainingSet,
    options: &SessionOptions,
    tx: &Sender<TrainEvent>,
    paused: &AtomicBool,
    cancelled: &AtomicBool,
) -> Result<(), ModelError>
where
    F: FnOnce() -> Result<Trainer, ModelError>,
{
    // A closed receiver only means nobody listens any more; training goes on.
    let send = |event| {
        let _ = tx.send(event);
    };
    let mut trainer = make()?;
    data.validate()?;
    send(TrainEvent::Started {
        step: trainer.step,
        total_steps: trainer.total_steps(),
    });
    let log_every = trainer.config.log_every.max(1) as u64;
    let checkpoint_every = trainer.config.checkpoint_every.max(1) as u64;
    while !trainer.finished() {
        while paused.load(Ordering::SeqCst) && !cancelled.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(20));
        }
        if cancelled.load(Ordering::SeqCst) {
            send(TrainEvent::Cancelled { step: trainer.step });
            return Ok(());
        }
        let start = Instant::now();
        let report = trainer.next_step(data)?;
        let step = report.step;
        if step % log_every == 0 || trainer.finished() {
            let seconds = start.elapsed().as_secs_f64();
            send(TrainEvent::Step { report, seconds });
        }
        if options.sample_every > 0 && step % options.sample_every == 0 {
            // Previews cycle through the classes, one-hot.
            let classes = trainer.model.classes;
            let mut mix = vec![0.0; classes];
            mix[(step / options.sample_every) as usize % classes] = 1.0;
            let clip =
                trainer
                    .sampler(&options.data_info)
                    .sample(&mix, options.sample_frames, step)?;
            send(TrainEvent::Sample { step, clip });
        }
        if step % checkpoint_every == 0 && !trainer.finished() {
            trainer.save_checkpoint(&options.checkpoint, &options.data_info)?;
            send(TrainEvent::CheckpointWritten {
                path: options.checkpoint.clone(),
                step,
            });
        }
    }
    trainer.save_checkpoint(&options.checkpoint, &options.data_info)?;
    send(TrainEvent::CheckpointWritten {
        path: options.checkpoint.clone(),
        step: trainer.step,
    });
    send(TrainEvent::Finished { step: trainer.step });
    Ok(())
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}
