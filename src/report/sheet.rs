//! Contact sheets of the eval frames: one row per frame with the input
//! colour, the render, input and rendered depth, input and rendered labels
//! (palette) and the uncertainty 1 − C, captioned with the frame's PSNR,
//! depth L1 and mIoU. Rows come in pages of [`ROWS_PER_PAGE`].

use super::colour::{self, Rgb};
use super::plot::{draw_on, font};
use crate::data::resample::{resize_color, resize_labels, resize_nearest};
use crate::data::{Dataset, ResizeFilter};
use crate::eval::report::FrameImageMetrics;
use crate::eval::semantic::Confusion;
use crate::eval::{MiouProtocol, RenderPaths};
use crate::img::{Image, LabelMap};
use crate::{Error, Result, io};
use plotters::prelude::*;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Frames per sheet page.
pub const ROWS_PER_PAGE: usize = 10;
/// Tile width, pixels (frames are scaled to it, keeping their aspect).
pub const TILE_WIDTH: usize = 192;
const GAP: usize = 6;
const HEADER_H: usize = 30;
const CAPTION_H: usize = 24;

/// Which tiles a row has, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Column {
    InputColour,
    Render,
    InputDepth,
    RenderedDepth,
    InputLabels,
    RenderedLabels,
    Uncertainty,
}

impl Column {
    fn title(self) -> &'static str {
        match self {
            Column::InputColour => "input colour",
            Column::Render => "render",
            Column::InputDepth => "input depth",
            Column::RenderedDepth => "rendered depth",
            Column::InputLabels => "input labels",
            Column::RenderedLabels => "rendered labels",
            Column::Uncertainty => "uncertainty 1-C",
        }
    }
}

/// An RGB8 tile.
struct Tile {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Tile {
    fn from_fn(w: usize, h: usize, f: impl Fn(usize) -> Rgb) -> Self {
        Self {
            w,
            h,
            rgb: (0..w * h).flat_map(f).collect(),
        }
    }
}

fn colour_tile(img: &Image, w: usize, h: usize) -> Tile {
    let s = resize_color(img, w, h, ResizeFilter::Area);
    let n = w * h;
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    Tile::from_fn(w, h, |i| {
        [q(s.data[i]), q(s.data[n + i]), q(s.data[2 * n + i])]
    })
}

/// `img` through `ramp` over `[0, max]`; values ≤ 0 or non-finite are black
/// (no depth measured / no render).
fn ramp_tile(img: &Image, w: usize, h: usize, max: f32, ramp: colour::Ramp) -> Tile {
    let s = resize_nearest(img, w, h);
    Tile::from_fn(w, h, |i| {
        let v = s.data[i];
        if v.is_finite() && v > 0.0 {
            ramp.at((v / max) as f64)
        } else {
            [0, 0, 0]
        }
    })
}

fn label_tile(l: &LabelMap, w: usize, h: usize) -> Tile {
    let s = resize_labels(l, w, h);
    Tile::from_fn(w, h, |i| io::palette(s.data[i]))
}

fn blank_tile(w: usize, h: usize) -> Tile {
    Tile::from_fn(w, h, |_| [225, 225, 225])
}

struct Row {
    caption: String,
    tiles: Vec<Tile>,
}

/// What the sheets need from a run.
pub struct SheetInput<'a> {
    /// The run's dataset (input frames).
    pub dataset: &'a dyn Dataset,
    /// The run's `renders/` folder.
    pub renders: &'a Path,
    /// Per eval frame metrics from `metrics.json` (frame index, PSNR, depth L1).
    pub frames: &'a [FrameImageMetrics],
}

