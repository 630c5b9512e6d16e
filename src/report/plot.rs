//! The report's charts, drawn with plotters into an RGB buffer and written
//! as PNG: the trajectory from above, the errors over time, the loop over
//! time, and bar charts of the ablation tables.

use super::colour::{self, Rgb};
use crate::{Error, Result};
use glam::DVec3;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
pub(super) type DrawResult<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Text style of the report's font at `size` pixels.
pub(super) fn font(size: u32) -> TextStyle<'static> {
    (super::font::FAMILY, size).into_font().into()
}

/// Draws with `f` onto `buf` (interleaved RGB8, `size` pixels); `path`
/// names the image in errors.
pub(super) fn draw_on<R>(
    path: &Path,
    buf: &mut [u8],
    size: (u32, u32),
    f: impl FnOnce(&Area) -> DrawResult<R>,
) -> Result<R> {
    super::font::ensure()?;
    let err = |e: &dyn std::fmt::Display| Error::image(path, format!("cannot draw: {e}"));
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    let out = f(&root).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(out)
}

/// Draws into a white canvas of `size` pixels with `f`, then writes it to `path`.
fn draw_png<R>(path: &Path, size: (u32, u32), f: impl FnOnce(&Area) -> DrawResult<R>) -> Result<R> {
    let mut buf = vec![255u8; size.0 as usize * size.1 as usize * 3];
    let out = draw_on(path, &mut buf, size, f)?;
    crate::io::write_rgb8_png(path, size.0 as usize, size.1 as usize, buf)?;
    Ok(out)
}

/// Axis tick text with `d` decimals (no `-0.00`).
fn tick(v: f64, d: usize) -> String {
    let t = format!("{v:.d$}");
    if t.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        t.trim_start_matches('-').to_string()
    } else {
        t
    }
}

/// Frame-axis tick text (frames are integers).
fn frame_tick(v: &f64) -> String {
    tick(*v, 0)
}

/// `[lo, hi]` of the finite values, widened so that it is never empty.
fn finite_range(vals: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if hi - lo < 1e-12 * hi.abs().max(1.0) {
        let d = 0.5 * hi.abs().max(1e-9);
        return Some((lo - d, hi + d));
    }
    Some((lo, hi))
}

/// `0 ..= 1.1 max` of the finite values (1 when there are none or all are 0).
fn zero_based(vals: impl IntoIterator<Item = f64>) -> f64 {
    let m = vals
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    if m > 0.0 { 1.1 * m } else { 1.0 }
}

/// The two principal axes of a point set (unit vectors, largest spread
/// first), each signed so that its largest-magnitude component is positive.
pub fn principal_axes(points: &[DVec3]) -> [DVec3; 2] {
    let n = points.len().max(1) as f64;
    let mu = points.iter().fold(DVec3::ZERO, |a, &p| a + p) / n;
    let m = faer::Mat::<f64>::from_fn(3, 3, |i, j| {
        points
            .iter()
            .map(|p| (p[i] - mu[i]) * (p[j] - mu[j]))
            .sum::<f64>()
            / n
    });
    let fallback = [DVec3::X, DVec3::Z];
    let Ok(svd) = m.svd() else {
        return fallback;
    };
    let (u, s) = (svd.U(), svd.S());
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    let axis = |k: usize| {
        let v = DVec3::new(*u.get(0, k), *u.get(1, k), *u.get(2, k));
        let big = (0..3)
            .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
            .unwrap_or(0);
        if v[big] < 0.0 { -v } else { v }
    };
    let (a, b) = (axis(order[0]), axis(order[1]));
    if a.is_finite() && b.is_finite() && a.length() > 0.5 && b.length() > 0.5 {
        [a, b]
    } else {
        fallback
    }
}

/// Input of [`trajectory_plot`]. Points are world camera centres in metres.
#[derive(Clone, Copy, Debug)]
pub struct TrajectoryPlot<'a> {
    pub title: &'a str,
    /// GT camera centres, when the run has GT.
    pub gt: Option<&'a [DVec3]>,
    /// Estimated camera centres (aligned onto GT when there is GT).
    pub est: &'a [DVec3],
    /// Per estimated pose: its ATE position error in cm (colours the path).
    pub error_cm: Option<&'a [f64]>,
    /// Indices into `est` of the keyframes.
    pub keyframes: &'a [usize],
}

