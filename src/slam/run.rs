//! A complete run: open the dataset, feed every frame to the [`System`],
//! then write `runs/<name>/` — resolved `config.toml`, `traj_est.txt` /
//! `traj_gt.txt` (TUM, camera-to-world), `map.ply`, `renders/` of the eval
//! frames, `metrics.json` (from [`crate::eval`]), `frames.csv`
//! ([`super::frame_log`]), `log.txt` and, with `eval.report`, the visual
//! report `report/` ([`crate::report`]).

use super::config::SlamConfig;
use super::export::{write_renders, write_trajectories};
use super::frame_log::{FrameRecord, write_csv};
use super::system::{FrameResult, System, Timing};
use crate::eval::{EvalOptions, Metrics, PhaseTimes, evaluate, is_eval_frame};
use crate::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Result of [`run`].
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// `runs_dir/<name>`.
    pub dir: PathBuf,
    pub metrics: Metrics,
    pub timing: Timing,
    /// Gaussians in the final map.
    pub num_gaussians: usize,
}

/// Progress report after each frame: the frame's result, the timing so far
/// and the number of frames in the run.
pub type Progress<'a> = &'a mut dyn FnMut(&FrameResult, &Timing, usize);

/// One line of `log.txt` for a frame.
fn log_line(r: &FrameResult) -> String {
    let mut s = format!("frame {:5}  gaussians {:7}", r.t, r.num_gaussians);
    if let Some(t) = &r.tracking {
        s += &format!(
            "  track loss {:.4e} -> {:.4e} ({} px, {} it)",
            t.initial_loss, t.loss, t.pixels, t.iterations
        );
    }
    if r.lost {
        s += "  LOST (no map coverage: kept the motion-model pose)";
    }
    if let Some(m) = &r.mapping {
        s += &format!(
            "  map {} it on {} loss {:.4e} -> {:.4e}  added {} pruned {}+{}",
            m.iterations,
            m.active,
            m.first.total,
            m.last.total,
            r.added,
            r.pruned.transparent,
            r.pruned.too_big
        );
    } else if r.added > 0 {
        s += &format!("  seeded {}", r.added);
    }
    s + &format!(
        "  [{:.2}s track, {:.2}s map]",
        r.tracking_seconds, r.mapping_seconds
    )
}

