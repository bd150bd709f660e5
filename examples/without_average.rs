//! Copies a checkpoint without its generator average (`generator_ema`), so that its
//! sampler reads the weights trained last: for measuring what the average changes on
//! the same run. The other sections are copied untouched.
//!
//! Run: `cargo run --example without_average -- IN.ckpt OUT.ckpt`.

use motion_studio::checkpoint::{Checkpoint, GENERATOR_AVERAGE, write_checkpoint};
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [from, to] = args.as_slice() else {
        anyhow::bail!("usage: without_average IN.ckpt OUT.ckpt");
    };
    let checkpoint = Checkpoint::read(Path::new(from))?;
    let sections: Vec<(String, Vec<u8>)> = (checkpoint.sections().iter())
        .filter(|(name, _)| name != GENERATOR_AVERAGE)
        .cloned()
        .collect();
    if sections.len() == checkpoint.sections().len() {
        anyhow::bail!("{from}: no generator average to leave out");
    }
    write_checkpoint(Path::new(to), checkpoint.header.clone(), &sections)?;
    println!("{to}: {from}'s trained weights, without the average");
    Ok(())
}
