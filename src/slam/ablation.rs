//! The paper's two tables from a set of runs: the ablation table (depth L1,
//! ATE, PSNR, LPIPS, mIoU per method) and the mechanism table (depth-inconsistent
//! mIoU, boundary F1, error-detection AUROC; baseline vs full), plus the
//! speed of each method, as Markdown, and one bar chart per table
//! ([`write_charts`]). Each table takes, per method, the runs its cell is
//! over (scenes × label-noise seeds) and shows their mean, `± sd` (sample
//! standard deviation) when there is more than one. Both tables carry an
//! "input labels" row: the 2D labels the system was given, scored against
//! the clean labels on the same eval frames.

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
    /// The input labels' `visible-subset` mIoU, % (NaN without clean labels).
    pub input_miou: f64,
    /// The input labels' depth-inconsistent mIoU (this run's mask), %.
    pub input_miou_inconsistent: f64,
    /// The input labels' boundary F1 (fraction).
    pub input_boundary_f1: f64,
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
        let inp = s.and_then(|s| s.input_labels.as_ref());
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
            input_miou: inp.map_or(nan, |i| 100.0 * i.miou.get(vs)),
            input_miou_inconsistent: inp.map_or(nan, |i| 100.0 * i.depth_inconsistent_miou.get(vs)),
            input_boundary_f1: inp.map_or(nan, |i| i.boundary_f1.f1),
            tracking_fps: t.map_or(nan, |t| t.tracking_fps),
            mapping_fps: t.map_or(nan, |t| t.mapping_fps),
            slam_fps: t.map_or(nan, |t| t.slam_fps),
        }
    }

    /// The fields in a fixed order (for field-wise statistics).
    fn fields(&self) -> [f64; 14] {
        [
            self.depth_l1_cm,
            self.ate_cm,
            self.psnr_db,
            self.lpips,
            self.miou,
            self.miou_inconsistent,
            self.boundary_f1,
            self.auroc,
            self.input_miou,
            self.input_miou_inconsistent,
            self.input_boundary_f1,
            self.tracking_fps,
            self.mapping_fps,
            self.slam_fps,
        ]
    }

    fn from_fields(v: [f64; 14]) -> Self {
        Self {
            depth_l1_cm: v[0],
            ate_cm: v[1],
            psnr_db: v[2],
            lpips: v[3],
            miou: v[4],
            miou_inconsistent: v[5],
            boundary_f1: v[6],
            auroc: v[7],
            input_miou: v[8],
            input_miou_inconsistent: v[9],
            input_boundary_f1: v[10],
            tracking_fps: v[11],
            mapping_fps: v[12],
            slam_fps: v[13],
        }
    }

    /// Field-wise mean (NaN if any input is NaN: a missing value is shown, not hidden).
    pub fn mean(runs: &[RunNumbers]) -> Self {
        let k = runs.len() as f64;
        let mut acc = [0.0f64; 14];
        for r in runs {
            for (a, v) in acc.iter_mut().zip(r.fields()) {
                *a += v;
            }
        }
        Self::from_fields(acc.map(|a| a / k))
    }

    /// Field-wise sample standard deviation (n − 1 in the denominator; NaN
    /// for fewer than two runs or where any value is NaN).
    pub fn sd(runs: &[RunNumbers]) -> Self {
        let m = Self::mean(runs).fields();
        let k = runs.len() as f64;
        let mut acc = [0.0f64; 14];
        for r in runs {
            for ((a, v), mu) in acc.iter_mut().zip(r.fields()).zip(m) {
                *a += (v - mu) * (v - mu);
            }
        }
        Self::from_fields(acc.map(|a| {
            if k >= 2.0 {
                (a / (k - 1.0)).sqrt()
            } else {
                f64::NAN
            }
        }))
    }
}

/// Per method, the runs a table cell is over.
pub type Samples = [(Preset, Vec<RunNumbers>)];

/// `mean ± sd` of `v` (`mean` alone for one value), the mean with a sign
/// when `sign`.
fn stat(v: &[f64], digits: usize, sign: bool) -> String {
    if v.is_empty() {
        return "n/a".into();
    }
    let k = v.len() as f64;
    let mean = v.iter().sum::<f64>() / k;
    let m = if sign {
        signed(mean, digits)
    } else {
        f(mean, digits)
    };
    if v.len() < 2 || !mean.is_finite() {
        return m;
    }
    let sd = (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (k - 1.0)).sqrt();
    format!("{m} ± {}", f(sd, digits))
}

/// `mean ± sd` of one field over `runs`.
fn cell(runs: &[RunNumbers], get: fn(&RunNumbers) -> f64, digits: usize) -> String {
    stat(&runs.iter().map(get).collect::<Vec<_>>(), digits, false)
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

const TABLE_ORDER: [Preset; 5] = [
    Preset::NoVcsu,
    Preset::NoScea,
    Preset::NoCauw,
    Preset::Baseline,
    Preset::Full,
];

/// The ablation table: one row per method present in `rows` (table order),
/// then the input labels' mIoU (the same labels for every method; the
/// first method's runs give it).
pub fn ablation_table(rows: &Samples) -> String {
    let mut s = String::from(
        "| Settings | Depth L1 [cm] ↓ | ATE RMSE [cm] ↓ | PSNR [dB] ↑ | LPIPS ↓ | mIoU [%] ↑ |\n|---|---:|---:|---:|---:|---:|\n",
    );
    for p in TABLE_ORDER {
        if let Some((_, r)) = rows.iter().find(|(q, _)| *q == p) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                label(p),
                cell(r, |r| r.depth_l1_cm, 3),
                cell(r, |r| r.ate_cm, 3),
                cell(r, |r| r.psnr_db, 2),
                cell(r, |r| r.lpips, 4),
                cell(r, |r| r.miou, 2)
            );
        }
    }
    if let Some((_, r)) = rows.first() {
        let _ = writeln!(
            s,
            "| input labels (2D, as given) | | | | | {} |",
            cell(r, |r| r.input_miou, 2)
        );
    }
    s
}

