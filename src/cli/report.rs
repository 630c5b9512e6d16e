//! `vcs-slam report`: (re)writes the visual report of a finished run.

use std::path::PathBuf;

/// Arguments of `vcs-slam report`.
#[derive(clap::Args)]
pub struct Args {
    /// Run folder written by `vcs-slam run` (e.g. runs/room0-full). The
    /// input frames come from the dataset its config.toml names.
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let r = vcs_slam::report::write_report(&args.run_dir)?;
    println!(
        "wrote {} files in {:.2}s: {}",
        r.files.len(),
        r.seconds,
        r.dir.join("index.html").display()
    );
    Ok(())
}
