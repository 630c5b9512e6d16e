//! The one [`Dataset`] implementation every loader produces: a list of
//! per-frame files and poses found at open, read lazily in `frame(i)`,
//! validated, brought to the native (depth) size and optionally resized.

use super::frame::{Dataset, Frame};
use super::resample::{ResizeFilter, resize_color, resize_labels, resize_nearest};
use super::{DatasetConfig, Error};
use crate::Result;
use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap};
use crate::io;
use std::path::{Path, PathBuf};

/// The files and ground truth of one stored frame.
#[derive(Clone, Debug)]
pub struct FrameFiles {
    pub color: PathBuf,
    pub depth: PathBuf,
    pub labels: Option<PathBuf>,
    /// Evaluation labels when they differ from `labels`.
    pub eval_labels: Option<PathBuf>,
    /// Camera-to-world, `None` when the dataset has no (finite) pose.
    pub pose_wc: Option<Pose>,
    /// Seconds.
    pub timestamp: f64,
}

/// Where an effective value came from, for the open-time summary.
#[derive(Clone, Debug)]
pub struct Provenance {
    pub depth_scale: &'static str,
    pub intrinsics: String,
    pub num_classes: &'static str,
}

/// A lazily loaded sequence.
pub struct Sequence {
    pub name: String,
    pub root: PathBuf,
    /// Frames after start/end/stride.
    pub frames: Vec<FrameFiles>,
    /// Stored frame count before selection, and the selection.
    pub total: usize,
    pub range: (usize, usize, usize),
    /// Stored depth units per metre.
    pub depth_scale: f64,
    /// Intrinsics at the native size (the depth images' size).
    pub native: Intrinsics,
    /// Size colour images are stored at; resized to the native size when it differs.
    pub color_size: (usize, usize),
    /// Intrinsics of the returned frames (after `resize`).
    pub out: Intrinsics,
    pub filter: ResizeFilter,
    pub num_classes: Option<usize>,
    pub label_dirs: (Option<PathBuf>, Option<PathBuf>),
    pub provenance: Provenance,
    /// Extra lines for the summary (association counts, flags).
    pub notes: Vec<String>,
}

/// Applies start/end/stride to `n` stored frames; returns the kept indices
/// and the effective (start, end, stride).
pub fn select(n: usize, cfg: &DatasetConfig) -> Result<(Vec<usize>, (usize, usize, usize))> {
    if n == 0 {
        return Err(Error::invalid(
            "dataset",
            format!("{} contains no frames", cfg.path.display()),
        ));
    }
    if cfg.start >= n {
        return Err(Error::config(
            "dataset.start",
            format!(
                "{} is past the last frame (the sequence has {n})",
                cfg.start
            ),
        ));
    }
    let end = cfg.end.unwrap_or(n).min(n);
    let idx: Vec<usize> = (cfg.start..end).step_by(cfg.stride).collect();
    Ok((idx, (cfg.start, end, cfg.stride)))
}

/// Width and height of an image file from its header (no full decode).
pub fn image_size(path: &Path) -> Result<(usize, usize)> {
    if !path.exists() {
        return Err(Error::image(path, "file not found"));
    }
    // Guess the format from the content, as `io` does when decoding, so a
    // mislabelled extension behaves the same at open and in `frame(i)`.
    let (w, h) = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?
        .into_dimensions()
        .map_err(|e| Error::image(path, format!("cannot read image header: {e}")))?;
    Ok((w as usize, h as usize))
}

/// Native and output intrinsics from intrinsics given at the colour size.
pub fn intrinsics_for(
    at_color: Intrinsics,
    depth_size: (usize, usize),
    cfg: &DatasetConfig,
) -> (Intrinsics, Intrinsics) {
    let native = if (at_color.width, at_color.height) == depth_size {
        at_color
    } else {
        at_color.resized(depth_size.0, depth_size.1)
    };
    let out = match cfg.resize {
        Some([w, h]) => native.resized(w, h),
        None => native,
    };
    (native, out)
}

impl Sequence {
    /// Log name `layout:folder` of a sequence rooted at `root`.
    pub(crate) fn name_for(layout: &str, root: &Path) -> String {
        let folder = root
            .file_name()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default();
        format!("{layout}:{folder}")
    }

