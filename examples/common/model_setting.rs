//! What `set_latent_smoothing` and `set_lstm_warmup` share: one sampling setting of a
//! trained checkpoint's `[model]`, changed in place and atomically, the weights copied
//! untouched. Training never reads these keys, so the result is the checkpoint that
//! the same config with the key set would train.

use motion_studio::checkpoint::{Checkpoint, write_checkpoint};
use motion_studio::model::ModelConfig;
use std::path::Path;

/// Reads `CHECKPOINT VALUE` from the command line (`usage` otherwise), sets the value
/// with `apply` (which parses it and says the change, `key before -> after`), checks
/// the model still validates, writes the file and prints the change.
pub fn set_from_args(
    usage: &str,
    apply: impl FnOnce(&mut ModelConfig, &str) -> anyhow::Result<String>,
) -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, value] = args.as_slice() else {
        anyhow::bail!("usage: {usage}");
    };
    let path = Path::new(path);
    let checkpoint = Checkpoint::read(path)?;
    let mut header = checkpoint.header.clone();
    let change =
        apply(&mut header.model, value).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    header
        .model
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    write_checkpoint(path, header, checkpoint.sections())?;
    println!("{}: {change}", path.display());
    Ok(())
}
