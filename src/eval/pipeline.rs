//! The evaluation pipeline: a dataset, an estimated trajectory and (optionally)
//! a renders folder in, a [`Metrics`] record out.
//!
//! Renders folder layout (project-wide, written by the SLAM `run`), `%06d` =
//! dataset frame index, one set per eval frame ([`super::is_eval_frame`]):
//! `color_%06d.png` (RGB), `depth_%06d.exr` (metres), `sem_%06d.png` (16-bit
//! class ids = argmax), `uncert_%06d.exr` (uncertainty, higher = less certain;
//! optional: used when the folder holds any, then required for every eval frame).

use super::auroc::{AurocAccumulator, error_detection_auroc};
use super::boundary::{BoundaryF1, BoundaryF1Accumulator, DEFAULT_TOLERANCE_PX, frame_boundary_f1};
use super::image::{MS_SSIM_MIN_SIDE, depth_l1, ms_ssim, psnr, psnr_splatam_compat, ssim};
use super::lpips::{LPIPS_MIN_SIDE, Lpips};
use super::report::{
    FrameImageMetrics, InputLabelMetrics, Metrics, RenderMetrics, SemanticMetrics,
    TrajectoryMetrics,
};
use super::semantic::{Confusion, MiouAccumulator, MiouResult, depth_inconsistent_mask};
use super::trajectory::{associate_pairs, ate, rpe};
use crate::data::Dataset;
use crate::geom::Pose;
use crate::geom::tum::Stamped;
use crate::img::{Image, LabelMap};
use crate::{Error, Result, io};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Evaluation settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalOptions {
    /// Timestamp association tolerance, seconds (default 0.02).
    pub max_dt_s: f64,
    /// Boundary F1 tolerance θ, pixels (default 3).
    pub boundary_tolerance_px: f64,
    /// Depth-inconsistent threshold on `|rendered − sensor|`, metres (default 0.05).
    pub depth_threshold_m: f64,
    /// Compute LPIPS for the rendered colour images (default true; the
    /// slowest image metric, costs in docs/BENCHMARKS.md).
    pub lpips: bool,
}

impl EvalOptions {
    /// Errors naming the option when a value is not finite and ≥ 0.
    pub fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("max_dt", self.max_dt_s),
            ("boundary_tolerance", self.boundary_tolerance_px),
            ("depth_threshold", self.depth_threshold_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::config(key, format!("{v} is not a finite value ≥ 0")));
            }
        }
        Ok(())
    }
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            max_dt_s: 0.02,
            boundary_tolerance_px: DEFAULT_TOLERANCE_PX,
            depth_threshold_m: 0.05,
            lpips: true,
        }
    }
}

/// The render files of one frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RenderPaths {
    pub color: PathBuf,
    pub depth: PathBuf,
    pub sem: PathBuf,
    pub uncert: PathBuf,
}

impl RenderPaths {
    /// Paths of frame `t`'s renders inside `dir`.
    pub fn new(dir: &Path, t: usize) -> Self {
        Self {
            color: dir.join(format!("color_{t:06}.png")),
            depth: dir.join(format!("depth_{t:06}.exr")),
            sem: dir.join(format!("sem_{t:06}.png")),
            uncert: dir.join(format!("uncert_{t:06}.exr")),
        }
    }
}

/// What one label map contributes on one eval frame: the confusion counts
/// over all labelled pixels and over the depth-inconsistent ones, and the
/// frame's boundary F1.
struct LabelScores {
    confusion: Confusion,
    inconsistent: Confusion,
    boundary: Option<f64>,
}

impl LabelScores {
    /// Scores `pred` against `gt`, `mask` = the frame's depth-inconsistent pixels.
    fn new(gt: &LabelMap, pred: &LabelMap, mask: &[bool], opts: &EvalOptions) -> Result<Self> {
        Ok(Self {
            confusion: Confusion::from_maps(gt, pred, None)?,
            inconsistent: Confusion::from_maps(gt, pred, Some(mask))?,
            boundary: frame_boundary_f1(gt, pred, opts.boundary_tolerance_px)?,
        })
    }
}

/// mIoU, depth-inconsistent mIoU and boundary F1 over the eval frames, in frame order.
fn summarise<'a>(
    frames: impl Iterator<Item = &'a LabelScores>,
    opts: &EvalOptions,
) -> (MiouResult, MiouResult, BoundaryF1) {
    let (mut all, mut inc) = (MiouAccumulator::new(), MiouAccumulator::new());
    let mut bf = BoundaryF1Accumulator::new(opts.boundary_tolerance_px);
    for s in frames {
        all.add(&s.confusion);
        inc.add(&s.inconsistent);
        bf.add(s.boundary);
    }
    (all.result(), inc.result(), bf.result())
}

/// What one eval frame contributes to the semantic metrics.
struct FrameSemantic {
    /// The rendered labels.
    render: LabelScores,
    /// The 2D input labels the system was given, scored the same way
    /// (only where the dataset has separate clean labels).
    input: Option<LabelScores>,
    auroc: Option<super::auroc::Auroc>,
}

