//! Error-detection AUROC: how well an uncertainty map (higher = less certain)
//! ranks wrongly labelled pixels above correctly labelled ones.
//!
//! `AUROC = (R⁺ − n⁺(n⁺+1)/2) / (n⁺ n⁻)` where `R⁺` is the sum of the
//! ascending ranks of the positives' scores, tied scores sharing their mid-rank
//! (equivalently `P(s⁺ > s⁻) + ½ P(s⁺ = s⁻)`). NaN when either class is
//! empty. NaN scores are dropped and counted; ±∞ scores rank normally.

use crate::img::{Image, LabelMap};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// AUROC with the counts it was computed from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Auroc {
    /// In [0, 1]; NaN when there is no positive or no negative.
    pub auroc: f64,
    pub positives: usize,
    pub negatives: usize,
    /// Samples dropped because their score was NaN.
    pub nan_dropped: usize,
}

/// AUROC of `scores` for detecting `positive` samples (paired by index).
pub fn auroc(scores: &[f32], positive: &[bool]) -> Result<Auroc> {
    if scores.len() != positive.len() {
        return Err(Error::invalid(
            "AUROC input",
            format!("{} scores vs {} labels", scores.len(), positive.len()),
        ));
    }
    let mut v: Vec<(f32, bool)> = scores
        .iter()
        .zip(positive)
        .filter(|(s, _)| !s.is_nan())
        .map(|(&s, &p)| (s, p))
        .collect();
    let nan_dropped = scores.len() - v.len();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n_pos = v.iter().filter(|x| x.1).count();
    let n_neg = v.len() - n_pos;
    // Sum of mid-ranks (1-based) of positives, tie group by tie group.
    let mut rank_sum = 0.0f64;
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        // -0.0 and +0.0 compare equal as scores.
        while j < v.len() && v[j].0 == v[i].0 {
            j += 1;
        }
        let mid = (i + 1 + j) as f64 / 2.0;
        let pos_in_group = v[i..j].iter().filter(|x| x.1).count();
        rank_sum += mid * pos_in_group as f64;
        i = j;
    }
    let auroc = if n_pos == 0 || n_neg == 0 {
        f64::NAN
    } else {
        let np = n_pos as f64;
        (rank_sum - np * (np + 1.0) / 2.0) / (np * n_neg as f64)
    };
    Ok(Auroc {
        auroc,
        positives: n_pos,
        negatives: n_neg,
        nan_dropped,
    })
}

/// AUROC of one frame: samples are the pixels with GT label ≠ 0, positives
/// those whose predicted class differs from GT, scores the uncertainty map.
pub fn error_detection_auroc(gt: &LabelMap, pred: &LabelMap, uncertainty: &Image) -> Result<Auroc> {
    if gt.width != pred.width || gt.height != pred.height {
        return Err(Error::invalid(
            "label maps",
            format!(
                "GT is {}x{}, prediction {}x{}",
                gt.width, gt.height, pred.width, pred.height
            ),
        ));
    }
    uncertainty.check_shape("uncertainty map", gt.width, gt.height, 1)?;
    let (mut s, mut p) = (Vec::new(), Vec::new());
    for ((&g, &q), &u) in gt.data.iter().zip(&pred.data).zip(uncertainty.plane(0)) {
        if g != 0 {
            s.push(u);
            p.push(q != g);
        }
    }
    auroc(&s, &p)
}

/// Sequence summary: the mean of per-frame AUROCs over frames where it is defined.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AurocSummary {
    /// Mean over frames with a defined AUROC; NaN when there is none.
    pub mean_auroc: f64,
    pub frames: usize,
    /// Frames where AUROC was undefined (no error or no correct pixel).
    pub frames_undefined: usize,
    pub positives: usize,
    pub negatives: usize,
    pub nan_dropped: usize,
}

/// Accumulates per-frame AUROCs in the order frames are added.
#[derive(Clone, Debug, Default)]
pub struct AurocAccumulator {
    values: Vec<f64>,
    undefined: usize,
    positives: usize,
    negatives: usize,
    nan_dropped: usize,
}

impl AurocAccumulator {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add(&mut self, a: &Auroc) {
        if a.auroc.is_nan() {
            self.undefined += 1;
        } else {
            self.values.push(a.auroc);
        }
        self.positives += a.positives;
        self.negatives += a.negatives;
        self.nan_dropped += a.nan_dropped;
    }

    pub fn result(&self) -> AurocSummary {
        AurocSummary {
            mean_auroc: self.values.iter().sum::<f64>() / self.values.len() as f64,
            frames: self.values.len(),
            frames_undefined: self.undefined,
            positives: self.positives,
            negatives: self.negatives,
            nan_dropped: self.nan_dropped,
        }
    }
}