/// Where [`trajectory_plot`] put the world: `u = axes[0]·p`, `v = axes[1]·p`
/// (metres along the principal axes of the GT path, or of the estimate
/// without GT), and pixel `x = x0 + px_per_m·u`, `y = y0 − px_per_m·v`
/// (equal scale on both axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectoryLayout {
    pub axes: [DVec3; 2],
    pub x0: f64,
    pub y0: f64,
    pub px_per_m: f64,
    /// Largest error of the colour scale, cm (the ramp's top).
    pub max_error_cm: f64,
}

impl TrajectoryLayout {
    /// Pixel (column, row) of world point `p`.
    pub fn pixel(&self, p: DVec3) -> (i32, i32) {
        let (u, v) = (self.axes[0].dot(p), self.axes[1].dot(p));
        (
            (self.x0 + self.px_per_m * u).round() as i32,
            (self.y0 - self.px_per_m * v).round() as i32,
        )
    }
}

/// Image size of the trajectory plot, pixels.
pub const TRAJECTORY_SIZE: (u32, u32) = (900, 720);

/// The camera path from above: GT in grey, the estimate coloured by its
/// per-pose ATE error (colour bar at the right), start (filled circle) and
/// end (filled square) marked, keyframes as rings. Writes `path`.
pub fn trajectory_plot(path: &Path, p: &TrajectoryPlot) -> Result<TrajectoryLayout> {
    if p.est.is_empty() {
        return Err(Error::invalid("trajectory plot", "no estimated poses"));
    }
    if let Some(e) = p.error_cm.filter(|e| e.len() != p.est.len()) {
        return Err(Error::invalid(
            "trajectory plot",
            format!("{} errors for {} poses", e.len(), p.est.len()),
        ));
    }
    let axes = principal_axes(p.gt.unwrap_or(p.est));
    let uv = |q: &DVec3| (axes[0].dot(*q), axes[1].dot(*q));
    let all: Vec<(f64, f64)> = p.est.iter().chain(p.gt.unwrap_or(&[])).map(uv).collect();
    let (ulo, uhi) = finite_range(all.iter().map(|a| a.0)).unwrap_or((-1.0, 1.0));
    let (vlo, vhi) = finite_range(all.iter().map(|a| a.1)).unwrap_or((-1.0, 1.0));
    let max_err = p.error_cm.map_or(0.0, |e| {
        e.iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    });
    draw_png(path, TRAJECTORY_SIZE, |root| {
        root.fill(&WHITE)?;
        let (main, side) = root.split_horizontally(TRAJECTORY_SIZE.0 - 110);
        let build = |x: (f64, f64), y: (f64, f64)| {
            ChartBuilder::on(&main)
                .caption(p.title, font(20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x.0..x.1, y.0..y.1)
        };
        // Equal metres per pixel on both axes: size the ranges to the
        // plotting area, centred on the data with a 6 % border.
        let (pw, ph) = build((0.0, 1.0), (0.0, 1.0))?
            .plotting_area()
            .dim_in_pixel();
        let (du, dv) = (1.12 * (uhi - ulo), 1.12 * (vhi - vlo));
        let s = (pw as f64 / du).min(ph as f64 / dv);
        let (uc, vc) = (0.5 * (ulo + uhi), 0.5 * (vlo + vhi));
        let (hu, hv) = (0.5 * pw as f64 / s, 0.5 * ph as f64 / s);
        let (xr, yr) = ((uc - hu, uc + hu), (vc - hv, vc + hv));
        let mut chart = build(xr, yr)?;
        chart
            .configure_mesh()
            .x_desc("principal axis 1 [m]")
            .y_desc("principal axis 2 [m]")
            .x_label_formatter(&|v| tick(*v, 2))
            .y_label_formatter(&|v| tick(*v, 2))
            .label_style(font(14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let area = chart.plotting_area();
        let (a, b) = (
            area.map_coordinate(&(xr.0, yr.0)),
            area.map_coordinate(&(xr.1, yr.1)),
        );
        let px_per_m = (b.0 - a.0) as f64 / (xr.1 - xr.0);
        let layout = TrajectoryLayout {
            axes,
            x0: a.0 as f64 - px_per_m * xr.0,
            y0: a.1 as f64 + px_per_m * yr.0,
            px_per_m,
            max_error_cm: max_err,
        };
        if let Some(gt) = p.gt {
            chart
                .draw_series(LineSeries::new(
                    gt.iter().map(uv),
                    rgb(colour::GT).stroke_width(3),
                ))?
                .label("ground truth")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], rgb(colour::GT).stroke_width(3))
                });
        }
        let seg_colour = |i: usize| match p.error_cm {
            Some(e) if max_err > 0.0 => rgb(colour::ERROR.at(0.5 * (e[i] + e[i + 1]) / max_err)),
            _ => rgb(colour::ESTIMATE),
        };
        let est_uv: Vec<(f64, f64)> = p.est.iter().map(uv).collect();
        chart
            .draw_series((0..est_uv.len().saturating_sub(1)).map(|i| {
                PathElement::new([est_uv[i], est_uv[i + 1]], seg_colour(i).stroke_width(2))
            }))?
            .label(if p.gt.is_some() {
                "estimate (aligned), colour = ATE error"
            } else {
                "estimate"
            })
            .legend(|(x, y)| {
                PathElement::new(
                    [(x, y), (x + 20, y)],
                    rgb(colour::ERROR.at(0.7)).stroke_width(2),
                )
            });
        chart
            .draw_series(
                p.keyframes
                    .iter()
                    .filter_map(|&k| est_uv.get(k))
                    .map(|&q| Circle::new(q, 5, rgb(colour::KEYFRAME).stroke_width(1))),
            )?
            .label("keyframe")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, rgb(colour::KEYFRAME).stroke_width(1)));
        let start = est_uv[0];
        chart
            .draw_series([Circle::new(start, 7, rgb(colour::START).filled())])?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, rgb(colour::START).filled()));
        let end = est_uv[est_uv.len() - 1];
        let d = 6.0 / px_per_m;
        chart
            .draw_series([Rectangle::new(
                [(end.0 - d, end.1 - d), (end.0 + d, end.1 + d)],
                rgb(colour::END).filled(),
            )])?
            .label("end")
            .legend(|(x, y)| {
                Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], rgb(colour::END).filled())
            });
        chart
            .configure_series_labels()
            .label_font(font(14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
        if p.error_cm.is_some() {
            colour_bar(&side, "ATE [cm]", max_err)?;
        }
        Ok(layout)
    })
}

