//! Pinhole camera intrinsics (OpenCV axes: x right, y down, z forward).
//!
//! Pixel-centre convention: pixel (u, v) has its centre at integer coordinates,
//! so a centred principal point is `cx = (W - 1) / 2`. Projection and
//! back-projection use the same convention (docs/CONVENTIONS.md §1).

use crate::{Error, Result};
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics in pixels, with the image size they belong to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: usize,
    pub height: usize,
}

impl Intrinsics {
    /// Builds and validates intrinsics.
    pub fn new(fx: f32, fy: f32, cx: f32, cy: f32, width: usize, height: usize) -> Result<Self> {
        let k = Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        };
        k.validate()?;
        Ok(k)
    }

    /// Error unless focal lengths are finite and positive, the principal point
    /// is finite and the image is non-empty.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !v.is_finite() || v <= 0.0 {
                return Err(Error::invalid(
                    "intrinsics",
                    format!("{name} = {v} must be finite and > 0"),
                ));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(Error::invalid(
                    "intrinsics",
                    format!("{name} = {v} must be finite"),
                ));
            }
        }
        if self.width == 0 || self.height == 0 {
            return Err(Error::invalid(
                "intrinsics",
                format!(
                    "image size {}x{} must be non-empty",
                    self.width, self.height
                ),
            ));
        }
        Ok(())
    }

    /// Intrinsics for the same camera resampled to `width x height`.
    ///
    /// With pixel centres at integers, a pixel coordinate maps as
    /// `u' = (u + 0.5) * sx - 0.5`, so `cx' = (cx + 0.5) * sx - 0.5`, `fx' = fx * sx`.
    pub fn resized(&self, width: usize, height: usize) -> Self {
        let sx = width as f32 / self.width as f32;
        let sy = height as f32 / self.height as f32;
        Self {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        }
    }

    /// Intrinsics scaled by a factor (image size rounded to the nearest pixel).
    pub fn scaled(&self, factor: f32) -> Self {
        let w = ((self.width as f32 * factor).round() as usize).max(1);
        let h = ((self.height as f32 * factor).round() as usize).max(1);
        self.resized(w, h)
    }

    /// Horizontal field of view in radians.
    pub fn fov_x(&self) -> f32 {
        2.0 * (self.width as f32 / (2.0 * self.fx)).atan()
    }

    /// Vertical field of view in radians.
    pub fn fov_y(&self) -> f32 {
        2.0 * (self.height as f32 / (2.0 * self.fy)).atan()
    }

    /// Projects a camera-space point (z > 0) to pixel coordinates.
    #[inline]
    pub fn project(&self, p: Vec3) -> Vec2 {
        Vec2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// Back-projects pixel (u, v) at depth `z` (metres along the optical axis)
    /// to a camera-space point.
    #[inline]
    pub fn backproject(&self, u: f32, v: f32, z: f32) -> Vec3 {
        Vec3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z)
    }

    /// Number of pixels.
    pub fn num_pixels(&self) -> usize {
        self.width * self.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_backproject_roundtrip() {
        let k = Intrinsics::new(600.0, 600.0, 599.5, 339.5, 1200, 680).unwrap();
        let p = k.backproject(10.0, 20.0, 2.5);
        let q = k.project(p);
        assert!((q.x - 10.0).abs() < 1e-3 && (q.y - 20.0).abs() < 1e-3);
    }

    #[test]
    fn resize_keeps_centre_convention() {
        let k = Intrinsics::new(600.0, 600.0, 599.5, 339.5, 1200, 680).unwrap();
        let h = k.resized(600, 340);
        assert_eq!(h.fx, 300.0);
        assert!((h.cx - 299.5).abs() < 1e-5 && (h.cy - 169.5).abs() < 1e-5);
    }

    #[test]
    fn rejects_bad_values() {
        assert!(Intrinsics::new(f32::NAN, 1.0, 0.0, 0.0, 4, 4).is_err());
        assert!(Intrinsics::new(1.0, -1.0, 0.0, 0.0, 4, 4).is_err());
        assert!(Intrinsics::new(1.0, 1.0, 0.0, 0.0, 0, 4).is_err());
    }
}
