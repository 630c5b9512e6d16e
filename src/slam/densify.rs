//! Densification (SplaTAM's rule, docs/CONVENTIONS.md §4) and pruning.

use super::config::DensifyConfig;
use crate::img::Image;
use crate::map::GaussianMap;

/// Pixels where new Gaussians are added, row-major: valid sensor depth and
/// either `S < silhouette_threshold`, or `D > D_obs` with
/// `|D_obs − D| > factor · median(|D_obs − D|)`. The median is taken over
/// the valid-depth pixels (SplaTAM includes the invalid ones as zeros,
/// which biases it low; docs/CONVENTIONS.md §4 restricts the rule to `D_obs > 0`).
/// `depth` is the rendered (unnormalised) depth, metres.
pub fn densify_mask(
    silhouette: &Image,
    depth: &Image,
    sensor_depth: &Image,
    silhouette_threshold: f32,
    depth_error_factor: f32,
) -> Vec<bool> {
    let (s, d, o) = (silhouette.plane(0), depth.plane(0), sensor_depth.plane(0));
    let mut errs: Vec<f32> = o
        .iter()
        .zip(d)
        .filter(|(o, _)| **o > 0.0)
        .map(|(o, d)| (o - d).abs())
        .collect();
    let median = if errs.is_empty() {
        0.0
    } else {
        // Lower median (torch.median's choice), exact and order-independent.
        let k = (errs.len() - 1) / 2;
        *errs.select_nth_unstable_by(k, f32::total_cmp).1
    };
    let thr = depth_error_factor * median;
    (0..o.len())
        .map(|p| {
            o[p] > 0.0
                && (s[p] < silhouette_threshold || (d[p] > o[p] && (o[p] - d[p]).abs() > thr))
        })
        .collect()
}

/// The fraction of the frame's pixels [`densify_mask`] selects with the
/// thresholds of `cfg`: how much of the frame a densification at this
/// render's pose would add (at `map.stride` 1, before any `max_gaussians`
/// limit). 0 for an empty image.
pub fn new_content_fraction(
    silhouette: &Image,
    depth: &Image,
    sensor_depth: &Image,
    cfg: &DensifyConfig,
) -> f64 {
    let mask = densify_mask(
        silhouette,
        depth,
        sensor_depth,
        cfg.silhouette_threshold,
        cfg.depth_error_factor,
    );
    let n = mask.iter().filter(|&&m| m).count();
    if mask.is_empty() {
        0.0
    } else {
        n as f64 / mask.len() as f64
    }
}

/// When seeding at the pixels `mask` selects (all when `None`) on every
/// `stride`-th pixel with valid `depth` would add more than `room` Gaussians,
/// a mask of `room` of those candidates, evenly spread over them in
/// row-major order (candidate j is kept when `⌊(j+1)·room/n⌋ > ⌊j·room/n⌋`),
/// and the candidate count n. `None` when everything fits. The rule matches
/// the candidate test of [`GaussianMap::seed_from_rgbd`].
pub fn cap_mask(
    depth: &Image,
    mask: Option<&[bool]>,
    stride: usize,
    room: usize,
) -> Option<(Vec<bool>, usize)> {
    let (w, h) = (depth.width, depth.height);
    let stride = stride.max(1);
    let is_candidate = |p: usize| {
        let z = depth.data[p];
        z > 0.0 && z.is_finite() && mask.is_none_or(|m| m.get(p).copied().unwrap_or(false))
    };
    let grid = || {
        (0..h)
            .step_by(stride)
            .flat_map(move |y| (0..w).step_by(stride).map(move |x| y * w + x))
    };
    let n = grid().filter(|&p| is_candidate(p)).count();
    if n <= room {
        return None;
    }
    let mut out = vec![false; w * h];
    let (n64, r64) = (n as u128, room as u128);
    for (j, p) in grid().filter(|&p| is_candidate(p)).enumerate() {
        let j = j as u128;
        out[p] = (j + 1) * r64 / n64 > j * r64 / n64;
    }
    Some((out, n))
}

/// Why Gaussians were pruned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PruneStats {
    pub transparent: usize,
    pub too_big: usize,
}

/// Removes Gaussians with opacity `< min_opacity` or largest scale
/// `> max_scale` (metres). Returns how many were removed, by reason (a
/// Gaussian failing both counts as transparent).
pub fn prune(map: &mut GaussianMap, min_opacity: f32, max_scale: f32) -> PruneStats {
    let mut st = PruneStats::default();
    let keep: Vec<bool> = (0..map.len())
        .map(|i| {
            if map.opacity(i) < min_opacity {
                st.transparent += 1;
                false
            } else if map.max_scale(i) > max_scale {
                st.too_big += 1;
                false
            } else {
                true
            }
        })
        .collect();
    if st.transparent + st.too_big > 0 {
        map.retain(&keep);
    }
    st
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::ScaleKind;

    #[test]
    fn mask_rule() {
        // 6 pixels: sensor depth 1 except pixel 5 (no depth).
        let obs = Image::from_vec(6, 1, 1, vec![1.0, 1.0, 1.0, 1.0, 1.0, 0.0]).unwrap();
        let sil = Image::from_vec(6, 1, 1, vec![1.0, 0.4, 1.0, 1.0, 1.0, 0.0]).unwrap();
        // Errors 0.01, 0.01, 0.01 (behind), 0.9 in front, 0.9 behind.
        let d = Image::from_vec(6, 1, 1, vec![1.01, 1.01, 0.99, 0.1, 1.9, 0.0]).unwrap();
        let m = densify_mask(&sil, &d, &obs, 0.5, 50.0);
        assert_eq!(m, vec![false, true, false, false, true, false]);
    }

    #[test]
    fn prune_rule() {
        let mut m = GaussianMap::new(ScaleKind::Isotropic, 0);
        for (o, s) in [(0.0, -3.0), (-6.0, -3.0), (0.0, 0.0), (3.0, -2.4)] {
            m.push([0.0; 3], &[s], [1.0, 0.0, 0.0, 0.0], o, [0.5; 3], &[], 0)
                .unwrap();
        }
        // sigmoid(-6) = 0.0025 < 0.005; exp(0) = 1 > 0.1; exp(-2.4) = 0.09.
        let st = prune(&mut m, 0.005, 0.1);
        assert_eq!(
            st,
            PruneStats {
                transparent: 1,
                too_big: 1
            }
        );
        assert_eq!(m.opacity_logits, vec![0.0, 3.0]);
    }
}
