//! Corruption of the INPUT labels, modelling the typical errors of a 2D
//! segmentation network (the clean labels are kept for evaluation):
//!
//! - (b) surface bleeding: at a label boundary with no depth edge (a rug on
//!   the floor, a poster on a wall, a wall–floor crease) one label spreads
//!   `surface_bleed_px` pixels into the other, along the surface. Which label
//!   wins is a random per-frame class priority.
//! - (a) occlusion bleeding: at a depth discontinuity the nearer object's
//!   label spreads `occlusion_bleed_px` pixels onto the surface behind it.
//! - (c) wrong-class blobs: a Poisson number of irregular discs of a wrong
//!   (but present-in-scene) class.
//!
//! Bleeding acts only inside smooth random patches covering about
//! `*_rate` of the image, so it comes and goes along a boundary. The steps
//! run in the order (b), (a), (c); each sees the previous step's labels and
//! the exact depth. Spreading is done in synchronous 8-neighbour passes, so
//! after `k` passes a label has moved at most `k` pixels (Chebyshev).

use super::config::CorruptionConfig;
use super::texture::value_noise;
use crate::img::{Image, LabelMap};
use glam::Vec3;
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

const NB: [(i32, i32); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Deciles of 2D value noise (measured over 1.5 M samples), so a mask can
/// cover a requested share of the image.
const NOISE_DECILES: [f32; 11] = [
    0.0, 0.215, 0.307, 0.382, 0.449, 0.512, 0.573, 0.636, 0.704, 0.789, 1.0,
];

/// Smooth random mask covering about `rate` of the image (patches of ~24 px).
fn patch_mask(w: usize, h: usize, rate: f32, rng: &mut ChaCha8Rng) -> Vec<bool> {
    // Drawn whatever the rate, so the RNG sequence does not depend on it.
    let off = Vec3::new(
        rng.random_range(0.0..1000.0),
        rng.random_range(0.0..1000.0),
        0.0,
    );
    if rate >= 1.0 {
        return vec![true; w * h];
    }
    if rate <= 0.0 {
        return vec![false; w * h];
    }
    let q = rate * 10.0;
    let k = (q as usize).min(9);
    let thr = NOISE_DECILES[k] + (q - k as f32) * (NOISE_DECILES[k + 1] - NOISE_DECILES[k]);
    let mut m = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let p = Vec3::new(x as f32 / 24.0, y as f32 / 24.0, 0.0) + off;
            m[y * w + x] = value_noise(p) < thr;
        }
    }
    m
}

/// Neighbour of (x, y) in direction `k`, if inside.
#[inline]
fn nb(x: usize, y: usize, k: usize, w: usize, h: usize) -> Option<usize> {
    let (dx, dy) = NB[k];
    let (nx, ny) = (x as i32 + dx, y as i32 + dy);
    if nx < 0 || ny < 0 || nx >= w as i32 || ny >= h as i32 {
        None
    } else {
        Some(ny as usize * w + nx as usize)
    }
}

/// Depth jump that counts as an edge at depth `z`: `thr` up to 1 m, then
/// growing linearly, so a floor seen at a grazing angle far away (whose
/// neighbouring pixels differ by ~z²/(f·h)) is not mistaken for an edge.
#[inline]
pub fn edge(thr: f32, z: f32) -> f32 {
    thr * z.max(1.0)
}

/// (a): the label of a nearer surface spreads up to `px` pixels onto pixels
/// more than [`edge`]`(thr, depth)` behind that surface.
pub fn occlusion_bleed(labels: &mut LabelMap, depth: &Image, thr: f32, px: usize, mask: &[bool]) {
    let (w, h) = (labels.width, labels.height);
    let d = depth.plane(0);
    let mut lab = labels.data.clone();
    // Depth of the surface each pixel's current label came from.
    let mut src: Vec<f32> = d.to_vec();
    for _ in 0..px {
        let (mut nl, mut ns) = (lab.clone(), src.clone());
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if !mask[i] || d[i] <= 0.0 {
                    continue;
                }
                let mut best = src[i].min(d[i] - edge(thr, d[i]));
                let mut pick = None;
                for k in 0..8 {
                    if let Some(j) = nb(x, y, k, w, h) {
                        if lab[j] != 0 && src[j] > 0.0 && src[j] < best {
                            best = src[j];
                            pick = Some(j);
                        }
                    }
                }
                if let Some(j) = pick {
                    nl[i] = lab[j];
                    ns[i] = src[j];
                }
            }
        }
        lab = nl;
        src = ns;
    }
    labels.data = lab;
}

/// (b): at depth-continuous label boundaries, labels of higher `priority`
/// spread up to `px` pixels into lower-priority ones, never across a depth
/// jump larger than [`edge`]`(thr, depth)`.
pub fn surface_bleed(
    labels: &mut LabelMap,
    depth: &Image,
    thr: f32,
    px: usize,
    mask: &[bool],
    priority: &[u32],
) {
    let (w, h) = (labels.width, labels.height);
    let d = depth.plane(0);
    let prio = |l: u16| priority.get(l as usize).copied().unwrap_or(0);
    let mut lab = labels.data.clone();
    for _ in 0..px {
        let mut nl = lab.clone();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if !mask[i] || lab[i] == 0 {
                    continue;
                }
                let mut best = prio(lab[i]);
                for k in 0..8 {
                    if let Some(j) = nb(x, y, k, w, h) {
                        let l = lab[j];
                        if l != 0 && (d[j] - d[i]).abs() <= edge(thr, d[i]) && prio(l) > best {
                            best = prio(l);
                            nl[i] = l;
                        }
                    }
                }
            }
        }
        lab = nl;
    }
    labels.data = lab;
}

