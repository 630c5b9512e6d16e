//! `vcs-slam synth`.

/// Arguments of `vcs-slam synth`.
#[derive(clap::Args)]
pub struct Args {}

pub fn main(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`synth` is not built yet")
}
