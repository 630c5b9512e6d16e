//! TUM RGB-D layout:
//!
//! ```text
//! rgb.txt          `timestamp rgb/....png` lines, `#` comments
//! depth.txt        `timestamp depth/....png` lines (uint16, value / 5000 = metres)
//! groundtruth.txt  `t tx ty tz qx qy qz qw`, camera-to-world (optional)
//! ```
//!
//! Each rgb image is associated with the nearest depth image and the nearest
//! ground-truth pose within `max_dt` seconds (docs/CONVENTIONS.md §6, no interpolation).
//! Rule for unmatched frames, printed at open with counts: an rgb image with
//! no depth within `max_dt` is dropped (an RGB-D frame needs depth); one with
//! no pose within `max_dt` is kept with `gt_pose_wc = None`. A sequence
//! without `groundtruth.txt` (TUM's test sequences) has no GT poses.
//! Timestamps are the rgb timestamps. TUM images are not undistorted.

use super::sequence::{FrameFiles, Provenance, Sequence, image_size, intrinsics_for, select};
use super::text::{read_text, tum_list};
use super::{DatasetConfig, Error, TumCamera};
use crate::Result;
use crate::geom::{Intrinsics, tum};

const DEFAULT_DEPTH_SCALE: f64 = 5000.0;
const SIZE: (usize, usize) = (640, 480);

fn camera_k(c: TumCamera) -> (f32, f32, f32, f32) {
    match c {
        TumCamera::Fr1 => (517.3, 516.5, 318.6, 255.3),
        TumCamera::Fr2 => (520.9, 521.0, 325.1, 249.7),
        TumCamera::Fr3 => (535.4, 539.2, 320.1, 247.6),
    }
}

/// `freiburgN` in the folder path (as in `rgbd_dataset_freiburg1_desk`).
fn infer_camera(path: &std::path::Path) -> Option<TumCamera> {
    let s = path.to_string_lossy();
    [
        ("freiburg1", TumCamera::Fr1),
        ("freiburg2", TumCamera::Fr2),
        ("freiburg3", TumCamera::Fr3),
    ]
    .into_iter()
    .find(|(k, _)| s.contains(k))
    .map(|(_, c)| c)
}

pub fn open(cfg: &DatasetConfig) -> Result<Sequence> {
    let root = &cfg.path;
    let (rgb_path, depth_path) = (root.join("rgb.txt"), root.join("depth.txt"));
    let rgb = tum_list(&read_text(&rgb_path)?, &rgb_path)?;
    let depth = tum_list(&read_text(&depth_path)?, &depth_path)?;
    let gt_path = root.join("groundtruth.txt");
    let gt = if gt_path.exists() {
        Some(tum::read_tum(&gt_path)?)
    } else {
        None
    };

    let rgb_t: Vec<f64> = rgb.iter().map(|e| e.timestamp).collect();
    let depth_t: Vec<f64> = depth.iter().map(|e| e.timestamp).collect();
    let d_match = tum::associate(&rgb_t, &depth_t, cfg.max_dt);
    let p_match = match &gt {
        Some(g) => {
            let gt_t: Vec<f64> = g.iter().map(|s| s.timestamp).collect();
            tum::associate(&rgb_t, &gt_t, cfg.max_dt)
        }
        None => vec![None; rgb.len()],
    };
    let mut stored = Vec::new();
    for (k, e) in rgb.iter().enumerate() {
        let Some(j) = d_match[k] else { continue };
        stored.push(FrameFiles {
            color: root.join(&e.file),
            depth: root.join(&depth[j].file),
            labels: None,
            eval_labels: None,
            pose_wc: p_match[k].and_then(|p| gt.as_ref().map(|g| g[p].pose)),
            timestamp: e.timestamp,
        });
    }
    if stored.is_empty() {
        return Err(Error::parse(
            &rgb_path,
            None,
            format!(
                "no frames: {} colour entries here, {} in {}, none associated within max_dt = {} s",
                rgb.len(),
                depth.len(),
                depth_path.display(),
                cfg.max_dt
            ),
        ));
    }
    let dropped = rgb.len() - stored.len();
    let total = stored.len();
    let (sel, range) = select(total, cfg)?;
    let frames: Vec<FrameFiles> = sel.iter().map(|&i| stored[i].clone()).collect();
    for f in &frames {
        for (p, list) in [(&f.color, &rgb_path), (&f.depth, &depth_path)] {
            if !p.is_file() {
                // Name the list too: the path may be a typo there.
                let what = if p.exists() {
                    "not a file"
                } else {
                    "file not found"
                };
                return Err(Error::image(
                    p,
                    format!("{what} (listed in {})", list.display()),
                ));
            }
        }
    }
    let no_pose = frames.iter().filter(|f| f.pose_wc.is_none()).count();

    let size = image_size(&frames[0].color)?;
    let dsize = image_size(&frames[0].depth)?;
    if size != dsize {
        return Err(Error::image(
            &frames[0].color,
            format!(
                "colour is {}x{}, but depth {} is {}x{} (colour/depth size mismatch)",
                size.0,
                size.1,
                frames[0].depth.display(),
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
    } else {
        let (cam, how) = match (cfg.tum_camera, infer_camera(root)) {
            (Some(c), _) => (c, "dataset.tum_camera"),
            (None, Some(c)) => (c, "inferred from the path"),
            (None, None) => {
                return Err(Error::config(
                    "dataset.tum_camera",
                    format!(
                        "no `freiburg1/2/3` in {}: set dataset.tum_camera = \"fr1\" | \"fr2\" | \"fr3\" or dataset.intrinsics",
                        root.display()
                    ),
                ));
            }
        };
        if size != SIZE {
            return Err(Error::config(
                "dataset.intrinsics",
                format!(
                    "images are {}x{}, not TUM's 640x480: set dataset.intrinsics",
                    size.0, size.1
                ),
            ));
        }
        let (fx, fy, cx, cy) = camera_k(cam);
        (
            Intrinsics::new(fx, fy, cx, cy, SIZE.0, SIZE.1)?,
            format!("TUM {cam:?}, {how}"),
        )
    };
    let (native, out) = intrinsics_for(k, size, cfg);
    let (depth_scale, ds_src) = match cfg.depth_scale {
        Some(d) => (d, "config"),
        None => (DEFAULT_DEPTH_SCALE, "TUM default"),
    };
    let notes = vec![format!(
        "association within {} s: {dropped} of {} rgb images have no depth and are dropped; {no_pose} of {} selected frames have no GT pose{}",
        cfg.max_dt,
        rgb.len(),
        frames.len(),
        if gt.is_none() {
            " (no groundtruth.txt)"
        } else {
            ""
        }
    )];
    Ok(Sequence {
        name: Sequence::name_for("tum", root),
        root: root.clone(),
        frames,
        total,
        range,
        depth_scale,
        native,
        color_size: size,
        out,
        filter: cfg.resize_filter,
        num_classes: cfg.num_classes,
        label_dirs: (None, None),
        provenance: Provenance {
            depth_scale: ds_src,
            intrinsics: k_src,
            num_classes: "config",
        },
        notes,
    })
}
