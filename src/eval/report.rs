//! The serialisable metrics record (`metrics.json`) and its plain-text table.
//! Non-finite values (NaN = undefined, +∞ = PSNR of identical images) are
//! written as JSON `null` by serde_json and printed as `n/a` / `inf`.

use super::auroc::AurocSummary;
use super::boundary::BoundaryF1;
use super::semantic::{MiouProtocol, MiouResult};
use super::timing::TimingSummary;
use super::trajectory::{Ate, Rpe};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fmt::Write;
use std::path::Path;

/// Everything `vcs-slam eval` (or the SLAM run) measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Dataset name.
    pub dataset: String,
    /// Frames in the dataset (after start/stride).
    pub frames: usize,
    pub trajectory: Option<TrajectoryMetrics>,
    pub rendering: Option<RenderMetrics>,
    pub semantic: Option<SemanticMetrics>,
    pub timing: Option<TimingSummary>,
    /// How the SLAM run that wrote this ended (absent from `vcs-slam eval`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunStatus>,
}

/// How a SLAM run ended: `metrics.json` key `run`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunStatus {
    /// False when the run stopped early; the metrics then cover the
    /// processed frames only.
    pub complete: bool,
    /// The error that stopped the run (`None` when complete).
    pub stop_reason: Option<String>,
    /// Dataset index of the last frame processed (`None` before any).
    pub last_frame: Option<usize>,
    /// Frames processed (skipped ones not included).
    pub frames_processed: usize,
    /// Frames left out under `dataset.on_bad_frame = "skip"`.
    pub frames_skipped: usize,
    pub skipped: Vec<SkippedFrame>,
    /// Peak resident set size of the process, bytes (`VmHWM`; `None` where
    /// the OS does not report it). Of the last process when resumed.
    pub peak_rss_bytes: Option<u64>,
}

/// A frame a run skipped, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkippedFrame {
    /// Dataset index (after start/stride).
    pub frame: usize,
    pub reason: String,
}

/// Trajectory metrics over the frames with a GT pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryMetrics {
    pub ate: Ate,
    /// `None` with fewer than 2 evaluated poses.
    pub rpe: Option<Rpe>,
    pub poses_evaluated: usize,
    /// Frames whose GT pose is unknown (e.g. ScanNet `-inf`); not evaluated.
    pub frames_without_gt: usize,
    /// Association tolerance, seconds.
    pub max_dt_s: f64,
}

/// Per-frame image metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameImageMetrics {
    pub frame: usize,
    pub psnr: f64,
    pub psnr_splatam_compat: f64,
    pub ssim: f64,
    pub ms_ssim: Option<f64>,
    /// LPIPS (AlexNet, v0.1); `None` when switched off or the image is
    /// smaller than `lpips::LPIPS_MIN_SIDE` on a side.
    pub lpips: Option<f64>,
    pub depth_l1_cm: f64,
}

/// Means over eval frames of the per-frame image metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RenderMetrics {
    pub eval_frames: usize,
    /// dB.
    pub psnr: f64,
    /// SplaTAM's masked per-channel PSNR (compat), dB.
    pub psnr_splatam_compat: f64,
    /// 3DGS-form SSIM.
    pub ssim: f64,
    /// MS-SSIM (SplaTAM's "SSIM"); `None` when the images are smaller than
    /// `image::MS_SSIM_MIN_SIDE` on a side.
    pub ms_ssim: Option<f64>,
    /// LPIPS (AlexNet, v0.1; lower = more similar); `None` when switched off
    /// (`eval.lpips = false`, `--no-lpips`) or the images are smaller than
    /// `lpips::LPIPS_MIN_SIDE` on a side.
    pub lpips: Option<f64>,
    /// cm, over valid sensor depth.
    pub depth_l1_cm: f64,
    pub per_frame: Vec<FrameImageMetrics>,
}

/// Semantic metrics over eval frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SemanticMetrics {
    pub miou: MiouResult,
    /// mIoU restricted to pixels with `|rendered − sensor depth| > depth_threshold_m`.
    pub depth_inconsistent_miou: MiouResult,
    pub depth_threshold_m: f64,
    pub boundary_f1: BoundaryF1,
    /// `None` without uncertainty maps.
    pub error_auroc: Option<AurocSummary>,
    /// The same metrics of the 2D input labels the system was given, scored
    /// against the clean labels on the same eval frames with the same
    /// depth-inconsistent mask (the render's); `None` unless the dataset has
    /// clean labels separate from its input labels (and in records written
    /// before this field existed).
    #[serde(default)]
    pub input_labels: Option<InputLabelMetrics>,
}

/// Semantic metrics of the INPUT labels against the clean labels: what the
/// map would score if it rendered exactly what it was given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputLabelMetrics {
    pub miou: MiouResult,
    /// Over the pixels where the RENDERED depth is inconsistent (the same
    /// mask as [`SemanticMetrics::depth_inconsistent_miou`]).
    pub depth_inconsistent_miou: MiouResult,
    pub boundary_f1: BoundaryF1,
}

