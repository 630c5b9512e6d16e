//! RGB-D datasets: the [`Frame`] type, the lazy [`Dataset`] interface, the
//! Replica / ScanNet / TUM loaders and the synthetic benchmark generator.
//!
//! Every loader lists files and parses trajectories when it opens, and reads
//! images only in [`Dataset::frame`]. Poses are camera-to-world (`T_wc`) in
//! the world frame the dataset stores (no re-anchoring to the first frame;
//! evaluation does that). Depth is in metres, 0 = no measurement.

pub mod frame;
mod replica;
pub mod resample;
mod scannet;
mod sequence;
pub mod synth;
mod text;
mod tum;

pub use frame::{Dataset, Frame};
pub use resample::ResizeFilter;

use crate::{Error, Result};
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

impl DatasetKind {
    /// Lower-case name as written in configs.
    pub fn name(self) -> &'static str {
        match self {
            DatasetKind::Replica => "replica",
            DatasetKind::Scannet => "scannet",
            DatasetKind::Tum => "tum",
        }
    }
}

/// Intrinsics given in a config, overriding the dataset's own. Pixels, at the
/// resolution of the colour images as stored (ScanNet: the colour resolution,
/// scaled to the depth size like `intrinsic_color.txt`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsOverride {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

/// The TUM RGB-D camera a sequence was recorded with (docs/CONVENTIONS.md §6 intrinsics).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TumCamera {
    /// freiburg1: fx 517.3, fy 516.5, cx 318.6, cy 255.3.
    Fr1,
    /// freiburg2: fx 520.9, fy 521.0, cx 325.1, cy 249.7.
    Fr2,
    /// freiburg3: fx 535.4, fy 539.2, cx 320.1, cy 247.6.
    Fr3,
}

/// What a run does with a frame that cannot be read or is invalid
/// (truncated or undecodable image, size mismatch, NaN depth, label id out of
/// range): `dataset.on_bad_frame`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnBadFrame {
    /// Stop the run with the error (partial outputs are still written).
    #[default]
    Fail,
    /// Log the frame and the reason, count it in `metrics.json`, leave it out
    /// of the trajectories and the evaluation, and track the next frame from
    /// the motion-model prediction.
    Skip,
}

/// The `[dataset]` TOML section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    pub kind: DatasetKind,
    /// Sequence folder.
    pub path: PathBuf,
    /// Stored depth units per metre (Replica 6553.5, ScanNet 1000, TUM 5000);
    /// `None` = the layout's default (Replica: `scene.json` if present).
    #[serde(default)]
    pub depth_scale: Option<f64>,
    /// Intrinsics at the stored resolution, overriding the dataset's.
    #[serde(default)]
    pub intrinsics: Option<IntrinsicsOverride>,
    /// First frame index (inclusive).
    #[serde(default)]
    pub start: usize,
    /// Last frame index (exclusive); `None` = to the end. Clamped to the
    /// number of frames (the effective range is printed).
    #[serde(default)]
    pub end: Option<usize>,
    /// Take every `stride`-th frame.
    #[serde(default = "one")]
    pub stride: usize,
    /// Resize every frame to `[width, height]`, intrinsics scaled to match.
    #[serde(default)]
    pub resize: Option<[usize; 2]>,
    /// Colour resampling filter for `resize` and the ScanNet colour-to-depth
    /// resize; depth and labels are always resampled nearest.
    #[serde(default)]
    pub resize_filter: ResizeFilter,
    /// Number of semantic classes C (ids `0..C`), overriding the dataset's
    /// (Replica: `scene.json`); label ids `>= C` are then an error.
    #[serde(default)]
    pub num_classes: Option<usize>,
    /// ScanNet only: folder (relative to `path`) of class-id PNGs named
    /// `%d.png`, e.g. `"label-filt"`. Unset = no labels.
    #[serde(default)]
    pub label_dir: Option<PathBuf>,
    /// TUM only: which camera's intrinsics to use; unset = inferred from a
    /// `freiburg1/2/3` in the path.
    #[serde(default)]
    pub tum_camera: Option<TumCamera>,
    /// TUM only: largest rgb-to-depth and rgb-to-pose time difference in
    /// seconds for association.
    #[serde(default = "default_max_dt")]
    pub max_dt: f64,
    /// What a run does with a bad frame (default: fail).
    #[serde(default)]
    pub on_bad_frame: OnBadFrame,
}

