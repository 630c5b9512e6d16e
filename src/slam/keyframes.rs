//! Keyframes and the overlap-ranked mapping window (docs/CONVENTIONS.md §4).
//!
//! SplaTAM samples current-frame points, projects them into every keyframe,
//! ranks keyframes by the share that lands inside the image, then shuffles
//! the ranking away; we keep the ranking (docs/CONVENTIONS.md §4), with ties broken by the
//! keyframe's age (older first) so the order is total.

use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap};
use glam::DVec3;

/// A stored frame with its estimated pose (not refined after it is stored).
#[derive(Clone, Debug)]
pub struct Keyframe {
    /// Sequence position t.
    pub index: usize,
    /// Estimated world-to-camera pose.
    pub pose_cw: Pose,
    /// RGB in [0, 1].
    pub color: Image,
    /// Metres, 0 = no measurement.
    pub depth: Image,
    /// Training labels.
    pub labels: Option<LabelMap>,
}

/// World points of up to `samples` valid-depth pixels of `depth`, seen from
/// `pose_cw`: every k-th valid pixel in row-major order (a regular,
/// deterministic sample instead of SplaTAM's random one).
pub fn sample_points(
    depth: &Image,
    intr: &Intrinsics,
    pose_cw: &Pose,
    samples: usize,
) -> Vec<DVec3> {
    let valid: Vec<usize> = (0..depth.plane_len())
        .filter(|&p| depth.data[p] > 0.0 && depth.data[p].is_finite())
        .collect();
    if valid.is_empty() || samples == 0 {
        return Vec::new();
    }
    let step = valid.len().div_ceil(samples).max(1);
    let wc = pose_cw.inverse();
    valid
        .iter()
        .step_by(step)
        .map(|&p| {
            let (x, y) = ((p % depth.width) as f32, (p / depth.width) as f32);
            let c = intr.backproject(x, y, depth.data[p]).as_dvec3();
            wc.transform_point(c)
        })
        .collect()
}

/// Share of `points` (world) that project inside the image of a camera at
/// `pose_cw` with positive depth. Pixel centres are integers, so the image
/// covers `[-0.5, W - 0.5) × [-0.5, H - 0.5)`.
pub fn overlap(points: &[DVec3], intr: &Intrinsics, pose_cw: &Pose) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let (w, h) = (intr.width as f64 - 0.5, intr.height as f64 - 0.5);
    let n = points
        .iter()
        .filter(|p| {
            let c = pose_cw.transform_point(**p);
            if c.z <= 0.0 {
                return false;
            }
            let u = intr.fx as f64 * c.x / c.z + intr.cx as f64;
            let v = intr.fy as f64 * c.y / c.z + intr.cy as f64;
            (-0.5..w).contains(&u) && (-0.5..h).contains(&v)
        })
        .count();
    n as f64 / points.len() as f64
}

/// Indices into `keyframes` of the mapping window for a current frame with
/// world points `points` (see [`sample_points`]): the `window − 2`
/// keyframes of largest positive overlap, then the latest keyframe if not
/// already chosen. The current frame itself is added by the caller (it is
/// the window's last member). Ranked, not shuffled.
pub fn select_window(
    keyframes: &[Keyframe],
    points: &[DVec3],
    intr: &Intrinsics,
    window: usize,
) -> Vec<usize> {
    let mut ranked: Vec<(f64, usize)> = keyframes
        .iter()
        .enumerate()
        .map(|(i, k)| (overlap(points, intr, &k.pose_cw), i))
        .filter(|(o, _)| *o > 0.0)
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut out: Vec<usize> = ranked
        .into_iter()
        .take(window.saturating_sub(2))
        .map(|(_, i)| i)
        .collect();
    if let Some(last) = keyframes.len().checked_sub(1) {
        if !out.contains(&last) && window >= 2 {
            out.push(last);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kf(index: usize, pose_cw: Pose) -> Keyframe {
        Keyframe {
            index,
            pose_cw,
            color: Image::zeros(8, 6, 3),
            depth: Image::filled(8, 6, 1, 2.0),
            labels: None,
        }
    }

    #[test]
    fn ranking_by_overlap() {
        let k = Intrinsics::new(8.0, 8.0, 3.5, 2.5, 8, 6).unwrap();
        let depth = Image::filled(8, 6, 1, 2.0);
        let pts = sample_points(&depth, &k, &Pose::IDENTITY, 1600);
        assert_eq!(pts.len(), 48);
        // Camera shifted sideways by x sees part; shifted far sees nothing;
        // turned around sees nothing.
        let shift = |x: f64| Pose::exp(&[-x, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let kfs = vec![
            kf(0, shift(1.0)),
            kf(5, Pose::IDENTITY),
            kf(10, shift(10.0)),
            kf(15, shift(0.5)),
            kf(
                20,
                Pose::exp(&[0.0, 0.0, 0.0, 0.0, std::f64::consts::PI, 0.0]),
            ),
        ];
        assert_eq!(overlap(&pts, &k, &kfs[1].pose_cw), 1.0);
        assert_eq!(overlap(&pts, &k, &kfs[2].pose_cw), 0.0);
        assert_eq!(select_window(&kfs, &pts, &k, 24), vec![1, 3, 0, 4]);
        assert_eq!(select_window(&kfs, &pts, &k, 3), vec![1, 4]);
        assert!(select_window(&[], &pts, &k, 24).is_empty());
    }
}
