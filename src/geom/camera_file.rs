//! The camera JSON file of `vcs-slam render`:
//!
//! ```json
//! {
//!   "intrinsics": { "fx": 600.0, "fy": 600.0, "cx": 599.5, "cy": 339.5,
//!                   "width": 1200, "height": 680 },
//!   "camera_to_world": [1, 0, 0, 0,  0, 1, 0, 0,  0, 0, 1, 0,  0, 0, 0, 1]
//! }
//! ```
//!
//! Intrinsics in pixels with pixel centres at integer coordinates (docs/CONVENTIONS.md §1);
//! `camera_to_world` is the 4×4 rigid `T_wc`, row-major (the Replica /
//! ScanNet pose-file convention), OpenCV camera axes, metres.

use crate::geom::{Intrinsics, Pose};
use crate::{Error, Result};
use serde_json::Value;
use std::path::Path;

/// Reads a camera file; returns the intrinsics and the world-to-camera pose
/// `T_cw` the renderer takes. Errors name the file and the key.
pub fn read_camera_json(path: &Path) -> Result<(Intrinsics, Pose)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| Error::parse(path, Some(e.line()), format!("invalid JSON: {e}")))?;
    let perr = |key: &str, msg: &str| Error::parse(path, None, format!("key `{key}`: {msg}"));
    let k = v
        .get("intrinsics")
        .ok_or_else(|| perr("intrinsics", "missing"))?;
    let num = |key: &str| -> Result<f64> {
        let full = format!("intrinsics.{key}");
        let x = k.get(key).ok_or_else(|| perr(&full, "missing"))?;
        x.as_f64().ok_or_else(|| perr(&full, "must be a number"))
    };
    let size = |key: &str| -> Result<usize> {
        let full = format!("intrinsics.{key}");
        let x = k.get(key).ok_or_else(|| perr(&full, "missing"))?;
        x.as_u64()
            .filter(|&n| n > 0 && n <= 1 << 16)
            .map(|n| n as usize)
            .ok_or_else(|| perr(&full, "must be an integer in 1..=65536"))
    };
    let intr = Intrinsics::new(
        num("fx")? as f32,
        num("fy")? as f32,
        num("cx")? as f32,
        num("cy")? as f32,
        size("width")?,
        size("height")?,
    )
    .map_err(|e| perr("intrinsics", &e.to_string()))?;
    let m = v
        .get("camera_to_world")
        .ok_or_else(|| perr("camera_to_world", "missing"))?
        .as_array()
        .ok_or_else(|| perr("camera_to_world", "must be an array of 16 numbers"))?;
    if m.len() != 16 {
        return Err(perr(
            "camera_to_world",
            &format!("has {} entries, expected 16 (row-major 4×4)", m.len()),
        ));
    }
    let mut a = [0.0f64; 16];
    for (i, x) in m.iter().enumerate() {
        a[i] = x
            .as_f64()
            .ok_or_else(|| perr("camera_to_world", &format!("entry {i} is not a number")))?;
    }
    let pose_wc = Pose::from_row_major(&a).map_err(|e| perr("camera_to_world", &e.to_string()))?;
    Ok((intr, pose_wc.inverse()))
}