fn one() -> usize {
    1
}

fn default_max_dt() -> f64 {
    0.08
}

impl DatasetConfig {
    /// A config with every optional key at its default.
    pub fn new(kind: DatasetKind, path: impl Into<PathBuf>) -> Self {
        Self {
            kind,
            path: path.into(),
            depth_scale: None,
            intrinsics: None,
            start: 0,
            end: None,
            stride: 1,
            resize: None,
            resize_filter: ResizeFilter::default(),
            num_classes: None,
            label_dir: None,
            tum_camera: None,
            max_dt: default_max_dt(),
            on_bad_frame: OnBadFrame::Fail,
        }
    }

    /// Checks the keys that do not depend on the files (the one home of
    /// every `dataset.*` range check); errors name the key.
    pub fn validate(&self) -> Result<()> {
        if let Some(s) = self.depth_scale {
            if !s.is_finite() || s <= 0.0 {
                return Err(Error::config(
                    "dataset.depth_scale",
                    format!("{s} must be finite and > 0 (stored units per metre)"),
                ));
            }
        }
        if let Some(k) = &self.intrinsics {
            for (key, v) in [("fx", k.fx), ("fy", k.fy), ("cx", k.cx), ("cy", k.cy)] {
                let bad = !v.is_finite() || ((key == "fx" || key == "fy") && v <= 0.0);
                if bad {
                    return Err(Error::config(
                        format!("dataset.intrinsics.{key}"),
                        format!("{v} must be finite (and > 0 for focal lengths)"),
                    ));
                }
            }
        }
        if self.stride == 0 {
            return Err(Error::config("dataset.stride", "must be >= 1"));
        }
        if let Some(e) = self.end {
            if e <= self.start {
                return Err(Error::config(
                    "dataset.end",
                    format!("{e} must be > dataset.start = {}", self.start),
                ));
            }
        }
        if let Some([w, h]) = self.resize {
            if w == 0 || h == 0 {
                return Err(Error::config(
                    "dataset.resize",
                    format!("[{w}, {h}] must be non-empty"),
                ));
            }
        }
        if self.num_classes == Some(0) {
            return Err(Error::config("dataset.num_classes", "must be >= 1"));
        }
        if !self.max_dt.is_finite() || self.max_dt < 0.0 {
            return Err(Error::config(
                "dataset.max_dt",
                format!("{} must be finite and >= 0 seconds", self.max_dt),
            ));
        }
        if self.label_dir.is_some() && self.kind != DatasetKind::Scannet {
            return Err(Error::config(
                "dataset.label_dir",
                format!(
                    "only used by kind = \"scannet\" ({} finds its labels itself)",
                    self.kind.name()
                ),
            ));
        }
        if self.tum_camera.is_some() && self.kind != DatasetKind::Tum {
            return Err(Error::config(
                "dataset.tum_camera",
                "only used by kind = \"tum\"",
            ));
        }
        Ok(())
    }
}

/// Opens the dataset described by `cfg` and prints (stderr) its effective
/// depth scale, intrinsics, frame range and label folders.
pub fn open(cfg: &DatasetConfig) -> Result<Box<dyn Dataset>> {
    let seq = open_sequence(cfg)?;
    eprintln!("{}", seq.describe());
    Ok(Box::new(seq))
}

/// [`open`] without printing, returning the summary it would print.
pub fn open_quiet(cfg: &DatasetConfig) -> Result<(Box<dyn Dataset>, String)> {
    let seq = open_sequence(cfg)?;
    let summary = seq.describe();
    Ok((Box::new(seq), summary))
}

fn open_sequence(cfg: &DatasetConfig) -> Result<sequence::Sequence> {
    cfg.validate()?;
    if !cfg.path.is_dir() {
        return Err(Error::config(
            "dataset.path",
            format!(
                "{} is not a folder{}",
                cfg.path.display(),
                if cfg.path.exists() {
                    ""
                } else {
                    " (it does not exist)"
                }
            ),
        ));
    }
    match cfg.kind {
        DatasetKind::Replica => replica::open(cfg),
        DatasetKind::Scannet => scannet::open(cfg),
        DatasetKind::Tum => tum::open(cfg),
    }
}
