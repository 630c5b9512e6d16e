//! One RGB-D frame and the lazy dataset interface.

use crate::Result;
use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap};

/// One RGB-D frame, all images at the dataset's (possibly resized) resolution.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Position in the dataset (after start/stride), 0-based.
    pub index: usize,
    /// Seconds.
    pub timestamp: f64,
    /// RGB in [0, 1], 3 channels.
    pub color: Image,
    /// Metres along the optical axis, 1 channel, 0 = no measurement.
    pub depth: Image,
    /// Input semantic labels (what the SLAM trains on), 0 = unlabelled.
    pub labels: Option<LabelMap>,
    /// Labels for evaluation; differs from `labels` when the dataset ships
    /// clean labels beside corrupted inputs (the synthetic benchmark).
    pub eval_labels: Option<LabelMap>,
    /// Ground-truth camera-to-world pose `T_wc`, when known and finite.
    pub gt_pose_wc: Option<Pose>,
}

/// A sequence of frames, loaded lazily so long sequences are not held in memory.
pub trait Dataset: Send + Sync {
    /// Short name for logs.
    fn name(&self) -> String;
    /// Number of frames.
    fn len(&self) -> usize;
    /// True when there are no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Intrinsics of the frames this dataset returns.
    fn intrinsics(&self) -> Intrinsics;
    /// Number of semantic classes C (logit channels, class id = channel) if known.
    fn num_classes(&self) -> Option<usize>;
    /// Loads frame `i` (0-based, after start/stride).
    fn frame(&self, i: usize) -> Result<Frame>;
}