#[derive(Default)]
struct FrameResult {
    timestamp: f64,
    gt: Option<Pose>,
    image: Option<FrameImageMetrics>,
    semantic: Option<FrameSemantic>,
}

/// Reads a render and checks its shape; `finite` also rejects NaN/Inf
/// (uncertainty maps may hold NaN: AUROC drops and counts those).
fn read_checked(
    path: &Path,
    reader: fn(&Path) -> Result<Image>,
    (w, h, c): (usize, usize, usize),
    finite: bool,
) -> Result<Image> {
    let img = reader(path)?;
    if img.width != w || img.height != h || img.channels != c {
        return Err(Error::image(
            path,
            format!(
                "is {}x{}x{}, the dataset frame is {w}x{h}x{c}",
                img.width, img.height, img.channels
            ),
        ));
    }
    if finite {
        img.check_finite(&path.display().to_string())?;
    }
    Ok(img)
}

fn eval_frame(
    ds: &dyn Dataset,
    i: usize,
    renders: Option<&Path>,
    use_uncert: bool,
    net: Option<&Lpips>,
    opts: &EvalOptions,
) -> Result<FrameResult> {
    let f = ds.frame(i)?;
    let mut out = FrameResult {
        timestamp: f.timestamp,
        gt: f.gt_pose_wc,
        ..Default::default()
    };
    // The frame's own index names its renders: a dataset view that leaves
    // frames out (a run's skipped frames) keeps the indices of the rest.
    let t = f.index;
    let Some(dir) = renders.filter(|_| super::is_eval_frame(t)) else {
        return Ok(out);
    };
    let p = RenderPaths::new(dir, t);
    let (w, h) = (f.color.width, f.color.height);
    let color = read_checked(&p.color, io::read_color, (w, h, 3), true)?;
    let depth = read_checked(&p.depth, io::read_exr, (w, h, 1), true)?;
    let ms = if w.min(h) >= MS_SSIM_MIN_SIDE {
        Some(ms_ssim(&color, &f.color)?)
    } else {
        None
    };
    let lp = match net {
        Some(net) if w.min(h) >= LPIPS_MIN_SIDE => Some(net.distance(&color, &f.color)?),
        _ => None,
    };
    out.image = Some(FrameImageMetrics {
        frame: t,
        psnr: psnr(&color, &f.color)?,
        psnr_splatam_compat: psnr_splatam_compat(&color, &f.color, &f.depth)?,
        ssim: ssim(&color, &f.color)?,
        ms_ssim: ms,
        lpips: lp,
        depth_l1_cm: depth_l1(&depth, &f.depth)?.cm,
    });
    if let Some(gt) = f.eval_labels.as_ref().or(f.labels.as_ref()) {
        let pred = io::read_labels_png(&p.sem)?;
        check_labels(&p.sem, &pred, gt)?;
        let mask = depth_inconsistent_mask(&depth, &f.depth, opts.depth_threshold_m)?;
        let auroc = if use_uncert {
            let u = read_checked(&p.uncert, io::read_exr, (w, h, 1), false)?;
            Some(error_detection_auroc(gt, &pred, &u)?)
        } else {
            None
        };
        // The input labels are scored only against separate clean labels
        // (against themselves they would score 100 %).
        let input = match (f.labels.as_ref(), f.eval_labels.as_ref()) {
            (Some(input), Some(clean)) => Some(LabelScores::new(clean, input, &mask, opts)?),
            _ => None,
        };
        out.semantic = Some(FrameSemantic {
            render: LabelScores::new(gt, &pred, &mask, opts)?,
            input,
            auroc,
        });
    }
    Ok(out)
}

/// True when `dir` holds any `uncert_*.exr` (the first eval frame of a
/// run that skipped frame 0 is not frame 0).
fn has_uncert(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|rd| {
        rd.flatten().any(|e| {
            let n = e.file_name();
            let n = n.to_string_lossy();
            n.starts_with("uncert_") && n.ends_with(".exr")
        })
    })
}

fn check_labels(path: &Path, pred: &LabelMap, gt: &LabelMap) -> Result<()> {
    if pred.width != gt.width || pred.height != gt.height {
        return Err(Error::image(
            path,
            format!(
                "is {}x{}, the GT labels are {}x{}",
                pred.width, pred.height, gt.width, gt.height
            ),
        ));
    }
    Ok(())
}

