//! A complete run: open the dataset, feed every frame to the [`System`],
//! then write `runs/<name>/` — resolved `config.toml`, `traj_est.txt` /
//! `traj_gt.txt` (TUM, camera-to-world), `map.ply`, `renders/` of the eval
//! frames, `metrics.json` (from [`crate::eval`]), `frames.csv`
//! ([`super::frame_log`]), `log.txt` and, with `eval.report`, the visual
//! report `report/` ([`crate::report`]).
//!
//! A run that stops early — a bad frame under `dataset.on_bad_frame =
//! "fail"`, an I/O error, an invalid value inside the loop, or the caller's
//! stop request ([`RunOptions::stop`], e.g. Ctrl-C) — still writes every
//! output for the frames processed, marks `metrics.json` incomplete
//! (`run.complete = false`, the reason, the last frame), ends `log.txt` with
//! the error and returns [`Error::Stopped`]. When it stopped between frames
//! (a stop request, a bad frame, an output error) it also writes a
//! checkpoint ([`super::checkpoint`]) that [`resume`] continues from.

use super::checkpoint::{self, RunProgress};
use super::config::SlamConfig;
use super::export::{write_renders, write_trajectories};
use super::frame_log::{FrameRecord, write_csv};
use super::system::{FrameResult, System, Timing};
use crate::data::{Dataset, Frame, OnBadFrame};
use crate::eval::report::{RunStatus, SkippedFrame};
use crate::eval::{EvalOptions, Metrics, PhaseTimes, evaluate, is_eval_frame};
use crate::geom::Intrinsics;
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

/// A stop request: asked before every frame; `Some(reason)` stops the run
/// there (e.g. a flag a signal handler sets). It must be cheap.
pub type StopCheck<'a> = &'a (dyn Fn() -> Option<String> + Sync);

/// What a run does beyond its config.
#[derive(Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Process at most this many frames (a fresh run only; the written
    /// config pins the range).
    pub max_frames: Option<usize>,
    /// Asked before every frame; see [`StopCheck`].
    pub stop: Option<StopCheck<'a>>,
    /// Overrides `checkpoint_every` (of the config, or of the checkpoint's
    /// config when resuming).
    pub checkpoint_every: Option<usize>,
    /// Overrides `eval.report`.
    pub report: Option<bool>,
}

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

/// The line saying `map.max_gaussians` limited seeding or densification.
fn limit_line(t: &str, max: usize, candidates: usize, added: usize) -> String {
    format!(
        "{t}: map.max_gaussians = {max} limited densification: added {added} of {candidates} candidate Gaussians"
    )
}

/// `log.txt`, flushed per line so `tail -f log.txt` follows a long run.
struct Log {
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
}

impl Log {
    fn open(path: PathBuf, append: bool) -> Result<Self> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(append)
            .truncate(!append)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        Ok(Self {
            file: std::io::BufWriter::new(f),
            path,
        })
    }
    fn line(&mut self, s: &str) -> Result<()> {
        writeln!(self.file, "{s}")
            .and_then(|_| self.file.flush())
            .map_err(|e| Error::io(&self.path, e))
    }
}

/// The processed frames of a run as a dataset, for the evaluation: frame
/// `j` is dataset frame `indices[j]` and keeps that index.
struct Processed<'a> {
    ds: &'a dyn Dataset,
    indices: &'a [usize],
}

impl Dataset for Processed<'_> {
    fn name(&self) -> String {
        self.ds.name()
    }
    fn len(&self) -> usize {
        self.indices.len()
    }
    fn intrinsics(&self) -> Intrinsics {
        self.ds.intrinsics()
    }
    fn num_classes(&self) -> Option<usize> {
        self.ds.num_classes()
    }
    fn frame(&self, j: usize) -> Result<Frame> {
        let i = *self.indices.get(j).ok_or_else(|| {
            Error::internal(format!("processed frame {j} of {}", self.indices.len()))
        })?;
        self.ds.frame(i)
    }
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
    let opts = RunOptions {
        max_frames,
        ..Default::default()
    };
    run_with(cfg, runs_dir, &opts, progress)
}

