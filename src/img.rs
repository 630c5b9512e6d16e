//! A minimal planar `f32` image used for every rendered and observed image.
//!
//! Layout is channel-major ("planar"): `data[c * width * height + y * width + x]`.
//! [`Image::view`] and [`LabelMap::view`] give zero-copy `ndarray` views
//! with axes `(channel, row, column)` and `(row, column)`.
//! Pixel (x, y) has its centre at integer coordinates (see docs/CONVENTIONS.md §1).

use crate::{Error, Result};

/// Index of the first non-finite (NaN or ±Inf) value of `v`, if any.
///
/// The common all-finite case is a branch-free scan that vectorises: per
/// fixed block, an OR over "exponent bits all ones" tests, in parallel over
/// large fixed-size chunks; only a block that holds a bad value is searched
/// element by element. `position_first` keeps the answer the first index
/// whatever the thread count.
pub(crate) fn first_non_finite(v: &[f32]) -> Option<usize> {
    use rayon::prelude::*;
    /// Values per parallel task (fixed, so the split never depends on the pool).
    const PAR_CHUNK: usize = 1 << 18;
    if v.len() <= PAR_CHUNK {
        return first_non_finite_serial(v);
    }
    let k = v.par_chunks(PAR_CHUNK).position_first(has_non_finite)?;
    let start = k * PAR_CHUNK;
    let end = (start + PAR_CHUNK).min(v.len());
    first_non_finite_serial(&v[start..end]).map(|i| start + i)
}

/// Values tested per vectorised block.
const BLOCK: usize = 32;

/// Exponent field of an f32; all ones means NaN or ±Inf.
const EXP: u32 = 0x7f80_0000;

/// Bit 31 of `(bits & EXP) + 2²³` is set exactly for NaN and ±Inf (the sum
/// carries into bit 31 only when the exponent is all ones), so an OR of
/// these over many values flags any non-finite one without a branch.
#[inline(always)]
pub(crate) fn non_finite_bit(x: f32) -> u32 {
    (x.to_bits() & EXP) + 0x0080_0000
}

/// The bit [`non_finite_bit`] sets for NaN and ±Inf.
pub(crate) const NON_FINITE: u32 = 0x8000_0000;

/// [`non_finite_bit`] of every value of `v`, OR-ed (branch-free: test the
/// result against [`NON_FINITE`]).
#[inline]
pub(crate) fn non_finite_bits(v: &[f32]) -> u32 {
    v.iter().fold(0, |acc, &x| acc | non_finite_bit(x))
}

/// True when any value of `v` is NaN or ±Inf (no early exit inside a block).
fn has_non_finite(v: &[f32]) -> bool {
    let blocks = v.chunks_exact(BLOCK);
    let mut acc = non_finite_bits(blocks.remainder());
    for b in blocks {
        let b: &[f32; BLOCK] = b.try_into().expect("exact chunk");
        acc |= non_finite_bits(b);
        if acc & NON_FINITE != 0 {
            return true;
        }
    }
    acc & NON_FINITE != 0
}

fn first_non_finite_serial(v: &[f32]) -> Option<usize> {
    if !has_non_finite(v) {
        return None;
    }
    v.iter().position(|x| !x.is_finite())
}

/// Planar f32 image with a runtime channel count. The default is the
/// empty 0×0×0 image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// `channels * height * width` values, channel-major.
    pub data: Vec<f32>,
}

impl Image {
    /// All-zero image.
    pub fn zeros(width: usize, height: usize, channels: usize) -> Self {
        Self {
            width,
            height,
            channels,
            data: vec![0.0; width * height * channels],
        }
    }

    /// Image filled with `value`.
    pub fn filled(width: usize, height: usize, channels: usize, value: f32) -> Self {
        Self {
            width,
            height,
            channels,
            data: vec![value; width * height * channels],
        }
    }

    /// Wraps planar data; errors if the length does not match.
    pub fn from_vec(width: usize, height: usize, channels: usize, data: Vec<f32>) -> Result<Self> {
        if data.len() != width * height * channels {
            return Err(Error::invalid(
                "image",
                format!(
                    "{} values given for {width}x{height}x{channels} (= {})",
                    data.len(),
                    width * height * channels
                ),
            ));
        }
        Ok(Self {
            width,
            height,
            channels,
            data,
        })
    }