impl Metrics {
    /// Writes pretty JSON to `path`.
    pub fn write_json(&self, path: &Path) -> Result<()> {
        let s = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid("metrics", format!("cannot serialise: {e}")))?;
        if let Some(p) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
        }
        std::fs::write(path, s + "\n").map_err(|e| Error::io(path, e))
    }

    /// Reads a `metrics.json` written by [`Metrics::write_json`]; its
    /// `null`s (non-finite values) read back as NaN.
    pub fn read_json(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        crate::serde_util::from_json_null_as_nan(&text)
            .map_err(|e| Error::parse(path, None, format!("not a metrics record: {e}")))
    }

    /// Like [`Metrics::write_json`], but when `self.timing` is `None` and
    /// `path` already holds a `timing` record (written by the SLAM run), that
    /// record is kept, so `vcs-slam eval` does not erase the run's FPS.
    pub fn write_json_keeping_timing(&self, path: &Path) -> Result<()> {
        let old_timing = (self.timing.is_none() && path.exists())
            .then(|| std::fs::read_to_string(path).ok())
            .flatten()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("timing").cloned())
            .filter(|t| !t.is_null());
        let Some(timing) = old_timing else {
            return self.write_json(path);
        };
        let mut v = serde_json::to_value(self)
            .map_err(|e| Error::invalid("metrics", format!("cannot serialise: {e}")))?;
        v["timing"] = timing;
        let s = serde_json::to_string_pretty(&v)
            .map_err(|e| Error::invalid("metrics", format!("cannot serialise: {e}")))?;
        // The file exists, so its folder does too.
        std::fs::write(path, s + "\n").map_err(|e| Error::io(path, e))
    }

    /// A two-column plain-text table of the headline numbers.
    pub fn table(&self) -> String {
        let rows = self.rows();
        let w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
        let mut out = String::new();
        for (k, v) in rows {
            let pad = w - k.chars().count();
            let _ = writeln!(out, "{k}{}  {v}", " ".repeat(pad));
        }
        out
    }

    /// The rows of [`Metrics::table`]: (name with unit, formatted value).
    pub fn rows(&self) -> Vec<(String, String)> {
        let mut rows: Vec<(String, String)> = vec![
            ("dataset".into(), self.dataset.clone()),
            ("frames".into(), self.frames.to_string()),
        ];
        let mut row = |k: &str, v: String| rows.push((k.to_string(), v));
        if let Some(t) = &self.trajectory {
            row("ATE RMSE [cm]", num(t.ate.cm.rmse, 3));
            row(
                "ATE mean / median / max [cm]",
                format!(
                    "{} / {} / {}",
                    num(t.ate.cm.mean, 3),
                    num(t.ate.cm.median, 3),
                    num(t.ate.cm.max, 3)
                ),
            );
            row("ATE SplaTAM-compat [cm]", num(t.ate.splatam_compat_cm, 3));
            if let Some(r) = &t.rpe {
                row(
                    "RPE trans RMSE / mean [cm]",
                    format!(
                        "{} / {}",
                        num(r.translation_cm.rmse, 3),
                        num(r.translation_cm.mean, 3)
                    ),
                );
                row(
                    "RPE rot RMSE / mean [deg]",
                    format!(
                        "{} / {}",
                        num(r.rotation_deg.rmse, 3),
                        num(r.rotation_deg.mean, 3)
                    ),
                );
            }
            row(
                "poses evaluated (no GT)",
                format!("{} ({})", t.poses_evaluated, t.frames_without_gt),
            );
        }
        if let Some(r) = &self.rendering {
            row("eval frames", r.eval_frames.to_string());
            row("PSNR [dB]", num(r.psnr, 2));
            row("PSNR SplaTAM-compat [dB]", num(r.psnr_splatam_compat, 2));
            row("SSIM", num(r.ssim, 4));
            row(
                "MS-SSIM",
                r.ms_ssim
                    .map_or("n/a (image too small)".into(), |v| num(v, 4)),
            );
            row(
                "LPIPS (AlexNet)",
                r.lpips
                    .map_or("n/a (off or image too small)".into(), |v| num(v, 4)),
            );
            row("Depth L1 [cm]", num(r.depth_l1_cm, 3));
        }
        if let Some(s) = &self.semantic {
            for p in MiouProtocol::ALL {
                row(&format!("mIoU {p} [%]"), num(100.0 * s.miou.get(p), 2));
            }
            for p in MiouProtocol::ALL {
                row(
                    &format!(
                        "depth-inconsistent mIoU {p} [%] (>{} m)",
                        s.depth_threshold_m
                    ),
                    num(100.0 * s.depth_inconsistent_miou.get(p), 2),
                );
            }
            row(
                &format!("boundary F1 [%] (θ = {} px)", s.boundary_f1.tolerance_px),
                num(100.0 * s.boundary_f1.f1, 2),
            );
            if let Some(i) = &s.input_labels {
                let vs = MiouProtocol::VisibleSubset;
                row(
                    "input labels: mIoU / DI-mIoU / boundary F1 [%]",
                    format!(
                        "{} / {} / {}",
                        num(100.0 * i.miou.get(vs), 2),
                        num(100.0 * i.depth_inconsistent_miou.get(vs), 2),
                        num(100.0 * i.boundary_f1.f1, 2)
                    ),
                );
            }
            if let Some(a) = &s.error_auroc {
                row(
                    "error AUROC (frames)",
                    format!(
                        "{} ({}, {} undefined)",
                        num(a.mean_auroc, 4),
                        a.frames,
                        a.frames_undefined
                    ),
                );
            }
        }
        if let Some(r) = &self.run {
            if !r.complete {
                let last = r.last_frame.map_or("none".into(), |f| f.to_string());
                let why = r.stop_reason.as_deref().unwrap_or("unknown");
                row(
                    "run INCOMPLETE (last frame)",
                    format!("{last}; stopped: {why}"),
                );
            }
            if r.frames_skipped > 0 {
                row("frames skipped (bad)", r.frames_skipped.to_string());
            }
            if let Some(b) = r.peak_rss_bytes {
                row("peak RSS [MB]", format!("{:.0}", b as f64 / 1e6));
            }
        }
        if let Some(t) = &self.timing {
            row(
                "tracking / mapping / SLAM FPS",
                format!(
                    "{} / {} / {}",
                    num(t.tracking_fps, 2),
                    num(t.mapping_fps, 2),
                    num(t.slam_fps, 2)
                ),
            );
        }
        rows
    }
}

