//! What `eval` measured, as `report.json` and as the tables of `report.md`.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

/// A mean over repeats with its 95% half-width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    pub mean: f64,
    pub ci95: f64,
}

impl Interval {
    pub fn of(values: &[f64]) -> Self {
        let (mean, ci95) = super::stats::mean_ci95(values);
        Self { mean, ci95 }
    }
}

/// Per-class figures of one model (or of real data for the floor).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassScores {
    /// Clips compared (real test windows, and as many generated clips).
    pub clips: usize,
    pub mmd_avg: f64,
    pub mmd_seq: f64,
    /// The recogniser's accuracy on this class's clips.
    pub recogniser_accuracy: f64,
    /// The jointly trained classifier C's accuracy on this class's clips (none for
    /// the floor: real data have no C of their own).
    pub classifier_accuracy: Option<f64>,
}

/// The same metrics between real train and real test clips: the best a model can do.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FloorScores {
    pub mmd_avg: f64,
    pub mmd_seq: f64,
    /// FID of real train vs real test features (mean over repeats).
    pub fid: f64,
    pub fid_interval: Interval,
    /// The recogniser's accuracy on real test clips.
    pub accuracy: f64,
    /// Of real test features.
    pub diversity: Interval,
    pub multimodality: Interval,
    pub per_class: BTreeMap<String, ClassScores>,
}

/// 10-second clips of every class, second by second (see `eval::long`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LongScores {
    /// Generated clips per class.
    pub clips_per_class: usize,
    /// Frames per clip (10 s at `sample::CLIP_FPS`, the rate users play clips at).
    pub frames: usize,
    /// Per second: root-relative joint acceleration of generated clips over that of
    /// real test clips of the class, mean over classes (1 is real's).
    pub acceleration_ratio: Vec<f64>,
    /// Per second: root-relative joint speed, the same way.
    pub speed_ratio: Vec<f64>,
    /// Bone-length coefficient of variation over frames, mean over bones and clips.
    pub bone_length_cv: f64,
    /// The share of frames and hinge joints (elbows, knees, ...) bent outside the
    /// range real train clips bend them (`eval::long::AngleRange`).
    pub joint_angles_outside: f64,
    /// MMD_seq of training-length windows cut from seconds 5-10 against the real test
    /// windows of Table 1, mean over classes.
    pub mmd_seq_late: f64,
    /// The two ratios above class by class, in the report's class order (`None` for a
    /// class with no real test clip): the mean over classes hides classes on both
    /// sides of real.
    pub per_class: Vec<Option<ClassLongScores>>,
}

/// One class's long clips, second by second.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassLongScores {
    /// Per second: acceleration over that of the class's real test clips.
    pub acceleration_ratio: Vec<f64>,
    /// Per second: joint speed, the same way.
    pub speed_ratio: Vec<f64>,
}

/// The same figures for real clips.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RealLongScores {
    /// Bone-length CV of real test clips.
    pub bone_length_cv: f64,
    /// Real test clips' share of hinge-frames outside the train clips' range.
    pub joint_angles_outside: f64,
    /// Per second: real train clips that last that long, over real test clips (none
    /// where no train clip of any class lasts that long).
    pub train_acceleration_ratio: Vec<Option<f64>>,
    pub train_speed_ratio: Vec<Option<f64>>,
    /// Longest real clip, seconds.
    pub longest_clip_seconds: f64,
    /// Per class: the shortest and longest real test clip, in seconds (`None` without
    /// any). A class whose real clips end in a few seconds (one gesture) is compared
    /// in the later seconds with motion that real clips no longer have.
    pub class_clip_seconds: Vec<Option<(f64, f64)>>,
}

/// 50/50 mixes of two classes: the recogniser's average probability of each.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MixScore {
    pub a: String,
    pub b: String,
    pub p_a: f64,
    pub p_b: f64,
}

