//! The paper's two tables from a set of runs: the ablation table (depth L1,
//! ATE, PSNR, LPIPS, mIoU per method) and the mechanism table (depth-inconsistent
//! mIoU, boundary F1, error-detection AUROC; baseline vs full), plus the
//! speed of each method, as Markdown, and one bar chart per table
//! ([`write_charts`]). Values are means over scenes.

use super::config::Preset;
use crate::Result;
use crate::eval::{Metrics, MiouProtocol};
use crate::report::plot::{Bar, BarPanel, bar_chart};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The numbers one run contributes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunNumbers {
    pub depth_l1_cm: f64,
    pub ate_cm: f64,
    pub psnr_db: f64,
    /// LPIPS (AlexNet, v0.1); NaN when it was switched off.
    pub lpips: f64,
    /// `visible-subset` mIoU, %.
    pub miou: f64,
    /// `visible-subset` mIoU on depth-inconsistent pixels, %.
    pub miou_inconsistent: f64,
    pub boundary_f1: f64,
    pub auroc: f64,
    pub tracking_fps: f64,
    pub mapping_fps: f64,
    pub slam_fps: f64,
}

impl RunNumbers {
    /// Picks the table values out of a metrics record (NaN where absent).
    pub fn from_metrics(m: &Metrics) -> Self {
        let nan = f64::NAN;
        let vs = MiouProtocol::VisibleSubset;
        let r = m.rendering.as_ref();
        let s = m.semantic.as_ref();
        let t = m.timing.as_ref();
        Self {
            depth_l1_cm: r.map_or(nan, |r| r.depth_l1_cm),
            ate_cm: m.trajectory.as_ref().map_or(nan, |t| t.ate.cm.rmse),
            psnr_db: r.map_or(nan, |r| r.psnr),
            lpips: r.and_then(|r| r.lpips).unwrap_or(nan),
            miou: s.map_or(nan, |s| 100.0 * s.miou.get(vs)),
            miou_inconsistent: s.map_or(nan, |s| 100.0 * s.depth_inconsistent_miou.get(vs)),
            boundary_f1: s.map_or(nan, |s| s.boundary_f1.f1),
            auroc: s
                .and_then(|s| s.error_auroc.as_ref())
                .map_or(nan, |a| a.mean_auroc),
            tracking_fps: t.map_or(nan, |t| t.tracking_fps),
            mapping_fps: t.map_or(nan, |t| t.mapping_fps),
            slam_fps: t.map_or(nan, |t| t.slam_fps),
        }
    }

    /// Field-wise mean (NaN if any input is NaN: a missing value is shown, not hidden).
    pub fn mean(runs: &[RunNumbers]) -> Self {
        let k = runs.len() as f64;
        let m = |f: fn(&RunNumbers) -> f64| runs.iter().map(f).sum::<f64>() / k;
        Self {
            depth_l1_cm: m(|r| r.depth_l1_cm),
            ate_cm: m(|r| r.ate_cm),
            psnr_db: m(|r| r.psnr_db),
            lpips: m(|r| r.lpips),
            miou: m(|r| r.miou),
            miou_inconsistent: m(|r| r.miou_inconsistent),
            boundary_f1: m(|r| r.boundary_f1),
            auroc: m(|r| r.auroc),
            tracking_fps: m(|r| r.tracking_fps),
            mapping_fps: m(|r| r.mapping_fps),
            slam_fps: m(|r| r.slam_fps),
        }
    }
}

fn f(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "n/a".into()
    }
}

fn signed(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:+.digits$}")
    } else {
        "n/a".into()
    }
}

fn label(p: Preset) -> &'static str {
    match p {
        Preset::Full => "With all modules (full)",
        Preset::NoVcsu => "without VCSU module",
        Preset::NoScea => "without SCEA module",
        Preset::NoCauw => "without CAUW module",
        Preset::Baseline => "baseline (uniform CE, no SCEA)",
    }
}

/// The ablation table: one row per method present in `rows` (table order).
pub fn ablation_table(rows: &[(Preset, RunNumbers)]) -> String {
    let mut s = String::from(
        "| Settings | Depth L1 [cm] ↓ | ATE RMSE [cm] ↓ | PSNR [dB] ↑ | LPIPS ↓ | mIoU [%] ↑ |\n|---|---:|---:|---:|---:|---:|\n",
    );
    for p in [
        Preset::NoVcsu,
        Preset::NoScea,
        Preset::NoCauw,
        Preset::Baseline,
        Preset::Full,
    ] {
        if let Some((_, r)) = rows.iter().find(|(q, _)| *q == p) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                label(p),
                f(r.depth_l1_cm, 3),
                f(r.ate_cm, 3),
                f(r.psnr_db, 2),
                f(r.lpips, 4),
                f(r.miou, 2)
            );
        }
    }
    s
}

/// The mechanism table (baseline vs full); empty when either is missing.
pub fn mechanism_table(rows: &[(Preset, RunNumbers)]) -> String {
    let get = |p: Preset| rows.iter().find(|(q, _)| *q == p).map(|(_, r)| *r);
    let (Some(b), Some(o)) = (get(Preset::Baseline), get(Preset::Full)) else {
        return String::new();
    };
    let mut s = String::from(
        "| Module | Targeted metric | Baseline | Full (ours) | Improvement |\n|---|---|---:|---:|---:|\n",
    );
    let rows3 = [
        (
            "VCSU",
            "Depth-inconsistent mIoU (%) ↑",
            b.miou_inconsistent,
            o.miou_inconsistent,
            2,
        ),
        ("SCEA", "Boundary F1 ↑", b.boundary_f1, o.boundary_f1, 3),
        ("CAUW", "Error-detection AUROC ↑", b.auroc, o.auroc, 3),
    ];
    for (m, name, bv, ov, d) in rows3 {
        let _ = writeln!(
            s,
            "| {m} | {name} | {} | {} | {} |",
            f(bv, d),
            f(ov, d),
            signed(ov - bv, d)
        );
    }
    s
}

