//! The visual run report: `runs/<name>/report/` with pictures of the run
//! that a person looks at instead of reading `metrics.json`.
//!
//! - `trajectory.png`: the estimated vs GT camera path from above (the two
//!   principal axes of the GT path), the estimate after the ATE alignment
//!   and coloured by its per-frame ATE error, start, end and keyframes marked;
//! - `errors.png`: per-frame ATE (after alignment) and RPE, translation and
//!   rotation, LOST frames and frames without GT marked;
//! - `loop.png`: tracking loss before/after, map size, tracking and mapping
//!   time per frame;
//! - `sheet_*.png`: contact sheets of the eval frames ([`sheet`]);
//! - `index.html`: all of the above with the metrics table, self-contained.
//!
//! Everything is read from the run folder ([`data::RunData`]) plus, for the
//! sheets, the dataset its `config.toml` names, so [`write_report`] works on
//! any finished run (`vcs-slam report RUN_DIR`). [`plot::bar_chart`] draws
//! the ablation charts ([`crate::slam::ablation::write_charts`]).
//! Not to be confused with [`crate::eval::report`], the metrics record.

pub mod colour;
pub mod data;
mod font;
pub mod html;
pub mod plot;
pub mod sheet;

use crate::eval::Timer;
use crate::{Error, Result};
use data::{RunData, trajectory_errors};
use html::{Figure, Page, Section};
use plot::{FrameMarks, TrajectoryPlot};
use std::path::{Path, PathBuf};

/// What [`write_report`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportSummary {
    /// `run_dir/report`.
    pub dir: PathBuf,
    /// Every file written, `index.html` last.
    pub files: Vec<PathBuf>,
    /// Wall time of the whole report, seconds.
    pub seconds: f64,
}

/// Writes `run_dir/report/` (replacing an earlier one) from the run folder.
pub fn write_report(run_dir: &Path) -> Result<ReportSummary> {
    let timer = Timer::start();
    let run = RunData::load(run_dir)?;
    let out = run_dir.join("report");
    if out.exists() {
        std::fs::remove_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    }
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let mut files = Vec::new();
    let mut sections = Vec::new();
    let name = run.dir.file_name().map_or_else(
        || run.config.run_name(),
        |s| s.to_string_lossy().into_owned(),
    );

    let errors = if run.gt.is_empty() {
        None
    } else {
        Some(trajectory_errors(&run.gt, &run.est, run.max_dt_s())?)
    };
    let lost = run.lost();
    let keyframes = run.keyframes();
    let no_gt: Vec<usize> = match &errors {
        Some(e) => e.no_gt.clone(),
        None => (0..run.frames.len()).collect(),
    };
    let marks = FrameMarks {
        num_frames: run.frames.len(),
        lost: &lost,
        no_gt: &no_gt,
    };

    let est_raw: Vec<glam::DVec3> = run.est.iter().map(|s| s.pose.translation).collect();
    let title = format!("{name}: camera path from above");
    let traj = match &errors {
        Some(e) => TrajectoryPlot {
            title: &title,
            gt: Some(&e.gt_centres),
            est: &e.est_aligned,
            error_cm: Some(&e.est_error_cm),
            keyframes: &keyframes,
        },
        None => TrajectoryPlot {
            title: &title,
            gt: None,
            est: &est_raw,
            error_cm: None,
            keyframes: &keyframes,
        },
    };
    let p = out.join("trajectory.png");
    plot::trajectory_plot(&p, &traj)?;
    files.push(p);
    let mut figs = vec![Figure {
        src: "trajectory.png".into(),
        caption: if errors.is_some() {
            "Estimated (after the ATE alignment, coloured by per-frame ATE error) vs GT camera \
             centres, projected on the two principal axes of the GT path. Circle: start, \
             square: end, rings: keyframes."
                .into()
        } else {
            "Estimated camera centres (no GT), projected on their two principal axes. Circle: \
             start, square: end, rings: keyframes."
                .into()
        },
    }];
    let note = if let Some(e) = &errors {
        let p = out.join("errors.png");
        plot::error_plot(&p, &e.series, &marks)?;
        files.push(p);
        figs.push(Figure {
            src: "errors.png".into(),
            caption: "Per-frame translation and rotation error: ATE after the alignment \
                      (position-only, as evo_ape -a: on a short or nearly straight path its \
                      rotation is loosely fixed, which shows as an offset of the rotation error) \
                      and RPE of the step ending at the frame. Red lines: tracking LOST; grey: no \
                      GT pose."
                .into(),
        });
        None
    } else {
        Some("The run has no GT poses (no traj_gt.txt): no error plot.".to_string())
    };
    sections.push(Section {
        title: "Trajectory".into(),
        note,
        figures: figs,
    });

    let p = out.join("loop.png");
    plot::loop_plot(&p, &run.loop_series(), &marks)?;
    files.push(p);
    sections.push(Section {
        title: "The loop".into(),
        note: None,
        figures: vec![Figure {
            src: "loop.png".into(),
            caption: "Tracking loss at the initial and the tracked pose, map size after each \
                      frame, wall time of tracking per tracked frame and of densify + mapping + \
                      pruning per mapped frame (from frames.csv; the final mapping round after \
                      the last frame is in log.txt)."
                .into(),
        }],
    });

    let renders = run.dir.join("renders");
    let eval_frames = run.metrics.rendering.as_ref().map(|r| &r.per_frame[..]);
    let (sheet_note, sheet_figs) = match eval_frames {
        Some(frames) if renders.is_dir() => {
            let (ds, _) = crate::data::open_quiet(&run.config.dataset)?;
            let sheets = sheet::contact_sheets(
                &out,
                &sheet::SheetInput {
                    dataset: ds.as_ref(),
                    renders: &renders,
                    frames,
                },
            )?;
            let n = sheets.len();
            let figs = sheets
                .iter()
                .enumerate()
                .map(|(k, p)| Figure {
                    src: p
                        .file_name()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    caption: format!(
                        "Eval frames, page {} of {n}: depth on one scale per frame (sensor max), \
                         labels in the palette, uncertainty 1-C scaled to its frame maximum.",
                        k + 1
                    ),
                })
                .collect();
            files.extend(sheets);
            (None, figs)
        }
        _ => (
            Some("No renders in this run (eval.renders = false): no contact sheet.".to_string()),
            Vec::new(),
        ),
    };
    sections.push(Section {
        title: "Eval frames".into(),
        note: sheet_note,
        figures: sheet_figs,
    });

    let mut links = Vec::new();
    for f in [
        "metrics.json",
        "log.txt",
        "frames.csv",
        "config.toml",
        "traj_est.txt",
        "traj_gt.txt",
    ] {
        if run.dir.join(f).is_file() {
            links.push((f.to_string(), format!("../{f}")));
        }
    }
    let page = Page {
        title: format!("Run report: {name}"),
        facts: vec![format!(
            "dataset {} · method {} · seed {} · {} frames ({} keyframes, {} mapped, {} LOST)",
            run.metrics.dataset,
            run.config.method_name(),
            run.config.seed,
            run.frames.len(),
            keyframes.len(),
            run.frames.iter().filter(|f| f.mapped).count(),
            lost.len()
        )],
        metrics: run.metrics.rows(),
        sections,
        links,
    };
    let p = out.join("index.html");
    std::fs::write(&p, html::render(&page)).map_err(|e| Error::io(&p, e))?;
    files.push(p);
    Ok(ReportSummary {
        dir: out,
        files,
        seconds: timer.elapsed_s(),
    })
}
