//! Replica, NICE-SLAM layout (also what `vcs-slam synth` writes):
//!
//! ```text
//! results/frame%06d.jpg|png   colour
//! results/depth%06d.png       uint16, metres = value / depth_scale (6553.5)
//! traj.txt                    one row-major 4x4 camera-to-world per line
//! semantic_class/semantic_class_%d.png        input labels (optional)
//! semantic_class_clean/semantic_class_%d.png  eval labels (optional)
//! scene.json                  sidecar: intrinsics, depth_scale, num_classes (optional)
//! ```
//!
//! Frames must be numbered `0..N` without gaps and `traj.txt` must have
//! exactly N rows. Timestamps are the frame number in seconds.

use super::sequence::{FrameFiles, Provenance, Sequence, image_size, intrinsics_for, select};
use super::text::{matrices_per_line, read_text};
use super::{DatasetConfig, Error};
use crate::Result;
use crate::geom::{Intrinsics, Pose};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Replica's published camera (docs/CONVENTIONS.md §6), valid at 1200x680 only.
const DEFAULT_K: (f32, f32, f32, f32, usize, usize) = (600.0, 600.0, 599.5, 339.5, 1200, 680);
const DEFAULT_DEPTH_SCALE: f64 = 6553.5;

#[derive(Deserialize)]
struct SidecarK {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: usize,
    height: usize,
}

/// The parts of the generator's `scene.json` a loader needs; the rest is ignored.
#[derive(Deserialize)]
struct Sidecar {
    intrinsics: Option<SidecarK>,
    depth_scale: Option<f64>,
    num_classes: Option<usize>,
}

fn read_sidecar(path: &Path) -> Result<Option<Sidecar>> {
    if !path.exists() {
        return Ok(None);
    }
    let text = read_text(path)?;
    let s: Sidecar = serde_json::from_str(&text)
        .map_err(|e| Error::parse(path, Some(e.line()), format!("invalid scene.json: {e}")))?;
    if let Some(d) = s.depth_scale {
        if !d.is_finite() || d <= 0.0 {
            return Err(Error::parse(
                path,
                None,
                format!("depth_scale {d} must be finite and > 0"),
            ));
        }
    }
    Ok(Some(s))
}

/// Frame number → file, for names `prefix%d.ext` (any zero padding).
fn numbered(dir: &Path, prefix: &str, exts: &[&str]) -> Result<BTreeMap<usize, PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = BTreeMap::new();
    for entry in rd {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(rest) = name.strip_prefix(prefix) else {
            continue;
        };
        let Some((num, ext)) = rest.rsplit_once('.') else {
            continue;
        };
        if !exts.contains(&ext) || num.is_empty() || !num.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let Ok(i) = num.parse::<usize>() else {
            continue;
        };
        if let Some(prev) = out.insert(i, entry.path()) {
            return Err(Error::invalid(
                "dataset",
                format!(
                    "two files for frame {i}: {} and {}",
                    prev.display(),
                    entry.path().display()
                ),
            ));
        }
    }
    Ok(out)
}

