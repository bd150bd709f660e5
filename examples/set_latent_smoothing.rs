//! Sets a trained checkpoint's sampling low-pass, `[model] latent_smoothing` (the pole
//! a of the filter the sampler runs the latent path through; 0 is none), in place and
//! atomically. Training never reads the key, so this gives the checkpoint that the
//! same config with the key set would train; the weights are copied untouched.
//!
//! Run: `cargo run --example set_latent_smoothing -- assets/hdm05.ckpt 0.5`.

use motion_studio::checkpoint::{Checkpoint, write_checkpoint};
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, value] = args.as_slice() else {
        anyhow::bail!("usage: set_latent_smoothing CHECKPOINT POLE (0 <= POLE < 1)");
    };
    let value: f64 = value
        .parse()
        .map_err(|_| anyhow::anyhow!("`{value}` is not a number"))?;
    let path = Path::new(path);
    let checkpoint = Checkpoint::read(path)?;
    if checkpoint.header.model.actor || checkpoint.header.model.pose_space {
        anyhow::bail!("{}: a baseline without a latent path", path.display());
    }
    let mut header = checkpoint.header.clone();
    let before = header.model.latent_smoothing;
    header.model.latent_smoothing = value;
    header
        .model
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    write_checkpoint(path, header, checkpoint.sections())?;
    println!("{}: latent_smoothing {before} -> {value}", path.display());
    Ok(())
}
