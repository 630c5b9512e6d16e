//! RGB-D datasets: the [`Frame`] type, the lazy [`Dataset`] interface, the
//! Replica / ScanNet / TUM loaders and the synthetic benchmark generator.

pub mod frame;
pub mod synth;

pub use frame::{Dataset, Frame};

use crate::Result;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which on-disk layout a dataset uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DatasetKind {
    /// NICE-SLAM Replica layout (also what `vcs-slam synth` writes).
    Replica,
    /// Exported ScanNet (`color/`, `depth/`, `pose/`).
    Scannet,
    /// TUM RGB-D (`rgb.txt`, `depth.txt`, `groundtruth.txt`).
    Tum,
}

/// Intrinsics given in a config, overriding the dataset's own.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsOverride {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

/// The `[dataset]` TOML section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    pub kind: DatasetKind,
    /// Sequence folder.
    pub path: PathBuf,
    /// Stored depth units per metre (Replica 6553.5, ScanNet 1000, TUM 5000);
    /// `None` = the layout's default.
    #[serde(default)]
    pub depth_scale: Option<f64>,
    /// Intrinsics at the stored resolution, overriding the dataset's.
    #[serde(default)]
    pub intrinsics: Option<IntrinsicsOverride>,
    /// First frame index (inclusive).
    #[serde(default)]
    pub start: usize,
    /// Last frame index (exclusive); `None` = to the end.
    #[serde(default)]
    pub end: Option<usize>,
    /// Take every `stride`-th frame.
    #[serde(default = "one")]
    pub stride: usize,
    /// Resize every frame to `[width, height]`, intrinsics scaled to match.
    #[serde(default)]
    pub resize: Option<[usize; 2]>,
}

fn one() -> usize {
    1
}

/// Opens the dataset described by `cfg` and prints its effective depth scale
/// and intrinsics.
pub fn open(cfg: &DatasetConfig) -> Result<Box<dyn Dataset>> {
    let _ = cfg;
    Err(crate::Error::config("dataset", "loaders not built yet"))
}
