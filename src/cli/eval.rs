//! `vcs-slam eval`: trajectory, rendering and semantic metrics of a run.

use std::path::PathBuf;
use vcs_slam::eval::{self, EvalOptions};

/// Arguments of `vcs-slam eval`.
#[derive(clap::Args)]
pub struct Args {
    /// TOML config with a `[dataset]` section (a full SLAM config works).
    #[arg(long, value_name = "CONFIG")]
    dataset: PathBuf,
    /// Estimated trajectory, TUM format, camera-to-world, one pose per
    /// dataset frame stamped with the frame's timestamp.
    #[arg(long, value_name = "EST.txt")]
    traj: PathBuf,
    /// Renders folder (color_%06d.png, depth_%06d.exr, sem_%06d.png,
    /// optional uncert_%06d.exr) for the eval frames.
    #[arg(long, value_name = "DIR")]
    renders: Option<PathBuf>,
    /// Where `metrics.json` goes (default: the folder of EST.txt). A `timing`
    /// record already in that file (from the SLAM run) is kept.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Timestamp association tolerance in seconds.
    #[arg(long, default_value_t = 0.02)]
    max_dt: f64,
    /// Boundary F1 tolerance in pixels.
    #[arg(long, default_value_t = 3.0)]
    boundary_tol: f64,
    /// Depth-inconsistent mIoU threshold on |rendered - sensor| in metres.
    #[arg(long, default_value_t = 0.05)]
    depth_threshold: f64,
    /// Skip LPIPS (the slowest image metric).
    #[arg(long)]
    no_lpips: bool,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let cfg = eval::pipeline::read_dataset_section(&args.dataset)?;
    let ds = vcs_slam::data::open(&cfg)?;
    let est = vcs_slam::geom::tum::read_tum(&args.traj)?;
    let opts = EvalOptions {
        max_dt_s: args.max_dt,
        boundary_tolerance_px: args.boundary_tol,
        depth_threshold_m: args.depth_threshold,
        lpips: !args.no_lpips,
    };
    let name = args.traj.display().to_string();
    let metrics = eval::evaluate(ds.as_ref(), &est, &name, args.renders.as_deref(), &opts)?;
    print!("{}", metrics.table());
    let out = args
        .out
        .unwrap_or_else(|| args.traj.parent().map(PathBuf::from).unwrap_or_default());
    let path = out.join("metrics.json");
    metrics.write_json_keeping_timing(&path)?;
    println!("wrote {}", path.display());
    Ok(())
}
