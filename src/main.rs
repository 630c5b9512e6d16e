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
    /// Run SLAM (default: the full method on the default synthetic scene,
    /// generated on first use) and write runs/<name>/ with metrics.
    Run(cli::run::Args),
    /// The paper's ablation on the corrupted-label benchmark scenes:
    /// full, no-vcsu, no-scea, no-cauw, baseline; writes Markdown tables.
    Ablate(cli::ablate::Args),
    /// Frames per second of the full loop on a benchmark scene.
    Bench(cli::bench::Args),
    /// Render a map from a camera (colour, depth, silhouette, semantics).
    Render(cli::render::Args),
    /// Generate a synthetic RGB-D + semantics sequence.
    Synth(cli::synth::Args),
    /// Evaluate an estimated trajectory (and renders) against a dataset.
    Eval(cli::eval::Args),
    /// Write the visual report (plots, contact sheets, index.html) of a
    /// finished run into RUN_DIR/report/.
    Report(cli::report::Args),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()?;
    }
    match cli.cmd {
        Cmd::Run(a) => cli::run::main(a),
        Cmd::Ablate(a) => cli::ablate::main(a),
        Cmd::Bench(a) => cli::bench::main(a),
        Cmd::Render(a) => cli::render::main(a),
        Cmd::Synth(a) => cli::synth::main(a),
        Cmd::Eval(a) => cli::eval::main(a),
        Cmd::Report(a) => cli::report::main(a),
    }
}
