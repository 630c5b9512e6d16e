//! Semantic mIoU in three named protocols, and the depth-inconsistent mask.
//!
//! Label maps hold class ids; id 0 in GT is "unlabelled" and such pixels are
//! dropped everywhere. A predicted id 0 is never a class of its own: it is a
//! wrong prediction for the GT class at that pixel.
//!
//! Protocols (docs/CONVENTIONS.md §5):
//! - `visible-subset` (SGS-SLAM): IoU per class present in the frame's GT,
//!   mean per frame, mean over frames. SGS-SLAM lets each pixel take only a
//!   class present in that frame's GT; with logits use
//!   [`crate::img::argmax_labels`] with [`crate::img::ArgmaxRule::PresentIn`]
//!   to produce such a prediction. Given an unrestricted argmax, a predicted
//!   class absent from GT counts as a miss of the GT class but adds no class.
//! - `per-frame` (Hier-SLAM): IoU per class present in the frame's GT or
//!   prediction (a class only predicted scores 0), mean per frame, mean over frames.
//! - `dataset`: one confusion matrix over all frames; IoU per class present
//!   in GT or prediction anywhere; mean over those classes.

use crate::img::{Image, LabelMap};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// mIoU protocol, parsed from `visible-subset`, `per-frame` or `dataset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MiouProtocol {
    VisibleSubset,
    PerFrame,
    Dataset,
}

impl MiouProtocol {
    /// All protocols, in the order tables print them.
    pub const ALL: [MiouProtocol; 3] = [Self::VisibleSubset, Self::PerFrame, Self::Dataset];

    /// The protocol's name as parsed and printed.
    pub fn name(self) -> &'static str {
        match self {
            Self::VisibleSubset => "visible-subset",
            Self::PerFrame => "per-frame",
            Self::Dataset => "dataset",
        }
    }
}

impl std::fmt::Display for MiouProtocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for MiouProtocol {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                Error::config(
                    "protocol",
                    format!("unknown mIoU protocol `{s}` (visible-subset, per-frame, dataset)"),
                )
            })
    }
}

/// Sparse confusion counts `(gt, pred) -> pixels`, GT id ≠ 0, sorted by key.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Confusion {
    pub counts: BTreeMap<(u16, u16), u64>,
}

impl Confusion {
    /// Counts over pixels with `gt ≠ 0` and `mask` true (all when `None`).
    pub fn from_maps(gt: &LabelMap, pred: &LabelMap, mask: Option<&[bool]>) -> Result<Self> {
        if gt.width != pred.width || gt.height != pred.height {
            return Err(Error::invalid(
                "label maps",
                format!(
                    "GT is {}x{}, prediction {}x{}",
                    gt.width, gt.height, pred.width, pred.height
                ),
            ));
        }
        if let Some(m) = mask {
            if m.len() != gt.data.len() {
                return Err(Error::invalid(
                    "pixel mask",
                    format!("{} values for {} pixels", m.len(), gt.data.len()),
                ));
            }
        }
        // Compact ids (first-appearance order) so the counts are a small dense matrix.
        let mut idx = vec![u32::MAX; 1 << 16];
        let mut ids: Vec<u16> = Vec::new();
        let mut compact = |v: u16, ids: &mut Vec<u16>| -> usize {
            if idx[v as usize] == u32::MAX {
                idx[v as usize] = ids.len() as u32;
                ids.push(v);
            }
            idx[v as usize] as usize
        };
        let mut pairs = Vec::with_capacity(gt.data.len());
        for (i, (&g, &p)) in gt.data.iter().zip(&pred.data).enumerate() {
            if g == 0 || mask.is_some_and(|m| !m[i]) {
                continue;
            }
            pairs.push((compact(g, &mut ids), compact(p, &mut ids)));
        }
        let k = ids.len();
        let mut dense = vec![0u64; k * k];
        for (g, p) in pairs {
            dense[g * k + p] += 1;
        }
        let mut counts = BTreeMap::new();
        for g in 0..k {
            for p in 0..k {
                if dense[g * k + p] > 0 {
                    counts.insert((ids[g], ids[p]), dense[g * k + p]);
                }
            }
        }
        Ok(Self { counts })
    }

    /// Adds another confusion's counts.
    pub fn merge(&mut self, other: &Confusion) {
        for (&k, &v) in &other.counts {
            *self.counts.entry(k).or_insert(0) += v;
        }
    }

    /// Total counted pixels.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }

