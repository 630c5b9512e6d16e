//! `vcs-slam render`.

/// Arguments of `vcs-slam render`.
#[derive(clap::Args)]
pub struct Args {}

pub fn main(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`render` is not built yet")
}