/// [`run`] with a stop request, checkpoint and report overrides.
pub fn run_with(
    cfg: &SlamConfig,
    runs_dir: &Path,
    opts: &RunOptions,
    progress: Progress,
) -> Result<RunOutput> {
    let start = Instant::now();
    let mut cfg = cfg.clone();
    apply_overrides(&mut cfg, opts);
    cfg.validate()?;
    if opts.max_frames == Some(0) {
        return Err(Error::config("frames", "must be at least 1"));
    }
    let (ds, summary) = crate::data::open_quiet(&cfg.dataset)?;
    if ds.is_empty() {
        return Err(Error::invalid(ds.name(), "dataset has no frames"));
    }
    let n = opts.max_frames.map_or(ds.len(), |m| m.min(ds.len()));
    // Pin the frame range so the written config (and the evaluation) match.
    let (ds, summary) = if n < ds.len() {
        let d = &mut cfg.dataset;
        d.end = Some(d.start + (n - 1) * d.stride + 1);
        crate::data::open_quiet(&cfg.dataset)?
    } else {
        (ds, summary)
    };
    let dir = runs_dir.join(cfg.run_name());
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    // A checkpoint of an earlier run of the same name must not be resumed
    // into this one.
    for f in [checkpoint::FILE, checkpoint::TEMP_FILE] {
        let p = dir.join(f);
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    std::fs::write(dir.join("config.toml"), cfg.to_toml()?)
        .map_err(|e| Error::io(dir.join("config.toml"), e))?;
    let mut log = Log::open(dir.join("log.txt"), false)?;
    log.line(&summary)?;
    log.line(&format!(
        "method {} · seed {} · {} frames · rayon threads {}",
        cfg.method_name(),
        cfg.seed,
        n,
        rayon::current_num_threads()
    ))?;
    let num_classes = ds.num_classes().unwrap_or(0);
    let sys = System::new(cfg.clone(), ds.intrinsics(), num_classes)?;
    let prog = RunProgress {
        frames_total: n,
        ..Default::default()
    };
    Driver {
        cfg,
        dir,
        ds,
        sys,
        prog,
        log,
        start,
    }
    .drive(opts, progress)
}

/// Continues the run in `run_dir` from its `checkpoint.safetensors`, with
/// the config stored in the checkpoint (`opts` may change
/// `checkpoint_every` and `eval.report`; `max_frames` must be `None`). The
/// outputs are those of the uninterrupted run, bit for bit (trajectories,
/// map, metrics; wall times aside); `log.txt` is appended to. A stale
/// `checkpoint.safetensors.tmp` (a write that was cut short) is removed.
pub fn resume(run_dir: &Path, opts: &RunOptions, progress: Progress) -> Result<RunOutput> {
    let start = Instant::now();
    if opts.max_frames.is_some() {
        return Err(Error::config(
            "frames",
            "cannot be changed on resume (the checkpoint's config fixes the range)",
        ));
    }
    let ck_path = run_dir.join(checkpoint::FILE);
    let tmp = run_dir.join(checkpoint::TEMP_FILE);
    let stale = tmp.exists();
    if stale {
        std::fs::remove_file(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    if !ck_path.is_file() {
        return Err(Error::invalid(
            "resume",
            format!(
                "{} not found: no checkpoint to resume from (a finished run removes its checkpoint)",
                ck_path.display()
            ),
        ));
    }
    let ck = checkpoint::read(&ck_path)?;
    let mut cfg = ck.config;
    apply_overrides(&mut cfg, opts);
    cfg.validate()?;
    let (ds, summary) = crate::data::open_quiet(&cfg.dataset)?;
    let p = &ck.progress;
    let mismatch = |what: String| {
        Error::parse(
            &ck_path,
            None,
            format!("does not fit dataset {}: {what}", ds.name()),
        )
    };
    if ds.len() != p.frames_total {
        return Err(mismatch(format!(
            "{} frames, the checkpoint's run has {}",
            ds.len(),
            p.frames_total
        )));
    }
    if ds.intrinsics() != ck.intrinsics {
        return Err(mismatch(format!(
            "intrinsics {:?}, the checkpoint has {:?}",
            ds.intrinsics(),
            ck.intrinsics
        )));
    }
    let c = ds.num_classes().unwrap_or(0);
    if c != ck.system.map.num_classes {
        return Err(mismatch(format!(
            "{c} classes, the checkpoint's map has {}",
            ck.system.map.num_classes
        )));
    }
    std::fs::write(run_dir.join("config.toml"), cfg.to_toml()?)
        .map_err(|e| Error::io(run_dir.join("config.toml"), e))?;
    let mut log = Log::open(run_dir.join("log.txt"), true)?;
    log.line(&summary)?;
    log.line(&format!(
        "resumed from {} at frame {} of {} ({} processed, {} skipped){} · rayon threads {}",
        ck_path.display(),
        p.next_frame,
        p.frames_total,
        p.processed.len(),
        p.skipped.len(),
        if stale {
            "; removed an unfinished checkpoint.safetensors.tmp"
        } else {
            ""
        },
        rayon::current_num_threads()
    ))?;
    let sys = System::from_state(cfg.clone(), ck.intrinsics, ck.system)
        .map_err(|e| Error::parse(&ck_path, None, e.to_string()))?;
    Driver {
        cfg,
        dir: run_dir.to_path_buf(),
        ds,
        sys,
        prog: ck.progress,
        log,
        start,
    }
    .drive(opts, progress)
}

fn apply_overrides(cfg: &mut SlamConfig, opts: &RunOptions) {
    if let Some(k) = opts.checkpoint_every {
        cfg.checkpoint_every = k;
    }
    if let Some(r) = opts.report {
        cfg.eval.report = r;
    }
}

/// Why the loop ended early, and whether the state is the consistent one
/// after a whole frame (then a checkpoint of it can be resumed).
struct Stop {
    error: Error,
    consistent: bool,
}

/// The loop and the outputs, shared by a fresh run and a resumed one.
struct Driver {
    cfg: SlamConfig,
    dir: PathBuf,
    ds: Box<dyn Dataset>,
    sys: System,
    prog: RunProgress,
    log: Log,
    /// Start of this process's part of the run (earlier parts are in
    /// `prog.wall_seconds`).
    start: Instant,
}

impl Driver {
    fn wall(&self) -> f64 {
        self.prog.wall_seconds + self.start.elapsed().as_secs_f64()
    }

    fn checkpoint(&mut self) -> Result<()> {
        let mut prog = std::mem::take(&mut self.prog);
        let wall_before = prog.wall_seconds;
        prog.wall_seconds = wall_before + self.start.elapsed().as_secs_f64();
        let r = checkpoint::write(&self.dir, &self.sys, &prog);
        prog.wall_seconds = wall_before;
        self.prog = prog;
        let (path, bytes) = r?;
        self.log.line(&format!(
            "checkpoint after frame {} ({} frames done): {} ({:.1} MB)",
            self.prog.next_frame.saturating_sub(1),
            self.prog.next_frame,
            path.display(),
            bytes as f64 / 1e6
        ))
    }

    /// Reads frame `i` and checks it against the system; the error is a
    /// bad frame.
    fn read_frame(&mut self, i: usize) -> Result<Frame> {
        let t = Instant::now();
        let f = self.ds.frame(i);
        self.prog.io_seconds += t.elapsed().as_secs_f64();
        let f = f?;
        self.sys.check_frame(&f)?;
        Ok(f)
    }

    /// One frame: read, process (or skip), log. `Err` stops the loop.
    fn step(&mut self, i: usize, progress: &mut Progress) -> std::result::Result<(), Stop> {
        let n = self.prog.frames_total;
        let consistent = |error| Stop {
            error,
            consistent: true,
        };
        let frame = match self.read_frame(i) {
            Ok(f) => f,
            Err(e) if self.cfg.dataset.on_bad_frame == OnBadFrame::Skip => {
                let pose = self.sys.skip();
                self.prog.skipped.push(SkippedFrame {
                    frame: i,
                    reason: e.to_string(),
                });
                self.prog.next_frame = i + 1;
                let t = pose.inverse().translation;
                return self
                    .log
                    .line(&format!(
                        "frame {i:5}  SKIPPED (dataset.on_bad_frame = \"skip\"): {e}; pose = motion-model prediction ({:.4}, {:.4}, {:.4}) m, not in the trajectories",
                        t.x, t.y, t.z
                    ))
                    .map_err(consistent);
            }
            Err(e) => return Err(consistent(e)),
        };
        let r = self.sys.process(&frame).map_err(|error| Stop {
            error,
            consistent: false,
        })?;
        self.prog.next_frame = i + 1;
        self.prog.processed.push(i);
        self.prog.timestamps.push(frame.timestamp);
        self.prog.gt_wc.push(frame.gt_pose_wc);
        self.prog.records.push(FrameRecord::from_result(&r));
        self.log.line(&log_line(&r)).map_err(consistent)?;
        if let Some(c) = r.limited_from {
            let line = limit_line(
                &format!("frame {i}"),
                self.cfg.map.max_gaussians,
                c,
                r.added,
            );
            self.log.line(&line).map_err(consistent)?;
        }
        progress(&r, &self.sys.timing(), n);
        Ok(())
    }

    fn drive(mut self, opts: &RunOptions, mut progress: Progress) -> Result<RunOutput> {
        let n = self.prog.frames_total;
        let every = self.cfg.checkpoint_every;
        let mut stop: Option<Stop> = None;
        while self.prog.next_frame < n {
            if let Some(reason) = opts.stop.and_then(|f| f()) {
                stop = Some(Stop {
                    error: Error::Interrupted { reason },
                    consistent: true,
                });
                break;
            }
            let i = self.prog.next_frame;
            if let Err(s) = self.step(i, &mut progress) {
                stop = Some(s);
                break;
            }
            let done = self.prog.next_frame;
            if every > 0 && done % every == 0 && done < n {
                if let Err(e) = self.checkpoint() {
                    // The state is fine, but checkpointing again at the stop
                    // would most likely fail the same way.
                    stop = Some(Stop {
                        error: e,
                        consistent: false,
                    });
                    break;
                }
            }
        }
        if stop.is_none() {
            match self.sys.finish() {
                Ok(Some((added, stats, pruned))) => {
                    let line = format!(
                        "final mapping round on frame {}: {added} Gaussians added, {} pruned, mean loss {:.4e}",
                        n - 1,
                        pruned.transparent + pruned.too_big,
                        stats.mean_total
                    );
                    let mut r = self.log.line(&line);
                    if let (Ok(()), Some(c)) = (&r, self.sys.last_round_limited()) {
                        let max = self.cfg.map.max_gaussians;
                        r = self
                            .log
                            .line(&limit_line("final mapping round", max, c, added));
                    }
                    if let Err(e) = r {
                        stop = Some(Stop {
                            error: e,
                            consistent: false,
                        });
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    stop = Some(Stop {
                        error: e,
                        consistent: false,
                    })
                }
            }
        }
        if let Some(s) = &stop {
            let last = self.prog.processed.last().copied();
            let line = format!(
                "STOPPING after {} processed frames (last frame {}): {}",
                self.prog.processed.len(),
                last.map_or("none".into(), |f| f.to_string()),
                s.error
            );
            let _ = self.log.line(&line);
            if s.consistent {
                if let Err(e) = self.checkpoint() {
                    let _ = self.log.line(&format!("could not write a checkpoint: {e}"));
                }
            } else {
                let _ = self.log.line(
                    "no checkpoint of this state (stopped inside a frame, or the checkpoint write failed); --resume continues from the last one written, if any",
                );
            }
        }
        let (metrics, mut errors) = self.outputs(stop.as_ref().map(|s| &s.error));
        let complete = stop.is_none() && errors.is_empty();
        if complete {
            // Nothing is left to resume; a checkpoint holds the whole map
            // and every keyframe image, often more than the outputs.
            let p = self.dir.join(checkpoint::FILE);
            if p.exists() {
                if let Err(e) = std::fs::remove_file(&p) {
                    errors.push(Error::io(&p, e));
                }
            }
        }
        if let Some(first) = stop
            .map(|s| s.error)
            .or_else(|| (!errors.is_empty()).then(|| errors.remove(0)))
        {
            for e in &errors {
                let _ = self.log.line(&format!("also: {e}"));
            }
            let err = Error::Stopped {
                dir: self.dir.clone(),
                frames: self.prog.processed.len(),
                cause: Box::new(first),
            };
            let _ = self.log.line(&format!("error: {err}"));
            return Err(err);
        }
        Ok(RunOutput {
            dir: self.dir,
            metrics,
            timing: self.sys.timing(),
            num_gaussians: self.sys.map().len(),
        })
    }

    /// Writes every output of the processed frames, best effort: a step that
    /// fails is recorded and the steps that do not need it still run.
    /// `stopped` is the error that ended the loop early, if any.
    fn outputs(&mut self, stopped: Option<&Error>) -> (Metrics, Vec<Error>) {
        let mut errors: Vec<Error> = Vec::new();
        let dir = self.dir.clone();
        let p = &self.prog;
        let poses: Vec<_> = p
            .processed
            .iter()
            .map(|&i| self.sys.trajectory_cw()[i])
            .collect();
        let est = match write_trajectories(&dir, &p.timestamps, &poses, &p.gt_wc) {
            Ok(e) => Some(e),
            Err(e) => {
                errors.push(e);
                None
            }
        };
        if let Err(e) = write_csv(&dir.join("frames.csv"), &p.records) {
            errors.push(e);
        }
        if let Err(e) = crate::map::ply::write_ply(&dir.join("map.ply"), self.sys.map()) {
            errors.push(e);
        }
        let mut renders = None;
        if self.cfg.eval.renders && !p.processed.is_empty() {
            let rdir = dir.join("renders");
            let r = std::fs::create_dir_all(&rdir)
                .map_err(|e| Error::io(&rdir, e))
                .and_then(|_| {
                    let eval: Vec<usize> = p
                        .processed
                        .iter()
                        .copied()
                        .filter(|&i| is_eval_frame(i))
                        .collect();
                    for i in eval {
                        let pose = self.sys.trajectory_cw()[i];
                        let out = self.sys.render(&pose)?;
                        write_renders(&rdir, i, &out, self.cfg.semantic.gamma)?;
                    }
                    Ok(())
                });
            match r {
                Ok(()) => renders = Some(rdir),
                Err(e) => errors.push(e),
            }
        }
        let p = &self.prog;
        let opts = EvalOptions {
            depth_threshold_m: self.cfg.eval.depth_threshold,
            boundary_tolerance_px: self.cfg.eval.boundary_tolerance,
            lpips: self.cfg.eval.lpips,
            ..Default::default()
        };
        let view = Processed {
            ds: self.ds.as_ref(),
            indices: &p.processed,
        };
        let mut metrics = match &est {
            Some(est) if !p.processed.is_empty() => {
                match evaluate(&view, est, "traj_est.txt", renders.as_deref(), &opts) {
                    Ok(m) => m,
                    Err(e) => {
                        errors.push(e);
                        Metrics::default()
                    }
                }
            }
            _ => Metrics::default(),
        };
        metrics.dataset = self.ds.name();
        metrics.frames = p.processed.len();
        let timing = self.sys.timing();
        let mut phases = PhaseTimes::new();
        phases.frames = timing.frames;
        phases.tracking_s = timing.tracking_seconds;
        phases.mapping_s = timing.mapping_seconds;
        // Whole loop including frame loading (docs/CONVENTIONS.md §5: frames / total wall time).
        phases.total_s = timing.total_seconds + p.io_seconds;
        metrics.timing = Some(phases.summary());
        let reason = stopped.or(errors.first()).map(|e| e.to_string());
        metrics.run = Some(RunStatus {
            complete: reason.is_none(),
            stop_reason: reason,
            last_frame: p.processed.last().copied(),
            frames_processed: p.processed.len(),
            frames_skipped: p.skipped.len(),
            skipped: p.skipped.clone(),
            peak_rss_bytes: crate::eval::timing::peak_rss_bytes(),
        });
        if let Err(e) = metrics.write_json(&dir.join("metrics.json")) {
            errors.push(e);
        }
        let wall = self.wall();
        let mut lines = vec![
            format!(
                "final map: {} Gaussians; frame loading {:.2}s; wall time {wall:.2}s",
                self.sys.map().len(),
                p.io_seconds,
            ),
            timing.breakdown(),
        ];
        if !p.skipped.is_empty() {
            lines.push(format!(
                "skipped {} bad frames: {:?}",
                p.skipped.len(),
                p.skipped.iter().map(|s| s.frame).collect::<Vec<_>>()
            ));
        }
        let rast = self.sys.rasterizer();
        if let Some(dev) = rast.device_name() {
            let x = rast.transfers();
            let per = |v: f64| v / timing.frames.max(1) as f64;
            lines.push(format!(
                "render backend {} on {dev}: per frame {:.2} MB up ({:.1} ms), {:.2} MB down \
                 ({:.1} ms incl. kernels), {:.0} kernel submits",
                self.cfg.render.backend,
                per(x.upload_bytes as f64) / 1e6,
                per(x.upload_s) * 1e3,
                per(x.download_bytes as f64) / 1e6,
                per(x.download_s) * 1e3,
                per(x.submits as f64)
            ));
        }
        if let Some(b) = crate::eval::timing::peak_rss_bytes() {
            lines.push(format!("peak RSS {:.0} MB", b as f64 / 1e6));
        }
        lines.push(metrics.table());
        for l in lines {
            if let Err(e) = self.log.line(&l) {
                errors.push(e);
                break;
            }
        }
        if self.cfg.eval.report && !self.prog.processed.is_empty() {
            match crate::report::write_report(&dir) {
                Ok(rep) => {
                    let line = format!(
                        "report: {} files in report/ in {:.2}s ({:.1} % of the run's wall time {wall:.2}s)",
                        rep.files.len(),
                        rep.seconds,
                        100.0 * rep.seconds / wall
                    );
                    if let Err(e) = self.log.line(&line) {
                        errors.push(e);
                    }
                }
                Err(e) => errors.push(e),
            }
        }
        (metrics, errors)
    }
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
