//! `vcs-slam` command-line interface. Parsing and printing only; the work is
//! done by the library.

mod cli;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "vcs-slam",
    version,
    about = "Geometry-validated semantic Gaussian SLAM on the CPU"
)]
struct Cli {
    /// Worker threads (default: all cores). Results are identical for any count.
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render a map from a camera (colour, depth, silhouette, semantics).
    Render(cli::render::Args),
    /// Generate a synthetic RGB-D + semantics sequence.
    Synth(cli::synth::Args),
    /// Evaluate an estimated trajectory (and renders) against a dataset.
    Eval(cli::eval::Args),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()?;
    }
    match cli.cmd {
        Cmd::Render(a) => cli::render::main(a),
        Cmd::Synth(a) => cli::synth::main(a),
        Cmd::Eval(a) => cli::eval::main(a),
    }
}
