//! The `motion-studio` command line: subcommands that call the library, nothing more.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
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
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Look into data sets.
    Data {
        #[command(subcommand)]
        command: DataCommand,
    },
    /// Convert a clip: .amc, .bvh or clip .json in; .json, .bvh, .npy, .csv, .gif or
    /// .png (contact sheet) out, picked by the extension.
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// The ASF skeleton of an AMC file (found automatically when beside it or in
        /// a skeletons/ folder above it).
        #[arg(long)]
        skeleton: Option<PathBuf>,
        /// Contact sheet (.png): show every k-th frame (default: eight cells).
        #[arg(long)]
        every: Option<usize>,
    },
}

#[derive(Subcommand)]
enum DataCommand {
    /// Classes, clips and frames per class, frame rates and joints of a data set
    /// folder or of one clip.
    Inspect {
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
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        // One clear line (with its causes), no backtrace.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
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
        } => convert(&input, &output, skeleton.as_deref(), every)?,
    }
    Ok(())
}

fn convert(
    input: &Path,
    output: &Path,
    skeleton: Option<&Path>,
    every: Option<usize>,
) -> Result<()> {
    let out_ext = formats::extension(output).unwrap_or_default();
    if !export::EXTENSIONS.contains(&out_ext.as_str()) {
        bail!(
            "{}: unknown output format (expected .{})",
            output.display(),
            export::EXTENSIONS.join(", .")
        );
    }
    let frames = if formats::extension(input).as_deref() == Some("json") {
        // Positions only: BVH output fits rotations to them.
        let clip = Clip::read(input)?;
        let options = export::ExportOptions {
            sheet_every: every,
            ..Default::default()
        };
        export::write_clip(output, &clip, &options)?;
        clip.frames()
    } else {
        let loaded = formats::load_motion(input, skeleton)?;
        if out_ext == "bvh" {
            // Rotations are known: write them as they are, no fitting.
            let channels = formats::bvh::standard_channels(&loaded.skeleton);
            let text = formats::bvh::write(&loaded.skeleton, &channels, &loaded.motion)?;
            motion_studio::error::write_atomic(output, text.as_bytes())?;
        } else {
            let positions = kinematics::forward(&loaded.skeleton, &loaded.motion);
            let clip = Clip::new(loaded.motion.fps, &loaded.skeleton, positions);
            let options = export::ExportOptions {
                sheet_every: every,
                ..Default::default()
            };
            export::write_clip(output, &clip, &options)?;
        }
        loaded.motion.frames()
    };
    eprintln!("wrote {} ({frames} frames)", output.display());
    Ok(())
}