/// The mechanism table (input labels, baseline, full); empty when baseline
/// or full is missing. The input labels' depth-inconsistent mIoU is taken on
/// the full runs' mask; input labels have no uncertainty, hence no AUROC.
pub fn mechanism_table(rows: &Samples) -> String {
    let get = |p: Preset| {
        rows.iter()
            .find(|(q, _)| *q == p)
            .map(|(_, r)| r.as_slice())
    };
    let (Some(b), Some(o)) = (get(Preset::Baseline), get(Preset::Full)) else {
        return String::new();
    };
    let mut s = String::from(
        "| Module | Targeted metric | Input labels | Baseline | Full (ours) | Improvement |\n|---|---|---:|---:|---:|---:|\n",
    );
    type Get = fn(&RunNumbers) -> f64;
    let rows3: [(&str, &str, Get, Get, usize); 3] = [
        (
            "VCSU",
            "Depth-inconsistent mIoU (%) ↑",
            |r| r.miou_inconsistent,
            |r| r.input_miou_inconsistent,
            2,
        ),
        (
            "SCEA",
            "Boundary F1 ↑",
            |r| r.boundary_f1,
            |r| r.input_boundary_f1,
            3,
        ),
        (
            "CAUW",
            "Error-detection AUROC ↑",
            |r| r.auroc,
            |_| f64::NAN,
            3,
        ),
    ];
    for (m, name, g, gi, d) in rows3 {
        // The improvement pairs runs of the same scene and seed (same order).
        let diff: Vec<f64> = o.iter().zip(b).map(|(o, b)| g(o) - g(b)).collect();
        let imp = stat(&diff, d, true);
        let _ = writeln!(
            s,
            "| {m} | {name} | {} | {} | {} | {imp} |",
            cell(o, gi, d),
            cell(b, g, d),
            cell(o, g, d),
        );
    }
    s
}

/// Tracking / mapping / SLAM FPS per method.
pub fn speed_table(rows: &Samples) -> String {
    let mut s =
        String::from("| Method | Tracking FPS | Mapping FPS | SLAM FPS |\n|---|---:|---:|---:|\n");
    for (p, r) in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            p.name(),
            cell(r, |r| r.tracking_fps, 3),
            cell(r, |r| r.mapping_fps, 3),
            cell(r, |r| r.slam_fps, 3)
        );
    }
    s
}

/// The table order of the methods present in `runs`.
fn table_order(runs: &Samples) -> Vec<&(Preset, Vec<RunNumbers>)> {
    TABLE_ORDER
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

    fn r(x: f64) -> RunNumbers {
        RunNumbers {
            depth_l1_cm: x,
            ate_cm: x,
            psnr_db: 30.0 + x,
            lpips: 0.1 + x / 100.0,
            miou: 90.0 + x,
            miou_inconsistent: 80.0 + x,
            boundary_f1: 0.5 + x / 10.0,
            auroc: 0.6 + x / 10.0,
            input_miou: 70.0,
            input_miou_inconsistent: 60.0 + x,
            input_boundary_f1: 0.4,
            tracking_fps: 1.0,
            mapping_fps: 2.0,
            slam_fps: 0.5,
        }
    }

    #[test]
    fn tables() {
        let rows = vec![
            (Preset::Full, vec![r(1.0)]),
            (Preset::Baseline, vec![r(0.0)]),
        ];
        let a = ablation_table(&rows);
        assert!(
            a.contains("| With all modules (full) | 1.000 | 1.000 | 31.00 | 0.1100 | 91.00 |"),
            "{a}"
        );
        assert!(
            a.contains("| input labels (2D, as given) | | | | | 70.00 |"),
            "{a}"
        );
        assert!(!a.contains("without VCSU"));
        let m = mechanism_table(&rows);
        assert!(
            m.contains("| VCSU | Depth-inconsistent mIoU (%) ↑ | 61.00 | 80.00 | 81.00 | +1.00 |"),
            "{m}"
        );
        assert!(
            m.contains("| CAUW | Error-detection AUROC ↑ | n/a | 0.600 | 0.700 | +0.100 |"),
            "{m}"
        );
        assert!(mechanism_table(&rows[..1]).is_empty());
        let mean = RunNumbers::mean(&[r(0.0), r(2.0)]);
        assert_eq!(mean.psnr_db, 31.0);
        assert_eq!(RunNumbers::sd(&[r(0.0), r(2.0)]).psnr_db, 2f64.sqrt());
        assert!(RunNumbers::sd(&[r(0.0)]).psnr_db.is_nan());
        assert!(
            RunNumbers::from_metrics(&Metrics::default())
                .ate_cm
                .is_nan()
        );
        assert!(speed_table(&rows).contains("| baseline | 1.000 | 2.000 | 0.500 |"));
    }

    #[test]
    fn tables_show_the_spread_over_runs() {
        // Two runs each: full at 91 and 93 (mean 92, sd √2), baseline at 90 and 90.
        let rows = vec![
            (Preset::Full, vec![r(1.0), r(3.0)]),
            (Preset::Baseline, vec![r(0.0), r(0.0)]),
        ];
        let a = ablation_table(&rows);
        assert!(a.contains("| 92.00 ± 1.41 |"), "{a}");
        let m = mechanism_table(&rows);
        // Paired differences +1 and +3: mean +2, sd √2.
        assert!(m.contains("| +2.00 ± 1.41 |"), "{m}");
    }
}