pub fn open(cfg: &DatasetConfig) -> Result<Sequence> {
    let root = &cfg.path;
    let results = root.join("results");
    if !results.is_dir() {
        return Err(Error::parse(
            &results,
            None,
            "folder not found (Replica layout needs results/frame*.jpg and results/depth*.png)",
        ));
    }
    let colors = numbered(&results, "frame", &["jpg", "jpeg", "png"])?;
    let n = colors.len();
    // Frames 0..n without gaps: a gap is a missing file, not a shorter
    // sequence; a depth image without colour is data that would be skipped.
    for (k, (&i, _)) in colors.iter().enumerate() {
        if i != k {
            return Err(Error::image(
                results.join(format!("frame{k:06}.jpg")),
                format!(
                    "file not found (nor .png): frame numbers must run from 0 without gaps, and frame{i:06} exists"
                ),
            ));
        }
    }
    let depth_path = |i: usize| results.join(format!("depth{i:06}.png"));
    for i in 0..n {
        if !depth_path(i).exists() {
            return Err(Error::image(depth_path(i), "file not found"));
        }
    }
    let depths = numbered(&results, "depth", &["png"])?;
    if let Some((_, extra)) = depths.range(n..).next() {
        return Err(Error::image(
            extra,
            format!("depth image without a colour frame (there are {n} colour frames)"),
        ));
    }
    let traj_path = root.join("traj.txt");
    let rows = matrices_per_line(&read_text(&traj_path)?, &traj_path)?;
    if rows.len() != n {
        return Err(Error::parse(
            &traj_path,
            None,
            format!(
                "{} poses for {n} frames in {} (one row per frame expected)",
                rows.len(),
                results.display()
            ),
        ));
    }
    let mut poses = Vec::with_capacity(n);
    for (m, line) in &rows {
        if m.iter().any(|v| !v.is_finite()) {
            return Err(Error::parse(
                &traj_path,
                Some(*line),
                "non-finite pose entry",
            ));
        }
        poses.push(
            Pose::from_row_major(m)
                .map_err(|e| Error::parse(&traj_path, Some(*line), e.to_string()))?,
        );
    }

    let label_dir = root.join("semantic_class");
    let clean_dir = root.join("semantic_class_clean");
    let label_path = |d: &Path, i: usize| d.join(format!("semantic_class_{i}.png"));
    let has_labels = label_dir.is_dir();
    let has_clean = clean_dir.is_dir();
    for (on, d) in [(has_labels, &label_dir), (has_clean, &clean_dir)] {
        if on {
            for i in 0..n {
                if !label_path(d, i).exists() {
                    return Err(Error::image(label_path(d, i), "file not found"));
                }
            }
        }
    }

    let sidecar_path = root.join("scene.json");
    let sidecar = read_sidecar(&sidecar_path)?;
    let (depth_scale, ds_src) = match (
        cfg.depth_scale,
        sidecar.as_ref().and_then(|s| s.depth_scale),
    ) {
        (Some(d), _) => (d, "config"),
        (None, Some(d)) => (d, "scene.json"),
        (None, None) => (DEFAULT_DEPTH_SCALE, "Replica default"),
    };
    let (num_classes, nc_src) = match (
        cfg.num_classes,
        sidecar.as_ref().and_then(|s| s.num_classes),
    ) {
        (Some(c), _) => (Some(c), "config"),
        (None, Some(c)) => (Some(c), "scene.json"),
        (None, None) => (None, ""),
    };

    let (total, selected) = (n, select(n, cfg)?);
    let first = selected.0[0];
    let size = image_size(&colors[&first])?;
    let dsize = image_size(&depth_path(first))?;
    if size != dsize {
        return Err(Error::image(
            &colors[&first],
            format!(
                "colour is {}x{}, but depth {} is {}x{} (colour/depth size mismatch)",
                size.0,
                size.1,
                depth_path(first).display(),
                dsize.0,
                dsize.1
            ),
        ));
    }
    let (k, k_src) = if let Some(o) = cfg.intrinsics {
        (
            Intrinsics::new(o.fx, o.fy, o.cx, o.cy, size.0, size.1)?,
            "config".to_string(),
        )
    } else if let Some(sk) = sidecar.as_ref().and_then(|s| s.intrinsics.as_ref()) {
        if (sk.width, sk.height) != size {
            return Err(Error::parse(
                &sidecar_path,
                None,
                format!(
                    "intrinsics are for {}x{} but the images are {}x{}",
                    sk.width, sk.height, size.0, size.1
                ),
            ));
        }
        let k = Intrinsics::new(sk.fx, sk.fy, sk.cx, sk.cy, sk.width, sk.height)
            .map_err(|e| Error::parse(&sidecar_path, None, e.to_string()))?;
        (k, "scene.json".to_string())
    } else {
        let (fx, fy, cx, cy, w, h) = DEFAULT_K;
        if size != (w, h) {
            return Err(Error::config(
                "dataset.intrinsics",
                format!(
                    "images in {} are {}x{}, not Replica's {w}x{h}, and there is no scene.json: set dataset.intrinsics (fx, fy, cx, cy at {}x{})",
                    results.display(),
                    size.0,
                    size.1,
                    size.0,
                    size.1
                ),
            ));
        }
        (
            Intrinsics::new(fx, fy, cx, cy, w, h)?,
            "Replica default".to_string(),
        )
    };
    let (native, out) = intrinsics_for(k, size, cfg);

    let frames = selected
        .0
        .iter()
        .map(|&i| FrameFiles {
            color: colors[&i].clone(),
            depth: depth_path(i),
            labels: has_labels.then(|| label_path(&label_dir, i)),
            eval_labels: has_clean.then(|| label_path(&clean_dir, i)),
            pose_wc: Some(poses[i]),
            timestamp: i as f64,
        })
        .collect();
    Ok(Sequence {
        name: Sequence::name_for("replica", root),
        root: root.clone(),
        frames,
        total,
        range: selected.1,
        depth_scale,
        native,
        color_size: size,
        out,
        filter: cfg.resize_filter,
        num_classes,
        label_dirs: (
            has_labels.then(|| label_dir.clone()),
            if has_clean {
                Some(clean_dir.clone())
            } else {
                has_labels.then(|| label_dir.clone())
            },
        ),
        provenance: Provenance {
            depth_scale: ds_src,
            intrinsics: k_src,
            num_classes: nc_src,
        },
        notes: Vec::new(),
    })
}