    /// Pixels per channel (`width * height`).
    #[inline]
    pub fn plane_len(&self) -> usize {
        self.width * self.height
    }

    /// One channel as a slice of `width * height` values, row-major.
    #[inline]
    pub fn plane(&self, c: usize) -> &[f32] {
        let n = self.plane_len();
        &self.data[c * n..(c + 1) * n]
    }

    /// One channel as a mutable slice.
    #[inline]
    pub fn plane_mut(&mut self, c: usize) -> &mut [f32] {
        let n = self.plane_len();
        &mut self.data[c * n..(c + 1) * n]
    }

    /// Value at channel `c`, pixel (x, y).
    #[inline]
    pub fn get(&self, c: usize, x: usize, y: usize) -> f32 {
        self.data[c * self.plane_len() + y * self.width + x]
    }

    /// The image as a zero-copy `ndarray` view of shape
    /// `(channels, height, width)`: element `[c, y, x]` is value (c, x, y),
    /// the planar layout of [`Image::data`]. Errors when `data` does not
    /// hold `channels · height · width` values.
    pub fn view(&self) -> Result<ndarray::ArrayView3<'_, f32>> {
        let shape = (self.channels, self.height, self.width);
        ndarray::ArrayView3::from_shape(shape, &self.data).map_err(|e| self.shape_error(e))
    }

    /// [`Image::view`], mutable.
    pub fn view_mut(&mut self) -> Result<ndarray::ArrayViewMut3<'_, f32>> {
        let shape = (self.channels, self.height, self.width);
        let err = self.shape_error("wrong length");
        ndarray::ArrayViewMut3::from_shape(shape, &mut self.data).map_err(|_| err)
    }

    fn shape_error(&self, e: impl std::fmt::Display) -> Error {
        Error::invalid(
            "image",
            format!(
                "{} values for {}x{}x{} ({e})",
                self.data.len(),
                self.channels,
                self.height,
                self.width
            ),
        )
    }

    /// Sets channel `c`, pixel (x, y).
    #[inline]
    pub fn set(&mut self, c: usize, x: usize, y: usize, v: f32) {
        let n = self.plane_len();
        self.data[c * n + y * self.width + x] = v;
    }

    /// True when width, height and channel count match `other`.
    pub fn same_shape(&self, other: &Image) -> bool {
        self.width == other.width && self.height == other.height && self.channels == other.channels
    }

    /// Error unless every value is finite; `what` names the image in the message.
    pub fn check_finite(&self, what: &str) -> Result<()> {
        if let Some(i) = first_non_finite(&self.data) {
            let n = self.plane_len().max(1);
            let (c, p) = (i / n, i % n);
            return Err(Error::invalid(
                what,
                format!(
                    "non-finite value {} at channel {c}, pixel ({}, {})",
                    self.data[i],
                    p % self.width.max(1),
                    p / self.width.max(1)
                ),
            ));
        }
        Ok(())
    }

    /// Error unless the shape is `width x height x channels`.
    pub fn check_shape(
        &self,
        what: &str,
        width: usize,
        height: usize,
        channels: usize,
    ) -> Result<()> {
        if self.width != width || self.height != height || self.channels != channels {
            return Err(Error::invalid(
                what,
                format!(
                    "expected {width}x{height}x{channels}, got {}x{}x{}",
                    self.width, self.height, self.channels
                ),
            ));
        }
        Ok(())
    }
}

/// Per-pixel class ids, row-major. Class id 0 means "unlabelled"; class id `k`
/// corresponds to semantic logit channel `k`, so a map with classes
/// `1..=K` uses `C = K + 1` channels (channel 0 is never a training target).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LabelMap {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u16>,
}

