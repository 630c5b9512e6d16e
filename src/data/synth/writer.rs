//! Writes a generated sequence in the Replica / NICE-SLAM layout:
//!
//! ```text
//! DIR/results/frame%06d.png|jpg        colour, 8-bit
//! DIR/results/depth%06d.png            uint16, metres × 6553.5, 0 = missing
//! DIR/traj.txt                         one row-major 4×4 camera-to-world per line
//! DIR/semantic_class/semantic_class_%d.png        INPUT labels (possibly corrupted)
//! DIR/semantic_class_clean/semantic_class_%d.png  clean labels (evaluation)
//! DIR/scene.json                       intrinsics, depth scale, classes, resolved config
//! DIR/preview/frame%06d.png            optional: colour | depth | clean | input labels
//! ```
//!
//! Frames are rendered and written in parallel; each file depends only on
//! the config and its frame index, so the bytes are identical for any thread
//! count or order.

use super::config::ColorFormat;
use super::scene::{CLASS_NAMES, NUM_CLASSES};
use super::{Generator, SynthFrame};
use crate::img::{Image, LabelMap};
use crate::{Error, Result, io};
use rayon::prelude::*;
use std::path::Path;

/// Replica's depth scale: stored uint16 value per metre.
pub const DEPTH_SCALE: f64 = 6553.5;

/// What to write besides the sequence itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WriteOptions {
    /// Write `preview/frame%06d.png` grids.
    pub preview: bool,
    /// Preview every n-th frame (frame 0 always).
    pub preview_every: usize,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self {
            preview: false,
            preview_every: 30,
        }
    }
}

/// Path of the colour file of frame `i` for a format.
pub fn color_path(dir: &Path, i: usize, fmt: ColorFormat) -> std::path::PathBuf {
    let ext = match fmt {
        ColorFormat::Png => "png",
        ColorFormat::Jpg => "jpg",
    };
    dir.join("results").join(format!("frame{i:06}.{ext}"))
}

/// Generates every frame of `generator` into `dir`; `progress` is called once
/// per finished frame (from worker threads).
pub fn write_sequence(
    generator: &Generator,
    dir: &Path,
    opts: &WriteOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<()> {
    for sub in ["results", "semantic_class", "semantic_class_clean"] {
        let p = dir.join(sub);
        std::fs::create_dir_all(&p).map_err(|e| Error::io(&p, e))?;
    }
    write_meta(generator, dir)?;
    let every = opts.preview_every.max(1);
    (0..generator.num_frames())
        .into_par_iter()
        .try_for_each(|i| -> Result<()> {
            let f = generator.frame(i)?;
            write_frame(generator, dir, &f)?;
            if opts.preview && i % every == 0 {
                let p = dir.join("preview").join(format!("frame{i:06}.png"));
                io::write_color_png(&p, &preview_grid(&f))?;
            }
            progress();
            Ok(())
        })
}

fn write_frame(g: &Generator, dir: &Path, f: &SynthFrame) -> Result<()> {
    let i = f.index;
    let out = &g.config().output;
    let cp = color_path(dir, i, out.color_format);
    match out.color_format {
        ColorFormat::Png => io::write_color_png(&cp, &f.color)?,
        ColorFormat::Jpg => io::write_color_jpeg(&cp, &f.color, out.jpeg_quality)?,
    }
    let dp = dir.join("results").join(format!("depth{i:06}.png"));
    io::write_depth_png(&dp, &f.depth, DEPTH_SCALE)?;
    io::write_labels_png(
        &dir.join("semantic_class")
            .join(format!("semantic_class_{i}.png")),
        &f.labels_input,
    )?;
    io::write_labels_png(
        &dir.join("semantic_class_clean")
            .join(format!("semantic_class_{i}.png")),
        &f.labels_clean,
    )
}

/// `traj.txt` (shortest round-trip decimal of each f64) and `scene.json`.
fn write_meta(g: &Generator, dir: &Path) -> Result<()> {
    let mut traj = String::new();
    for p in g.poses_wc() {
        let m = p.to_matrix().transpose().to_cols_array(); // row-major
        let row: Vec<String> = m.iter().map(|v| format!("{v:e}")).collect();
        traj.push_str(&row.join(" "));
        traj.push('\n');
    }
    let tp = dir.join("traj.txt");
    std::fs::write(&tp, traj).map_err(|e| Error::io(&tp, e))?;
    let k = g.intrinsics();
    let classes: Vec<serde_json::Value> = CLASS_NAMES
        .iter()
        .enumerate()
        .map(|(id, name)| serde_json::json!({"id": id, "name": name}))
        .collect();
    let json = serde_json::json!({
        "intrinsics": {
            "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
            "width": k.width, "height": k.height,
        },
        "depth_scale": DEPTH_SCALE,
        "num_classes": NUM_CLASSES,
        "classes": classes,
        "classes_present": g.classes(),
        "frames": g.num_frames(),
        "fps": super::FPS,
        "generator": g.config(),
    });
    let sp = dir.join("scene.json");
    let text = serde_json::to_string_pretty(&json)
        .map_err(|e| Error::invalid("scene.json", e.to_string()))?;
    std::fs::write(&sp, text + "\n").map_err(|e| Error::io(&sp, e))
}

/// A perceptual-ish colour map for t in [0, 1] (dark blue → green → yellow).
fn depth_colour(t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    [
        (1.8 * t - 0.6).clamp(0.0, 1.0).max(0.15 * t),
        (1.2 * t).min(1.0 - 0.3 * t).clamp(0.0, 1.0),
        (0.6 + 0.8 * t - 1.6 * t * t).clamp(0.0, 1.0),
    ]
}

/// The preview grid `colour | depth | clean labels | input labels`, 4W × H.
/// Depth maps [0, max valid depth of the frame] to the colour map, missing = black.
pub fn preview_grid(f: &SynthFrame) -> Image {
    let (w, h) = (f.color.width, f.color.height);
    let mut out = Image::zeros(4 * w, h, 3);
    let n_out = out.plane_len();
    let n = w * h;
    let dmax = f
        .depth
        .data
        .iter()
        .cloned()
        .fold(0.0f32, f32::max)
        .max(1e-6);
    let put = |out: &mut Image, panel: usize, x: usize, y: usize, rgb: [f32; 3]| {
        for (c, v) in rgb.iter().enumerate() {
            out.data[c * n_out + y * 4 * w + panel * w + x] = *v;
        }
    };
    let pal = |l: &LabelMap, i: usize| io::palette(l.data[i]).map(|v| v as f32 / 255.0);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let rgb = [
                f.color.data[i],
                f.color.data[n + i],
                f.color.data[2 * n + i],
            ];
            put(&mut out, 0, x, y, rgb);
            let d = f.depth.data[i];
            let dc = if d > 0.0 {
                depth_colour(d / dmax)
            } else {
                [0.0; 3]
            };
            put(&mut out, 1, x, y, dc);
            put(&mut out, 2, x, y, pal(&f.labels_clean, i));
            put(&mut out, 3, x, y, pal(&f.labels_input, i));
        }
    }
    out
}
