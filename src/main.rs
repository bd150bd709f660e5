//! The `motion-studio` command line: subcommands that call the library, nothing more.

use anyhow::Result;
use clap::{Parser, Subcommand};
use motion_studio::dataset::parts::BodyPart;
use motion_studio::sample::{Key, Sampler, Timeline};
use motion_studio::train::session::{self, TrainEvent, TrainRequest};
use motion_studio::{clip::Clip, dataset, export, formats, kinematics};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "motion-studio",
    version,
    about = "Synthesise, inspect and convert human motion"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Open the studio window (what running with no subcommand does).
    Studio {
        /// A checkpoint to open instead of the shipped model.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Render the first frames, save a PNG of the whole window here and exit.
        #[arg(long)]
        screenshot: Option<PathBuf>,
    },
    /// Train a model on a data set folder.
    Train {
        /// The data set folder (HDM05's ASF/AMC or Bandai's BVH layout; see `data inspect`).
        #[arg(long)]
        data: PathBuf,
        /// Run folder: checkpoint.ckpt, log.jsonl, config.toml.
        #[arg(long)]
        out: PathBuf,
        /// TOML with [model], [train] and [data] sections (every key optional).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Total steps, split between stage 1 and 2 as in the config.
        #[arg(long)]
        steps: Option<usize>,
        /// The run's random seed [default: the config's].
        #[arg(long)]
        seed: Option<u64>,
        /// Continue from the run folder's checkpoint.
        #[arg(long)]
        resume: bool,
        /// cpu (the default), wgpu or wgpu:N (a GPU through Vulkan, Metal or
        /// DirectX); several, comma-separated (wgpu:0,wgpu:1), split stage 2's
        /// batches between them.
        #[arg(long, value_name = "DEVICES")]
        device: Option<motion_studio::device::DeviceSet>,
    },
    /// Generate a clip from a checkpoint.
    Sample {
        /// A checkpoint (.ckpt), such as assets/hdm05.ckpt.
        #[arg(long)]
        model: PathBuf,
        /// `walk=0.5,wave-right-hand=0.5`, or one class name: the whole clip's
        /// mixture (the same as `--at 0:MIX`).
        #[arg(long, required_unless_present = "keys")]
        mix: Option<String>,
        /// SECONDS:MIX (repeatable, in time order, the first at 0): from then on the
        /// clip moves to that mixture. `--at 0:walk --at 4:wave-right-hand --at 8:walk`.
        #[arg(long = "at", value_name = "SECONDS:MIX")]
        keys: Vec<String>,
        /// Seconds the class vector takes to move from one key's mixture to the next.
        #[arg(long, default_value_t = motion_studio::sample::DEFAULT_TRANSITION, allow_negative_numbers = true)]
        transition: f32,
        /// Frames, at --fps.
        #[arg(long, default_value_t = 180)]
        frames: usize,
        /// Frames per second of the clip, 1 to 120; frames between the model's own
        /// (15 fps for the shipped models) are decoded from its latent path, never
        /// repeated.
        #[arg(long, default_value_t = motion_studio::sample::CLIP_FPS, allow_negative_numbers = true)]
        fps: f32,
        /// The clip's seed: the same seed, mix and length give the same clip.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// PART:MIX (repeatable): that body part follows its own mixture, in --mix's
        /// form, the rest of the body --mix. PART: legs (with the root's travel),
        /// torso, head, left_arm, right_arm. `--part right_arm:wave-right-hand`.
        #[arg(long = "part", value_name = "PART:MIX")]
        parts: Vec<String>,
        /// The pole of the low-pass the latent path runs through, 0 (none) to under 1
        /// (smoother and slower) [default: the model's own, the `latent_smoothing` it
        /// was saved with].
        #[arg(long, value_name = "POLE", allow_negative_numbers = true)]
        smoothing: Option<f64>,
        /// Write the clip in place: the root's travel over the ground taken away, its
        /// height and turns kept (a walk that walks on the spot, as game engines loop it).
        #[arg(long)]
        in_place: bool,
        /// Write the clip's best loop: the stretch of at least half of it whose end
        /// flows best into its start, its last quarter second blended into the frames
        /// before that start (a model of joint rotations).
        #[arg(long = "loop")]
        looped: bool,
        /// .json, .bvh, .glb, .npy, .csv, .gif or .png, by the extension.
        #[arg(long)]
        out: PathBuf,
    },
    /// Score checkpoints against held-out real clips (MMD, FID, accuracy, diversity,
    /// multimodality, 50/50 mixes) beside the real train-vs-test floor; writes
    /// report.md, report.json and diversity plots to --out.
    Eval {
        /// The model to evaluate.
        #[arg(long)]
        model: PathBuf,
        /// Baselines measured the same way (repeatable).
        #[arg(long)]
        baseline: Vec<PathBuf>,
        /// The data set the model was trained on (its test split is used).
        #[arg(long)]
        data: PathBuf,
        /// Take id held out for test in flat take folders [default: the one the
        /// model's run held out, 005 for older checkpoints].
        #[arg(long)]
        test_take: Option<String>,
        /// The folder the report is written to.
        #[arg(long)]
        out: PathBuf,
        /// At most this many clips per class.
        #[arg(long, default_value_t = 200)]
        samples: usize,
        /// The seed of the generated clips and of the recognisers' training.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Repeats of the recogniser-based metrics (mean and 95% interval).
        #[arg(long, default_value_t = 20)]
        repeats: usize,
        /// Training steps of the recogniser.
        #[arg(long, default_value_t = 1500)]
        recogniser_steps: usize,
    },
    /// Look into data sets.
    Data {
        #[command(subcommand)]
        command: DataCommand,
    },
    /// Convert a clip: .amc, .bvh or clip .json in; .json, .bvh, .glb, .npy, .csv, .gif or
    /// .png (contact sheet) out, picked by the extension.
    Convert {
        /// .amc, .bvh or clip .json.
        input: PathBuf,
        /// .json, .bvh, .glb, .npy, .csv, .gif or .png.
        output: PathBuf,
        /// The ASF skeleton of an AMC file (found automatically when beside it or in
        /// a skeletons/ folder above it).
        #[arg(long)]
        skeleton: Option<PathBuf>,
        /// Contact sheet (.png): show every k-th frame (default: eight cells).
        #[arg(long)]
        every: Option<usize>,
        /// Write the clip in place: the root's travel over the ground taken away, its
        /// height and turns kept.
        #[arg(long)]
        in_place: bool,
        /// Write the clip's best loop, as `sample --loop` does (a clip with joint
        /// rotations: a BVH or AMC file, or a clip JSON that records them).
        #[arg(long = "loop")]
        looped: bool,
    },
}