/// Evaluates `est` (camera-to-world, one pose per dataset frame, stamped
/// with the frames' timestamps) and, with `renders`, the rendered images of
/// every eval frame. `est_name` names the trajectory in error messages.
/// Frames are loaded in parallel; results are combined in frame order.
pub fn evaluate(
    ds: &dyn Dataset,
    est: &[Stamped],
    est_name: &str,
    renders: Option<&Path>,
    opts: &EvalOptions,
) -> Result<Metrics> {
    opts.validate()?;
    let n = ds.len();
    if n == 0 {
        return Err(Error::invalid(ds.name(), "dataset has no frames"));
    }
    if est.len() != n {
        return Err(Error::invalid(
            est_name,
            format!(
                "{} poses, but dataset `{}` has {n} frames (one pose per frame expected)",
                est.len(),
                ds.name()
            ),
        ));
    }
    if let Some(dir) = renders {
        if !dir.is_dir() {
            return Err(Error::image(dir, "renders folder not found"));
        }
    }
    let use_uncert = renders.is_some_and(has_uncert);
    let net = if opts.lpips && renders.is_some() {
        Some(Lpips::alex()?)
    } else {
        None
    };
    let frames: Vec<FrameResult> = (0..n)
        .into_par_iter()
        .map(|i| eval_frame(ds, i, renders, use_uncert, net, opts))
        .collect::<Result<_>>()?;

    let mut metrics = Metrics {
        dataset: ds.name(),
        frames: n,
        ..Default::default()
    };

    // Trajectory over frames with a GT pose.
    let gt: Vec<Stamped> = frames
        .iter()
        .filter_map(|f| {
            f.gt.map(|pose| Stamped {
                timestamp: f.timestamp,
                pose,
            })
        })
        .collect();
    if !gt.is_empty() {
        let pairs = associate_pairs(&gt, est, opts.max_dt_s, est_name)?;
        let g: Vec<Pose> = pairs.iter().map(|&(i, _)| gt[i].pose).collect();
        let e: Vec<Pose> = pairs.iter().map(|&(_, j)| est[j].pose).collect();
        metrics.trajectory = Some(TrajectoryMetrics {
            ate: ate(&g, &e)?,
            rpe: if g.len() >= 2 {
                Some(rpe(&g, &e)?)
            } else {
                None
            },
            poses_evaluated: g.len(),
            frames_without_gt: n - gt.len(),
            max_dt_s: opts.max_dt_s,
        });
    }

    let per_frame: Vec<FrameImageMetrics> = frames.iter().filter_map(|f| f.image.clone()).collect();
    if !per_frame.is_empty() {
        let k = per_frame.len() as f64;
        let mean = |g: fn(&FrameImageMetrics) -> f64| per_frame.iter().map(g).sum::<f64>() / k;
        let ms: Option<Vec<f64>> = per_frame.iter().map(|f| f.ms_ssim).collect();
        let lp: Option<Vec<f64>> = per_frame.iter().map(|f| f.lpips).collect();
        metrics.rendering = Some(RenderMetrics {
            eval_frames: per_frame.len(),
            psnr: mean(|f| f.psnr),
            psnr_splatam_compat: mean(|f| f.psnr_splatam_compat),
            ssim: mean(|f| f.ssim),
            ms_ssim: ms.map(|v| v.iter().sum::<f64>() / k),
            lpips: lp.map(|v| v.iter().sum::<f64>() / k),
            depth_l1_cm: mean(|f| f.depth_l1_cm),
            per_frame,
        });
    }

    let sem: Vec<&FrameSemantic> = frames.iter().filter_map(|f| f.semantic.as_ref()).collect();
    if !sem.is_empty() {
        let mut au = AurocAccumulator::new();
        for a in sem.iter().filter_map(|s| s.auroc.as_ref()) {
            au.add(a);
        }
        let (miou, depth_inconsistent_miou, boundary_f1) =
            summarise(sem.iter().map(|s| &s.render), opts);
        // Present only when every eval frame had input and clean labels.
        let inputs: Option<Vec<&LabelScores>> = sem.iter().map(|s| s.input.as_ref()).collect();
        let input_labels = inputs.map(|v| {
            let (miou, depth_inconsistent_miou, boundary_f1) = summarise(v.into_iter(), opts);
            InputLabelMetrics {
                miou,
                depth_inconsistent_miou,
                boundary_f1,
            }
        });
        metrics.semantic = Some(SemanticMetrics {
            miou,
            depth_inconsistent_miou,
            depth_threshold_m: opts.depth_threshold_m,
            boundary_f1,
            error_auroc: use_uncert.then(|| au.result()),
            input_labels,
        });
    }
    Ok(metrics)
}

/// Reads the `[dataset]` section of a TOML config file (other sections are
/// ignored, so a full SLAM config works). Relative dataset paths are used as
/// written (relative to the working directory).
pub fn read_dataset_section(path: &Path) -> Result<crate::data::DatasetConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let table: toml::Table = toml::from_str(&text)
        .map_err(|e| Error::parse(path, None, format!("invalid TOML: {e}")))?;
    let section = table
        .get("dataset")
        .ok_or_else(|| Error::parse(path, None, "missing [dataset] section"))?;
    section
        .clone()
        .try_into()
        .map_err(|e| Error::parse(path, None, format!("[dataset]: {e}")))
}
