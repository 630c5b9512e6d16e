//! Rigid transforms on SE(3), stored in f64.
//!
//! A `Pose` maps points `x -> R x + t`. Which frames it connects is named at
//! each use: the renderer takes world-to-camera `T_cw`, datasets and
//! trajectory files hold camera-to-world `T_wc`.
//!
//! Tangent vectors are `[ρx, ρy, ρz, φx, φy, φz]` (translation first, then
//! rotation). The exponential is the standard SE(3) one,
//! `exp(ρ, φ) = [exp([φ]×), V(φ) ρ]`, and perturbations are applied on the
//! left: `T ← exp(δ) · T`. For a camera-space point `x_c = T_cw x_w` a left
//! perturbation moves it to `x_c + ρ + φ × x_c` to first order, so
//! `∂L/∂ρ = ∂L/∂x_c` and `∂L/∂φ = x_c × ∂L/∂x_c`.

use crate::{Error, Result};
use glam::{DMat3, DMat4, DQuat, DVec3, Mat3, Vec3};

/// Rigid transform `x -> rotation * x + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Unit quaternion.
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// From a rotation (normalised here) and a translation; errors on non-finite input.
    pub fn new(rotation: DQuat, translation: DVec3) -> Result<Self> {
        if !rotation.is_finite() || !translation.is_finite() {
            return Err(Error::invalid("pose", "non-finite rotation or translation"));
        }
        let n = rotation.length();
        if n < 1e-12 {
            return Err(Error::invalid("pose", "zero-length quaternion"));
        }
        Ok(Self {
            rotation: rotation / n,
            translation,
        })
    }

    /// From a 4×4 rigid matrix. Errors if it is non-finite, its last row is
    /// not (0, 0, 0, 1) or its rotation block is not orthonormal (tolerance 1e-3).
    pub fn from_matrix(m: DMat4) -> Result<Self> {
        let a = m.to_cols_array();
        if a.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("pose", "non-finite matrix entry"));
        }
        let row3 = m.row(3);
        if (row3 - glam::DVec4::new(0.0, 0.0, 0.0, 1.0))
            .abs()
            .max_element()
            > 1e-6
        {
            return Err(Error::invalid(
                "pose",
                format!("last row is {row3:?}, expected (0, 0, 0, 1)"),
            ));
        }
        let r = DMat3::from_mat4(m);
        let err = (r.transpose() * r - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .fold(0.0f64, |a, b| a.max(b.abs()));
        if err > 1e-3 || r.determinant() < 0.0 {
            return Err(Error::invalid(
                "pose",
                format!("rotation block is not a rotation (|RᵀR - I| = {err:.3e})"),
            ));
        }
        Ok(Self {
            rotation: DQuat::from_mat3(&r).normalize(),
            translation: m.w_axis.truncate(),
        })
    }

    /// From a row-major 4×4 matrix (as in Replica / ScanNet pose files).
    pub fn from_row_major(v: &[f64; 16]) -> Result<Self> {
        Self::from_matrix(DMat4::from_cols_array(v).transpose())
    }

    /// The 4×4 matrix.
    pub fn to_matrix(&self) -> DMat4 {
        DMat4::from_rotation_translation(self.rotation, self.translation)
    }

    /// Rotation as a 3×3 matrix.
    pub fn rotation_matrix(&self) -> DMat3 {
        DMat3::from_quat(self.rotation)
    }

    /// Rotation as an f32 matrix (for the renderer).
    pub fn rotation_f32(&self) -> Mat3 {
        self.rotation_matrix().as_mat3()
    }

    /// Translation as f32 (for the renderer).
    pub fn translation_f32(&self) -> Vec3 {
        self.translation.as_vec3()
    }

    /// Inverse transform.
    pub fn inverse(&self) -> Self {
        let r = self.rotation.conjugate();
        Self {
            rotation: r,
            translation: -(r * self.translation),
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Pose) -> Self {
        Self {
            rotation: (self.rotation * other.rotation).normalize(),
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// Applies the transform to a point.
    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// SE(3) exponential of `[ρ, φ]`.
    pub fn exp(xi: &[f64; 6]) -> Self {
        let rho = DVec3::new(xi[0], xi[1], xi[2]);
        let phi = DVec3::new(xi[3], xi[4], xi[5]);
        let theta2 = phi.length_squared();
        let theta = theta2.sqrt();
        let k = skew(phi);
        let k2 = k * k;
        // Coefficients of V = I + b K + c K²; Taylor series near 0 avoids 0/0.
        let (b, c) = if theta < 1e-4 {
            (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
        } else {
            (
                (1.0 - theta.cos()) / theta2,
                (theta - theta.sin()) / (theta2 * theta),
            )
        };
        let v = DMat3::IDENTITY + k * b + k2 * c;
        let rotation = if theta < 1e-12 {
            DQuat::IDENTITY
        } else {
            DQuat::from_axis_angle(phi / theta, theta)
        };
        Self {
            rotation,
            translation: v * rho,
        }
    }

    /// SE(3) logarithm, the inverse of [`Pose::exp`] (rotation angle in [0, π]).
    pub fn log(&self) -> [f64; 6] {
        let q = if self.rotation.w < 0.0 {
            -self.rotation
        } else {
            self.rotation
        };
        let v = DVec3::new(q.x, q.y, q.z);
        let s = v.length();
        let theta = 2.0 * s.atan2(q.w);
        let phi = if s < 1e-12 { v * 2.0 } else { v * (theta / s) };
        let theta2 = theta * theta;
        let k = skew(phi);
        // V⁻¹ = I - K/2 + d K², d = (1 - θ sinθ / (2(1 - cosθ))) / θ².
        let d = if theta < 1e-4 {
            1.0 / 12.0 + theta2 / 720.0
        } else {
            (1.0 - theta * theta.sin() / (2.0 * (1.0 - theta.cos()))) / theta2
        };
        let vinv = DMat3::IDENTITY - k * 0.5 + k * k * d;
        let rho = vinv * self.translation;
        [rho.x, rho.y, rho.z, phi.x, phi.y, phi.z]
    }

    /// Left perturbation `exp(δ) · self`.
    pub fn retract_left(&self, delta: &[f64; 6]) -> Self {
        Pose::exp(delta).compose(self)
    }

    /// Camera centre in the world when `self` is world-to-camera (`-Rᵀ t`).
    pub fn camera_centre(&self) -> DVec3 {
        self.inverse().translation
    }

    /// Rotation angle of `self` in radians, in [0, π].
    pub fn rotation_angle(&self) -> f64 {
        let w = self.rotation.w.abs().min(1.0);
        2.0 * w.acos()
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }
}

impl std::ops::Mul for Pose {
    type Output = Pose;
    fn mul(self, rhs: Pose) -> Pose {
        self.compose(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Pose, b: &Pose, tol: f64) -> bool {
        let d = a.inverse().compose(b);
        d.translation.length() < tol && d.rotation_angle() < tol
    }

    #[test]
    fn exp_log_roundtrip() {
        for xi in [
            [0.1, -0.2, 0.3, 0.4, -0.5, 0.6],
            [1.0, 2.0, 3.0, 1e-6, 0.0, -1e-6],
            [0.0, 0.0, 0.0, 3.0, 0.1, 0.0],
            [0.0; 6],
        ] {
            let p = Pose::exp(&xi);
            let back = p.log();
            for i in 0..6 {
                assert!((back[i] - xi[i]).abs() < 1e-9, "{xi:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn left_perturbation_first_order() {
        let t = Pose::exp(&[0.3, -0.1, 0.7, 0.2, 0.4, -0.3]);
        let x = DVec3::new(0.5, -1.0, 2.0);
        let xc = t.transform_point(x);
        let eps = 1e-6;
        let d = [1.0, -2.0, 0.5, 0.3, -0.7, 0.2];
        let de: [f64; 6] = d.map(|v| v * eps);
        let moved = t.retract_left(&de).transform_point(x);
        let rho = DVec3::new(d[0], d[1], d[2]);
        let phi = DVec3::new(d[3], d[4], d[5]);
        let pred = xc + (rho + phi.cross(xc)) * eps;
        assert!((moved - pred).length() < 1e-10);
    }

    #[test]
    fn inverse_and_matrix() {
        let t = Pose::exp(&[0.3, -0.1, 0.7, 0.2, 0.4, -0.3]);
        assert!(close(&t.compose(&t.inverse()), &Pose::IDENTITY, 1e-12));
        let m = Pose::from_matrix(t.to_matrix()).unwrap();
        assert!(close(&m, &t, 1e-12));
        let mut bad = t.to_matrix();
        bad.x_axis.x = f64::NAN;
        assert!(Pose::from_matrix(bad).is_err());
        let mut scaled = t.to_matrix();
        scaled.x_axis *= 2.0;
        assert!(Pose::from_matrix(scaled).is_err());
    }
}
