//! A training run end to end, and the thread the studio runs it on.
//!
//! `run` loads the data set, builds or resumes the model, runs stage 1 then stage 2,
//! appends every logged step to `<out>/log.jsonl`, writes `<out>/checkpoint.ckpt`
//! atomically every `checkpoint_every` steps and at the end, and reports through a
//! callback. Every step draws its batches and noise from an RNG seeded by (seed,
//! step) (`Trainer::next_step`), so a resumed run continues exactly as if it had
//! never stopped, and the same seed on the same data gives the same run.
//!
//! The ACTOR baseline (`[model] actor = true`) runs through the same loop with its
//! own trainer ([`ActorTrainer`]), as one stage.
//!
//! `TrainingSession` runs `run` on its own thread, streams `TrainEvent`s through a
//! channel, can be paused and cancelled, and turns a panic into a `Failed` event.

use super::data::TrainingSet;
use super::run_config::RunConfig;
use super::{ActorTrainer, StepReport, Trainer};
use crate::checkpoint::Checkpoint;
use crate::checkpoint::DataInfo;
use crate::dataset::{Dataset, Split};
use crate::device::DeviceSet;
use crate::model::ModelError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";
pub const LOG_FILE: &str = "log.jsonl";
pub const CONFIG_FILE: &str = "config.toml";

#[derive(Debug, Clone, Default)]
pub struct TrainRequest {
    pub data: PathBuf,
    pub out: PathBuf,
    pub config: Option<PathBuf>,
    /// Total steps (stage 1 + stage 2), split between the stages in the config's
    /// proportion; `None`: the config's counts.
    pub steps: Option<usize>,
    /// Overrides the config's seed.
    pub seed: Option<u64>,
    /// Continue from `<out>/checkpoint.ckpt`.
    pub resume: bool,
    /// Overrides the config's `device` (the CPU when neither names one).
    pub device: Option<DeviceSet>,
}

#[derive(Debug, Clone)]
pub enum TrainEvent {
    Started {
        total: usize,
        classes: Vec<String>,
        clips: usize,
        /// Train clips shorter than the window (held on their last pose to fill it),
        /// by their path in the data set.
        padded: Vec<String>,
    },
    /// A logged step: its losses (and metrics), seconds since the run started.
    Progress {
        step: usize,
        total: usize,
        stage: String,
        losses: Vec<(String, f32)>,
        elapsed: f64,
    },
    Checkpoint {
        path: PathBuf,
        step: usize,
    },
    Finished {
        checkpoint: PathBuf,
    },
    Cancelled,
    Failed(String),
}

#[derive(Debug, Default)]
pub struct Control {
    cancel: AtomicBool,
    pause: AtomicBool,
}

impl Control {
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::SeqCst);
    }
    pub fn set_paused(&self, paused: bool) {
        self.pause.store(paused, Ordering::SeqCst);
    }
    pub fn is_paused(&self) -> bool {
        self.pause.load(Ordering::SeqCst)
    }
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }
}

/// (stage-1 steps, stage-2 steps) for a total, in the config's proportion.
fn split_steps(total: usize, stage1: usize, stage2: usize) -> (usize, usize) {
    if total == 0 {
        return (0, 0);
    }
    let s1 = ((total as f64) * stage1 as f64 / (stage1 + stage2).max(1) as f64).round() as usize;
    // At least one step of each stage the config has, where the total allows; a total
    // of 1 goes to stage 1, which comes first (a range of 1..=0 panicked here).
    let lo = usize::from(stage1 > 0);
    let hi = total.saturating_sub(usize::from(stage2 > 0)).max(lo);
    let s1 = s1.clamp(lo, hi);
    (s1, total - s1)
}