/// Tracking / mapping / SLAM FPS per method.
pub fn speed_table(rows: &[(Preset, RunNumbers)]) -> String {
    let mut s =
        String::from("| Method | Tracking FPS | Mapping FPS | SLAM FPS |\n|---|---:|---:|---:|\n");
    for (p, r) in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            p.name(),
            f(r.tracking_fps, 3),
            f(r.mapping_fps, 3),
            f(r.slam_fps, 3)
        );
    }
    s
}

/// The table order of the methods present in `runs`.
fn table_order(runs: &[(Preset, Vec<RunNumbers>)]) -> Vec<&(Preset, Vec<RunNumbers>)> {
    [
        Preset::NoVcsu,
        Preset::NoScea,
        Preset::NoCauw,
        Preset::Baseline,
        Preset::Full,
    ]
    .iter()
    .filter_map(|p| runs.iter().find(|(q, _)| q == p))
    .collect()
}

fn panel(title: &str, rows: &[&(Preset, Vec<RunNumbers>)], f: fn(&RunNumbers) -> f64) -> BarPanel {
    BarPanel {
        title: title.to_string(),
        bars: rows
            .iter()
            .map(|(p, rs)| Bar {
                label: p.name().to_string(),
                samples: rs.iter().map(f).collect(),
            })
            .collect(),
    }
}

/// One bar chart per table into `dir`: `ablation.png` (depth L1, ATE, PSNR,
/// mIoU per method), `mechanism.png` (baseline vs full; only when both ran)
/// and `speed.png`. `runs` holds per method the numbers of each run its
/// mean is over (one per scene): the bar is the mean, the whisker min–max.
pub fn write_charts(dir: &Path, runs: &[(Preset, Vec<RunNumbers>)]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, e))?;
    let rows = table_order(runs);
    let mut out = Vec::new();
    let p = dir.join("ablation.png");
    bar_chart(
        &p,
        "Ablation (bar: mean over scenes, whisker: min-max)",
        &[
            panel("Depth L1 [cm], lower is better", &rows, |r| r.depth_l1_cm),
            panel("ATE RMSE [cm], lower is better", &rows, |r| r.ate_cm),
            panel("PSNR [dB], higher is better", &rows, |r| r.psnr_db),
            panel("mIoU [%], higher is better", &rows, |r| r.miou),
        ],
    )?;
    out.push(p);
    let mech: Vec<_> = [Preset::Baseline, Preset::Full]
        .iter()
        .filter_map(|p| runs.iter().find(|(q, _)| q == p))
        .collect();
    if mech.len() == 2 {
        let p = dir.join("mechanism.png");
        bar_chart(
            &p,
            "Mechanism analysis, baseline vs full (higher is better)",
            &[
                panel("Depth-inconsistent mIoU [%]", &mech, |r| {
                    r.miou_inconsistent
                }),
                panel("Boundary F1", &mech, |r| r.boundary_f1),
                panel("Error-detection AUROC", &mech, |r| r.auroc),
            ],
        )?;
        out.push(p);
    }
    let speed: Vec<_> = runs.iter().collect();
    let p = dir.join("speed.png");
    bar_chart(
        &p,
        "Speed on this machine (frames per second, higher is better)",
        &[
            panel("Tracking FPS", &speed, |r| r.tracking_fps),
            panel("Mapping FPS", &speed, |r| r.mapping_fps),
            panel("SLAM FPS", &speed, |r| r.slam_fps),
        ],
    )?;
    out.push(p);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables() {
        let r = |x: f64| RunNumbers {
            depth_l1_cm: x,
            ate_cm: x,
            psnr_db: 30.0 + x,
            lpips: 0.1 + x / 100.0,
            miou: 90.0 + x,
            miou_inconsistent: 80.0 + x,
            boundary_f1: 0.5 + x / 10.0,
            auroc: 0.6 + x / 10.0,
            tracking_fps: 1.0,
            mapping_fps: 2.0,
            slam_fps: 0.5,
        };
        let rows = vec![(Preset::Full, r(1.0)), (Preset::Baseline, r(0.0))];
        let a = ablation_table(&rows);
        assert!(
            a.contains("| With all modules (full) | 1.000 | 1.000 | 31.00 | 0.1100 | 91.00 |"),
            "{a}"
        );
        assert!(!a.contains("without VCSU"));
        let m = mechanism_table(&rows);
        assert!(
            m.contains("| VCSU | Depth-inconsistent mIoU (%) ↑ | 80.00 | 81.00 | +1.00 |"),
            "{m}"
        );
        assert!(mechanism_table(&rows[..1]).is_empty());
        let mean = RunNumbers::mean(&[r(0.0), r(2.0)]);
        assert_eq!(mean.psnr_db, 31.0);
        assert!(
            RunNumbers::from_metrics(&Metrics::default())
                .ate_cm
                .is_nan()
        );
        assert!(speed_table(&rows).contains("| baseline | 1.000 | 2.000 | 0.500 |"));
    }
}
