//! `motion-studio eval`: one or more checkpoints scored against held-out real clips,
//! with the real train-vs-test floor beside them.
//!
//! Real clips: every window of the model's training length (every [`STRIDE`] frames)
//! of the test split, per class, at most `samples` of them; each model generates as
//! many clips of that class (one-hot), so every per-class comparison has equal set
//! sizes, as the MMD estimate wants. The floor compares the same number of train
//! windows with the test windows. FID, accuracy, diversity and multimodality come
//! from a recogniser trained on the train split, over `repeats` draws.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::prelude::*;

use super::plot::{self, Band};
use super::real::{class_windows, subset};
use super::recogniser::{Recogniser, RecogniserConfig};
use super::report::{ClassScores, FloorScores, Interval, MixScore, ModelScores, Report};
use super::{fid, mmd, stats};
use crate::dataset::{DataConfig, Dataset, Split};
use crate::device::inference_device;
use crate::model::Classifier;
use crate::sample::{SampleRequest, Sampler};
use crate::train::checkpoint::{Checkpoint, DataInfo};
use crate::train::data::seeded_rng;
use crate::train::session::training_set;

/// Frames between the starts of two real windows.
pub const STRIDE: usize = 4;
/// Clips per 50/50 mix.
const MIX_CLIPS: usize = 20;
/// Pairs for diversity, and same-class pairs per class for multimodality.
const DIVERSITY_PAIRS: usize = 200;
const MULTIMODALITY_PAIRS: usize = 20;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    /// The model first, then baselines.
    pub models: Vec<PathBuf>,
    pub data: PathBuf,
    pub out: PathBuf,
    /// At most this many clips per class.
    pub samples: usize,
    pub seed: u64,
    pub repeats: usize,
    pub recogniser_steps: usize,
}

/// One model to score.
struct Candidate {
    name: String,
    path: PathBuf,
    sampler: Sampler,
    classifier: Classifier,
}

/// Per class: the real test windows, as many train windows, and all train windows.
struct RealSets {
    test: Vec<Vec<f32>>,
    train: Vec<Vec<f32>>,
    train_pool: Vec<Vec<f32>>,
}

fn names_of(paths: &[PathBuf]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for p in paths {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        let mut name = stem.clone();
        let mut k = 2;
        while names.contains(&name) {
            name = format!("{stem}-{k}");
            k += 1;
        }
        names.push(name);
    }
    names
}

fn load_candidates(paths: &[PathBuf]) -> Result<(Vec<Candidate>, DataInfo, usize), String> {
    let device = inference_device();
    let mut out: Vec<Candidate> = Vec::new();
    let mut first: Option<(DataInfo, usize, PathBuf)> = None;
    for (path, name) in paths.iter().zip(names_of(paths)) {
        let ckpt = Checkpoint::read(path).map_err(|e| e.to_string())?;
        let info = ckpt.header.data.clone();
        match &first {
            None => first = Some((info.clone(), ckpt.header.train.window, path.clone())),
            Some((f, _, fp)) => {
                if f.class_names != info.class_names || f.dim != info.dim || f.fps != info.fps {
                    return Err(format!(
                        "{} and {} were trained on different data (classes, features or fps differ); \
                         evaluate them separately",
                        fp.display(),
                        path.display()
                    ));
                }
            }
        }
        let nets = ckpt.networks(&device).map_err(|e| e.to_string())?;
        let sampler = Sampler::from_generator(nets.generator, ckpt.header.model.clone(), info);
        out.push(Candidate {
            name,
            path: path.clone(),
            sampler,
            classifier: nets.classifier,
        });
    }
    let (info, window, _) = first.ok_or("no model to evaluate")?;
    Ok((out, info, window))
}

/// Logits of the model's own classifier on normalised clips, in batches.
fn classify(c: &Classifier, clips: &[f32], frames: usize, dim: usize) -> Vec<usize> {
    let device = inference_device();
    let mut out = Vec::new();
    for chunk in clips.chunks(256 * frames * dim) {
        let n = chunk.len() / (frames * dim);
        let x = Tensor::<3>::from_data(TensorData::new(chunk.to_vec(), [n, frames, dim]), &device);
        let picks = c.forward(x).argmax(1).into_data();
        out.extend(picks.iter::<i64>().map(|k| k as usize));
    }
    out
}