#[derive(Subcommand)]
enum DataCommand {
    /// Classes, clips and frames per class, frame rates and joints of a data set
    /// folder or of one clip.
    Inspect {
        /// A data set folder, or one .bvh or .amc clip.
        path: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Take id held out for test in flat take folders.
        #[arg(long, default_value = "005")]
        test_take: String,
    },
}

fn main() {
    motion_studio::device::prefer_cpu_by_default();
    let cli = Cli::try_parse().unwrap_or_else(|e| {
        // --help and --version print as clap has them; a usage error is one line: its
        // first paragraph (clap's own adds the usage and a hint below it).
        if !e.use_stderr() {
            e.exit();
        }
        let text = e.to_string();
        let first: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).collect();
        eprintln!(
            "{}",
            first.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ")
        );
        std::process::exit(2);
    });
    if let Err(e) = run(cli) {
        // One clear line (with its causes), no backtrace.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    // Before any thread starts: training (here and in the studio) reuses its buffers.
    motion_studio::device::keep_freed_memory();
    let command = cli.command.unwrap_or(Command::Studio {
        model: None,
        screenshot: None,
    });
    match command {
        Command::Studio { model, screenshot } => {
            check_studio_args(model.as_deref(), screenshot.as_deref())?;
            let options = motion_studio::studio::StudioOptions {
                fresh: screenshot.is_some(),
                model,
                screenshot,
            };
            motion_studio::studio::run(options).map_err(anyhow::Error::msg)?;
        }
        Command::Train {
            data,
            out,
            config,
            steps,
            seed,
            resume,
            device,
        } => train(TrainRequest {
            data,
            out,
            config,
            steps,
            seed,
            resume,
            device,
        })?,
        Command::Sample {
            model,
            mix,
            keys,
            transition,
            frames,
            fps,
            seed,
            parts,
            smoothing,
            in_place,
            looped,
            out,
        } => {
            let request = SampleArgs {
                mix,
                keys,
                transition,
                parts,
                smoothing,
            };
            let written = Written { in_place, looped };
            sample(&model, &request, frames, fps, seed, &out, written)?
        }
        Command::Eval {
            model,
            baseline,
            data,
            test_take,
            out,
            samples,
            seed,
            repeats,
            recogniser_steps,
        } => {
            let mut models = vec![model];
            models.extend(baseline);
            let request = motion_studio::eval::protocol::EvalRequest {
                models,
                data,
                test_take,
                out: out.clone(),
                samples,
                seed,
                repeats,
                recogniser_steps,
            };
            motion_studio::eval::protocol::run(&request, &mut |line| eprintln!("{line}"))
                .map_err(anyhow::Error::msg)?;
            println!("wrote {}", out.join("report.md").display());
        }
        Command::Data {
            command:
                DataCommand::Inspect {
                    path,
                    json,
                    test_take,
                },
        } => {
            let summary = dataset::inspect::inspect(&path, &test_take)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                println!("{summary}");
            }
        }
        Command::Convert {
            input,
            output,
            skeleton,
            every,
            in_place,
            looped,
        } => {
            let written = Written { in_place, looped };
            convert(&input, &output, skeleton.as_deref(), every, written)?
        }
    }
    Ok(())
}