/// Everything measured of one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelScores {
    pub checkpoint: String,
    pub mmd_avg: f64,
    pub mmd_seq: f64,
    /// FID of generated vs real test features (mean over repeats).
    pub fid: f64,
    pub fid_interval: Interval,
    /// The recogniser's accuracy on generated clips (mean over repeats).
    pub accuracy: f64,
    pub accuracy_interval: Interval,
    pub diversity: f64,
    pub diversity_interval: Interval,
    pub multimodality: f64,
    pub multimodality_interval: Interval,
    /// Table 2: the model's own classifier C on real test clips and on generated clips
    /// (none for the ACTOR baseline, which trains no classifier).
    pub classifier_accuracy_real: Option<f64>,
    pub classifier_accuracy_generated: Option<f64>,
    pub per_class: BTreeMap<String, ClassScores>,
    pub mixes: Vec<MixScore>,
    /// Mean over the mixes of the smaller of the two probabilities.
    pub mix_min_probability: f64,
    /// 10-second clips.
    pub long: LongScores,
    /// Legs of one class with the arms of another (models of joint rotations only).
    pub composition: Option<CompositionScores>,
    /// Timelines A -> B -> A (latent models).
    pub timelines: Option<TimelineScores>,
}

/// Timelines A -> B -> A of every ordered pair (see `eval::composition::timelines`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimelineScores {
    /// The whole-body recogniser reading each segment's class, away from the switches.
    pub segment_accuracy: f64,
    /// The same recogniser on pure generated clips (`PURE_CLIPS` a class, their first
    /// window).
    pub pure_accuracy: f64,
    /// The same recogniser on the segments after a switch (the second and third).
    pub switched_accuracy: f64,
    /// ... and on the same windows of the same seeds' clips of each such segment's
    /// class alone (no switch).
    pub alone_accuracy: f64,
    /// The peak acceleration in the second around a switch, mean over switches, over
    /// real test clips' 99th percentile of per-frame acceleration.
    pub switch_peak_over_p99: f64,
    /// The largest such peak over the same percentile.
    pub worst_switch_peak_over_p99: f64,
    /// The same peak in the same seconds of clips of the first key's class alone (same
    /// seeds, no switch), mean over switches, over the same percentile: how much of a
    /// switch's peak the model's motion has without one.
    pub no_switch_peak_over_p99: f64,
    /// That percentile, m/s^2.
    pub real_acceleration_p99: f64,
}

/// Composed clips (see `eval::composition`): accuracies of the part recognisers,
/// each averaged over the ordered pairs of classes (A, B) whose clips have the legs of
/// A and the arms of B.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompositionScores {
    pub clips_per_pair: usize,
    /// Pure generated clips of each class, which each pair's ratio is taken against.
    pub pure_clips_per_class: usize,
    /// The legs recogniser, reading A.
    pub legs: PartScores,
    /// The arms recogniser (arm joints relative to the root, as every feature is),
    /// reading B.
    pub arms: PartScores,
    /// The arms recogniser on arm joints relative to the chest joint they hang from
    /// and turned to the hips' facing, so the body's heading does not move them,
    /// reading B. The chest's pitch still does: the joint sets drop the clavicles, so
    /// the chest joint sits below the point the arms hang from.
    pub arms_attached: PartScores,
    /// The arms recogniser on each arm's joints below its shoulder, relative to the
    /// shoulder and turned to the hips' facing: the arms' own motion, wherever the
    /// torso carries them, reading B.
    pub arms_from_shoulders: PartScores,
}

/// What one part recogniser reads, mean over classes or pairs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartScores {
    /// On pure generated clips, reading their class.
    pub pure: f64,
    /// On composed clips, reading its part's class.
    pub composed: f64,
    /// The same on the paper's soft 50/50 mix of A and B.
    pub soft_mix: f64,
    /// Composed accuracy over the pure accuracy of the class, averaged over pairs.
    pub ratio: f64,
    /// `pure` class by class, in the report's class order.
    pub pure_by_class: Vec<f64>,
    /// `composed` class by class: the mean over the pairs whose part follows the class.
    pub composed_by_class: Vec<f64>,
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub classes: Vec<String>,
    pub data: String,
    pub fps: f32,
    /// Frames per compared clip.
    pub frames: usize,
    pub seed: u64,
    pub repeats: usize,
    pub recogniser_steps: usize,
    pub real_floor: FloorScores,
    /// Real clips' long-clip figures.
    pub real_long: RealLongScores,
    /// Model name (its file stem) -> scores; the first `--model` is `model_order[0]`.
    pub models: BTreeMap<String, ModelScores>,
    /// Names in the order given on the command line.
    pub model_order: Vec<String>,
}