    /// The text [`super::open`] prints.
    pub fn describe(&self) -> String {
        let k = &self.native;
        let mut s = format!(
            "dataset {} at {}: {} frames (stored {}, range {}..{} step {})\n  depth scale {} units/m ({})\n  intrinsics fx {} fy {} cx {} cy {} at {}x{} ({})",
            self.name,
            self.root.display(),
            self.frames.len(),
            self.total,
            self.range.0,
            self.range.1,
            self.range.2,
            self.depth_scale,
            self.provenance.depth_scale,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            k.width,
            k.height,
            self.provenance.intrinsics
        );
        if self.color_size != (k.width, k.height) {
            s += &format!(
                "\n  colour stored at {}x{} (intrinsics above scaled from it), resized ({:?}) to the depth size",
                self.color_size.0, self.color_size.1, self.filter
            );
        }
        if self.out != self.native {
            let o = &self.out;
            s += &format!(
                "\n  resized to {}x{} ({:?} colour, nearest depth/labels): fx {} fy {} cx {} cy {}",
                o.width, o.height, self.filter, o.fx, o.fy, o.cx, o.cy
            );
        }
        let dir = |d: &Option<PathBuf>| {
            d.as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "none".into())
        };
        s += &format!(
            "\n  labels: input {}, eval {}; classes {}",
            dir(&self.label_dirs.0),
            dir(&self.label_dirs.1),
            match self.num_classes {
                Some(c) => format!("{c} ({})", self.provenance.num_classes),
                None => "unknown".into(),
            }
        );
        for n in &self.notes {
            s += "\n  ";
            s += n;
        }
        s
    }

    fn read_labels(&self, path: &Path, depth_file: &Path) -> Result<LabelMap> {
        let (w, h) = (self.native.width, self.native.height);
        let l = io::read_labels_png(path)?;
        let l = if (l.width, l.height) == (w, h) {
            l
        } else if (l.width, l.height) == self.color_size {
            resize_labels(&l, w, h)
        } else {
            return Err(Error::image(
                path,
                format!(
                    "labels are {}x{}, but depth {} is {w}x{h}",
                    l.width,
                    l.height,
                    depth_file.display()
                ),
            ));
        };
        if let Some(c) = self.num_classes {
            let m = l.max_id() as usize;
            if m >= c {
                return Err(Error::image(
                    path,
                    format!("class id {m} >= num_classes = {c} (set dataset.num_classes)"),
                ));
            }
        }
        Ok(match self.out {
            o if o != self.native => resize_labels(&l, o.width, o.height),
            _ => l,
        })
    }
}

impl Dataset for Sequence {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn len(&self) -> usize {
        self.frames.len()
    }

    fn intrinsics(&self) -> Intrinsics {
        self.out
    }

    fn num_classes(&self) -> Option<usize> {
        self.num_classes
    }

    fn frame(&self, i: usize) -> Result<Frame> {
        let f = self.frames.get(i).ok_or_else(|| {
            Error::invalid(
                "frame index",
                format!(
                    "{i} out of range (dataset has {} frames)",
                    self.frames.len()
                ),
            )
        })?;
        let (w, h) = (self.native.width, self.native.height);
        // Decoding dominates; the two files are independent, so decode them
        // concurrently (no shared state, same result on any thread count).
        let (depth, color) = rayon::join(
            || io::read_depth_png(&f.depth, self.depth_scale),
            || io::read_color(&f.color),
        );
        let depth = depth?;
        if (depth.width, depth.height) != (w, h) {
            return Err(Error::image(
                &f.depth,
                format!(
                    "depth is {}x{}, expected {w}x{h} like the first frame",
                    depth.width, depth.height
                ),
            ));
        }
        check_depth(&depth, &f.depth)?;
        let color = color?;
        let color = if (color.width, color.height) == (w, h) {
            color
        } else if (color.width, color.height) == self.color_size {
            resize_color(&color, w, h, self.filter)
        } else {
            return Err(Error::image(
                &f.color,
                format!(
                    "colour is {}x{}, but depth {} is {w}x{h} (colour/depth size mismatch)",
                    color.width,
                    color.height,
                    f.depth.display()
                ),
            ));
        };
        let labels = f
            .labels
            .as_ref()
            .map(|p| self.read_labels(p, &f.depth))
            .transpose()?;
        let eval_labels = match &f.eval_labels {
            Some(p) => Some(self.read_labels(p, &f.depth)?),
            None => labels.clone(),
        };
        let (color, depth) = if self.out != self.native {
            let (ow, oh) = (self.out.width, self.out.height);
            (
                resize_color(&color, ow, oh, self.filter),
                resize_nearest(&depth, ow, oh),
            )
        } else {
            (color, depth)
        };
        Ok(Frame {
            index: i,
            timestamp: f.timestamp,
            color,
            depth,
            labels,
            eval_labels,
            gt_pose_wc: f.pose_wc,
        })
    }
}

/// Depth must be finite and non-negative (0 = no measurement).
pub fn check_depth(depth: &Image, file: &Path) -> Result<()> {
    if let Some(i) = depth.data.iter().position(|d| !d.is_finite() || *d < 0.0) {
        let w = depth.width.max(1);
        return Err(Error::image(
            file,
            format!(
                "depth value {} at pixel ({}, {}) is not a finite, non-negative distance",
                depth.data[i],
                i % w,
                i / w
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_depth_names_file() {
        let mut d = Image::filled(4, 3, 1, 1.0);
        d.set(0, 2, 1, f32::NAN);
        let e = check_depth(&d, Path::new("seq/depth7.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("seq/depth7.png") && e.contains("(2, 1)"), "{e}");
        d.set(0, 2, 1, -1.0);
        assert!(check_depth(&d, Path::new("a")).is_err());
        d.set(0, 2, 1, 0.0);
        assert!(check_depth(&d, Path::new("a")).is_ok());
    }

    #[test]
    fn selection() {
        let mut cfg = DatasetConfig::new(super::super::DatasetKind::Replica, "x");
        cfg.start = 2;
        cfg.end = Some(100);
        cfg.stride = 3;
        let (idx, r) = select(10, &cfg).unwrap();
        assert_eq!(idx, vec![2, 5, 8]);
        assert_eq!(r, (2, 10, 3));
        cfg.start = 10;
        assert!(select(10, &cfg).is_err());
        assert!(select(0, &DatasetConfig::new(super::super::DatasetKind::Tum, "x")).is_err());
    }
}
