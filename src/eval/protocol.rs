//! `motion-studio eval`: one or more checkpoints scored against held-out real clips,
//! with the real train-vs-test floor beside them.
//!
//! Real clips: every window of the model's training length (every [`STRIDE`] frames)
//! of the test split, per class, at most `samples` of them; each model generates as
//! many clips of that class (one-hot), so every per-class comparison has equal set
//! sizes, as the MMD estimate wants. The floor compares the same number of train
//! windows with the test windows. FID, accuracy, diversity and multimodality come
//! from a recogniser trained on the train split, over `repeats` draws. Then 10-second
//! clips of each class, second by second (`long`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::candidate::{self, Candidate};
use super::composition::{self, PartRecognisers};
use super::long::{self, LONG_CLIPS, LongReference};
use super::plot::{self, Band};
use super::real::{class_windows, subset};
use super::recogniser::{Recogniser, RecogniserConfig};
use super::report::{FloorScores, Interval, ModelScores, Report};
use super::scoring::{ClassMmd, FeatureScores, TestSet, accuracy, class_accuracy, mean, pooled};
use crate::checkpoint::DataInfo;
use crate::dataset::{DataConfig, Dataset, Split};
use crate::rng::{SeededRng, seeded_rng};
use crate::sample::CLIP_FPS;
use crate::train::TrainingSet;

/// Frames between the starts of two real windows.
pub const STRIDE: usize = 4;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    /// The model first, then baselines.
    pub models: Vec<PathBuf>,
    pub data: PathBuf,
    /// The take held out for test in flat take folders; `None`: the one the model's
    /// run held out (`005` for checkpoints that predate the record). Split folders
    /// ignore it.
    pub test_take: Option<String>,
    pub out: PathBuf,
    /// At most this many clips per class.
    pub samples: usize,
    pub seed: u64,
    pub repeats: usize,
    pub recogniser_steps: usize,
}

/// Per class: the real test windows, as many train windows, and all train windows.
struct RealSets {
    test: Vec<Vec<f32>>,
    train: Vec<Vec<f32>>,
    train_pool: Vec<Vec<f32>>,
}

/// What every row is scored against.
struct Context<'a> {
    request: &'a EvalRequest,
    real: RealSets,
    /// Test windows per class (each model generates as many).
    counts: Vec<usize>,
    frames: usize,
    dim: usize,
    recogniser: Recogniser,
    test: TestSet,
    class_names: &'a [String],
    long: LongReference,
    parts: Option<PartRecognisers>,
}

impl Context<'_> {
    fn per_clip(&self) -> usize {
        self.frames * self.dim
    }

    fn repeats(&self) -> usize {
        self.request.repeats.max(1)
    }
}

/// How `run` reads the data set for a model trained with `info`: at the model's rate,
/// holding out the request's take, else the one the model's run held out.
pub fn data_config(request: &EvalRequest, info: &DataInfo) -> DataConfig {
    DataConfig {
        fps: info.fps,
        test_take: (request.test_take.clone())
            .or_else(|| info.test_take.clone())
            .unwrap_or_else(|| DataConfig::default().test_take),
        ..DataConfig::default()
    }
}