/// What the studio would only find out inside its window (or, for the screenshot,
/// after rendering): checked first, so a typo is an error on the command line.
fn check_studio_args(model: Option<&Path>, screenshot: Option<&Path>) -> Result<()> {
    if let Some(model) = model {
        Sampler::from_checkpoint(model)?;
    }
    if let Some(shot) = screenshot
        && formats::extension(shot).as_deref() != Some("png")
    {
        anyhow::bail!("{}: the screenshot is a PNG: name it .png", shot.display());
    }
    Ok(())
}

/// How `sample` and `convert` write the clip: `--in-place`, `--loop`.
#[derive(Clone, Copy)]
struct Written {
    in_place: bool,
    looped: bool,
}

fn convert(
    input: &Path,
    output: &Path,
    skeleton: Option<&Path>,
    every: Option<usize>,
    written: Written,
) -> Result<()> {
    // Checked before any reading, so a typo fails at once.
    export::Format::of(output)?;
    let json = match formats::extension(input).as_deref() {
        Some("json") => true,
        Some("bvh" | "amc") => false,
        _ => anyhow::bail!(
            "{}: convert reads .amc, .bvh or clip .json files",
            input.display()
        ),
    };
    let (clip, rig, rest) = if json {
        let mut clip = Clip::read(input)?;
        // A clip JSON with its rotations is written from them; one of positions only,
        // or whose positions were edited since, has rotations fitted to them, on the
        // rest pose it records (its rig's, for an edited one; else its first frame).
        let (rig, rig_rest) = match clip.rig() {
            Ok(rig) => (rig, None),
            Err(why) => {
                let rest = clip.rig_rest();
                let on = if rest.is_some() {
                    ", on the rig's rest pose"
                } else {
                    ""
                };
                eprintln!(
                    "note: {}: {why}; rotations are fitted to the positions instead{on}",
                    input.display()
                );
                clip.drop_rig();
                (None, rest)
            }
        };
        let rest = clip.rest().unwrap_or_else(|why| {
            eprintln!(
                "note: {}: {why}; its first frame is the rest pose instead",
                input.display()
            );
            clip.drop_rest();
            None
        });
        let rest = rest.or(rig_rest);
        (clip, rig, rest)
    } else {
        let loaded = formats::load_motion(input, skeleton)?;
        let positions = kinematics::forward(&loaded.skeleton, &loaded.motion);
        let clip = Clip::new(loaded.motion.fps, &loaded.skeleton, positions);
        (clip, Some((loaded.skeleton, loaded.motion)), None)
    };
    let options = export::ExportOptions {
        sheet_every: every,
        rig,
        rest,
        in_place: written.in_place,
        looped: written.looped,
    };
    let frames = export::write_clip(output, &clip, &options)?;
    let what = if written.looped { "a loop of " } else { "" };
    eprintln!("wrote {} ({what}{frames} frames)", output.display());
    Ok(())
}