fn f(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

fn pm(i: &Interval) -> String {
    format!("{} +- {}", f(i.mean), f(i.ci95))
}

impl Report {
    /// `report.md`: the paper's Table 1 (MMD) and Table 2 (accuracy), the field's
    /// table, per-class figures and the mixing check.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let floor = &self.real_floor;
        let _ = writeln!(s, "# Evaluation report\n");
        let _ = writeln!(
            s,
            "Data `{}`: {} classes, clips of {} frames at {} fps, normalised space; seed {}, \
             {} repeats (mean +- 95% interval), recogniser trained {} steps on real train clips.\n",
            self.data,
            self.classes.len(),
            self.frames,
            self.fps,
            self.seed,
            self.repeats,
            self.recogniser_steps
        );
        let _ = writeln!(s, "## Table 1: MMD to real test clips (lower is better)\n");
        let _ = writeln!(s, "| | MMD_avg | MMD_seq | x floor (avg / seq) |");
        let _ = writeln!(s, "|---|---|---|---|");
        let _ = writeln!(
            s,
            "| real train vs test (floor) | {} | {} | 1.00 / 1.00 |",
            f(floor.mmd_avg),
            f(floor.mmd_seq)
        );
        for (name, m) in self.ordered() {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {:.2} / {:.2} |",
                f(m.mmd_avg),
                f(m.mmd_seq),
                m.mmd_avg / floor.mmd_avg,
                m.mmd_seq / floor.mmd_seq
            );
        }
        let _ = writeln!(s, "\n## Table 2: classification accuracy\n");
        let _ = writeln!(
            s,
            "| | own C on real test | own C on generated | recogniser on real test | recogniser on generated |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|");
        for (name, m) in self.ordered() {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {} |",
                m.classifier_accuracy_real.map_or("—".into(), f),
                m.classifier_accuracy_generated.map_or("—".into(), f),
                f(floor.accuracy),
                pm(&m.accuracy_interval)
            );
        }
        let _ = writeln!(s, "\n## The field's protocol (recogniser features)\n");
        let _ = writeln!(s, "| | FID | accuracy | diversity | multimodality |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        let _ = writeln!(
            s,
            "| real (train vs test) | {} | {} | {} | {} |",
            pm(&floor.fid_interval),
            f(floor.accuracy),
            pm(&floor.diversity),
            pm(&floor.multimodality)
        );
        for (name, m) in self.ordered() {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {} |",
                pm(&m.fid_interval),
                pm(&m.accuracy_interval),
                pm(&m.diversity_interval),
                pm(&m.multimodality_interval)
            );
        }
        let _ = writeln!(
            s,
            "\n## Per class: MMD_avg / MMD_seq / recogniser accuracy\n"
        );
        let mut header = String::from("| class | clips | floor |");
        let mut rule = String::from("|---|---|---|");
        for name in &self.model_order {
            let _ = write!(header, " {name} |");
            rule.push_str("---|");
        }
        let _ = writeln!(s, "{header}\n{rule}");
        for class in &self.classes {
            let Some(fc) = floor.per_class.get(class) else {
                continue;
            };
            let cell = |c: &ClassScores| {
                format!(
                    "{} / {} / {}",
                    f(c.mmd_avg),
                    f(c.mmd_seq),
                    f(c.recogniser_accuracy)
                )
            };
            let mut row = format!("| {class} | {} | {} |", fc.clips, cell(fc));
            for (_, m) in self.ordered() {
                let c = m.per_class.get(class).map(cell).unwrap_or_default();
                let _ = write!(row, " {c} |");
            }
            let _ = writeln!(s, "{row}");
        }
        let _ = writeln!(
            s,
            "\n## 50/50 mixes: the recogniser's mean probability of each class\n"
        );
        for (name, m) in self.ordered() {
            let both = m
                .mixes
                .iter()
                .filter(|x| x.p_a >= 0.25 && x.p_b >= 0.25)
                .count();
            let _ = writeln!(
                s,
                "- {name}: mean of the smaller probability {}; both classes at 0.25 or more in {both} of {} pairs",
                f(m.mix_min_probability),
                m.mixes.len()
            );
        }
        self.long_table(&mut s);
        self.composition_markdown(&mut s);
        self.timelines_markdown(&mut s);
        s
    }

    /// The long-clip table: what training-length windows cannot show.
    fn long_table(&self, s: &mut String) {
        let real = &self.real_long;
        let seconds = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(
            s,
            "\n## Long clips: 10 seconds, second by second\n\n\
             Clips at {} fps, the rate the studio and exports use, and real clips resampled \
             to it. Root-relative joint acceleration and speed of generated clips over real \
             test clips' of the class (1.00 is real), each second from the first to the \
             tenth; bone-length variation; MMD_seq of windows from seconds 5-10 (at the \
             model's rate) against the real test windows (x the floor of Table 1); the \
             share of frames and hinge joints (elbows, knees, the neck: a joint with one \
             child) bent outside the 0.1st-99.9th percentile of real train clips' angle \
             at that joint (the real row: test clips). Real clips last {:.1} s at most.\n",
            crate::sample::CLIP_FPS,
            real.longest_clip_seconds
        );
        let _ = writeln!(
            s,
            "| | acceleration / real, per second | speed / real, per second | bone-length CV | late MMD_seq (x floor) | joint angles outside real |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|");
        let optional = |v: &[Option<f64>]| {
            v.iter()
                .map(|x| x.map_or("-".to_string(), |x| format!("{x:.2}")))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(
            s,
            "| real train clips | {} | {} | {:.2}% | | {:.2}% |",
            optional(&real.train_acceleration_ratio),
            optional(&real.train_speed_ratio),
            100.0 * real.bone_length_cv,
            100.0 * real.joint_angles_outside
        );
        for (name, m) in self.ordered() {
            let l = &m.long;
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {:.2}% | {} ({:.2}) | {:.2}% |",
                seconds(&l.acceleration_ratio),
                seconds(&l.speed_ratio),
                100.0 * l.bone_length_cv,
                f(l.mmd_seq_late),
                l.mmd_seq_late / self.real_floor.mmd_seq,
                100.0 * l.joint_angles_outside
            );
        }
        self.long_class_table(s);
    }

    /// The first model's long clips class by class.
    fn long_class_table(&self, s: &mut String) {
        let Some((name, m)) = self.ordered().next() else {
            return;
        };
        let _ = writeln!(
            s,
            "\n### {name}, class by class\n\n\
             The same ratios for each class alone (the rows above are their mean), beside \
             how long the class's real test clips last.\n"
        );
        let _ = writeln!(
            s,
            "| class | real clips last | acceleration / real, per second | speed / real, per second |"
        );
        let _ = writeln!(s, "|---|---|---|---|");
        let seconds = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let lasting = self.real_long.class_clip_seconds.iter();
        for ((class, scores), last) in self.classes.iter().zip(&m.long.per_class).zip(lasting) {
            let last = last.map_or("-".to_string(), |(a, b)| format!("{a:.1}-{b:.1} s"));
            let (acc, speed) = scores.as_ref().map_or(("-".into(), "-".into()), |c| {
                (seconds(&c.acceleration_ratio), seconds(&c.speed_ratio))
            });
            let _ = writeln!(s, "| {class} | {last} | {acc} | {speed} |");
        }
    }

    /// The timeline table, for the models that follow keys.
    fn timelines_markdown(&self, s: &mut String) {
        let rows: Vec<_> = (self.ordered())
            .filter_map(|(name, m)| m.timelines.as_ref().map(|t| (name, t)))
            .collect();
        let Some((_, first)) = rows.first() else {
            return;
        };
        let _ = writeln!(
            s,
            "\n## Timelines: A, then B at 4 s, then A at 8 s\n\n\
             One 12-second clip for every ordered pair of classes (`sample --at`, 0.5 s \
             transitions). The recogniser on a window from 1 s after each key, against its \
             accuracy on pure generated clips ({} a class, the first window); the \
             segments after a switch beside the same windows of the same seeds' clips of \
             the key's class alone (the first segment, before any switch, is that clip); \
             the peak acceleration in the second around \
             each switch (at {} fps) over real test clips' 99th percentile ({:.1} m/s^2), and \
             in the same seconds of the same seeds' clips of A alone (no switch).\n",
            super::composition::PURE_CLIPS,
            crate::sample::CLIP_FPS,
            first.real_acceleration_p99
        );
        let _ = writeln!(
            s,
            "| | segments read as their key | pure clips | ratio | after a switch: segments / the same windows, key alone | ratio | switch peak / p99 (mean, worst) | no switch: peak / p99 |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for (name, t) in rows {
            let over = |read: f64, base: f64| if base > 0.0 { read / base } else { 0.0 };
            let _ = writeln!(
                s,
                "| {name} | {:.2} | {:.2} | {:.2} | {:.2} / {:.2} | {:.2} | {:.2}, {:.2} | {:.2} |",
                t.segment_accuracy,
                t.pure_accuracy,
                over(t.segment_accuracy, t.pure_accuracy),
                t.switched_accuracy,
                t.alone_accuracy,
                over(t.switched_accuracy, t.alone_accuracy),
                t.switch_peak_over_p99,
                t.worst_switch_peak_over_p99,
                t.no_switch_peak_over_p99
            );
        }
    }

    /// The composition table, for the models that mix by body part.
    fn composition_markdown(&self, s: &mut String) {
        let rows: Vec<_> = (self.ordered())
            .filter_map(|(name, m)| m.composition.as_ref().map(|c| (name, c)))
            .collect();
        if rows.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "\n## Composition: the legs of A, the arms of B\n\n\
             For every ordered pair of classes, clips whose legs follow A and whose arms \
             follow B (`sample --part`), read by a legs recogniser (for A) and by arms \
             recognisers (for B), each trained on real train clips of its joints alone: \
             the arms' joints relative to the root as every feature is (where the torso \
             of A carries the shoulders counts); relative to the chest joint they hang \
             from, turned to the way the hips face (the chest's pitch in A still moves \
             them: the joint set has no clavicles, so the chest joint sits below the \
             point the arms hang from); and each arm's joints below its shoulder \
             relative to that shoulder, turned the same way (the arms' own motion). \
             Beside them, the same recognisers on pure generated clips of the class and \
             on the soft 50/50 mix of A and B. Ratio: composed over pure, mean over \
             pairs ({} clips a pair, {} pure clips a class).\n",
            rows[0].1.clips_per_pair, rows[0].1.pure_clips_per_class,
        );
        let _ = writeln!(
            s,
            "| | legs: pure / composed / 50-50 mix | ratio | arms from the root: pure / composed / 50-50 mix | ratio | arms from the chest: pure / composed / 50-50 mix | ratio | arms from the shoulders: pure / composed / 50-50 mix | ratio |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        let cell = |p: &PartScores| {
            format!(
                "{:.2} / {:.2} / {:.2} | {:.2}",
                p.pure, p.composed, p.soft_mix, p.ratio
            )
        };
        for &(name, c) in &rows {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {} |",
                cell(&c.legs),
                cell(&c.arms),
                cell(&c.arms_attached),
                cell(&c.arms_from_shoulders)
            );
        }
        self.composition_class_table(s, rows[0]);
    }

    /// The first model's composition class by class.
    fn composition_class_table(&self, s: &mut String, (name, c): (&String, &CompositionScores)) {
        let _ = writeln!(
            s,
            "\n### {name}, class by class\n\n\
             Each recogniser's accuracy on pure clips of the class, and on composed \
             clips whose part (the legs, or the arms) follows the class, the mean over \
             the classes the rest of the body follows.\n"
        );
        let _ = writeln!(
            s,
            "| class | legs: pure / composed | arms from the root | arms from the chest | arms from the shoulders |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|");
        let parts = [&c.legs, &c.arms, &c.arms_attached, &c.arms_from_shoulders];
        for (k, class) in self.classes.iter().enumerate() {
            let cells: Vec<String> = (parts.iter())
                .map(
                    |p| match (p.pure_by_class.get(k), p.composed_by_class.get(k)) {
                        (Some(pure), Some(composed)) => format!("{pure:.2} / {composed:.2}"),
                        _ => "-".into(),
                    },
                )
                .collect();
            let _ = writeln!(s, "| {class} | {} |", cells.join(" | "));
        }
    }

    fn ordered(&self) -> impl Iterator<Item = (&String, &ModelScores)> {
        self.model_order
            .iter()
            .filter_map(|n| self.models.get(n).map(|m| (n, m)))
    }
}
