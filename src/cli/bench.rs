//! `vcs-slam bench`: frames per second of the full SLAM loop (tracking,
//! densification, mapping, pruning) on a benchmark scene, without the
//! evaluation renders. Prints tracking / mapping / SLAM FPS.

use super::run::{ConfigArgs, progress_bar, report};
use vcs_slam::slam::System;

/// Arguments of `vcs-slam bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Frames to process.
    #[arg(long, default_value_t = 40, value_name = "N")]
    pub frames: usize,
    #[arg(long)]
    pub quiet: bool,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let cfg = args.cfg.resolve(None)?;
    if let Some(msg) = vcs_slam::slam::run::ensure_dataset(&cfg)? {
        eprintln!("{msg}");
    }
    let (ds, summary) = vcs_slam::data::open_quiet(&cfg.dataset)?;
    eprintln!("{summary}");
    let n = args.frames.min(ds.len());
    let intr = ds.intrinsics();
    let mut sys = System::new(cfg.clone(), intr, ds.num_classes().unwrap_or(0))?;
    let pb = progress_bar(args.quiet, "bench");
    let frames: Vec<_> = (0..n).map(|i| ds.frame(i)).collect::<Result<_, _>>()?;
    for f in &frames {
        let r = sys.process(f)?;
        report(&pb, &r, &sys.timing(), n);
    }
    pb.finish_and_clear();
    let t = sys.timing();
    let (tf, mf, sf) = t.fps();
    println!(
        "{} frames of {} at {}x{} · method {} · tracking {} it, mapping {} it every {} · {} threads",
        n,
        ds.name(),
        intr.width,
        intr.height,
        cfg.method_name(),
        cfg.tracking.iterations,
        cfg.mapping.iterations,
        cfg.mapping.every,
        rayon::current_num_threads()
    );
    println!("tracking {tf:.3} FPS · mapping {mf:.3} FPS · SLAM {sf:.3} FPS (frames preloaded)");
    let rast = sys.rasterizer();
    if let Some(dev) = rast.device_name() {
        let x = rast.transfers();
        let per = |v: f64| v / n as f64;
        println!(
            "backend {} on {dev}: per frame {:.2} MB up ({:.1} ms), {:.2} MB down ({:.1} ms incl. kernels), {:.0} submits",
            cfg.render.backend,
            per(x.upload_bytes as f64) / 1e6,
            per(x.upload_s) * 1e3,
            per(x.download_bytes as f64) / 1e6,
            per(x.download_s) * 1e3,
            per(x.submits as f64)
        );
    }
    println!(
        "per frame: tracking {:.3} s, mapping {:.3} s; final map {} Gaussians",
        t.tracking_seconds / n as f64,
        t.mapping_seconds / n as f64,
        sys.map().len()
    );
    println!("{}", t.breakdown());
    if let Some(b) = vcs_slam::eval::timing::peak_rss_bytes() {
        println!("peak RSS {:.0} MB", b as f64 / 1e6);
    }
    Ok(())
}
