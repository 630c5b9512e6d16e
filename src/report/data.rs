//! What the report reads from a run folder, and the per-frame series it
//! derives with the evaluation's own functions (association, the ATE
//! alignment, RPE steps), so the plots show exactly what `metrics.json` sums up.

use super::plot::{ErrorSeries, LoopSeries};
use crate::eval::Metrics;
use crate::eval::trajectory::{align_poses, associate_pairs, rpe_steps};
use crate::geom::Pose;
use crate::geom::tum::{Stamped, read_tum};
use crate::slam::SlamConfig;
use crate::slam::frame_log::{FrameRecord, read_csv};
use crate::{Error, Result};
use glam::DVec3;
use std::path::{Path, PathBuf};

/// A finished run folder, as written by [`crate::slam::run::run`].
#[derive(Clone, Debug)]
pub struct RunData {
    pub dir: PathBuf,
    /// The resolved `config.toml` (names the dataset for the input frames).
    pub config: SlamConfig,
    pub metrics: Metrics,
    /// `frames.csv`, one record per frame.
    pub frames: Vec<FrameRecord>,
    /// `traj_est.txt`: one camera-to-world pose per frame.
    pub est: Vec<Stamped>,
    /// `traj_gt.txt`; empty when the run has no GT.
    pub gt: Vec<Stamped>,
}

impl RunData {
    /// Reads `config.toml`, `metrics.json`, `frames.csv`, `traj_est.txt` and
    /// (when present) `traj_gt.txt` from `dir`. Errors name the file.
    pub fn load(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(Error::invalid(
                "run folder",
                format!("{} is not a folder", dir.display()),
            ));
        }
        let config = SlamConfig::from_file(&dir.join("config.toml"))?;
        let metrics = Metrics::read_json(&dir.join("metrics.json"))?;
        let frames = read_csv(&dir.join("frames.csv"))?;
        let est = read_tum(&dir.join("traj_est.txt"))?;
        if est.len() != frames.len() {
            return Err(Error::invalid(
                dir.join("traj_est.txt").display().to_string(),
                format!(
                    "{} poses but frames.csv has {} frames",
                    est.len(),
                    frames.len()
                ),
            ));
        }
        let gpath = dir.join("traj_gt.txt");
        let gt = if gpath.exists() {
            read_tum(&gpath)?
        } else {
            Vec::new()
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            config,
            metrics,
            frames,
            est,
            gt,
        })
    }

    /// Frames where tracking was LOST.
    pub fn lost(&self) -> Vec<usize> {
        self.frames.iter().filter(|f| f.lost).map(|f| f.t).collect()
    }

    /// Keyframe indices t.
    pub fn keyframes(&self) -> Vec<usize> {
        self.frames
            .iter()
            .filter(|f| f.keyframe)
            .map(|f| f.t)
            .collect()
    }

    /// The loop's per-frame series.
    pub fn loop_series(&self) -> LoopSeries {
        let col = |f: fn(&FrameRecord) -> f64| self.frames.iter().map(f).collect();
        LoopSeries {
            track_loss_before: col(|f| f.track_loss_before),
            track_loss_after: col(|f| f.track_loss_after),
            gaussians: col(|f| f.gaussians as f64),
            // Frame 0 is seeded, not tracked; only mapped frames have mapping time.
            tracking_s: col(|f| if f.t > 0 { f.tracking_s } else { f64::NAN }),
            mapping_s: col(|f| if f.mapped { f.mapping_s } else { f64::NAN }),
        }
    }

    /// The association tolerance the evaluation used (seconds).
    pub fn max_dt_s(&self) -> f64 {
        self.metrics
            .trajectory
            .as_ref()
            .map_or(crate::eval::EvalOptions::default().max_dt_s, |t| t.max_dt_s)
    }
}

/// The trajectory pair as the plots show it.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryErrors {
    /// GT camera centres of the evaluated frames, metres.
    pub gt_centres: Vec<DVec3>,
    /// Every estimated camera centre (all frames) moved by the ATE alignment.
    pub est_aligned: Vec<DVec3>,
    /// Per estimated frame: ATE position error in cm (NaN without GT).
    pub est_error_cm: Vec<f64>,
    pub series: ErrorSeries,
    /// Frames with no GT pose associated (not evaluated).
    pub no_gt: Vec<usize>,
}

/// Pairs GT with the estimate as the evaluation does (nearest timestamp
/// within `max_dt` s), aligns them with the ATE alignment and returns the
/// per-frame errors. `est` has one pose per frame, frame t at index t.
pub fn trajectory_errors(gt: &[Stamped], est: &[Stamped], max_dt: f64) -> Result<TrajectoryErrors> {
    let pairs = associate_pairs(gt, est, max_dt, "traj_est.txt")?;
    let g: Vec<Pose> = pairs.iter().map(|&(i, _)| gt[i].pose).collect();
    let e: Vec<Pose> = pairs.iter().map(|&(_, j)| est[j].pose).collect();
    let a = align_poses(&g, &e)?;
    let (rpe_cm, rpe_deg) = if g.len() >= 2 {
        rpe_steps(&g, &e)?
    } else {
        (Vec::new(), Vec::new())
    };
    // Step i -> i+1 is shown at the frame it ends on.
    let lead = |v: Vec<f64>| {
        std::iter::once(f64::NAN)
            .chain(v)
            .take(pairs.len())
            .collect()
    };
    let mut est_error_cm = vec![f64::NAN; est.len()];
    for (k, &(_, j)) in pairs.iter().enumerate() {
        est_error_cm[j] = 100.0 * a.position_m[k];
    }
    let no_gt = (0..est.len())
        .filter(|&j| est_error_cm[j].is_nan())
        .collect();
    Ok(TrajectoryErrors {
        gt_centres: g.iter().map(|p| p.translation).collect(),
        est_aligned: est
            .iter()
            .map(|s| a.alignment.apply(s.pose.translation))
            .collect(),
        est_error_cm,
        series: ErrorSeries {
            frames: pairs.iter().map(|&(_, j)| j).collect(),
            ate_cm: a.position_m.iter().map(|m| 100.0 * m).collect(),
            ate_deg: a.rotation_deg,
            rpe_cm: lead(rpe_cm),
            rpe_deg: lead(rpe_deg),
        },
        no_gt,
    })
}
