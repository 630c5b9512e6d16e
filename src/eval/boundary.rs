//! Boundary F1 (Csurka et al. 2013) with a pixel tolerance.
//!
//! Definitions used here:
//! - A pixel is a boundary pixel of class k in a label map when its label is
//!   k ≠ 0 and at least one of its 4-neighbours inside the image has another
//!   label (pixels outside the image do not count as different).
//! - A boundary pixel is matched when a boundary pixel of the same class in
//!   the other map lies within Euclidean distance θ (`dx² + dy² ≤ θ²`, found
//!   by a bounded search over the (2⌊θ⌋+1)² window — exact, no approximation).
//! - Precision of class k: share of predicted boundary pixels of k matched by
//!   a GT boundary pixel; predicted boundary pixels on unlabelled GT pixels
//!   are not scored. Recall: share of GT boundary pixels of k matched by a
//!   predicted boundary pixel (scored or not).
//! - F = 2PR/(P+R) (0 when P+R = 0, e.g. one side has no boundary). Per frame
//!   the mean over classes with a boundary pixel in GT or prediction; over a
//!   sequence the mean over frames (frames with no such class are counted, not averaged).

use crate::img::LabelMap;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Default tolerance θ in pixels (paper).
pub const DEFAULT_TOLERANCE_PX: f64 = 3.0;

/// Per pixel: the class whose boundary it lies on, or 0.
pub fn boundary_map(labels: &LabelMap) -> Vec<u16> {
    let (w, h) = (labels.width, labels.height);
    let mut out = vec![0u16; w * h];
    for y in 0..h {
        for x in 0..w {
            let k = labels.data[y * w + x];
            if k == 0 {
                continue;
            }
            let differs = (x > 0 && labels.data[y * w + x - 1] != k)
                || (x + 1 < w && labels.data[y * w + x + 1] != k)
                || (y > 0 && labels.data[(y - 1) * w + x] != k)
                || (y + 1 < h && labels.data[(y + 1) * w + x] != k);
            if differs {
                out[y * w + x] = k;
            }
        }
    }
    out
}

fn offsets(tol: f64) -> Vec<(isize, isize)> {
    let r = tol.floor() as isize;
    let mut v = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= tol * tol {
                v.push((dx, dy));
            }
        }
    }
    v
}

/// Per-class boundary counts of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClassCounts {
    pub pred_total: u64,
    pub pred_matched: u64,
    pub gt_total: u64,
    pub gt_matched: u64,
}

impl ClassCounts {
    /// F = 2PR/(P+R), with P = 0 (R = 0) when there is no predicted (GT) boundary.
    pub fn f1(&self) -> f64 {
        let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let (p, r) = (
            ratio(self.pred_matched, self.pred_total),
            ratio(self.gt_matched, self.gt_total),
        );
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

/// Per-class boundary counts of one frame, sorted by class id.
pub fn boundary_counts(
    gt: &LabelMap,
    pred: &LabelMap,
    tolerance_px: f64,
) -> Result<BTreeMap<u16, ClassCounts>> {
    if gt.width != pred.width || gt.height != pred.height {
        return Err(Error::invalid(
            "label maps",
            format!(
                "GT is {}x{}, prediction {}x{}",
                gt.width, gt.height, pred.width, pred.height
            ),
        ));
    }
    if !(tolerance_px.is_finite() && tolerance_px >= 0.0) {
        return Err(Error::config(
            "boundary_tolerance",
            format!("{tolerance_px} is not a finite value ≥ 0"),
        ));
    }
    let (w, h) = (gt.width as isize, gt.height as isize);
    let (bg, bp) = (boundary_map(gt), boundary_map(pred));
    let offs = offsets(tolerance_px);
    let near = |map: &[u16], x: isize, y: isize, k: u16| {
        offs.iter().any(|&(dx, dy)| {
            let (u, v) = (x + dx, y + dy);
            u >= 0 && v >= 0 && u < w && v < h && map[(v * w + u) as usize] == k
        })
    };
    let mut out: BTreeMap<u16, ClassCounts> = BTreeMap::new();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let kp = bp[i];
            if kp != 0 && gt.data[i] != 0 {
                let c = out.entry(kp).or_default();
                c.pred_total += 1;
                c.pred_matched += near(&bg, x, y, kp) as u64;
            }
            let kg = bg[i];
            if kg != 0 {
                let c = out.entry(kg).or_default();
                c.gt_total += 1;
                c.gt_matched += near(&bp, x, y, kg) as u64;
            }
        }
    }
    Ok(out)
}

/// Boundary F1 of one frame (mean over classes); `None` when neither map has
/// a scored boundary pixel.
pub fn frame_boundary_f1(gt: &LabelMap, pred: &LabelMap, tolerance_px: f64) -> Result<Option<f64>> {
    let c = boundary_counts(gt, pred, tolerance_px)?;
    if c.is_empty() {
        return Ok(None);
    }
    Ok(Some(
        c.values().map(ClassCounts::f1).sum::<f64>() / c.len() as f64,
    ))
}

/// Boundary F1 over a sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundaryF1 {
    /// Mean of per-frame values; NaN when no frame had a boundary.
    pub f1: f64,
    pub tolerance_px: f64,
    pub frames: usize,
    /// Frames with no boundary pixel in GT or prediction (not averaged).
    pub frames_without_boundary: usize,
}

/// Accumulates per-frame boundary F1 in the order frames are added.
#[derive(Clone, Debug)]
pub struct BoundaryF1Accumulator {
    tolerance_px: f64,
    values: Vec<f64>,
    empty: usize,
}

impl BoundaryF1Accumulator {
    pub fn new(tolerance_px: f64) -> Self {
        Self {
            tolerance_px,
            values: Vec::new(),
            empty: 0,
        }
    }

    /// Adds one frame's value (`None` = no boundary).
    pub fn add(&mut self, v: Option<f64>) {
        match v {
            Some(f) => self.values.push(f),
            None => self.empty += 1,
        }
    }

    /// Computes and adds one frame.
    pub fn add_maps(&mut self, gt: &LabelMap, pred: &LabelMap) -> Result<()> {
        self.add(frame_boundary_f1(gt, pred, self.tolerance_px)?);
        Ok(())
    }

    pub fn result(&self) -> BoundaryF1 {
        BoundaryF1 {
            f1: self.values.iter().sum::<f64>() / self.values.len() as f64,
            tolerance_px: self.tolerance_px,
            frames: self.values.len(),
            frames_without_boundary: self.empty,
        }
    }
}
