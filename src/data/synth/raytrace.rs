//! Exact ray casting of colour, depth and labels, rayon-parallel over rows.
//!
//! The ray of pixel (u, v) passes through the pixel centre at integer
//! coordinates (docs/CONVENTIONS.md §1): camera-space direction `((u − cx)/fx, (v − cy)/fy, 1)`.
//! With that unnormalised direction the hit parameter `t` *is* the depth
//! along the optical axis, so depth is exact up to f32 rounding. Labels come
//! from the same centre ray. Colour averages `ss × ss` stratified sub-pixel
//! rays (ss = `render.supersample`) against edge aliasing, and textures are
//! band-limited by the sub-pixel footprint.

use super::scene::{Hit, Scene};
use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap};
use glam::Vec3;
use rayon::prelude::*;

/// One rendered row: colour, depth, labels.
type Row = (Vec<[f32; 3]>, Vec<f32>, Vec<u16>);

/// Noise-free images of one view.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    /// RGB in [0, 1].
    pub color: Image,
    /// Metres along the optical axis (always > 0 inside a closed room).
    pub depth: Image,
    /// Class id of the surface seen through each pixel centre.
    pub labels: LabelMap,
}

/// Renders `scene` from the camera-to-room pose `pose_rc`.
pub fn render(scene: &Scene, k: &Intrinsics, pose_rc: &Pose, ss: usize) -> Rendered {
    let (w, h) = (k.width, k.height);
    let rot = pose_rc.rotation_f32();
    let o = pose_rc.translation_f32();
    let ss = ss.max(1);
    let f_mean = 0.5 * (k.fx + k.fy);
    let ray = |u: f32, v: f32| rot * Vec3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
    // Surface size of one sub-pixel at depth z, stretched on oblique surfaces
    // (capped so grazing floors blur rather than vanish).
    let footprint = |z: f32, n: Vec3, d: Vec3| {
        let cos = (n.dot(d) / d.length()).abs().max(0.25);
        z / (f_mean * ss as f32 * cos)
    };
    // Surface key (object, class, face of a box) of the rays through the
    // pixel corners, shared by the four pixels around each corner. A pixel
    // whose corners and centre see one surface is shaded once with the whole
    // pixel's band-limited footprint (the same box filter, ~5x cheaper);
    // other pixels, at edges, average ss × ss shaded sub-pixel rays.
    let key = |hit: &Hit| (hit.object, hit.class, normal_key(hit.normal));
    let corners: Vec<Vec<(u32, u16, u8)>> = if ss > 1 {
        (0..=h)
            .into_par_iter()
            .map(|y| {
                (0..=w)
                    .map(|x| key(&scene.trace(o, ray(x as f32 - 0.5, y as f32 - 0.5))))
                    .collect()
            })
            .collect()
    } else {
        Vec::new()
    };
    let rows: Vec<Row> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut col = Vec::with_capacity(w);
            let mut dep = Vec::with_capacity(w);
            let mut lab = Vec::with_capacity(w);
            for x in 0..w {
                let d = ray(x as f32, y as f32);
                let hit = scene.trace(o, d);
                dep.push(hit.t);
                lab.push(hit.class);
                let k = key(&hit);
                let uniform = ss == 1
                    || (corners[y][x] == k
                        && corners[y][x + 1] == k
                        && corners[y + 1][x] == k
                        && corners[y + 1][x + 1] == k);
                let c = if uniform {
                    let fp = footprint(hit.t, hit.normal, d) * ss as f32;
                    scene.shade(&hit, o + d * hit.t, fp)
                } else {
                    let mut acc = Vec3::ZERO;
                    for j in 0..ss {
                        for i in 0..ss {
                            let du = (i as f32 + 0.5) / ss as f32 - 0.5;
                            let dv = (j as f32 + 0.5) / ss as f32 - 0.5;
                            let ds = ray(x as f32 + du, y as f32 + dv);
                            let hs = scene.trace(o, ds);
                            acc += scene.shade(&hs, o + ds * hs.t, footprint(hs.t, hs.normal, ds));
                        }
                    }
                    acc / (ss * ss) as f32
                };
                col.push(c.to_array());
            }
            (col, dep, lab)
        })
        .collect();
    let n = w * h;
    let mut color = Image::zeros(w, h, 3);
    let mut depth = Image::zeros(w, h, 1);
    let mut labels = LabelMap::zeros(w, h);
    for (y, (col, dep, lab)) in rows.into_iter().enumerate() {
        let base = y * w;
        for (x, rgb) in col.iter().enumerate() {
            for (c, v) in rgb.iter().enumerate() {
                color.data[c * n + base + x] = *v;
            }
        }
        depth.data[base..base + w].copy_from_slice(&dep);
        labels.data[base..base + w].copy_from_slice(&lab);
    }
    Rendered {
        color,
        depth,
        labels,
    }
}

/// Which flat face a normal belongs to (0..6 for axis-aligned normals, 6 for
/// curved surfaces, whose shading varies smoothly anyway).
#[inline]
fn normal_key(n: Vec3) -> u8 {
    let a = n.abs();
    if a.x == 1.0 {
        (n.x > 0.0) as u8
    } else if a.y == 1.0 {
        2 + (n.y > 0.0) as u8
    } else if a.z == 1.0 {
        4 + (n.z > 0.0) as u8
    } else {
        6
    }
}
