//! Sets a trained checkpoint's sampling low-pass, `[model] latent_smoothing` (the pole
//! a of the filter the sampler runs the latent path through; 0 is none), in place and
//! atomically. Training never reads the key, so this gives the checkpoint that the
//! same config with the key set would train; the weights are copied untouched.
//!
//! Run: `cargo run --example set_latent_smoothing -- assets/hdm05.ckpt 0.5`.

#[path = "common/model_setting.rs"]
mod model_setting;

fn main() -> anyhow::Result<()> {
    let usage = "set_latent_smoothing CHECKPOINT POLE (0 <= POLE < 1)";
    model_setting::set_from_args(usage, |model, value| {
        let value: f64 = value
            .parse()
            .map_err(|_| anyhow::anyhow!("`{value}` is not a number"))?;
        if model.actor || model.pose_space {
            anyhow::bail!("a baseline without a latent path");
        }
        let before = std::mem::replace(&mut model.latent_smoothing, value);
        Ok(format!("latent_smoothing {before} -> {value}"))
    })
}
