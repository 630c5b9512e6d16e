//! A minimal planar `f32` image used for every rendered and observed image.
//!
//! Layout is channel-major ("planar"): `data[c * width * height + y * width + x]`.
//! Pixel (x, y) has its centre at integer coordinates (see SPEC §1).

use crate::{Error, Result};

/// Planar f32 image with a runtime channel count.
#[derive(Clone, Debug, PartialEq)]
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
        if let Some(i) = self.data.iter().position(|v| !v.is_finite()) {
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

    /// Largest id present (0 for an empty or all-unlabelled map).
    pub fn max_id(&self) -> u16 {
        self.data.iter().copied().max().unwrap_or(0)
    }
}
