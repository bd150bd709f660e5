//! Sets a trained checkpoint's LSTM warm-up, `[model] lstm_warmup` (the steps the
//! sampler runs the generator's LSTM, and drops, before a clip's first frame; 0 is
//! none), in place and atomically. Like `latent_smoothing`, training never reads the
//! key; the weights are copied untouched.
//!
//! Run: `cargo run --example set_lstm_warmup -- assets/hdm05.ckpt 20`.

#[path = "common/model_setting.rs"]
mod model_setting;

fn main() -> anyhow::Result<()> {
    model_setting::set_from_args("set_lstm_warmup CHECKPOINT STEPS", |model, value| {
        let value: usize = value
            .parse()
            .map_err(|_| anyhow::anyhow!("`{value}` is not a number of steps"))?;
        let before = std::mem::replace(&mut model.lstm_warmup, value);
        Ok(format!("lstm_warmup {before} -> {value}"))
    })
}