/// Opens the log for appending: a fresh run (`resume_at` None) starts it empty; a
/// resumed one keeps the lines up to its checkpoint's step. A run killed mid-run had
/// logged steps past its last checkpoint (they are run again) and perhaps half a line,
/// which the next line would have run into.
fn open_log(path: &Path, resume_at: Option<u64>) -> Result<std::fs::File, String> {
    let old = match resume_at {
        Some(_) => std::fs::read_to_string(path).unwrap_or_default(),
        None => String::new(),
    };
    let kept: String = old
        .split_inclusive('\n')
        .filter(|line| line.ends_with('\n'))
        .filter(|line| {
            let step = serde_json::from_str::<serde_json::Value>(line)
                .ok()
                .and_then(|v| v["step"].as_u64());
            step.zip(resume_at).is_some_and(|(s, at)| s <= at)
        })
        .collect();
    crate::fs::write_atomic(path, kept.as_bytes()).map_err(|e| e.to_string())?;
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Runs a training request to its end, or until cancelled (a checkpoint is written)
/// or failed (the last good checkpoint is kept). Returns the final checkpoint.
pub fn run(
    request: &TrainRequest,
    control: &Control,
    emit: &mut dyn FnMut(TrainEvent),
) -> Result<PathBuf, String> {
    let mut config = match &request.config {
        Some(p) => RunConfig::read(p)?,
        None => RunConfig::default(),
    };
    if let Some(seed) = request.seed {
        config.train.seed = seed;
    }
    config.train.validate().map_err(|e| match &request.config {
        Some(p) => format!("{}: {e}", p.display()),
        None => format!("configuration: {e}"),
    })?;
    // An unavailable device stops the run before anything is read or written.
    let device_set = (request.device.clone())
        .or_else(|| config.device.clone())
        .unwrap_or_default();
    let devices = device_set.open_for_training()?;
    // The run folder's config.toml says where it ran.
    config.device = Some(device_set.clone());
    if let Some(total) = request.steps {
        if total == 0 {
            return Err(
                "0 training steps: nothing would train (leave the step count out for the \
                 config's)"
                    .into(),
            );
        }
        let (s1, s2) = split_steps(total, config.train.stage1_steps, config.train.stage2_steps);
        config.train.stage1_steps = s1;
        config.train.stage2_steps = s2;
    }
    let ds = Dataset::load(&request.data, &config.data).map_err(|e| e.to_string())?;
    let mut set = TrainingSet::from_dataset(&ds, config.train.window).map_err(|e| e.to_string())?;
    set.info.source = Some(request.data.display().to_string());
    set.info.test_take = Some(config.data.test_take.clone());
    let model = config.model_config(set.classes(), set.dim())?;
    if model.actor && config.train.stage1_steps > 0 {
        return Err("ACTOR trains in one stage: set [train] stage1_steps = 0".into());
    }
    // ACTOR's reconstruction is measured on held-out train clips (never on test ones).
    let (set, validation) = match config.train.validation_every {
        every if model.actor && every > 0 => {
            let (kept, held) = set.split_validation(every);
            (kept, Some(held).filter(|h| !h.clips.is_empty()))
        }
        _ => (set, None),
    };
    let model = RunConfig::fit_to_set(model, &set);

    let checkpoint = request.out.join(CHECKPOINT_FILE);
    // A fresh run would overwrite the model already there at its first checkpoint.
    if !request.resume && checkpoint.exists() {
        return Err(format!(
            "{} already holds a model: resume it (--resume), or train into another folder",
            checkpoint.display()
        ));
    }
    let device = devices[0].clone();
    let mut trainer = if request.resume {
        let c = Checkpoint::read(&checkpoint).map_err(|e| e.to_string())?;
        c.expect_model(&model).map_err(|e| e.to_string())?;
        if c.header.data.class_names != set.info.class_names || c.header.data.dim != set.info.dim {
            return Err(format!(
                "{}: trained on other data (classes {:?}), cannot resume on {}",
                checkpoint.display(),
                c.header.data.class_names,
                request.data.display()
            ));
        }
        let mut t = RunTrainer::resume(c, &device).map_err(|e| e.to_string())?;
        // The schedule of this request (more steps, say) applies from here on.
        t.set_config(config.train.clone());
        t
    } else {
        RunTrainer::new(model, config.train.clone(), &set.info, &device)
            .map_err(|e| e.to_string())?
    };
    trainer
        .use_devices(devices)
        .map_err(|e| format!("--device {device_set}: {e}"))?;
    // Made only now that the run can start: a refused run leaves no folder behind.
    std::fs::create_dir_all(&request.out).map_err(|e| format!("{}: {e}", request.out.display()))?;
    crate::fs::write_atomic(&request.out.join(CONFIG_FILE), config.to_toml().as_bytes())
        .map_err(|e| e.to_string())?;

    let (s1, s2) = (config.train.stage1_steps, config.train.stage2_steps);
    let total = s1 + s2;
    emit(TrainEvent::Started {
        total,
        classes: set.info.class_names.clone(),
        clips: set.clips.len(),
        padded: (ds.split(Split::Train))
            .filter(|s| s.frames < config.train.window)
            .map(|s| s.source.display().to_string())
            .collect(),
    });
    let log_path = request.out.join(LOG_FILE);
    let mut log = open_log(&log_path, request.resume.then_some(trainer.step()))?;
    let started = Instant::now();
    let save = |trainer: &RunTrainer, emit: &mut dyn FnMut(TrainEvent)| -> Result<(), String> {
        trainer
            .save_checkpoint(&checkpoint, &set.info)
            .map_err(|e| e.to_string())?;
        emit(TrainEvent::Checkpoint {
            path: checkpoint.clone(),
            step: trainer.step() as usize,
        });
        Ok(())
    };
    let log_every = config.train.log_every.max(1);
    let checkpoint_every = config.train.checkpoint_every.max(1);
    while (trainer.step() as usize) < total {
        if control.cancelled() {
            save(&trainer, emit)?;
            emit(TrainEvent::Cancelled);
            return Ok(checkpoint);
        }
        if control.is_paused() {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        }
        let report = match trainer.next_step(&set) {
            Ok(r) => r,
            Err(e) => {
                return Err(format!(
                    "{e}; the last good checkpoint ({}) is kept",
                    if checkpoint.exists() {
                        checkpoint.display().to_string()
                    } else {
                        "none yet".into()
                    }
                ));
            }
        };
        let (done, mut losses) = (report.step as usize, report.losses);
        if done % log_every == 0 || done == total || done == 1 {
            let stage = report.stage.name();
            if let (RunTrainer::Actor(actor), Some(held)) = (&trainer, &validation) {
                let value = actor.validation_reconstruction(held);
                losses.values.push(("val_reconstruction", value));
            }
            let elapsed = started.elapsed().as_secs_f64();
            let mut line = serde_json::Map::new();
            line.insert("step".into(), done.into());
            line.insert("stage".into(), stage.into());
            for (name, value) in &losses.values {
                line.insert((*name).into(), serde_json::json!(value));
            }
            line.insert("seconds".into(), serde_json::json!(elapsed));
            writeln!(log, "{}", serde_json::Value::Object(line))
                .map_err(|e| format!("{}: {e}", log_path.display()))?;
            emit(TrainEvent::Progress {
                step: done,
                total,
                stage: stage.into(),
                losses: losses
                    .values
                    .iter()
                    .map(|(n, v)| (n.to_string(), *v))
                    .collect(),
                elapsed,
            });
        }
        if done % checkpoint_every == 0 && done < total {
            save(&trainer, emit)?;
        }
    }
    save(&trainer, emit)?;
    emit(TrainEvent::Finished {
        checkpoint: checkpoint.clone(),
    });
    Ok(checkpoint)
}

/// The trainer of the paper's GAN or of the ACTOR baseline.
enum RunTrainer {
    Gan(Box<Trainer>),
    Actor(Box<ActorTrainer>),
}

impl RunTrainer {
    fn new(
        model: crate::model::ModelConfig,
        config: crate::model::TrainConfig,
        info: &DataInfo,
        device: &burn::prelude::Device,
    ) -> Result<Self, ModelError> {
        Ok(if model.actor {
            Self::Actor(Box::new(ActorTrainer::new(model, config, info, device)?))
        } else {
            Self::Gan(Box::new(
                Trainer::new(model, config, device)?.on_data(info)?,
            ))
        })
    }

    fn resume(checkpoint: Checkpoint, device: &burn::prelude::Device) -> Result<Self, ModelError> {
        Ok(if checkpoint.header.model.actor {
            Self::Actor(Box::new(ActorTrainer::resume(checkpoint, device)?))
        } else {
            Self::Gan(Box::new(Trainer::resume(checkpoint, device)?))
        })
    }

    /// Splits stage 2 between `devices` (see [`Trainer::set_devices`]); ACTOR
    /// trains on one.
    fn use_devices(&mut self, devices: Vec<burn::prelude::Device>) -> Result<(), ModelError> {
        match self {
            Self::Gan(t) => t.set_devices(devices),
            Self::Actor(_) if devices.len() > 1 => Err(ModelError::Config(
                "ACTOR trains on one device, not several".into(),
            )),
            Self::Actor(_) => Ok(()),
        }
    }

    fn set_config(&mut self, config: crate::model::TrainConfig) {
        match self {
            Self::Gan(t) => t.config = config,
            Self::Actor(t) => t.config = config,
        }
    }

    fn step(&self) -> u64 {
        match self {
            Self::Gan(t) => t.step,
            Self::Actor(t) => t.step,
        }
    }

    fn next_step(&mut self, set: &TrainingSet) -> Result<StepReport, ModelError> {
        match self {
            Self::Gan(t) => t.next_step(set),
            Self::Actor(t) => t.next_step(set),
        }
    }

    fn save_checkpoint(&self, path: &Path, info: &DataInfo) -> Result<(), ModelError> {
        match self {
            Self::Gan(t) => t.save_checkpoint(path, info),
            Self::Actor(t) => t.save_checkpoint(path, info),
        }
    }
}

/// A run on its own thread.
pub struct TrainingSession {
    events: mpsc::Receiver<TrainEvent>,
    control: Arc<Control>,
    finished: Arc<AtomicBool>,
}

impl TrainingSession {
    pub fn start(request: TrainRequest) -> Self {
        Self::spawn(move |control, emit| run(&request, control, emit))
    }

    /// Runs `job` on the training thread as [`start`](Self::start) runs a training
    /// run: its events streamed, its error or panic turned into a `Failed` event.
    pub fn spawn<F>(job: F) -> Self
    where
        F: FnOnce(&Control, &mut dyn FnMut(TrainEvent)) -> Result<PathBuf, String> + Send + 'static,
    {
        let (tx, rx) = mpsc::channel();
        let control = Arc::new(Control::default());
        let finished = Arc::new(AtomicBool::new(false));
        let (c, f) = (control.clone(), finished.clone());
        std::thread::Builder::new()
            .name("training".into())
            .spawn(move || {
                let tx_events = tx.clone();
                let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let mut emit = |e: TrainEvent| {
                        let _ = tx_events.send(e);
                    };
                    job(&c, &mut emit)
                }));
                match outcome {
                    Ok(Ok(_)) => {}
                    Ok(Err(e)) => {
                        let _ = tx.send(TrainEvent::Failed(e));
                    }
                    Err(panic) => {
                        let what = panic
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_else(|| "unknown panic".into());
                        let _ = tx.send(TrainEvent::Failed(format!(
                            "the training thread panicked: {what}"
                        )));
                    }
                }
                f.store(true, Ordering::SeqCst);
            })
            .expect("the OS can start a thread");
        Self {
            events: rx,
            control,
            finished,
        }
    }

    /// The events that arrived since the last call.
    pub fn events(&self) -> Vec<TrainEvent> {
        self.events.try_iter().collect()
    }

    /// Waits for the next event (for tests and the CLI); `None` once the run ended.
    pub fn next_event(&self, timeout: Duration) -> Option<TrainEvent> {
        self.events.recv_timeout(timeout).ok()
    }

    pub fn pause(&self) {
        self.control.set_paused(true);
    }
    pub fn resume(&self) {
        self.control.set_paused(false);
    }
    pub fn is_paused(&self) -> bool {
        self.control.is_paused()
    }
    pub fn cancel(&self) {
        self.control.cancel();
        self.control.set_paused(false);
    }
    pub fn is_finished(&self) -> bool {
        self.finished.load(Ordering::SeqCst)
    }
}

impl Drop for TrainingSession {
    /// Closing the studio stops its run (with a checkpoint) instead of leaving it
    /// running unseen.
    fn drop(&mut self) {
        self.cancel();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_split_in_the_config_proportion() {
        assert_eq!(split_steps(100, 5000, 12500), (29, 71));
        assert_eq!(split_steps(2, 5000, 12500), (1, 1));
        assert_eq!(split_steps(10, 0, 5), (0, 10));
        assert_eq!(split_steps(10, 5, 0), (10, 0));
        assert_eq!(split_steps(1, 5000, 12500), (1, 0));
        assert_eq!(split_steps(1, 0, 5), (0, 1));
    }
}
