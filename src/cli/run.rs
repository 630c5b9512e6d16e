//! `vcs-slam run`: the main job. With no arguments it generates (or reuses)
//! the default synthetic scene and runs the full method on it.

use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use vcs_slam::slam::run::{RunOptions, RunOutput};
use vcs_slam::slam::{FrameResult, Preset, SlamConfig, Timing};

/// Options shared by `run`, `ablate` and `bench`: where the config comes from.
#[derive(clap::Args, Clone, Debug)]
pub struct ConfigArgs {
    /// TOML config (default: the built-in one, the default synthetic scene).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override a config key, e.g. `--set mapping.every=1`; repeatable.
    /// Values are TOML (`1`, `0.5`, `true`, `"text"`; bare words are strings).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ConfigArgs {
    pub fn resolve(&self, preset: Option<Preset>) -> anyhow::Result<SlamConfig> {
        Ok(SlamConfig::resolve(
            self.config.as_deref(),
            preset,
            &self.set,
        )?)
    }
}

/// Arguments of `vcs-slam run`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Method preset: full, no-vcsu, no-scea, no-cauw, baseline (applied
    /// after the config file, before `--set`).
    #[arg(long)]
    pub preset: Option<String>,
    /// Process at most N frames.
    #[arg(long, value_name = "N")]
    pub frames: Option<usize>,
    /// Write a checkpoint (`checkpoint.safetensors` in the run folder) after
    /// every N frames; 0 = none (same as `--set checkpoint_every=N`).
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<usize>,
    /// Continue the stopped run in RUN_DIR from its checkpoint, with the
    /// config stored there; the result is bit-identical to an
    /// uninterrupted run.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["config", "set", "preset", "frames"])]
    pub resume: Option<PathBuf>,
    /// Folder that receives `<name>/`.
    #[arg(long, default_value = "runs", value_name = "DIR")]
    pub runs: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Do not write the visual report `report/` (same as `--set eval.report=false`).
    #[arg(long)]
    pub no_report: bool,
}

/// A progress bar showing frame, live FPS, loss and map size.
pub fn progress_bar(quiet: bool, label: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{label} [{{bar:30}}] frame {{pos}}/{{len}} {{msg}} ({{elapsed}}, eta {{eta}})"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb
}

/// Updates `pb` after a frame.
pub fn report(pb: &ProgressBar, r: &FrameResult, t: &Timing, n: usize) {
    pb.set_length(n as u64);
    pb.set_position((r.t + 1) as u64);
    let (_, _, fps) = t.fps();
    let loss = r
        .mapping
        .map(|m| format!("map loss {:.4}", m.last.total))
        .or_else(|| r.tracking.map(|k| format!("track loss {:.2}", k.loss)))
        .unwrap_or_default();
    pb.set_message(format!(
        "· {fps:.2} FPS · {loss} · {} Gaussians",
        r.num_gaussians
    ));
}

/// Prepares the dataset (generating the synthetic scene if configured) and runs.
pub fn execute(
    cfg: &SlamConfig,
    runs: &std::path::Path,
    frames: Option<usize>,
    pb: &ProgressBar,
) -> anyhow::Result<RunOutput> {
    if let Some(msg) = vcs_slam::slam::run::ensure_dataset(cfg)? {
        pb.println(msg);
    }
    let opts = RunOptions {
        max_frames: frames,
        ..Default::default()
    };
    let out = vcs_slam::slam::run::run_with(cfg, runs, &opts, &mut |r, t, n| report(pb, r, t, n))?;
    Ok(out)
}

/// After a run stopped: where its outputs are, how to continue, and, when a
/// signal stopped it, the shell's exit status for that signal (128 + n).
fn stopped(e: vcs_slam::Error) -> anyhow::Result<()> {
    if let vcs_slam::Error::Stopped { dir, .. } = &e {
        let ck = dir.join(vcs_slam::slam::checkpoint::FILE);
        if ck.is_file() {
            eprintln!(
                "partial outputs in {}; continue with `vcs-slam run --resume {}`",
                dir.display(),
                dir.display()
            );
        }
    }
    if let (vcs_slam::Error::Interrupted { .. }, Some(sig)) = (e.root(), super::signal::received())
    {
        eprintln!("Error: {e}");
        std::process::exit(128 + sig);
    }
    Err(e.into())
}

pub fn main(args: Args) -> anyhow::Result<()> {
    super::signal::install();
    let stop = super::signal::stop_reason;
    let mut opts = RunOptions {
        stop: Some(&stop),
        checkpoint_every: args.checkpoint_every,
        report: args.no_report.then_some(false),
        ..Default::default()
    };
    let (pb, res, report_on) = if let Some(dir) = &args.resume {
        let name = dir.file_name().map(|s| s.to_string_lossy().into_owned());
        let pb = progress_bar(args.quiet, &name.unwrap_or_default());
        let res = vcs_slam::slam::run::resume(dir, &opts, &mut |r, t, n| report(&pb, r, t, n));
        let on = res.is_ok()
            && vcs_slam::slam::SlamConfig::from_file(&dir.join("config.toml"))
                .is_ok_and(|c| c.eval.report);
        (pb, res, on)
    } else {
        let preset = args.preset.as_deref().map(Preset::parse).transpose()?;
        let cfg = args.cfg.resolve(preset)?;
        opts.max_frames = args.frames;
        let pb = progress_bar(args.quiet, &cfg.run_name());
        if let Some(msg) = vcs_slam::slam::run::ensure_dataset(&cfg)? {
            pb.println(msg);
        }
        let runs = &args.runs;
        let res =
            vcs_slam::slam::run::run_with(&cfg, runs, &opts, &mut |r, t, n| report(&pb, r, t, n));
        let on = cfg.eval.report && !args.no_report;
        (pb, res, on)
    };
    pb.finish_and_clear();
    let out = match res {
        Ok(out) => out,
        Err(e) => return stopped(e),
    };
    let cfg_report = report_on;
    println!("{}", out.metrics.table());
    println!("final map: {} Gaussians", out.num_gaussians);
    println!("wrote {}", out.dir.display());
    if cfg_report {
        println!("report {}", out.dir.join("report/index.html").display());
    }
    Ok(())
}