/// A vertical colour bar of [`colour::ERROR`] from 0 (bottom) to `max`.
fn colour_bar(area: &Area, title: &str, max: f64) -> DrawResult<()> {
    let (_, h) = area.dim_in_pixel();
    let (x0, x1) = (20, 44);
    let (top, bottom) = (80, h as i32 - 80);
    area.draw(&Text::new(title.to_string(), (10, top - 36), font(15)))?;
    for y in top..=bottom {
        let f = (bottom - y) as f64 / (bottom - top).max(1) as f64;
        area.draw(&PathElement::new(
            [(x0, y), (x1, y)],
            rgb(colour::ERROR.at(f)),
        ))?;
    }
    area.draw(&Rectangle::new([(x0, top), (x1, bottom)], BLACK))?;
    let label = |v: f64, y: i32| Text::new(tick(v, 2), (x1 + 6, y - 8), font(13));
    area.draw(&label(max, top))?;
    area.draw(&label(0.5 * max, (top + bottom) / 2))?;
    area.draw(&label(0.0, bottom))?;
    Ok(())
}

/// Per-frame errors of a run, in frame order (`frames` ascending).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ErrorSeries {
    /// Frame t of each evaluated pose.
    pub frames: Vec<usize>,
    /// ATE after alignment: position (cm) and rotation (degrees).
    pub ate_cm: Vec<f64>,
    pub ate_deg: Vec<f64>,
    /// RPE of the step from the previous evaluated pose to this one (NaN on the first).
    pub rpe_cm: Vec<f64>,
    pub rpe_deg: Vec<f64>,
}

/// Vertical marker lines at frames `ts` across a chart's y range.
fn frame_marks<'a>(
    ts: &'a [usize],
    y: (f64, f64),
    c: Rgb,
) -> impl Iterator<Item = PathElement<(f64, f64)>> + 'a {
    ts.iter()
        .map(move |&t| PathElement::new([(t as f64, y.0), (t as f64, y.1)], rgb(c).stroke_width(1)))
}

/// Frame markers shared by the time plots: LOST frames and frames without GT.
#[derive(Clone, Copy, Debug)]
pub struct FrameMarks<'a> {
    /// Frames in the run.
    pub num_frames: usize,
    pub lost: &'a [usize],
    pub no_gt: &'a [usize],
}

/// Image size of the time plots, pixels.
pub const TIME_PLOT_SIZE: (u32, u32) = (1100, 720);