/// Fixed-decimals formatting; `n/a` for NaN, `inf` for +∞.
fn num(v: f64, decimals: usize) -> String {
    if v.is_nan() {
        "n/a".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v:.decimals$}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::trajectory::ErrorStats;

    #[test]
    fn json_round_trip_reads_null_back_as_nan_and_none() {
        let stats = ErrorStats {
            rmse: 1.5,
            mean: f64::NAN,
            median: 0.25,
            max: 2.0,
            count: 3,
        };
        let frame = FrameImageMetrics {
            frame: 4,
            psnr: f64::INFINITY,
            psnr_splatam_compat: 30.0,
            ssim: 0.9,
            ms_ssim: None,
            lpips: Some(0.125),
            depth_l1_cm: 0.5,
        };
        let m = Metrics {
            dataset: "d".into(),
            frames: 5,
            trajectory: Some(TrajectoryMetrics {
                ate: Ate {
                    cm: stats,
                    splatam_compat_cm: 0.1,
                },
                rpe: None,
                poses_evaluated: 5,
                frames_without_gt: 0,
                max_dt_s: 0.02,
            }),
            rendering: Some(RenderMetrics {
                eval_frames: 1,
                psnr: f64::INFINITY,
                psnr_splatam_compat: 30.0,
                ssim: 0.9,
                ms_ssim: Some(0.8),
                lpips: None,
                depth_l1_cm: 0.5,
                per_frame: vec![frame],
            }),
            semantic: None,
            timing: None,
            run: Some(RunStatus {
                complete: false,
                stop_reason: Some("frame 6: bad".into()),
                last_frame: Some(5),
                frames_processed: 5,
                frames_skipped: 1,
                skipped: vec![SkippedFrame {
                    frame: 2,
                    reason: "x.png: truncated".into(),
                }],
                peak_rss_bytes: Some(123_456_789),
            }),
        };
        let dir = std::env::temp_dir().join(format!("vcs_metrics_rt_{}", std::process::id()));
        let p = dir.join("metrics.json");
        m.write_json(&p).unwrap();
        // Plain serde cannot read the nulls back; read_json can.
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(serde_json::from_str::<Metrics>(&text).is_err());
        let back = Metrics::read_json(&p).unwrap();
        let t = back.trajectory.as_ref().unwrap();
        assert!(t.ate.cm.mean.is_nan());
        assert_eq!((t.ate.cm.rmse, t.ate.cm.count, t.rpe), (1.5, 3, None));
        let r = back.rendering.as_ref().unwrap();
        assert!(r.psnr.is_nan() && r.per_frame[0].psnr.is_nan());
        assert_eq!((r.ms_ssim, r.per_frame[0].ms_ssim), (Some(0.8), None));
        assert_eq!((r.lpips, r.per_frame[0].lpips), (None, Some(0.125)));
        assert_eq!(r.per_frame[0].depth_l1_cm, 0.5);
        assert_eq!(back.run, m.run);
        assert!(text.contains("\"complete\": false"), "{text}");
        std::fs::write(&p, "{\"dataset\": 3}").unwrap();
        let e = Metrics::read_json(&p).unwrap_err().to_string();
        assert!(
            e.contains("metrics.json") && e.contains("not a metrics record"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