/// Runs SLAM on `cfg.dataset` (at most `max_frames` frames) and writes the
/// run folder under `runs_dir`. The resolved config written records the
/// frame range actually used, so it reproduces the run.
pub fn run(
    cfg: &SlamConfig,
    runs_dir: &Path,
    max_frames: Option<usize>,
    progress: Progress,
) -> Result<RunOutput> {
    let total_start = Instant::now();
    let mut cfg = cfg.clone();
    cfg.validate()?;
    if max_frames == Some(0) {
        return Err(Error::config("frames", "must be at least 1"));
    }
    let (ds, summary) = crate::data::open_quiet(&cfg.dataset)?;
    if ds.is_empty() {
        return Err(Error::invalid(ds.name(), "dataset has no frames"));
    }
    let n = max_frames.map_or(ds.len(), |m| m.min(ds.len()));
    // Pin the frame range so the written config (and the evaluation) match.
    let ds = if n < ds.len() {
        let d = &mut cfg.dataset;
        d.end = Some(d.start + (n - 1) * d.stride + 1);
        crate::data::open_quiet(&cfg.dataset)?.0
    } else {
        ds
    };
    let dir = runs_dir.join(cfg.run_name());
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    std::fs::write(dir.join("config.toml"), cfg.to_toml()?)
        .map_err(|e| Error::io(dir.join("config.toml"), e))?;
    let log_path = dir.join("log.txt");
    let mut log = std::io::BufWriter::new(
        std::fs::File::create(&log_path).map_err(|e| Error::io(&log_path, e))?,
    );
    // Flushed per line so `tail -f log.txt` follows a long run.
    let mut logln = |s: &str| -> Result<()> {
        writeln!(log, "{s}")
            .and_then(|_| log.flush())
            .map_err(|e| Error::io(&log_path, e))
    };
    logln(&summary)?;
    logln(&format!(
        "method {} · seed {} · {} frames · rayon threads {}",
        cfg.method_name(),
        cfg.seed,
        n,
        rayon::current_num_threads()
    ))?;

    let intr = ds.intrinsics();
    let num_classes = ds.num_classes().unwrap_or(0);
    let mut sys = System::new(cfg.clone(), intr, num_classes)?;
    let mut timestamps = Vec::with_capacity(n);
    let mut gt = Vec::with_capacity(n);
    let mut records = Vec::with_capacity(n);
    let mut io_seconds = 0.0;
    for i in 0..n {
        let t_io = Instant::now();
        let frame = ds.frame(i)?;
        io_seconds += t_io.elapsed().as_secs_f64();
        timestamps.push(frame.timestamp);
        gt.push(frame.gt_pose_wc);
        let r = sys.process(&frame)?;
        logln(&log_line(&r))?;
        records.push(FrameRecord::from_result(&r));
        progress(&r, &sys.timing(), n);
    }
    if let Some((added, stats, pruned)) = sys.finish()? {
        logln(&format!(
            "final mapping round on frame {}: {added} Gaussians added, {} pruned, mean loss {:.4e}",
            n - 1,
            pruned.transparent + pruned.too_big,
            stats.mean_total
        ))?;
    }
    let timing = sys.timing();
    let est = write_trajectories(&dir, &timestamps, sys.trajectory_cw(), &gt)?;
    write_csv(&dir.join("frames.csv"), &records)?;
    crate::map::ply::write_ply(&dir.join("map.ply"), sys.map())?;

    let renders = if cfg.eval.renders {
        let rdir = dir.join("renders");
        std::fs::create_dir_all(&rdir).map_err(|e| Error::io(&rdir, e))?;
        for (i, pose) in sys.trajectory_cw().to_vec().iter().enumerate() {
            if is_eval_frame(i) {
                let out = sys.render(pose)?;
                write_renders(&rdir, i, &out, cfg.semantic.gamma)?;
            }
        }
        Some(rdir)
    } else {
        None
    };
    let opts = EvalOptions {
        depth_threshold_m: cfg.eval.depth_threshold,
        boundary_tolerance_px: cfg.eval.boundary_tolerance,
        lpips: cfg.eval.lpips,
        ..Default::default()
    };
    let mut metrics = evaluate(ds.as_ref(), &est, "traj_est.txt", renders.as_deref(), &opts)?;
    let mut phases = PhaseTimes::new();
    phases.frames = timing.frames;
    phases.tracking_s = timing.tracking_seconds;
    phases.mapping_s = timing.mapping_seconds;
    // Whole loop including frame loading (docs/CONVENTIONS.md §5: frames / total wall time).
    phases.total_s = timing.total_seconds + io_seconds;
    metrics.timing = Some(phases.summary());
    metrics.write_json(&dir.join("metrics.json"))?;
    logln(&format!(
        "final map: {} Gaussians; frame loading {io_seconds:.2}s; wall time {:.2}s",
        sys.map().len(),
        total_start.elapsed().as_secs_f64()
    ))?;
    logln(&timing.breakdown())?;
    if let Some(dev) = sys.rasterizer().device_name() {
        let x = sys.rasterizer().transfers();
        let per = |v: f64| v / timing.frames.max(1) as f64;
        logln(&format!(
            "render backend {} on {dev}: per frame {:.2} MB up ({:.1} ms), {:.2} MB down \
             ({:.1} ms incl. kernels), {:.0} kernel submits",
            cfg.render.backend,
            per(x.upload_bytes as f64) / 1e6,
            per(x.upload_s) * 1e3,
            per(x.download_bytes as f64) / 1e6,
            per(x.download_s) * 1e3,
            per(x.submits as f64)
        ))?;
    }
    if let Some(b) = crate::eval::timing::peak_rss_bytes() {
        logln(&format!("peak RSS {:.0} MB", b as f64 / 1e6))?;
    }
    logln(&metrics.table())?;
    if cfg.eval.report {
        let wall = total_start.elapsed().as_secs_f64();
        let rep = crate::report::write_report(&dir)?;
        logln(&format!(
            "report: {} files in report/ in {:.2}s ({:.1} % of the run's wall time {wall:.2}s)",
            rep.files.len(),
            rep.seconds,
            100.0 * rep.seconds / wall
        ))?;
    }
    Ok(RunOutput {
        dir,
        metrics,
        timing,
        num_gaussians: sys.map().len(),
    })
}

/// Makes sure `cfg.dataset.path` exists: when it does not and
/// `cfg.generate` names a synthetic scene config, generates the scene there.
/// Returns a message when it generated something.
pub fn ensure_dataset(cfg: &SlamConfig) -> Result<Option<String>> {
    let path = &cfg.dataset.path;
    if path.exists() {
        return Ok(None);
    }
    match &cfg.generate {
        Some(scene) => super::generate::generate(scene, path).map(Some),
        None => Err(Error::config(
            "dataset.path",
            format!(
                "{} does not exist (set `generate` to a configs/synth/*.toml to create it)",
                path.display()
            ),
        )),
    }
}