fn build_row(inp: &SheetInput, m: &FrameImageMetrics, cols: &[Column], tw: usize) -> Result<Row> {
    let f = inp.dataset.frame(m.frame)?;
    let (w, h) = (f.color.width, f.color.height);
    let th = (h * tw).div_ceil(w).max(1);
    let p = RenderPaths::new(inp.renders, m.frame);
    let check = |img: &Image, path: &Path| -> Result<()> {
        if img.width != w || img.height != h {
            return Err(Error::image(
                path,
                format!(
                    "is {}x{}, the dataset frame is {w}x{h}",
                    img.width, img.height
                ),
            ));
        }
        Ok(())
    };
    let render = io::read_color(&p.color)?;
    check(&render, &p.color)?;
    let depth = io::read_exr(&p.depth)?;
    check(&depth, &p.depth)?;
    // One depth scale for sensor and render, so their colours compare.
    let dmax = f
        .depth
        .data
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f32, f32::max);
    let dmax = if dmax > 0.0 { dmax } else { 1.0 };
    let mut caption = format!(
        "frame {}   PSNR {:.2} dB   depth L1 {:.2} cm",
        m.frame, m.psnr, m.depth_l1_cm
    );
    let mut tiles = Vec::with_capacity(cols.len());
    for c in cols {
        let tile = match c {
            Column::InputColour => colour_tile(&f.color, tw, th),
            Column::Render => colour_tile(&render, tw, th),
            Column::InputDepth => ramp_tile(&f.depth, tw, th, dmax, colour::DEPTH),
            Column::RenderedDepth => ramp_tile(&depth, tw, th, dmax, colour::DEPTH),
            Column::InputLabels => match &f.labels {
                Some(l) => label_tile(l, tw, th),
                None => blank_tile(tw, th),
            },
            Column::RenderedLabels => {
                let pred = io::read_labels_png(&p.sem)?;
                if pred.width != w || pred.height != h {
                    return Err(Error::image(
                        &p.sem,
                        format!(
                            "is {}x{}, the dataset frame is {w}x{h}",
                            pred.width, pred.height
                        ),
                    ));
                }
                match f.eval_labels.as_ref().or(f.labels.as_ref()) {
                    Some(gt) => {
                        let miou = Confusion::from_maps(gt, &pred, None)?
                            .miou(MiouProtocol::VisibleSubset);
                        caption += &format!("   mIoU {:.1} %", 100.0 * miou);
                    }
                    None => caption += "   mIoU n/a (no labels)",
                }
                label_tile(&pred, tw, th)
            }
            Column::Uncertainty => {
                let u = io::read_exr(&p.uncert)?;
                check(&u, &p.uncert)?;
                let umax = u
                    .data
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(0.0f32, f32::max);
                caption += &format!("   1-C max {umax:.3}");
                ramp_tile(
                    &u,
                    tw,
                    th,
                    if umax > 0.0 { umax } else { 1.0 },
                    colour::UNCERTAINTY,
                )
            }
        };
        tiles.push(tile);
    }
    Ok(Row { caption, tiles })
}

/// Writes `sheet_1.png`, `sheet_2.png`, ... into `out_dir` and returns their
/// paths. The label and uncertainty columns are there when the first eval
/// frame has `sem_*.png` / `uncert_*.exr` (then every frame needs them).
pub fn contact_sheets(out_dir: &Path, inp: &SheetInput) -> Result<Vec<PathBuf>> {
    let Some(first) = inp.frames.first() else {
        return Ok(Vec::new());
    };
    let p0 = RenderPaths::new(inp.renders, first.frame);
    let mut cols = vec![
        Column::InputColour,
        Column::Render,
        Column::InputDepth,
        Column::RenderedDepth,
    ];
    if p0.sem.exists() {
        cols.extend([Column::InputLabels, Column::RenderedLabels]);
    }
    if p0.uncert.exists() {
        cols.push(Column::Uncertainty);
    }
    let tw = TILE_WIDTH;
    let rows: Vec<Row> = inp
        .frames
        .par_iter()
        .map(|m| build_row(inp, m, &cols, tw))
        .collect::<Result<_>>()?;
    let pages: Vec<&[Row]> = rows.chunks(ROWS_PER_PAGE).collect();
    pages
        .par_iter()
        .enumerate()
        .map(|(k, page)| {
            let path = out_dir.join(format!("sheet_{}.png", k + 1));
            write_page(&path, page, &cols)?;
            Ok(path)
        })
        .collect()
}

fn write_page(path: &Path, rows: &[Row], cols: &[Column]) -> Result<()> {
    let (tw, th) = (rows[0].tiles[0].w, rows[0].tiles[0].h);
    let width = cols.len() * (tw + GAP) + GAP;
    let row_h = CAPTION_H + th + GAP;
    let height = HEADER_H + rows.len() * row_h + GAP;
    let mut buf = vec![255u8; 3 * width * height];
    for (r, row) in rows.iter().enumerate() {
        let y0 = HEADER_H + r * row_h + CAPTION_H;
        for (c, tile) in row.tiles.iter().enumerate() {
            let x0 = GAP + c * (tw + GAP);
            for y in 0..tile.h {
                let src = &tile.rgb[3 * y * tile.w..3 * (y + 1) * tile.w];
                let d = 3 * ((y0 + y) * width + x0);
                buf[d..d + src.len()].copy_from_slice(src);
            }
        }
    }
    draw_on(path, &mut buf, (width as u32, height as u32), |area| {
        for (c, col) in cols.iter().enumerate() {
            let x = (GAP + c * (tw + GAP)) as i32;
            area.draw(&Text::new(col.title(), (x, 7), font(15)))?;
        }
        for (r, row) in rows.iter().enumerate() {
            let y = (HEADER_H + r * row_h) as i32 + 3;
            area.draw(&Text::new(row.caption.clone(), (GAP as i32, y), font(14)))?;
        }
        Ok(())
    })?;
    io::write_rgb8_png(path, width, height, buf)
}
