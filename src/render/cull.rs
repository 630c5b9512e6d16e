//! A cheap, conservative visibility test: which Gaussians the projection
//! could keep for any of several cameras.
//!
//! A mapping round (Adam with fresh state over a keyframe window) leaves a
//! Gaussian that no window camera projects exactly as it was: its gradient
//! is 0 in every iteration, so its Adam moments stay 0 and its step is
//! `0 / (0 + ε) = 0`. Running the round on the Gaussians this test keeps
//! therefore gives the same bits as running it on the whole map, with
//! projection and optimiser work proportional to what the window sees.
//! The test must never drop a Gaussian the projection would keep; keeping
//! a few it would cull only costs time.

use super::project::{DILATION, GUARD, NEAR};
use crate::geom::{Intrinsics, Pose};
use crate::map::GaussianMap;
use glam::DVec3;
use rayon::prelude::*;

/// Relative slack on the footprint bound and absolute slack in pixels and
/// metres: the projection works in f32, this test in f64, so values on the
/// boundary may round either way; the slack keeps such Gaussians.
const REL_SLACK: f64 = 1e-2;
const PX_SLACK: f64 = 2.0;
const Z_SLACK: f64 = 1e-5;

/// For every Gaussian of `map`, whether the projection may keep it (near
/// plane passed and pixel box meeting the image) for at least one camera
/// with intrinsics `intr` at a world-to-camera pose in `poses_cw`.
/// Gaussians with a non-finite value are always kept, so the renderer
/// still reports them. Deterministic (one independent test per Gaussian).
///
/// The footprint bound: the splat's radius is `⌈3√λmax(Σ₂)⌉` with
/// `Σ₂ = J Σ Jᵀ + 0.3 I`, and `λmax(J Σ Jᵀ) ≤ ‖J‖_F² s_max²`, where `J` is
/// the guard-band-clamped perspective Jacobian and `s_max` the largest
/// scale (rotation does not change it).
pub fn visible_in_any(map: &GaussianMap, intr: &Intrinsics, poses_cw: &[Pose]) -> Vec<bool> {
    let d = map.scale_kind.dim();
    let (fx, fy) = (intr.fx as f64, intr.fy as f64);
    let (cx, cy) = (intr.cx as f64, intr.cy as f64);
    let (w, h) = (intr.width as f64, intr.height as f64);
    let lim_x = GUARD as f64 * 0.5 * w / fx;
    let lim_y = GUARD as f64 * 0.5 * h / fy;
    let near = NEAR as f64 - Z_SLACK;
    let keeps = |i: usize| -> bool {
        let m = map.mean(i);
        let ls = &map.log_scales[d * i..d * (i + 1)];
        let smax = ls.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)) as f64;
        let smax = smax.exp();
        let p = DVec3::new(m[0] as f64, m[1] as f64, m[2] as f64);
        if !p.is_finite() || !smax.is_finite() {
            return true;
        }
        poses_cw.iter().any(|pose| {
            let c = pose.transform_point(p);
            if c.z < near {
                return false;
            }
            let (rx, ry) = (c.x / c.z, c.y / c.z);
            let (ux, uy) = (rx.clamp(-lim_x, lim_x), ry.clamp(-lim_y, lim_y));
            let jf2 = (fx / c.z).powi(2) * (1.0 + ux * ux) + (fy / c.z).powi(2) * (1.0 + uy * uy);
            let lam = jf2 * smax * smax + DILATION as f64;
            let r = 3.0 * (lam * (1.0 + REL_SLACK)).sqrt() + 1.0 + PX_SLACK;
            let (px, py) = (fx * rx + cx, fy * ry + cy);
            px + r >= 0.0 && px - r <= w - 1.0 && py + r >= 0.0 && py - r <= h - 1.0
        })
    };
    let mut out = vec![false; map.len()];
    out.par_chunks_mut(4096).enumerate().for_each(|(j, ch)| {
        for (k, o) in ch.iter_mut().enumerate() {
            *o = keeps(j * 4096 + k);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::ScaleKind;
    use crate::render::{RenderRequest, render};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Never drops a Gaussian the renderer keeps, over random maps spread
    /// far beyond the frustum (behind, beside, at the near plane, large and
    /// tiny scales), for isotropic and anisotropic maps; and drops most of
    /// those far outside.
    #[test]
    fn keeps_every_gaussian_the_projection_keeps() {
        let intr = Intrinsics {
            fx: 60.0,
            fy: 58.0,
            cx: 39.5,
            cy: 29.5,
            width: 80,
            height: 60,
        };
        for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let mut map = GaussianMap::new(kind, 0);
            for _ in 0..4000 {
                let mean = [
                    rng.random_range(-6.0..6.0f32),
                    rng.random_range(-6.0..6.0f32),
                    rng.random_range(-3.0..6.0f32),
                ];
                let ls: Vec<f32> = (0..kind.dim())
                    .map(|_| rng.random_range(-6.0..0.5f32))
                    .collect();
                let q = [
                    rng.random_range(-1.0..1.0f32),
                    rng.random_range(-1.0..1.0f32),
                    rng.random_range(-1.0..1.0f32),
                    0.5,
                ];
                map.push(mean, &ls, q, 1.0, [0.5; 3], &[], 0).unwrap();
            }
            let poses = [Pose::IDENTITY, Pose::exp(&[0.3, -0.2, 0.5, 0.2, 0.9, -0.1])];
            let keep = visible_in_any(&map, &intr, &poses);
            let mut kept_by_renderer = vec![false; map.len()];
            for pose in &poses {
                let req = RenderRequest {
                    color: true,
                    ..Default::default()
                };
                let (_, saved) = render(&map, &intr, pose, &req).unwrap();
                for &id in &saved.ids {
                    kept_by_renderer[id as usize] = true;
                }
            }
            let mut n_kept = 0;
            for i in 0..map.len() {
                assert!(keep[i] || !kept_by_renderer[i], "dropped visible {i}");
                n_kept += kept_by_renderer[i] as usize;
            }
            let n_test = keep.iter().filter(|&&k| k).count();
            assert!(n_kept > 100, "{n_kept}");
            // Conservative, but not by much, and it does drop the far ones.
            assert!(
                n_test < map.len() * 3 / 4 && 2 * n_test < 3 * n_kept,
                "{n_test} {n_kept}"
            );
        }
    }
}