/// Per-frame translation and rotation error (ATE after alignment, RPE)
/// over frames, LOST frames and frames without GT marked. Writes `path`.
pub fn error_plot(path: &Path, e: &ErrorSeries, marks: &FrameMarks) -> Result<()> {
    let xmax = marks.num_frames.saturating_sub(1).max(1) as f64;
    draw_png(path, TIME_PLOT_SIZE, |root| {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 1));
        let rows: [(&str, &[f64], &[f64]); 2] = [
            ("translation error [cm]", &e.ate_cm, &e.rpe_cm),
            ("rotation error [deg]", &e.ate_deg, &e.rpe_deg),
        ];
        for (k, (area, (ydesc, ate, rpe))) in panels.iter().zip(rows).enumerate() {
            let ymax = zero_based(ate.iter().chain(rpe).copied());
            let mut chart = ChartBuilder::on(area)
                .caption(
                    if k == 0 {
                        "Error over time (ATE after alignment, RPE per step)"
                    } else {
                        ""
                    },
                    font(18),
                )
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(0.0..xmax, 0.0..ymax)?;
            chart
                .configure_mesh()
                .x_desc("frame")
                .y_desc(ydesc)
                .x_label_formatter(&frame_tick)
                .label_style(font(14))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            draw_marks(&mut chart, marks, (0.0, ymax))?;
            let pts = |v: &[f64]| -> Vec<(f64, f64)> {
                e.frames
                    .iter()
                    .zip(v)
                    .filter(|(_, y)| y.is_finite())
                    .map(|(&t, &y)| (t as f64, y))
                    .collect()
            };
            chart
                .draw_series(LineSeries::new(
                    pts(ate),
                    rgb(colour::ESTIMATE).stroke_width(2),
                ))?
                .label("ATE (aligned)")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], rgb(colour::ESTIMATE).stroke_width(2))
                });
            chart
                .draw_series(LineSeries::new(
                    pts(rpe),
                    rgb(colour::SECOND).stroke_width(2),
                ))?
                .label("RPE (per step)")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], rgb(colour::SECOND).stroke_width(2))
                });
            legend_box(&mut chart)?;
        }
        Ok(())
    })
}

type Chart<'a, 'b, X, Y> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>;

/// LOST (red) and no-GT (light grey) frame lines, with legend entries when present.
fn draw_marks<'a, 'b: 'a, Y>(
    chart: &mut Chart<'a, 'b, RangedCoordf64, Y>,
    marks: &FrameMarks,
    y: (f64, f64),
) -> DrawResult<()>
where
    Y: Ranged<ValueType = f64>,
{
    if !marks.no_gt.is_empty() {
        chart
            .draw_series(frame_marks(marks.no_gt, y, colour::NO_GT))?
            .label("no GT pose")
            .legend(|(x, y)| {
                PathElement::new([(x + 10, y - 6), (x + 10, y + 6)], rgb(colour::NO_GT))
            });
    }
    if !marks.lost.is_empty() {
        chart
            .draw_series(frame_marks(marks.lost, y, colour::LOST))?
            .label("tracking LOST")
            .legend(|(x, y)| {
                PathElement::new([(x + 10, y - 6), (x + 10, y + 6)], rgb(colour::LOST))
            });
    }
    Ok(())
}

fn legend_box<'a, 'b: 'a, X: Ranged, Y: Ranged>(chart: &mut Chart<'a, 'b, X, Y>) -> DrawResult<()> {
    chart
        .configure_series_labels()
        .label_font(font(13))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// What the loop did per frame (index = frame t); NaN = undefined.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopSeries {
    pub track_loss_before: Vec<f64>,
    pub track_loss_after: Vec<f64>,
    pub gaussians: Vec<f64>,
    /// Tracking wall time, seconds (NaN: not tracked).
    pub tracking_s: Vec<f64>,
    /// Densify + mapping + pruning wall time, seconds (NaN: not mapped).
    pub mapping_s: Vec<f64>,
}

/// A log-scale range of whole decades around the positive values.
fn decades(vals: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        finite_range(vals.into_iter().filter(|v| *v > 0.0).map(f64::log10)).unwrap_or((0.0, 1.0));
    (
        10f64.powf(lo.floor()),
        10f64.powf(hi.ceil().max(lo.floor() + 1.0)),
    )
}