fn accuracy(predicted: &[usize], labels: &[usize]) -> f64 {
    let hits = predicted.iter().zip(labels).filter(|(p, l)| p == l).count();
    hits as f64 / labels.len().max(1) as f64
}

/// The accuracy on the clips labelled `class` alone.
fn class_accuracy(predicted: &[usize], labels: &[usize], class: usize) -> f64 {
    let (mut hits, mut n) = (0usize, 0usize);
    for (p, l) in predicted.iter().zip(labels).filter(|(_, l)| **l == class) {
        n += 1;
        hits += usize::from(p == l);
    }
    hits as f64 / n.max(1) as f64
}

/// The real test clips every model is compared with, pooled over classes.
struct TestSet<'a> {
    /// Normalised clips, class-major.
    clips: &'a [f32],
    labels: &'a [usize],
    /// The recogniser's features of `clips`.
    features: &'a [f32],
}

/// Class-major concatenation and labels.
fn pooled(sets: &[Vec<f32>], per_clip: usize) -> (Vec<f32>, Vec<usize>) {
    let mut all = Vec::new();
    let mut labels = Vec::new();
    for (c, s) in sets.iter().enumerate() {
        all.extend_from_slice(s);
        labels.extend(std::iter::repeat_n(c, s.len() / per_clip));
    }
    (all, labels)
}

/// Generates `counts[c]` one-hot clips of each class c (seeds derived from `seed`).
fn generate(
    sampler: &Sampler,
    counts: &[usize],
    frames: usize,
    seed: u64,
) -> Result<Vec<Vec<f32>>, String> {
    let classes = counts.len();
    let mut per_class = Vec::with_capacity(classes);
    for (c, &n) in counts.iter().enumerate() {
        let mut mix = vec![0.0f32; classes];
        mix[c] = 1.0;
        let requests: Vec<SampleRequest> = (0..n)
            .map(|i| SampleRequest {
                mix: mix.clone(),
                seed: seed
                    .wrapping_mul(1_000_003)
                    .wrapping_add((c * 100_000 + i) as u64),
            })
            .collect();
        let mut clips = Vec::new();
        for chunk in requests.chunks(256) {
            for out in sampler
                .sample_batch_normalised(chunk, frames)
                .map_err(|e| e.to_string())?
            {
                clips.extend(out.features);
            }
        }
        per_class.push(clips);
    }
    Ok(per_class)
}