    /// Per-class IoU `TP / (TP + FP + FN)` for the classes the protocol scores.
    /// `VisibleSubset`: classes in GT; otherwise classes in GT or prediction
    /// (id 0 excluded). Sorted by class id.
    pub fn class_iou(&self, protocol: MiouProtocol) -> Vec<(u16, f64)> {
        let mut tp: BTreeMap<u16, u64> = BTreeMap::new();
        let mut gt_n: BTreeMap<u16, u64> = BTreeMap::new();
        let mut pred_n: BTreeMap<u16, u64> = BTreeMap::new();
        for (&(g, p), &c) in &self.counts {
            *gt_n.entry(g).or_insert(0) += c;
            *pred_n.entry(p).or_insert(0) += c;
            if g == p {
                *tp.entry(g).or_insert(0) += c;
            }
        }
        let mut classes: Vec<u16> = gt_n.keys().copied().collect();
        if protocol != MiouProtocol::VisibleSubset {
            classes.extend(pred_n.keys().copied().filter(|&p| p != 0));
            classes.sort_unstable();
            classes.dedup();
        }
        classes
            .into_iter()
            .map(|k| {
                let t = tp.get(&k).copied().unwrap_or(0);
                let union =
                    gt_n.get(&k).copied().unwrap_or(0) + pred_n.get(&k).copied().unwrap_or(0) - t;
                (k, t as f64 / union as f64)
            })
            .collect()
    }

    /// Mean of [`Confusion::class_iou`]; NaN when no class is scored.
    pub fn miou(&self, protocol: MiouProtocol) -> f64 {
        let v = self.class_iou(protocol);
        v.iter().map(|x| x.1).sum::<f64>() / v.len() as f64
    }
}

/// mIoU over a sequence in all three protocols.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MiouResult {
    pub visible_subset: f64,
    pub per_frame: f64,
    pub dataset: f64,
    /// Frames that had at least one counted pixel.
    pub frames: usize,
    /// Frames added with no counted pixel (no labelled / selected pixel); not averaged.
    pub frames_empty: usize,
    /// Per-class IoU of the `dataset` protocol, `(class id, IoU)`.
    pub dataset_per_class: Vec<(u16, f64)>,
}

impl MiouResult {
    /// The value of one protocol.
    pub fn get(&self, p: MiouProtocol) -> f64 {
        match p {
            MiouProtocol::VisibleSubset => self.visible_subset,
            MiouProtocol::PerFrame => self.per_frame,
            MiouProtocol::Dataset => self.dataset,
        }
    }
}

/// Accumulates frames in order; frames must be added in a fixed order for
/// bit-identical means.
#[derive(Clone, Debug, Default)]
pub struct MiouAccumulator {
    visible: Vec<f64>,
    per_frame: Vec<f64>,
    total: Confusion,
    empty: usize,
}

impl MiouAccumulator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one frame from its confusion counts.
    pub fn add(&mut self, c: &Confusion) {
        if c.total() == 0 {
            self.empty += 1;
            return;
        }
        self.visible.push(c.miou(MiouProtocol::VisibleSubset));
        self.per_frame.push(c.miou(MiouProtocol::PerFrame));
        self.total.merge(c);
    }

    /// Adds one frame from label maps (see [`Confusion::from_maps`]).
    pub fn add_maps(
        &mut self,
        gt: &LabelMap,
        pred: &LabelMap,
        mask: Option<&[bool]>,
    ) -> Result<()> {
        self.add(&Confusion::from_maps(gt, pred, mask)?);
        Ok(())
    }

    /// Results; NaN values when no frame had a counted pixel.
    pub fn result(&self) -> MiouResult {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        MiouResult {
            visible_subset: mean(&self.visible),
            per_frame: mean(&self.per_frame),
            dataset: self.total.miou(MiouProtocol::Dataset),
            frames: self.visible.len(),
            frames_empty: self.empty,
            dataset_per_class: self.total.class_iou(MiouProtocol::Dataset),
        }
    }
}

/// Pixels where the sensor has depth (`> 0`) and `|rendered − sensor| > threshold_m`.
pub fn depth_inconsistent_mask(
    rendered: &Image,
    sensor: &Image,
    threshold_m: f64,
) -> Result<Vec<bool>> {
    sensor.check_shape("sensor depth", rendered.width, rendered.height, 1)?;
    rendered.check_shape("rendered depth", sensor.width, sensor.height, 1)?;
    rendered.check_finite("rendered depth")?;
    sensor.check_finite("sensor depth")?;
    if !(threshold_m.is_finite() && threshold_m >= 0.0) {
        return Err(Error::config(
            "depth_threshold",
            format!("{threshold_m} is not a finite value ≥ 0"),
        ));
    }
    Ok(rendered
        .plane(0)
        .iter()
        .zip(sensor.plane(0))
        .map(|(&r, &s)| s > 0.0 && (r as f64 - s as f64).abs() > threshold_m)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn protocol_parse_roundtrip() {
        for p in MiouProtocol::ALL {
            assert_eq!(p.name().parse::<MiouProtocol>().unwrap(), p);
            assert_eq!(
                serde_json::to_string(&p).unwrap(),
                format!("\"{}\"", p.name())
            );
        }
        let e = "visible".parse::<MiouProtocol>().unwrap_err().to_string();
        assert!(e.contains("visible-subset"), "{e}");
    }
}