fn train(request: TrainRequest) -> Result<()> {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {msg:>8} [{bar:30}] {pos}/{len} {elapsed_precise} ETA {eta} {prefix}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message("loading");
    let control = session::Control::default();
    // Without a terminal the bar is hidden: say the same in plain lines on stderr.
    let say = |line: String| {
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
    };
    let mut emit = |event: TrainEvent| match event {
        TrainEvent::Started {
            total,
            classes,
            clips,
            padded,
        } => {
            bar.set_length(total as u64);
            say(format!(
                "{} classes, {clips} train clips, {total} steps",
                classes.len()
            ));
            if let Some(first) = padded.first() {
                say(format!(
                    "{} train clips are shorter than the window and hold their last pose \
                     to fill it ({first}{})",
                    padded.len(),
                    if padded.len() > 1 { ", ..." } else { "" }
                ));
            }
        }
        TrainEvent::Progress {
            step,
            total,
            stage,
            losses,
            elapsed,
        } => {
            bar.set_position(step as u64);
            let text: Vec<String> = losses.iter().map(|(n, v)| format!("{n} {v:.4}")).collect();
            if bar.is_hidden() {
                eprintln!(
                    "{stage} step {step}/{total} {elapsed:.0} s: {}",
                    text.join(" ")
                );
            }
            bar.set_message(stage);
            bar.set_prefix(text.join(" "));
        }
        TrainEvent::Checkpoint { path, step } => {
            say(format!("step {step}: wrote {}", path.display()))
        }
        TrainEvent::Finished { checkpoint } => say(format!("done: {}", checkpoint.display())),
        _ => {}
    };
    let result = session::run(&request, &control, &mut emit);
    bar.abandon();
    result.map(|_| ()).map_err(anyhow::Error::msg)
}

/// What `sample` was asked to compose: a mixture or keys over time, and parts.
struct SampleArgs {
    mix: Option<String>,
    keys: Vec<String>,
    transition: f32,
    parts: Vec<String>,
    /// `--smoothing`: the latent low-pass's pole in place of the model's.
    smoothing: Option<f64>,
}

impl SampleArgs {
    /// The timeline of `--mix` and `--at`.
    fn timeline(&self, sampler: &Sampler) -> Result<Timeline> {
        let mut keys = Vec::new();
        if let Some(mix) = &self.mix {
            keys.push(Key {
                seconds: 0.0,
                mix: sampler.parse_mix(mix)?,
            });
        }
        for text in &self.keys {
            let (at, mix) = text.split_once(':').ok_or_else(|| {
                anyhow::anyhow!("--at `{text}`: expected SECONDS:MIX, e.g. 4:wave-right-hand")
            })?;
            let seconds: f32 = at
                .trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("--at `{text}`: `{at}` is not a number of seconds"))?;
            let mix = sampler
                .parse_mix(mix)
                .map_err(|e| anyhow::anyhow!("--at `{text}`: {e}"))?;
            if self.mix.is_some() && seconds == 0.0 {
                anyhow::bail!(
                    "--at `{text}`: --mix is already the clip's key at 0 s; give the start \
                     once, as --mix or as --at 0:MIX"
                );
            }
            keys.push(Key { seconds, mix });
        }
        Ok(Timeline {
            keys,
            transition: self.transition,
        })
    }

    /// The `--part`s.
    fn parts(&self, sampler: &Sampler) -> Result<Vec<(BodyPart, Vec<f32>)>> {
        self.parts
            .iter()
            .map(|text| {
                let (part, mix) = text.split_once(':').ok_or_else(|| {
                    anyhow::anyhow!(
                        "--part `{text}`: expected PART:MIX, e.g. right_arm:wave-right-hand"
                    )
                })?;
                let part: BodyPart = part
                    .parse()
                    .map_err(|e| anyhow::anyhow!("--part `{text}`: {e}"))?;
                let mix = sampler
                    .parse_mix(mix)
                    .map_err(|e| anyhow::anyhow!("--part `{text}`: {e}"))?;
                Ok((part, mix))
            })
            .collect()
    }
}

fn sample(
    model: &Path,
    request: &SampleArgs,
    frames: usize,
    fps: f32,
    seed: u64,
    out: &Path,
    written: Written,
) -> Result<()> {
    export::Format::of(out)?;
    let mut sampler = Sampler::from_checkpoint(model)?;
    if let Some(a) = request.smoothing {
        sampler.set_latent_smoothing(a)?;
    }
    let timeline = request.timeline(&sampler)?;
    let parts = request.parts(&sampler)?;
    let generated = sampler.sample_parts(&timeline, &parts, frames, fps, seed)?;
    let clip = sampler.to_clip(&generated);
    let options = export::ExportOptions {
        rest: sampler.rest_offsets(),
        rig: sampler.rig_motion(&generated),
        in_place: written.in_place,
        looped: written.looped,
        ..Default::default()
    };
    let written_frames = export::write_clip(out, &clip, &options)?;
    let what = match written.looped {
        true => format!("a loop of {written_frames} of its {frames} frames"),
        false => format!("{frames} frames"),
    };
    eprintln!("wrote {} ({what} at {fps} fps, seed {seed})", out.display());
    Ok(())
}
