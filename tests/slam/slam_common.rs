//! A tiny analytic RGB-D scene for the SLAM tests: the inside of a box room
//! with a cube in it, ray-cast exactly (depth along the optical axis),
//! smoothly textured walls and one class id per surface.
#![allow(dead_code)]

use glam::DVec3;
use vcs_slam::data::Frame;
use vcs_slam::geom::{Intrinsics, Pose};
use vcs_slam::img::{Image, LabelMap};

pub const CLASSES: usize = 8;

/// The default config with the overrides `base`, then `sets` (a later
/// override of the same key wins).
pub fn overridden(base: &[&str], sets: &[&str]) -> vcs_slam::slam::SlamConfig {
    let all: Vec<String> = base.iter().chain(sets).map(|s| s.to_string()).collect();
    vcs_slam::slam::SlamConfig::resolve(None, None, &all).unwrap()
}

/// Room interior [-2, 2] × [-1.5, 1.5] × [-1, 4] and a cube [-0.6, 0.2] × [0.3, 1.1] × [1.8, 2.6].
fn hit(o: DVec3, d: DVec3) -> Option<(f64, DVec3, u16)> {
    let mut best: Option<(f64, DVec3, u16)> = None;
    let (lo, hi) = (DVec3::new(-2.0, -1.5, -1.0), DVec3::new(2.0, 1.5, 4.0));
    for axis in 0..3 {
        for (k, bound) in [(0u16, lo[axis]), (1, hi[axis])] {
            if d[axis].abs() < 1e-12 {
                continue;
            }
            let t = (bound - o[axis]) / d[axis];
            if t > 1e-6 && best.is_none_or(|b| t < b.0) {
                best = Some((t, o + d * t, 1 + 2 * axis as u16 + k));
            }
        }
    }
    // Cube by the slab method.
    let (clo, chi) = (DVec3::new(-0.6, 0.3, 1.8), DVec3::new(0.2, 1.1, 2.6));
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let (u, v) = ((clo[a] - o[a]) / d[a], (chi[a] - o[a]) / d[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    if t0 <= t1 && t0 > 1e-6 && best.is_none_or(|b| t0 < b.0) {
        best = Some((t0, o + d * t0, 7));
    }
    best
}

fn texture(p: DVec3, id: u16) -> [f32; 3] {
    let s = |f: f64, ph: f64| {
        (0.5 + 0.35 * ((p.x * f + ph).sin() * (p.y * f * 1.3 + ph).cos() + (p.z * f * 0.7).sin())
            / 2.0) as f32
    };
    let base = id as f64 * 0.9;
    [s(3.0, base), s(4.0, base + 1.0), s(2.5, base + 2.0)]
}

pub fn intrinsics(w: usize, h: usize) -> Intrinsics {
    let f = 0.8 * w as f32;
    Intrinsics::new(f, f, (w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0, w, h).unwrap()
}

/// Renders the scene from camera-to-world pose `wc`.
pub fn frame(index: usize, intr: &Intrinsics, wc: &Pose) -> Frame {
    let (w, h) = (intr.width, intr.height);
    let mut color = Image::zeros(w, h, 3);
    let mut depth = Image::zeros(w, h, 1);
    let mut labels = LabelMap::zeros(w, h);
    let r = wc.rotation_matrix();
    let o = wc.translation;
    for y in 0..h {
        for x in 0..w {
            let dc = intr.backproject(x as f32, y as f32, 1.0).as_dvec3();
            let dw = r * dc;
            if let Some((t, p, id)) = hit(o, dw) {
                depth.set(0, x, y, t as f32); // dc.z = 1, so t is the z-depth
                for (k, v) in texture(p, id).into_iter().enumerate() {
                    color.set(k, x, y, v);
                }
                labels.data[y * w + x] = id;
            }
        }
    }
    Frame {
        index,
        timestamp: index as f64 / 30.0,
        color,
        depth,
        labels: Some(labels.clone()),
        eval_labels: Some(labels),
        gt_pose_wc: Some(*wc),
    }
}

/// Camera-to-world pose of frame `i` of a slow arc (about 1 cm and 0.4° per frame).
pub fn trajectory(i: usize) -> Pose {
    let s = i as f64;
    Pose::exp(&[
        0.01 * s,
        -0.003 * s,
        0.006 * s,
        0.002 * s,
        0.007 * s,
        -0.001 * s,
    ])
}