/// Runs the evaluation and writes `report.json`, `report.md` and the plots to `out`.
pub fn run(request: &EvalRequest, progress: &mut dyn FnMut(&str)) -> Result<Report, String> {
    if request.samples < 2 {
        return Err(format!(
            "samples per class must be at least 2 (the MMD compares sets), got {}",
            request.samples
        ));
    }
    let (candidates, info, frames) = candidate::load(&request.models)?;
    let config = data_config(request, &info);
    let ds = Dataset::load(&request.data, &config).map_err(|e| e.to_string())?;
    if ds.classes != info.class_names || ds.dim() != info.dim {
        return Err(format!(
            "{} holds classes {:?} ({} features), the model was trained on {:?} ({} features)",
            request.data.display(),
            ds.classes,
            ds.dim(),
            info.class_names,
            info.dim
        ));
    }
    let (classes, dim) = (ds.classes.len(), ds.dim());
    let per_clip = frames * dim;
    let mut rng = seeded_rng(request.seed);

    let real = real_sets(&ds, &info, frames, request.samples, &mut rng);
    let counts: Vec<usize> = real.test.iter().map(|s| s.len() / per_clip).collect();
    if counts.iter().all(|&n| n < 2) {
        return Err(format!(
            "{}: the test split has fewer than 2 clips per class",
            request.data.display()
        ));
    }
    progress(&format!(
        "{} real test windows of {frames} frames over {classes} classes",
        counts.iter().sum::<usize>()
    ));
    // Before the minutes of work below: an --out that cannot be made fails now.
    std::fs::create_dir_all(&request.out)
        .map_err(|err| format!("{}: {err}", request.out.display()))?;

    let set = TrainingSet::from_dataset(&ds, frames).map_err(|e| e.to_string())?;
    let recogniser_config = RecogniserConfig {
        steps: request.recogniser_steps,
        window: frames,
        seed: request.seed,
        ..RecogniserConfig::default()
    };
    let recogniser = Recogniser::train(&set, &recogniser_config, &mut |step, loss| {
        progress(&format!(
            "recogniser step {step}/{}: loss {loss:.3}",
            request.recogniser_steps
        ))
    });

    let (clips, labels) = pooled(&real.test, per_clip);
    let recognition = recogniser.recognise(&clips, frames, dim);
    // Long clips are measured at the rate users play and export them, against real
    // clips at that rate.
    let at_clip_rate = DataConfig {
        fps: CLIP_FPS,
        ..config.clone()
    };
    let clip_rate_ds = Dataset::load(&request.data, &at_clip_rate).map_err(|e| e.to_string())?;
    let (long, real_long) = LongReference::new(&clip_rate_ds);
    // Recognisers of the legs and of the arms, for models that mix by body part.
    let parts = if candidates.iter().any(|c| c.sampler.model.rotations) {
        progress("part recognisers (legs, arms)");
        PartRecognisers::train(&set, &recogniser_config)
    } else {
        None
    };
    let ctx = Context {
        request,
        real,
        counts,
        frames,
        dim,
        recogniser,
        test: TestSet {
            clips,
            labels,
            recognition,
        },
        class_names: &ds.classes,
        long,
        parts,
    };

    let floor = score_floor(&ctx)?;
    progress(&format!(
        "real floor: MMD_avg {:.3}, MMD_seq {:.3}, FID {:.2}, recogniser accuracy {:.3}",
        floor.mmd_avg, floor.mmd_seq, floor.fid, floor.accuracy
    ));
    let mut models = BTreeMap::new();
    for cand in &candidates {
        let scores = score_model(cand, &ctx)?;
        progress(&format!(
            "{}: MMD_avg {:.3}, MMD_seq {:.3}, FID {:.2}, accuracy {:.3}",
            cand.name, scores.mmd_avg, scores.mmd_seq, scores.fid, scores.accuracy
        ));
        models.insert(cand.name.clone(), scores);
    }
    let report = Report {
        classes: ds.classes.clone(),
        data: request.data.display().to_string(),
        fps: info.fps,
        frames,
        seed: request.seed,
        repeats: ctx.repeats(),
        recogniser_steps: request.recogniser_steps,
        real_floor: floor,
        real_long,
        models,
        model_order: candidates.iter().map(|c| c.name.clone()).collect(),
    };
    let json = serde_json::to_string_pretty(&report).map_err(|err| err.to_string())?;
    write(&request.out.join("report.json"), json.as_bytes())?;
    write(&request.out.join("report.md"), report.markdown().as_bytes())?;
    Ok(report)
}

/// Real train windows scored as a model would be: the best a model can do. Their
/// diversity and multimodality are those of the real test clips.
fn score_floor(ctx: &Context) -> Result<FloorScores, String> {
    let test = &ctx.test;
    let classes = ctx.counts.len();
    let predicted = test.recognition.predictions(classes);
    let mmd = ClassMmd::of(
        &ctx.real.train,
        &ctx.real.test,
        &ctx.counts,
        ctx.frames,
        ctx.dim,
    )?;
    let mut scores = FeatureScores::default();
    for r in 0..ctx.repeats() {
        let mut rr = seeded_rng(ctx.request.seed ^ (0x5eed_0000 + r as u64));
        let draw: Vec<Vec<f32>> = (0..classes)
            .map(|c| {
                subset(
                    &ctx.real.train_pool[c],
                    ctx.per_clip(),
                    ctx.counts[c],
                    &mut rr,
                )
            })
            .collect();
        let (train_all, _) = pooled(&draw, ctx.per_clip());
        let train = ctx.recogniser.recognise(&train_all, ctx.frames, ctx.dim);
        let variety = (test.recognition.features.as_slice(), test.labels.as_slice());
        scores.push(&train.features, &test.recognition, variety, &mut rr)?;
    }
    let (mmd_avg, mmd_seq) = mmd.means();
    Ok(FloorScores {
        mmd_avg,
        mmd_seq,
        fid: mean(&scores.fid),
        fid_interval: scores.fid_interval(),
        accuracy: accuracy(&predicted, &test.labels),
        diversity: Interval::of(&scores.diversity),
        multimodality: Interval::of(&scores.multimodality),
        per_class: mmd.table(
            ctx.class_names,
            &ctx.counts,
            |c| class_accuracy(&predicted, &test.labels, c),
            |_| None,
        ),
    })
}