impl LabelMap {
    /// All-unlabelled map.
    pub fn zeros(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0; width * height],
        }
    }

    /// Wraps row-major ids; errors if the length does not match.
    pub fn from_vec(width: usize, height: usize, data: Vec<u16>) -> Result<Self> {
        if data.len() != width * height {
            return Err(Error::invalid(
                "label map",
                format!("{} values given for {width}x{height}", data.len()),
            ));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Id at pixel (x, y).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u16 {
        self.data[y * self.width + x]
    }

    /// The labels as a zero-copy `ndarray` view of shape `(height, width)`:
    /// element `[y, x]` is the id at pixel (x, y). Errors when `data` does
    /// not hold `height · width` ids.
    pub fn view(&self) -> Result<ndarray::ArrayView2<'_, u16>> {
        ndarray::ArrayView2::from_shape((self.height, self.width), &self.data).map_err(|e| {
            Error::invalid(
                "label map",
                format!(
                    "{} ids for {}x{} ({e})",
                    self.data.len(),
                    self.width,
                    self.height
                ),
            )
        })
    }

    /// Largest id present (0 for an empty or all-unlabelled map).
    pub fn max_id(&self) -> u16 {
        self.data.iter().copied().max().unwrap_or(0)
    }
}

/// Which classes [`argmax_labels`] may give a pixel.
#[derive(Clone, Copy, Debug)]
pub enum ArgmaxRule<'a> {
    /// Any of the channels `1..C`: channel 0 ("unlabelled") is never
    /// predicted. What a run exports (`sem_*.png`) and `vcs-slam render`
    /// writes.
    Labelled,
    /// The channels `1..C` of the classes present in the frame's GT
    /// (SGS-SLAM's visible-subset rule, docs/CONVENTIONS.md §5). Pixels
    /// whose GT is unlabelled, and frames whose GT has no class below C,
    /// fall back to [`ArgmaxRule::Labelled`].
    PresentIn(&'a LabelMap),
}

/// Per-pixel argmax of the semantic logits `logits` (C ≥ 2 channels) under
/// `rule`; ties go to the lowest class id. Errors on fewer than 2 channels,
/// a non-finite logit, or a GT of another size.
pub fn argmax_labels(logits: &Image, rule: ArgmaxRule) -> Result<LabelMap> {
    let (w, h, c) = (logits.width, logits.height, logits.channels);
    if c < 2 {
        return Err(Error::invalid(
            "semantic logits",
            "need at least 2 channels",
        ));
    }
    logits.check_finite("semantic logits")?;
    let all: Vec<usize> = (1..c).collect();
    // Per pixel, the candidate classes: `all`, or those present in the GT.
    let (gt, allowed) = match rule {
        ArgmaxRule::Labelled => (None, Vec::new()),
        ArgmaxRule::PresentIn(gt) => {
            if gt.width != w || gt.height != h {
                return Err(Error::invalid(
                    "semantic logits",
                    format!("logits are {w}x{h}, GT labels {}x{}", gt.width, gt.height),
                ));
            }
            let mut present = vec![false; c];
            for &g in &gt.data {
                if g != 0 && (g as usize) < c {
                    present[g as usize] = true;
                }
            }
            (Some(gt), (1..c).filter(|&k| present[k]).collect())
        }
    };
    let n = logits.plane_len();
    let data = (0..n)
        .map(|i| {
            let restricted = gt.is_some_and(|g| g.data[i] != 0) && !allowed.is_empty();
            let set = if restricted { &allowed } else { &all };
            let mut best = set[0];
            for &k in &set[1..] {
                if logits.data[k * n + i] > logits.data[best * n + i] {
                    best = k;
                }
            }
            best as u16
        })
        .collect();
    LabelMap::from_vec(w, h, data)
}

#[cfg(test)]
mod argmax_tests {
    use super::*;

    /// The views alias the data (no copy) with axes (channel, row, column)
    /// for images and (row, column) for label maps.
    #[test]
    fn ndarray_views_are_zero_copy_with_documented_axes() {
        let mut im = Image::zeros(4, 3, 2);
        for (i, v) in im.data.iter_mut().enumerate() {
            *v = i as f32;
        }
        let v = im.view().unwrap();
        assert_eq!(v.shape(), &[2, 3, 4]);
        assert_eq!(v.as_ptr(), im.data.as_ptr());
        for (c, y, x) in [(0, 0, 0), (1, 2, 3), (0, 1, 2), (1, 0, 3)] {
            assert_eq!(v[[c, y, x]], im.get(c, x, y));
        }
        im.view_mut().unwrap()[[1, 2, 0]] = -1.0;
        assert_eq!(im.get(1, 0, 2), -1.0);
        im.data.pop();
        assert!(im.view().is_err());
        let l = LabelMap::from_vec(3, 2, vec![0, 1, 2, 3, 4, 5]).unwrap();
        let lv = l.view().unwrap();
        assert_eq!(lv.shape(), &[2, 3]);
        assert_eq!(lv.as_ptr(), l.data.as_ptr());
        assert_eq!(lv[[1, 2]], l.get(2, 1));
        assert!(LabelMap { width: 4, ..l }.view().is_err());
    }

