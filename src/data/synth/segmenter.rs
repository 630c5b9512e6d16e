//! Label errors of a real 2D segmentation network, on top of the three
//! models of [`super::corrupt`] (each knob off = no change, bit for bit):
//!
//! - class confusion: whole 4-connected segments take a similar class
//!   (chair ↔ sofa, wall ↔ door, …, [`CONFUSABLE`]);
//! - boundary bands: within `band_min_px..=band_px` pixels (Chebyshev) of a
//!   label boundary one side's label takes over the other side, the width
//!   and the winning side varying smoothly along the boundary;
//! - low resolution: labels decided on `lowres_factor`-pixel blocks (the
//!   block's most frequent label) and upsampled by nearest neighbour;
//! - label–depth misregistration: labels from a slightly different camera —
//!   an integer shift of up to `misreg_shift_px`, an in-plane rotation of up
//!   to `misreg_rotation_deg` about the image centre, or (with probability
//!   `misreg_previous_rate`) the previous frame's labels;
//! - missing labels: a Poisson number of irregular holes (id 0).
//!
//! They run in that order after (b), (a), (c); each model draws from its own
//! ChaCha stream (`seeds[k]`), so switching one off does not change the
//! others' randomness.

use super::config::CorruptionConfig;
use super::texture::value_noise;
use crate::img::LabelMap;
use glam::Vec3;
use rand::Rng;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// Pairs of classes a segmenter confuses (ids of [`super::CLASS_NAMES`]):
/// wall–door, wall–window, wall–whiteboard, floor–rug, table–desk,
/// table–counter, chair–sofa, chair–stool, sofa–bed, cabinet–shelf,
/// cabinet–fridge, box–cabinet, picture–whiteboard, picture–monitor,
/// vase–bin, lamp–plant, pillow–sofa, book–box.
pub const CONFUSABLE: [(u16, u16); 18] = [
    (1, 4),
    (1, 5),
    (1, 25),
    (2, 6),
    (8, 17),
    (8, 21),
    (9, 10),
    (9, 23),
    (10, 15),
    (11, 12),
    (11, 22),
    (20, 11),
    (7, 25),
    (7, 18),
    (24, 26),
    (13, 14),
    (16, 10),
    (19, 20),
];

/// The classes `c` is confused with, in table order.
pub fn confusable_with(c: u16) -> Vec<u16> {
    CONFUSABLE
        .iter()
        .filter_map(|&(a, b)| {
            if a == c {
                Some(b)
            } else if b == c {
                Some(a)
            } else {
                None
            }
        })
        .collect()
}

/// 4-connected segments of equal label: the segment index of every pixel
/// (scan order of first pixel) and the number of segments. Label 0 pixels
/// form segments too.
pub fn segments(labels: &LabelMap) -> (Vec<u32>, usize) {
    let (w, h) = (labels.width, labels.height);
    let mut seg = vec![u32::MAX; w * h];
    let mut n = 0u32;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if seg[start] != u32::MAX {
            continue;
        }
        let l = labels.data[start];
        seg[start] = n;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if seg[j] == u32::MAX && labels.data[j] == l {
                    seg[j] = n;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        n += 1;
    }
    (seg, n as usize)
}

/// Class confusion: each labelled segment with a confusable class becomes
/// one of them (uniformly) with probability `rate`.
pub fn confuse(labels: &mut LabelMap, rate: f32, rng: &mut ChaCha8Rng) {
    let (seg, n) = segments(labels);
    // The first pixel of each segment gives its label (segments are numbered in scan order).
    let mut seg_label = vec![0u16; n];
    let mut seen = vec![false; n];
    for (i, &s) in seg.iter().enumerate() {
        if !seen[s as usize] {
            seen[s as usize] = true;
            seg_label[s as usize] = labels.data[i];
        }
    }
    // One draw per segment in segment order, whatever its class.
    let new: Vec<u16> = seg_label
        .iter()
        .map(|&l| {
            let (u, pick) = (rng.random::<f32>(), rng.random::<f32>());
            let alt = confusable_with(l);
            if l == 0 || alt.is_empty() || u >= rate {
                l
            } else {
                alt[((pick * alt.len() as f32) as usize).min(alt.len() - 1)]
            }
        })
        .collect();
    for (v, &s) in labels.data.iter_mut().zip(&seg) {
        *v = new[s as usize];
    }
}