/// One model: `repeats` sets of generated clips, as many per class as the test split
/// has, read by the recogniser; MMD, the per-class table, C's accuracy and the
/// diversity plot from the first set; then the 50/50 mixes.
fn score_model(cand: &Candidate, ctx: &Context) -> Result<ModelScores, String> {
    let (classes, frames) = (ctx.counts.len(), ctx.frames);
    let test = &ctx.test;
    let seed = ctx.request.seed;
    let own_real = (cand.classify(&test.clips, frames)).map(|own| accuracy(&own, &test.labels));
    let mut scores = FeatureScores::default();
    let mut accuracies = Vec::new();
    let mut first = None;
    for r in 0..ctx.repeats() {
        let generated = cand.generate(&ctx.counts, frames, seed + r as u64)?;
        let (all, labels) = pooled(&generated, ctx.per_clip());
        let rec = ctx.recogniser.recognise(&all, frames, ctx.dim);
        let predicted = rec.predictions(classes);
        let mut rr = seeded_rng(seed ^ (0xd1e5_0000 + r as u64));
        accuracies.push(accuracy(&predicted, &labels));
        scores.push(
            &rec.features,
            &test.recognition,
            (&rec.features, &labels),
            &mut rr,
        )?;
        if r == 0 {
            first = Some((generated, all, labels, predicted));
        }
    }
    // Once, on the first set: MMD, the per-class table, C on generated clips, the plot.
    let (generated, all, labels, predicted) = first.expect("at least one repeat");
    let own = cand.classify(&all, frames);
    let mmd = ClassMmd::of(&generated, &ctx.real.test, &ctx.counts, frames, ctx.dim)?;
    let per_class = mmd.table(
        ctx.class_names,
        &ctx.counts,
        |c| class_accuracy(&predicted, &labels, c),
        |c| own.as_ref().map(|own| class_accuracy(own, &labels, c)),
    );
    let bands: Vec<Band> = (mmd.rows.iter())
        .map(|&(c, _, _)| Band {
            class: ctx.class_names[c].clone(),
            real: ctx.real.test[c].clone(),
            generated: generated[c].clone(),
        })
        .collect();
    let png = plot::diversity_over_time(&bands, frames, ctx.dim);
    let path = ctx.request.out.join(format!("diversity_{}.png", cand.name));
    write(
        &path,
        &png.map_err(|err| format!("{}: {err}", path.display()))?,
    )?;

    let mixes = cand.mixes(&ctx.recogniser, frames, seed, ctx.class_names)?;
    let long = long::score(
        &cand.sampler,
        &ctx.long,
        &ctx.real.test,
        &ctx.counts,
        frames,
        LONG_CLIPS,
        seed,
    )?;
    let composition = match &ctx.parts {
        Some(parts) => composition::score(&cand.sampler, parts, frames, seed)?,
        None => None,
    };
    let timelines = if !cand.sampler.follows_timelines() {
        None
    } else {
        let t = composition::timelines(&cand.sampler, &ctx.recogniser, &ctx.long, frames, seed);
        Some(t?)
    };
    let mix_min = mean(&mixes.iter().map(|m| m.p_a.min(m.p_b)).collect::<Vec<_>>());
    let (mmd_avg, mmd_seq) = mmd.means();
    Ok(ModelScores {
        checkpoint: cand.path.display().to_string(),
        mmd_avg,
        mmd_seq,
        fid: mean(&scores.fid),
        fid_interval: scores.fid_interval(),
        accuracy: mean(&accuracies),
        accuracy_interval: Interval::of(&accuracies),
        diversity: mean(&scores.diversity),
        diversity_interval: Interval::of(&scores.diversity),
        multimodality: mean(&scores.multimodality),
        multimodality_interval: Interval::of(&scores.multimodality),
        classifier_accuracy_real: own_real,
        classifier_accuracy_generated: own.as_ref().map(|own| accuracy(own, &labels)),
        per_class,
        mixes,
        mix_min_probability: mix_min,
        long,
        composition,
        timelines,
    })
}

fn real_sets(
    ds: &Dataset,
    info: &DataInfo,
    frames: usize,
    samples: usize,
    rng: &mut SeededRng,
) -> RealSets {
    let per_clip = frames * ds.dim();
    let mut test = Vec::new();
    let mut train = Vec::new();
    let all_test = class_windows(ds, Split::Test, frames, STRIDE, info);
    let train_pool = class_windows(ds, Split::Train, frames, STRIDE, info);
    for (class_test, class_train) in all_test.iter().zip(&train_pool) {
        let n = (class_test.len() / per_clip).min(samples);
        let t = subset(class_test, per_clip, n, rng);
        train.push(subset(class_train, per_clip, n, rng));
        test.push(t);
    }
    RealSets {
        test,
        train,
        train_pool,
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    crate::fs::write_atomic(path, bytes).map_err(|err| err.to_string())
}