    /// Channel 0 is never chosen, ties go low, and the restricted rule
    /// keeps to the GT's classes except at unlabelled GT pixels.
    #[test]
    fn argmax_rules_skip_channel_zero_and_restrict_to_gt() {
        // 3 pixels, 4 channels (planar).
        let l = Image::from_vec(
            3,
            1,
            4,
            vec![9.0, 9.0, 9.0, 1.0, 0.5, 0.0, 1.0, 2.0, -1.0, 0.0, 0.0, 3.0],
        )
        .unwrap();
        let all = argmax_labels(&l, ArgmaxRule::Labelled).unwrap();
        assert_eq!(all.data, vec![1, 2, 3]);
        let gt = LabelMap::from_vec(3, 1, vec![1, 2, 0]).unwrap();
        let vis = argmax_labels(&l, ArgmaxRule::PresentIn(&gt)).unwrap();
        // Pixel 1 may only take classes 1 or 2; pixel 2 (unlabelled) any.
        assert_eq!(vis.data, vec![1, 2, 3]);
        let gt2 = LabelMap::from_vec(3, 1, vec![2, 1, 1]).unwrap();
        let vis2 = argmax_labels(&l, ArgmaxRule::PresentIn(&gt2)).unwrap();
        assert_eq!(vis2.data, vec![1, 2, 1]);
        let one = Image::zeros(3, 1, 1);
        assert!(argmax_labels(&one, ArgmaxRule::Labelled).is_err());
        let wrong = LabelMap::zeros(2, 1);
        assert!(argmax_labels(&l, ArgmaxRule::PresentIn(&wrong)).is_err());
    }
}

#[cfg(test)]
mod finite_tests {
    use super::*;

    /// The blocked scan finds the same first index as a plain search, for
    /// NaN/±Inf at the start, the end, block and chunk edges, and with two
    /// bad values (the first wins), also past the parallel chunk size.
    #[test]
    fn first_non_finite_matches_plain_search() {
        for len in [0usize, 1, 31, 32, 33, 100, (1 << 18) + 77, 3 << 18] {
            let mut v: Vec<f32> = (0..len).map(|i| (i as f32 * 0.37).sin() * 1e30).collect();
            // Largest finite values and subnormals are finite.
            if len > 2 {
                v[1] = f32::MAX;
                v[2] = -f32::MIN_POSITIVE / 2.0;
            }
            assert_eq!(first_non_finite(&v), None);
            let mut spots = vec![0, len / 2, len.saturating_sub(1), 31, 32, 63, 64];
            spots.extend([(1 << 18) - 1, 1 << 18, (1 << 18) + 1, 2 << 18]);
            for &at in spots.iter().filter(|&&a| a < len) {
                for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -f32::NAN] {
                    let mut w = v.clone();
                    w[at] = bad;
                    assert_eq!(first_non_finite(&w), Some(at), "len {len} at {at}");
                    if at + 5 < len {
                        w[at + 5] = f32::NAN;
                        assert_eq!(first_non_finite(&w), Some(at));
                    }
                }
            }
        }
    }

    #[test]
    fn check_finite_names_channel_and_pixel() {
        let mut im = Image::zeros(7, 5, 3);
        im.check_finite("x").unwrap();
        for (c, x, y) in [(0, 0, 0), (1, 3, 2), (2, 6, 4)] {
            let mut b = im.clone();
            b.set(c, x, y, f32::INFINITY);
            let e = b.check_finite("test image").unwrap_err().to_string();
            assert!(e.contains("test image"), "{e}");
            assert!(
                e.contains(&format!("inf at channel {c}, pixel ({x}, {y})")),
                "{e}"
            );
        }
        im.data[0] = f32::NAN;
        im.data[20] = f32::NAN;
        let e = im.check_finite("y").unwrap_err().to_string();
        assert!(e.contains("NaN at channel 0, pixel (0, 0)"), "{e}");
    }
}
