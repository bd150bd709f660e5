//! The `motion-studio` command line: subcommands that call the library, nothing more.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use motion_studio::{clip::Clip, dataset, formats, kinematics};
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
    /// Convert a clip: .amc or .bvh in; .bvh or .json (clip JSON, world positions) out.
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// The ASF skeleton of an AMC file (found automatically when beside it or in
        /// a skeletons/ folder above it).
        #[arg(long)]
        skeleton: Option<PathBuf>,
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
        } => convert(&input, &output, skeleton.as_deref())?,
    }
    Ok(())
}

fn convert(input: &Path, output: &Path, skeleton: Option<&Path>) -> Result<()> {
    let loaded = formats::load_motion(input, skeleton)?;
    match formats::extension(output).as_deref() {
        Some("bvh") => {
            let channels = formats::bvh::standard_channels(&loaded.skeleton);
            let text = formats::bvh::write(&loaded.skeleton, &channels, &loaded.motion)?;
            motion_studio::error::write_atomic(output, text.as_bytes())?;
        }
        Some("json") => {
            let positions = kinematics::forward(&loaded.skeleton, &loaded.motion);
            let clip = Clip::new(loaded.motion.fps, &loaded.skeleton, positions);
            clip.write(output)?;
        }
        _ => bail!(
            "{}: unknown output format (expected .bvh or .json)",
            output.display()
        ),
    }
    let frames = loaded.motion.frames();
    eprintln!("wrote {} ({frames} frames)", output.display());
    Ok(())
}