/// Pixels with a 4-neighbour of a different label.
pub fn boundary_pixels(labels: &LabelMap) -> Vec<bool> {
    let (w, h) = (labels.width, labels.height);
    let d = &labels.data;
    let mut m = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            m[i] = (x > 0 && d[i - 1] != d[i])
                || (x + 1 < w && d[i + 1] != d[i])
                || (y > 0 && d[i - w] != d[i])
                || (y + 1 < h && d[i + w] != d[i]);
        }
    }
    m
}

/// Smooth noise field in [0, 1) with features of ~`scale` pixels.
fn noise_field(w: usize, h: usize, scale: f32, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let off = Vec3::new(
        rng.random_range(0.0..1000.0),
        rng.random_range(0.0..1000.0),
        0.0,
    );
    let mut f = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            f[y * w + x] = value_noise(Vec3::new(x as f32 / scale, y as f32 / scale, 0.0) + off);
        }
    }
    f
}

/// Boundary bands: synchronous 8-neighbour passes; in pass `k` a pixel whose
/// local width is ≥ `k` takes a differing neighbour label that beats its own
/// in the local direction (a per-frame random class priority, reversed where
/// a smooth side field is below ½). A label moves at most one pixel a pass,
/// so every changed pixel lies within `max_px` (Chebyshev) of a boundary of
/// the input labels. Label 0 neither spreads nor is overwritten.
pub fn boundary_bands(
    labels: &mut LabelMap,
    min_px: usize,
    max_px: usize,
    num_classes: usize,
    rng: &mut ChaCha8Rng,
) {
    let (w, h) = (labels.width, labels.height);
    let mut priority: Vec<u32> = (0..num_classes.max(1) as u32).collect();
    priority.shuffle(rng);
    let width = noise_field(w, h, 20.0, rng);
    let side = noise_field(w, h, 20.0, rng);
    let lo = min_px.clamp(1, max_px.max(1));
    let span = (max_px.max(lo) - lo + 1) as f32;
    let local: Vec<usize> = width
        .iter()
        .map(|&u| lo + ((u * span) as usize).min(max_px.max(lo) - lo))
        .collect();
    let prio = |l: u16| priority.get(l as usize).copied().unwrap_or(0);
    let mut lab = labels.data.clone();
    for k in 1..=max_px {
        let mut nl = lab.clone();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if lab[i] == 0 || local[i] < k {
                    continue;
                }
                let flip = side[i] < 0.5;
                let beats = |a: u32, b: u32| if flip { a < b } else { a > b };
                let mut best = prio(lab[i]);
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let (nx, ny) = (x as i32 + dx, y as i32 + dy);
                        if (dx, dy) == (0, 0)
                            || nx < 0
                            || ny < 0
                            || nx >= w as i32
                            || ny >= h as i32
                        {
                            continue;
                        }
                        let l = lab[ny as usize * w + nx as usize];
                        if l != 0 && l != lab[i] && beats(prio(l), best) {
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

/// Low-resolution prediction: the most frequent non-zero label of each
/// `factor`×`factor` block (0 if the block has none; ties to the smallest
/// id), written back to every pixel of the block.
pub fn low_resolution(labels: &mut LabelMap, factor: usize) {
    let (w, h) = (labels.width, labels.height);
    let mut counts = std::collections::BTreeMap::new();
    for by in (0..h).step_by(factor) {
        for bx in (0..w).step_by(factor) {
            counts.clear();
            for y in by..(by + factor).min(h) {
                for x in bx..(bx + factor).min(w) {
                    let l = labels.data[y * w + x];
                    if l != 0 {
                        *counts.entry(l).or_insert(0usize) += 1;
                    }
                }
            }
            let mut best = (0u16, 0usize);
            for (&l, &c) in &counts {
                if c > best.1 {
                    best = (l, c);
                }
            }
            for y in by..(by + factor).min(h) {
                for x in bx..(bx + factor).min(w) {
                    labels.data[y * w + x] = best.0;
                }
            }
        }
    }
}

/// Nearest-neighbour warp: output pixel `p` takes the label at
/// `R(−θ)·(p − c − t) + c` (c = image centre), clamped to the image, so the
/// labels look shifted by `t` pixels and rotated by `θ` radians.
pub fn warp(labels: &LabelMap, shift: (i32, i32), angle: f32) -> LabelMap {
    let (w, h) = (labels.width, labels.height);
    let (cx, cy) = ((w as f32 - 1.0) * 0.5, (h as f32 - 1.0) * 0.5);
    let (s, c) = (-angle).sin_cos();
    let mut out = LabelMap::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            let (u, v) = (
                x as f32 - cx - shift.0 as f32,
                y as f32 - cy - shift.1 as f32,
            );
            let (sx, sy) = (c * u - s * v + cx, s * u + c * v + cy);
            let xi = (sx.round().max(0.0) as usize).min(w - 1);
            let yi = (sy.round().max(0.0) as usize).min(h - 1);
            out.data[y * w + x] = labels.data[yi * w + xi];
        }
    }
    out
}

/// Missing labels: `poisson(mean)` irregular holes of radius in `[r/2, r]`
/// set to id 0.
pub fn holes(labels: &mut LabelMap, mean: f32, radius: f32, rng: &mut ChaCha8Rng) {
    let (w, h) = (labels.width, labels.height);
    let n = super::corrupt::poisson(rng, mean);
    for _ in 0..n {
        let blob = super::corrupt::Blob::draw(rng, w, h, radius);
        for i in blob.pixels(w, h) {
            labels.data[i] = 0;
        }
    }
}

/// Whether any of the segmenter models is on.
pub fn any_on(cfg: &CorruptionConfig) -> bool {
    cfg.confusion_rate > 0.0
        || cfg.band_px > 0
        || cfg.lowres_factor > 1
        || cfg.misreg_shift_px > 0
        || cfg.misreg_rotation_deg > 0.0
        || cfg.misreg_previous_rate > 0.0
        || cfg.holes_per_frame > 0.0
}

/// Number of RNG streams [`apply`] takes (confusion, bands, misregistration, holes).
pub const STREAMS: usize = 4;

/// Applies the segmenter models to `labels` in place. `previous` gives the
/// previous frame's input labels made without misregistration (`None` on
/// frame 0), computed only when asked for; `seeds` seeds one ChaCha stream
/// per model.
pub fn apply(
    labels: &mut LabelMap,
    previous: &dyn Fn() -> Option<LabelMap>,
    cfg: &CorruptionConfig,
    num_classes: usize,
    seeds: [u64; STREAMS],
) {
    let rng = |k: usize| ChaCha8Rng::seed_from_u64(seeds[k]);
    if cfg.confusion_rate > 0.0 {
        confuse(labels, cfg.confusion_rate, &mut rng(0));
    }
    if cfg.band_px > 0 {
        boundary_bands(
            labels,
            cfg.band_min_px,
            cfg.band_px,
            num_classes,
            &mut rng(1),
        );
    }
    if cfg.lowres_factor > 1 {
        low_resolution(labels, cfg.lowres_factor);
    }
    if cfg.misreg_shift_px > 0 || cfg.misreg_rotation_deg > 0.0 || cfg.misreg_previous_rate > 0.0 {
        let mut r = rng(2);
        let s = cfg.misreg_shift_px as i32;
        let (mut dx, dy) = (r.random_range(-s..=s), r.random_range(-s..=s));
        let nudge = r.random::<bool>();
        if s > 0 && (dx, dy) == (0, 0) {
            // A misregistered camera is never exactly aligned: at least one pixel.
            dx = if nudge { 1 } else { -1 };
        }
        let a = cfg.misreg_rotation_deg.to_radians() * r.random_range(-1.0f32..=1.0);
        let use_prev = r.random::<f32>() < cfg.misreg_previous_rate;
        if use_prev {
            if let Some(p) = previous() {
                *labels = p;
            }
        }
        if (dx, dy) != (0, 0) || a != 0.0 {
            *labels = warp(labels, (dx, dy), a);
        }
    }
    if cfg.holes_per_frame > 0.0 {
        holes(labels, cfg.holes_per_frame, cfg.hole_radius, &mut rng(3));
    }
}