/// The loop over time: tracking loss before/after (log scale), map size,
/// tracking and mapping wall time per frame. Writes `path`.
pub fn loop_plot(path: &Path, l: &LoopSeries, marks: &FrameMarks) -> Result<()> {
    let xmax = marks.num_frames.saturating_sub(1).max(1) as f64;
    let pts = |v: &[f64], positive: bool| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .filter(|(_, y)| y.is_finite() && (!positive || **y > 0.0))
            .map(|(t, &y)| (t as f64, y))
            .collect()
    };
    draw_png(path, (TIME_PLOT_SIZE.0, 960), |root| {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((3, 1));
        // Tracking loss, log scale over the positive values.
        let before = pts(&l.track_loss_before, true);
        let after = pts(&l.track_loss_after, true);
        let yr = decades(before.iter().chain(&after).map(|p| p.1));
        let mut chart = ChartBuilder::on(&panels[0])
            .caption("The loop over time", font(18))
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..xmax, (yr.0..yr.1).log_scale())?;
        chart
            .configure_mesh()
            .y_desc("tracking loss")
            .x_label_formatter(&frame_tick)
            .label_style(font(14))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        draw_marks(&mut chart, marks, yr)?;
        for (series, c, name) in [
            (&before, colour::SECOND, "before (initial pose)"),
            (&after, colour::ESTIMATE, "after (tracked pose)"),
        ] {
            chart
                .draw_series(LineSeries::new(
                    series.iter().copied(),
                    rgb(c).stroke_width(2),
                ))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], rgb(c).stroke_width(2))
                });
        }
        legend_box(&mut chart)?;

        let g = pts(&l.gaussians, false);
        let gmax = zero_based(g.iter().map(|p| p.1));
        let mut chart = ChartBuilder::on(&panels[1])
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..xmax, 0.0..gmax)?;
        chart
            .configure_mesh()
            .y_desc("map size [Gaussians]")
            .x_label_formatter(&frame_tick)
            .label_style(font(14))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        draw_marks(&mut chart, marks, (0.0, gmax))?;
        chart
            .draw_series(LineSeries::new(g, rgb(colour::ESTIMATE).stroke_width(2)))?
            .label("Gaussians after the frame")
            .legend(|(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], rgb(colour::ESTIMATE).stroke_width(2))
            });
        legend_box(&mut chart)?;

        // Log scale: mapping rounds take 10-100x a tracked frame.
        let (tr, mp) = (pts(&l.tracking_s, true), pts(&l.mapping_s, true));
        let yr = decades(tr.iter().chain(&mp).map(|p| p.1));
        let mut chart = ChartBuilder::on(&panels[2])
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..xmax, (yr.0..yr.1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("frame")
            .y_desc("wall time [s]")
            .x_label_formatter(&frame_tick)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(font(14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        draw_marks(&mut chart, marks, yr)?;
        let c = colour::ESTIMATE;
        chart
            .draw_series(LineSeries::new(tr, rgb(c).stroke_width(2)))?
            .label("tracking")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], rgb(c).stroke_width(2)));
        let c = colour::SECOND;
        chart
            .draw_series(mp.iter().map(|&p| Circle::new(p, 4, rgb(c).filled())))?
            .label("densify + mapping + pruning (mapped frames)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, rgb(c).filled()));
        legend_box(&mut chart)?;
        Ok(())
    })
}

/// One bar of a [`BarPanel`]: a method and the values it got (one per run
/// the mean is over: scenes, or seeds).
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    pub label: String,
    pub samples: Vec<f64>,
}

/// One metric of a table, every method side by side.
#[derive(Clone, Debug, PartialEq)]
pub struct BarPanel {
    /// Metric name with unit and direction, e.g. `ATE RMSE [cm] (lower is better)`.
    pub title: String,
    pub bars: Vec<Bar>,
}

/// Width of one panel of a bar chart, pixels.
pub const BAR_PANEL_WIDTH: u32 = 340;