/// Poisson sample with mean `lambda` (Knuth; fine for the small means used here).
pub(crate) fn poisson(rng: &mut ChaCha8Rng, lambda: f32) -> usize {
    if lambda <= 0.0 {
        return 0;
    }
    let l = (-(lambda as f64)).exp();
    let mut k = 0;
    let mut p = 1.0f64;
    loop {
        p *= rng.random::<f64>();
        if p <= l || k >= 1000 {
            return k;
        }
        k += 1;
    }
}

/// (c): paints `poisson(mean)` irregular blobs of radius in `[r/2, r]`, each
/// with a class from `classes` that differs from the clean label at its centre.
pub fn blobs(
    labels: &mut LabelMap,
    clean: &LabelMap,
    mean: f32,
    radius: f32,
    classes: &[u16],
    rng: &mut ChaCha8Rng,
) {
    let (w, h) = (labels.width, labels.height);
    let n = poisson(rng, mean);
    for _ in 0..n {
        let blob = Blob::draw(rng, w, h, radius);
        let under = clean.get(blob.cx, blob.cy);
        let choices: Vec<u16> = classes
            .iter()
            .copied()
            .filter(|&c| c != under && c != 0)
            .collect();
        if choices.is_empty() {
            continue;
        }
        let cls = choices[rng.random_range(0..choices.len())];
        for i in blob.pixels(w, h) {
            if labels.data[i] != 0 {
                labels.data[i] = cls;
            }
        }
    }
}

/// An irregular blob: centre pixel, radius in `[r/2, r]` and the phases of
/// its two boundary harmonics (shared by the wrong-class blobs and the
/// segmenter's label holes, so both have the same shape rule).
pub(super) struct Blob {
    pub cx: usize,
    pub cy: usize,
    r: f32,
    p1: f32,
    p2: f32,
}

impl Blob {
    /// Draws a blob in a `w×h` image: five draws, always in this order.
    pub fn draw(rng: &mut ChaCha8Rng, w: usize, h: usize, radius: f32) -> Self {
        let cx = rng.random_range(0..w);
        let cy = rng.random_range(0..h);
        let r = rng.random_range(0.5 * radius..=radius);
        let (p1, p2) = (
            rng.random_range(0.0..std::f32::consts::TAU),
            rng.random_range(0.0..std::f32::consts::TAU),
        );
        Blob { cx, cy, r, p1, p2 }
    }

    /// Row-major indices of the pixels inside the blob (clipped to the image):
    /// distance from the centre ≤ `r·(1 + 0.25 sin(3a + p1) + 0.15 sin(5a + p2))`.
    pub fn pixels(&self, w: usize, h: usize) -> impl Iterator<Item = usize> + '_ {
        let rmax = (1.4 * self.r).ceil() as i32;
        let (cx, cy) = (self.cx as i32, self.cy as i32);
        (-rmax..=rmax).flat_map(move |dy| {
            (-rmax..=rmax).filter_map(move |dx| {
                let (x, y) = (cx + dx, cy + dy);
                if x < 0 || y < 0 || x >= w as i32 || y >= h as i32 {
                    return None;
                }
                let a = (dy as f32).atan2(dx as f32);
                let edge = self.r
                    * (1.0 + 0.25 * (3.0 * a + self.p1).sin() + 0.15 * (5.0 * a + self.p2).sin());
                (((dx * dx + dy * dy) as f32).sqrt() <= edge).then_some(y as usize * w + x as usize)
            })
        })
    }
}

/// Produces the input labels from the clean ones (exact depth in metres).
/// `classes` lists the scene's class ids (blob classes are drawn from it),
/// `num_classes` is C. The RNG draws happen in a fixed order whatever the
/// knobs, so turning one type off does not change the others' randomness.
pub fn corrupt(
    clean: &LabelMap,
    depth: &Image,
    cfg: &CorruptionConfig,
    classes: &[u16],
    num_classes: usize,
    rng: &mut ChaCha8Rng,
) -> LabelMap {
    let (w, h) = (clean.width, clean.height);
    let mut out = clean.clone();
    let mut priority: Vec<u32> = (0..num_classes as u32).collect();
    priority.shuffle(rng);
    let surf_mask = patch_mask(w, h, cfg.surface_bleed_rate, rng);
    let occ_mask = patch_mask(w, h, cfg.occlusion_bleed_rate, rng);
    if cfg.surface_bleed_px > 0 && cfg.surface_bleed_rate > 0.0 {
        surface_bleed(
            &mut out,
            depth,
            cfg.edge_threshold,
            cfg.surface_bleed_px,
            &surf_mask,
            &priority,
        );
    }
    if cfg.occlusion_bleed_px > 0 && cfg.occlusion_bleed_rate > 0.0 {
        occlusion_bleed(
            &mut out,
            depth,
            cfg.edge_threshold,
            cfg.occlusion_bleed_px,
            &occ_mask,
        );
    }
    if cfg.blobs_per_frame > 0.0 {
        blobs(
            &mut out,
            clean,
            cfg.blobs_per_frame,
            cfg.blob_radius,
            classes,
            rng,
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn patch_mask_covers_the_requested_share() {
        for rate in [0.0f32, 0.1, 0.3, 0.5, 0.8, 1.0] {
            let mut covered = 0usize;
            for s in 0..10 {
                let mut rng = ChaCha8Rng::seed_from_u64(100 + s);
                covered += patch_mask(320, 240, rate, &mut rng)
                    .iter()
                    .filter(|&&b| b)
                    .count();
            }
            let share = covered as f32 / (10.0 * 320.0 * 240.0);
            assert!((share - rate).abs() < 0.06, "rate {rate}: covered {share}");
        }
    }
}
