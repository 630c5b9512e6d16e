//! VCSU visibility mask, CAUW confidence and the reliability `ρ = M_vis·C`
//! (paper §III-C.1, §III-C.3, docs/CONVENTIONS.md §4), with their derivatives wrt the
//! rendered depth `D` and depth² `D2`.
//!
//! Per-pixel arithmetic is f64 (the variance `D2 − D²` cancels badly in
//! f32 at metre-scale depths); results are stored as f32.

use super::semantic::{MissingDepth, SemanticConfig};
use crate::Result;
use crate::img::Image;
use rayon::prelude::*;

/// Floor of the ray depth variance, m² (paper's ε in `V = max(D2 − D², ε)`).
pub const VARIANCE_FLOOR: f64 = 1e-8;

/// Per-pixel reliability and, when asked for, `∂ρ/∂D`, `∂ρ/∂D2`.
pub(crate) struct Reliability {
    pub m_vis: Vec<f32>,
    pub conf: Vec<f32>,
    pub rho: Vec<f32>,
    pub drho_dd: Vec<f32>,
    pub drho_dd2: Vec<f32>,
}

/// CAUW confidence of one pixel: `(C, ∂C/∂D, ∂C/∂D2)`, zero derivatives
/// where the variance floor is active (`D2 − D² ≤ 1e-8`).
#[inline]
fn confidence(d: f64, d2: f64, gamma: f64) -> (f64, f64, f64) {
    let v = d2 - d * d;
    if v > VARIANCE_FLOOR {
        let c = 1.0 / (1.0 + gamma * v);
        let dc_dv = -gamma * c * c;
        (c, dc_dv * (-2.0 * d), dc_dv)
    } else {
        (1.0 / (1.0 + gamma * VARIANCE_FLOOR), 0.0, 0.0)
    }
}

/// VCSU mask of one pixel: `(M_vis, ∂M_vis/∂D)`.
#[inline]
fn visibility(d: f64, d_obs: f64, sigma: f64, missing: MissingDepth) -> (f64, f64) {
    if d_obs > 0.0 {
        let r = d - d_obs;
        let m = (-r * r / (2.0 * sigma * sigma)).exp();
        (m, -m * r / (sigma * sigma))
    } else {
        match missing {
            MissingDepth::ZeroRho => (0.0, 0.0),
            MissingDepth::Visible => (1.0, 0.0),
        }
    }
}

/// `M_vis`, `C`, `ρ` for every pixel (inputs already validated: same size,
/// finite). Switched-off modules give exactly 1. The derivative planes are
/// empty unless `want_grad`.
pub(crate) fn reliability(
    depth: &Image,
    depth2: &Image,
    sensor: &Image,
    cfg: &SemanticConfig,
    want_grad: bool,
) -> Reliability {
    let n = depth.plane_len();
    let (sigma, gamma) = (cfg.sigma_vis as f64, cfg.gamma as f64);
    let per_pixel: Vec<[f32; 5]> = (0..n)
        .into_par_iter()
        .map(|p| {
            let (d, d2, d_obs) = (
                depth.data[p] as f64,
                depth2.data[p] as f64,
                sensor.data[p] as f64,
            );
            let (m, dm) = if cfg.vcsu {
                visibility(d, d_obs, sigma, cfg.missing_depth)
            } else {
                (1.0, 0.0)
            };
            let (c, dc_dd, dc_dd2) = if cfg.cauw {
                confidence(d, d2, gamma)
            } else {
                (1.0, 0.0, 0.0)
            };
            [
                m as f32,
                c as f32,
                (m * c) as f32,
                (dm * c + m * dc_dd) as f32,
                (m * dc_dd2) as f32,
            ]
        })
        .collect();
    let col = |i: usize| per_pixel.iter().map(|v| v[i]).collect::<Vec<f32>>();
    Reliability {
        m_vis: col(0),
        conf: col(1),
        rho: col(2),
        drho_dd: if want_grad { col(3) } else { Vec::new() },
        drho_dd2: if want_grad { col(4) } else { Vec::new() },
    }
}

/// CAUW confidence map `C = 1/(1 + γ·max(D2 − D², 1e-8))` of a rendered
/// depth (m) and depth² (m²), whatever the objective's switches (the value
/// the objective weights with when CAUW is on).
pub fn depth_confidence(depth: &Image, depth2: &Image, gamma: f32) -> Result<Image> {
    per_pixel_confidence(depth, depth2, gamma, |c| c)
}

/// CAUW uncertainty map `1 − C` (see [`depth_confidence`]), formed in f64
/// before rounding: the score the error-detection AUROC ranks pixels by, and
/// what a run exports as `uncert_*.exr` for every method (so a baseline is
/// scored by the same rule on its own map).
pub fn depth_uncertainty(depth: &Image, depth2: &Image, gamma: f32) -> Result<Image> {
    per_pixel_confidence(depth, depth2, gamma, |c| 1.0 - c)
}

/// `f(C)` per pixel, in f64, stored as f32; checks shapes, finiteness and γ.
fn per_pixel_confidence(
    depth: &Image,
    depth2: &Image,
    gamma: f32,
    f: impl Fn(f64) -> f64,
) -> Result<Image> {
    depth.check_shape("rendered depth", depth.width, depth.height, 1)?;
    depth2.check_shape("rendered depth² (vs depth)", depth.width, depth.height, 1)?;
    depth.check_finite("rendered depth")?;
    depth2.check_finite("rendered depth²")?;
    if !(gamma.is_finite() && gamma >= 0.0) {
        return Err(crate::Error::config(
            "gamma",
            format!("must be finite and >= 0, got {gamma}"),
        ));
    }
    let data = depth
        .data
        .iter()
        .zip(&depth2.data)
        .map(|(&d, &d2)| f(confidence(d as f64, d2 as f64, gamma as f64).0) as f32)
        .collect();
    Image::from_vec(depth.width, depth.height, 1, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The uncertainty is `1 − C` formed in f64: at a tiny variance, where
    /// an f32 `D2 − D²` would cancel to 0 (or below), it still resolves it.
    #[test]
    fn uncertainty_is_one_minus_confidence_in_f64() {
        let d = Image::filled(1, 1, 1, 2.0);
        let u = depth_uncertainty(&d, &Image::filled(1, 1, 1, 4.01), 100.0).unwrap();
        assert!((u.data[0] - 0.5).abs() < 1e-3, "{}", u.data[0]);
        let c = depth_confidence(&d, &Image::filled(1, 1, 1, 4.01), 100.0).unwrap();
        assert!((u.data[0] + c.data[0] - 1.0).abs() < 1e-6);
        // At D = 1000.1 m, D² needs 48 mantissa bits: an f32 `D2 − D·D`
        // rounds D² to a multiple of 1/16, f64 holds it exactly.
        let (d, d2) = (1000.1f32, 1000.1f32 * 1000.1 + 0.0625);
        let v = d2 as f64 - (d as f64) * (d as f64);
        let want = (1.0 - 1.0 / (1.0 + 100.0 * v)) as f32;
        let one = |x: f32| Image::filled(1, 1, 1, x);
        let u = depth_uncertainty(&one(d), &one(d2), 100.0).unwrap();
        assert_eq!(u.data[0].to_bits(), want.to_bits());
        let d = one(2.0);
        assert!(depth_uncertainty(&d, &Image::filled(2, 1, 1, 4.0), 1.0).is_err());
        assert!(depth_uncertainty(&d, &d, f32::NAN).is_err());
    }
}