/// One bar chart per table: a panel per metric, methods side by side; the
/// bar is the mean of a method's samples, and with more than one sample a
/// whisker spans min–max with the samples as dots. Non-finite samples are
/// left out of the mean and the whisker; a method with none shows `n/a`.
pub fn bar_chart(path: &Path, title: &str, panels: &[BarPanel]) -> Result<()> {
    if panels.is_empty() || panels.iter().any(|p| p.bars.is_empty()) {
        return Err(Error::invalid(
            "bar chart",
            format!("`{title}` has nothing to draw"),
        ));
    }
    let w = BAR_PANEL_WIDTH * panels.len() as u32;
    draw_png(path, (w, 440), |root| {
        root.fill(&WHITE)?;
        let root = root.titled(title, font(20))?;
        let areas = root.split_evenly((1, panels.len()));
        for (area, p) in areas.iter().zip(panels) {
            let finite: Vec<Vec<f64>> = p
                .bars
                .iter()
                .map(|b| {
                    b.samples
                        .iter()
                        .copied()
                        .filter(|v| v.is_finite())
                        .collect()
                })
                .collect();
            let (lo, hi) = finite_range(finite.iter().flatten().copied()).unwrap_or((0.0, 1.0));
            // Bars start at 0 unless every value is far from it (PSNR, AUROC).
            let (ylo, yhi) = if lo > 0.0 && lo > 0.6 * hi {
                let pad = 0.25 * (hi - lo).max(0.02 * hi);
                (lo - pad, hi + pad)
            } else {
                (lo.min(0.0), if hi > 0.0 { 1.12 * hi } else { 1.0 })
            };
            let n = p.bars.len();
            let labels: Vec<String> = p.bars.iter().map(|b| b.label.clone()).collect();
            let fmt = move |v: &SegmentValue<usize>| match v {
                SegmentValue::CenterOf(i) => labels.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            };
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, font(15))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(56)
                // plotters' integer ranges include their end: 0..n-1 is n
                // segments (one method keeps a second, empty one).
                .build_cartesian_2d((0..n.max(2) - 1).into_segmented(), ylo..yhi)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n)
                .x_label_formatter(&fmt)
                .label_style(font(13))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            for (i, vals) in finite.iter().enumerate() {
                let c = rgb(colour::ERROR.at(i as f64 / (n.max(2) - 1) as f64));
                if vals.is_empty() {
                    chart.draw_series([Text::new(
                        "n/a",
                        (SegmentValue::CenterOf(i), 0.5 * (ylo + yhi)),
                        font(14),
                    )])?;
                    continue;
                }
                let mean = vals.iter().sum::<f64>() / vals.len() as f64;
                let mut bar = Rectangle::new(
                    [
                        (SegmentValue::Exact(i), ylo.max(0.0).min(mean)),
                        (SegmentValue::Exact(i + 1), mean),
                    ],
                    c.mix(0.85).filled(),
                );
                bar.set_margin(0, 0, 14, 14);
                chart.draw_series([bar])?;
                if vals.len() > 1 {
                    let (mn, mx) = vals
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| {
                            (a.0.min(v), a.1.max(v))
                        });
                    let x = SegmentValue::CenterOf(i);
                    chart.draw_series([PathElement::new(
                        [(x.clone(), mn), (x, mx)],
                        BLACK.stroke_width(2),
                    )])?;
                    chart.draw_series(vals.iter().map(|&v| {
                        Circle::new((SegmentValue::CenterOf(i), v), 3, BLACK.filled())
                    }))?;
                }
                let top = vals.iter().copied().fold(mean, f64::max);
                chart.draw_series([Text::new(
                    format!("{mean:.3}"),
                    (SegmentValue::CenterOf(i), top),
                    font(13).pos(Pos::new(HPos::Center, VPos::Bottom)),
                )])?;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_axes_of_an_ellipse() {
        let pts: Vec<DVec3> = (0..50)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 50.0;
                DVec3::new(-2.0 * a.cos(), 0.1, 3.0 + a.sin())
            })
            .collect();
        let [a, b] = principal_axes(&pts);
        assert!((a - DVec3::X).length() < 1e-9, "{a}");
        assert!((b - DVec3::Z).length() < 1e-9, "{b}");
        // A single point still gives two unit axes.
        let [a, b] = principal_axes(&[DVec3::ONE]);
        assert!((a.length() - 1.0).abs() < 1e-9 && (b.length() - 1.0).abs() < 1e-9);
        assert!(a.dot(b).abs() < 1e-9);
    }

    #[test]
    fn ranges() {
        assert_eq!(finite_range([1.0, f64::NAN, 3.0]), Some((1.0, 3.0)));
        assert_eq!(finite_range([2.0, 2.0]), Some((1.0, 3.0)));
        assert_eq!(finite_range([f64::NAN]), None);
        assert_eq!(zero_based([f64::NAN, 0.0]), 1.0);
        assert!((zero_based([2.0, 1.0]) - 2.2).abs() < 1e-12);
    }
}