fn e<T>(r: Result<T, super::EvalError>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

/// Runs the evaluation and writes `report.json`, `report.md` and the plots to `out`.
pub fn run(request: &EvalRequest, progress: &mut dyn FnMut(&str)) -> Result<Report, String> {
    if request.samples < 2 {
        return Err(format!(
            "samples per class must be at least 2 (the MMD compares sets), got {}",
            request.samples
        ));
    }
    let (candidates, info, frames) = load_candidates(&request.models)?;
    let config = DataConfig {
        fps: info.fps,
        ..DataConfig::default()
    };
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

    let set = training_set(&ds, frames).map_err(|e| e.to_string())?;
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

    let (test_all, test_labels) = pooled(&real.test, per_clip);
    let test_rec = recogniser.recognise(&test_all, frames, dim);
    let fdim = test_rec.feature_dim;
    let test_pred = test_rec.predictions(classes);

    // The floor.
    let mut floor_class = BTreeMap::new();
    let (mut floor_avg, mut floor_seq) = (Vec::new(), Vec::new());
    for (c, &count) in counts.iter().enumerate() {
        if count < 2 {
            continue;
        }
        let avg = e(mmd::mmd_avg(&real.train[c], &real.test[c], frames, dim))?;
        let seq = e(mmd::mmd_seq(&real.train[c], &real.test[c], frames, dim))?;
        floor_avg.push(avg);
        floor_seq.push(seq);
        let class_acc = class_accuracy(&test_pred, &test_labels, c);
        floor_class.insert(
            ds.classes[c].clone(),
            ClassScores {
                clips: count,
                mmd_avg: avg,
                mmd_seq: seq,
                recogniser_accuracy: class_acc,
                classifier_accuracy: None,
            },
        );
    }
    let (mut fids, mut divs, mut mms) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..request.repeats.max(1) {
        let mut rr = seeded_rng(request.seed ^ (0x5eed_0000 + r as u64));
        let train_draw: Vec<Vec<f32>> = (0..classes)
            .map(|c| subset(&real.train_pool[c], per_clip, counts[c], &mut rr))
            .collect();
        let (train_all, _) = pooled(&train_draw, per_clip);
        let train_rec = recogniser.recognise(&train_all, frames, dim);
        fids.push(e(fid::fid(&train_rec.features, &test_rec.features, fdim))?);
        divs.push(e(stats::diversity(
            &test_rec.features,
            fdim,
            DIVERSITY_PAIRS,
            &mut rr,
        ))?);
        mms.push(e(stats::multimodality(
            &test_rec.features,
            &test_labels,
            fdim,
            MULTIMODALITY_PAIRS,
            &mut rr,
        ))?);
    }
    let floor = FloorScores {
        mmd_avg: mean(&floor_avg),
        mmd_seq: mean(&floor_seq),
        fid: mean(&fids),
        fid_interval: Interval::of(&fids),
        accuracy: accuracy(&test_pred, &test_labels),
        diversity: Interval::of(&divs),
        multimodality: Interval::of(&mms),
        per_class: floor_class,
    };
    progress(&format!(
        "real floor: MMD_avg {:.3}, MMD_seq {:.3}, FID {:.2}, recogniser accuracy {:.3}",
        floor.mmd_avg, floor.mmd_seq, floor.fid, floor.accuracy
    ));

    let mut models = BTreeMap::new();
    for cand in &candidates {
        let scores = score_model(
            cand,
            request,
            &real,
            &counts,
            frames,
            &recogniser,
            &TestSet {
                clips: &test_all,
                labels: &test_labels,
                features: &test_rec.features,
            },
            &ds.classes,
        )?;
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
        repeats: request.repeats.max(1),
        recogniser_steps: request.recogniser_steps,
        real_floor: floor,
        models,
        model_order: candidates.iter().map(|c| c.name.clone()).collect(),
    };
    let json = serde_json::to_string_pretty(&report).map_err(|err| err.to_string())?;
    write(&request.out.join("report.json"), json.as_bytes())?;
    write(&request.out.join("report.md"), report.markdown().as_bytes())?;
    Ok(report)
}

fn real_sets(
    ds: &Dataset,
    info: &DataInfo,
    frames: usize,
    samples: usize,
    rng: &mut crate::train::TrainRng,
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

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    crate::error::write_atomic(path, bytes).map_err(|err| err.to_string())
}

#[allow(clippy::too_many_arguments)]
fn score_model(
    cand: &Candidate,
    request: &EvalRequest,
    real: &RealSets,
    counts: &[usize],
    frames: usize,
    recogniser: &Recogniser,
    test: &TestSet,
    class_names: &[String],
) -> Result<ModelScores, String> {
    let classes = counts.len();
    let dim = cand.sampler.model.pose_dim;
    let per_clip = frames * dim;
    let own_real = accuracy(
        &classify(&cand.classifier, test.clips, frames, dim),
        test.labels,
    );
    let mut per_class = BTreeMap::new();
    let (mut avgs, mut seqs) = (Vec::new(), Vec::new());
    let (mut fids, mut accs, mut divs, mut mms) = (vec![], vec![], vec![], vec![]);
    let mut own_generated = 0.0;
    for r in 0..request.repeats.max(1) {
        let generated = generate(&cand.sampler, counts, frames, request.seed + r as u64)?;
        let (all, labels) = pooled(&generated, per_clip);
        let rec = recogniser.recognise(&all, frames, dim);
        let pred = rec.predictions(classes);
        let mut rr = seeded_rng(request.seed ^ (0xd1e5_0000 + r as u64));
        fids.push(e(fid::fid(&rec.features, test.features, rec.feature_dim))?);
        accs.push(accuracy(&pred, &labels));
        divs.push(e(stats::diversity(
            &rec.features,
            rec.feature_dim,
            DIVERSITY_PAIRS,
            &mut rr,
        ))?);
        mms.push(e(stats::multimodality(
            &rec.features,
            &labels,
            rec.feature_dim,
            MULTIMODALITY_PAIRS,
            &mut rr,
        ))?);
        if r > 0 {
            continue;
        }
        // Once: MMD, per-class figures, C on generated clips, the diversity plot.
        let own = classify(&cand.classifier, &all, frames, dim);
        own_generated = accuracy(&own, &labels);
        let mut bands = Vec::new();
        for c in 0..classes {
            if counts[c] < 2 {
                continue;
            }
            let avg = e(mmd::mmd_avg(&generated[c], &real.test[c], frames, dim))?;
            let seq = e(mmd::mmd_seq(&generated[c], &real.test[c], frames, dim))?;
            avgs.push(avg);
            seqs.push(seq);
            per_class.insert(
                class_names[c].clone(),
                ClassScores {
                    clips: counts[c],
                    mmd_avg: avg,
                    mmd_seq: seq,
                    recogniser_accuracy: class_accuracy(&pred, &labels, c),
                    classifier_accuracy: Some(class_accuracy(&own, &labels, c)),
                },
            );
            bands.push(Band {
                class: class_names[c].clone(),
                real: real.test[c].clone(),
                generated: generated[c].clone(),
            });
        }
        let png = plot::diversity_over_time(&bands, frames, dim);
        let path = request.out.join(format!("diversity_{}.png", cand.name));
        write(
            &path,
            &png.map_err(|err| format!("{}: {err}", path.display()))?,
        )?;
    }
    let mixes = mix_check(cand, recogniser, frames, request.seed, class_names)?;
    let mix_min = mean(&mixes.iter().map(|m| m.p_a.min(m.p_b)).collect::<Vec<_>>());
    Ok(ModelScores {
        checkpoint: cand.path.display().to_string(),
        mmd_avg: mean(&avgs),
        mmd_seq: mean(&seqs),
        fid: mean(&fids),
        fid_interval: Interval::of(&fids),
        accuracy: mean(&accs),
        accuracy_interval: Interval::of(&accs),
        diversity: mean(&divs),
        diversity_interval: Interval::of(&divs),
        multimodality: mean(&mms),
        multimodality_interval: Interval::of(&mms),
        classifier_accuracy_real: own_real,
        classifier_accuracy_generated: own_generated,
        per_class,
        mixes,
        mix_min_probability: mix_min,
    })
}

/// Every pair of classes mixed 50/50: the recogniser's mean probability of each.
fn mix_check(
    cand: &Candidate,
    recogniser: &Recogniser,
    frames: usize,
    seed: u64,
    class_names: &[String],
) -> Result<Vec<MixScore>, String> {
    let classes = class_names.len();
    let dim = cand.sampler.model.pose_dim;
    let mut out = Vec::new();
    for a in 0..classes {
        for b in a + 1..classes {
            let mut mix = vec![0.0f32; classes];
            mix[a] = 0.5;
            mix[b] = 0.5;
            let requests: Vec<SampleRequest> = (0..MIX_CLIPS)
                .map(|i| SampleRequest {
                    mix: mix.clone(),
                    seed: seed.wrapping_add(((a * classes + b) * MIX_CLIPS + i) as u64),
                })
                .collect();
            let clips: Vec<f32> = cand
                .sampler
                .sample_batch_normalised(&requests, frames)
                .map_err(|err| err.to_string())?
                .into_iter()
                .flat_map(|o| o.features)
                .collect();
            let rec = recogniser.recognise(&clips, frames, dim);
            let p = |k: usize| {
                rec.probabilities
                    .chunks(classes)
                    .map(|row| row[k] as f64)
                    .sum::<f64>()
                    / MIX_CLIPS as f64
            };
            out.push(MixScore {
                a: class_names[a].clone(),
                b: class_names[b].clone(),
                p_a: p(a),
                p_b: p(b),
            });
        }
    }
    Ok(out)
}
