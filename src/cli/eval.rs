//! `vcs-slam eval`.

/// Arguments of `vcs-slam eval`.
#[derive(clap::Args)]
pub struct Args {}

pub fn main(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`eval` is not built yet")
}
