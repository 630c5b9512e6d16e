//! ScanNet export layout (`SensReader` output):
//!
//! ```text
//! color/%d.jpg                     colour (1296x968), resized to the depth size
//! depth/%d.png                     uint16, metres = value / depth_scale (1000)
//! pose/%d.txt                      4x4 camera-to-world, four rows of four
//! intrinsic/intrinsic_color.txt    4x4 K at the colour size (optional)
//! <label_dir>/%d.png               class ids (optional, e.g. label-filt, NYU40)
//! ```
//!
//! Frame numbers are those of the colour files, sorted (an export may be
//! subsampled, so gaps are allowed); every frame must have its depth and pose
//! file. A pose with a non-finite entry (ScanNet marks lost tracking with
//! `-inf`) is not an error: the frame is kept with `gt_pose_wc = None`, and
//! the count is printed at open. Timestamps are the frame number in seconds.

use super::sequence::{FrameFiles, Provenance, Sequence, image_size, intrinsics_for, select};
use super::text::{matrix_4x4, read_text};
use super::{DatasetConfig, Error};
use crate::Result;
use crate::geom::{Intrinsics, Pose};
use std::path::{Path, PathBuf};

/// docs/CONVENTIONS.md §6 intrinsics at the 1296x968 colour resolution (digits as published).
#[allow(clippy::excessive_precision)]
const DEFAULT_K: (f32, f32, f32, f32, usize, usize) =
    (1169.621094, 1167.105103, 646.295044, 489.927032, 1296, 968);
const DEFAULT_DEPTH_SCALE: f64 = 1000.0;

fn need_dir(p: &Path) -> Result<()> {
    if !p.is_dir() {
        return Err(Error::parse(
            p,
            None,
            "folder not found (ScanNet export layout)",
        ));
    }
    Ok(())
}

/// Reads one pose file; `Ok(None)` when any entry is non-finite.
fn read_pose(path: &Path) -> Result<Option<Pose>> {
    if !path.exists() {
        return Err(Error::parse(path, None, "file not found"));
    }
    let m = matrix_4x4(&read_text(path)?, path)?;
    if m.iter().any(|v| !v.is_finite()) {
        return Ok(None);
    }
    Pose::from_row_major(&m)
        .map(Some)
        .map_err(|e| Error::parse(path, None, e.to_string()))
}

fn read_intrinsic(path: &Path, size: (usize, usize)) -> Result<Intrinsics> {
    let m = matrix_4x4(&read_text(path)?, path)?;
    Intrinsics::new(
        m[0] as f32,
        m[5] as f32,
        m[2] as f32,
        m[6] as f32,
        size.0,
        size.1,
    )
    .map_err(|e| Error::parse(path, None, e.to_string()))
}

pub fn open(cfg: &DatasetConfig) -> Result<Sequence> {
    let root = &cfg.path;
    let (cdir, ddir, pdir) = (root.join("color"), root.join("depth"), root.join("pose"));
    for d in [&cdir, &ddir, &pdir] {
        need_dir(d)?;
    }
    let mut ids = Vec::new();
    for entry in std::fs::read_dir(&cdir).map_err(|e| Error::io(&cdir, e))? {
        let entry = entry.map_err(|e| Error::io(&cdir, e))?;
        let p = entry.path();
        let is_img = matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("jpg" | "jpeg" | "png")
        );
        if let (true, Some(stem)) = (is_img, p.file_stem().and_then(|s| s.to_str())) {
            if let Ok(i) = stem.parse::<usize>() {
                ids.push((i, p));
            }
        }
    }
    ids.sort();
    if let Some(w) = ids.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(Error::invalid(
            "dataset",
            format!(
                "two colour files for frame {}: {} and {}",
                w[0].0,
                w[0].1.display(),
                w[1].1.display()
            ),
        ));
    }
    // A depth image without colour would be data silently skipped.
    for entry in std::fs::read_dir(&ddir).map_err(|e| Error::io(&ddir, e))? {
        let p = entry.map_err(|e| Error::io(&ddir, e))?.path();
        let id = p
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.parse::<usize>().ok());
        if let Some(id) = id {
            if ids.binary_search_by_key(&id, |e| e.0).is_err() {
                return Err(Error::image(
                    &p,
                    format!(
                        "depth image without a colour image {}",
                        cdir.join(format!("{id}.jpg")).display()
                    ),
                ));
            }
        }
    }
    let total = ids.len();
    let (sel, range) = select(total, cfg)?;
    let label_dir: Option<PathBuf> = match &cfg.label_dir {
        Some(d) => {
            let d = root.join(d);
            if !d.is_dir() {
                return Err(Error::config(
                    "dataset.label_dir",
                    format!("{} is not a folder", d.display()),
                ));
            }
            Some(d)
        }
        None => None,
    };

    let mut frames = Vec::with_capacity(sel.len());
    let mut no_pose = 0usize;
    for &k in &sel {
        let (i, color) = &ids[k];
        let depth = ddir.join(format!("{i}.png"));
        if !depth.exists() {
            return Err(Error::image(depth, "file not found"));
        }
        let pose_wc = read_pose(&pdir.join(format!("{i}.txt")))?;
        no_pose += pose_wc.is_none() as usize;
        let labels = match &label_dir {
            Some(d) => {
                let p = d.join(format!("{i}.png"));
                if !p.exists() {
                    return Err(Error::image(p, "file not found"));
                }
                Some(p)
            }
            None => None,
        };
        frames.push(FrameFiles {
            color: color.clone(),
            depth,
            labels,
            eval_labels: None,
            pose_wc,
            timestamp: *i as f64,
        });
    }

    let color_size = image_size(&frames[0].color)?;
    let depth_size = image_size(&frames[0].depth)?;
    let kpath = root.join("intrinsic").join("intrinsic_color.txt");
    let (k, k_src) = if let Some(o) = cfg.intrinsics {
        let k = Intrinsics::new(o.fx, o.fy, o.cx, o.cy, color_size.0, color_size.1)?;
        (k, "config, at the colour size".to_string())
    } else if kpath.exists() {
        (
            read_intrinsic(&kpath, color_size)?,
            format!("{}", kpath.display()),
        )
    } else {
        let (fx, fy, cx, cy, w, h) = DEFAULT_K;
        if color_size != (w, h) {
            return Err(Error::config(
                "dataset.intrinsics",
                format!(
                    "colour images are {}x{}, not ScanNet's {w}x{h}, and there is no {}: set dataset.intrinsics (at the colour size)",
                    color_size.0,
                    color_size.1,
                    kpath.display()
                ),
            ));
        }
        (
            Intrinsics::new(fx, fy, cx, cy, w, h)?,
            "ScanNet default".to_string(),
        )
    };
    let (native, out) = intrinsics_for(k, depth_size, cfg);
    let (depth_scale, ds_src) = match cfg.depth_scale {
        Some(d) => (d, "config"),
        None => (DEFAULT_DEPTH_SCALE, "ScanNet default"),
    };
    let mut notes = Vec::new();
    if no_pose > 0 {
        notes.push(format!(
            "{no_pose} of {} frames have a non-finite pose file: kept, without a GT pose",
            frames.len()
        ));
    }
    Ok(Sequence {
        name: Sequence::name_for("scannet", root),
        root: root.clone(),
        frames,
        total,
        range,
        depth_scale,
        native,
        color_size,
        out,
        filter: cfg.resize_filter,
        num_classes: cfg.num_classes,
        label_dirs: (label_dir.clone(), label_dir),
        provenance: Provenance {
            depth_scale: ds_src,
            intrinsics: k_src,
            num_classes: "config",
        },
        notes,
    })
}
