//! Depth-camera and colour-camera realism on top of the exact images:
//! missing depth at discontinuities and beyond a maximum range, depth noise
//! with σ = k·z², colour noise. Every knob at 0 leaves its image unchanged.

use super::config::SensorConfig;
use crate::img::Image;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Two independent standard normal samples (Box–Muller).
pub fn normal_pair(rng: &mut ChaCha8Rng) -> (f32, f32) {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let a = std::f64::consts::TAU * u2;
    ((r * a.cos()) as f32, (r * a.sin()) as f32)
}

/// Fills `out` with standard normal samples, in order.
fn normals(rng: &mut ChaCha8Rng, out: &mut [f32]) {
    for pair in out.chunks_mut(2) {
        let (a, b) = normal_pair(rng);
        pair[0] = a;
        if pair.len() > 1 {
            pair[1] = b;
        }
    }
}

/// Pixels whose depth differs from a 4-neighbour by more than `thr` metres,
/// dilated by `dilate` pixels (square structuring element).
pub fn discontinuity_mask(depth: &Image, thr: f32, dilate: usize) -> Vec<bool> {
    let (w, h) = (depth.width, depth.height);
    let d = depth.plane(0);
    let mut m = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let z = d[i];
            let jump = |j: usize| (d[j] - z).abs() > thr;
            m[i] = (x > 0 && jump(i - 1))
                || (x + 1 < w && jump(i + 1))
                || (y > 0 && jump(i - w))
                || (y + 1 < h && jump(i + w));
        }
    }
    dilate_mask(&m, w, h, dilate)
}

/// Square dilation by `r` pixels, separable (rows, then columns).
pub fn dilate_mask(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    if r == 0 {
        return m.to_vec();
    }
    let mut tmp = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (x.saturating_sub(r), (x + r).min(w - 1));
            tmp[y * w + x] = m[y * w + a..=y * w + b].iter().any(|&v| v);
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
        for x in 0..w {
            out[y * w + x] = (a..=b).any(|yy| tmp[yy * w + x]);
        }
    }
    out
}

/// Applies the sensor model to exact depth (metres) and colour ([0, 1]).
/// The random draws come from `rng` in a fixed order (depth noise for every
/// pixel, then colour noise), so the output depends only on the inputs and
/// the RNG state.
pub fn apply(
    depth: &Image,
    color: &Image,
    cfg: &SensorConfig,
    rng: &mut ChaCha8Rng,
) -> (Image, Image) {
    let mut d = depth.clone();
    let n = d.plane_len();
    if cfg.depth_noise_k > 0.0 {
        let mut z = vec![0.0f32; n];
        normals(rng, &mut z);
        for (v, g) in d.data.iter_mut().zip(&z) {
            if *v > 0.0 {
                let sigma = cfg.depth_noise_k * *v * *v;
                // A real sensor never reports depth behind the camera.
                *v = (*v + sigma * g).max(1e-3);
            }
        }
    }
    if cfg.edge_missing_threshold > 0.0 {
        let m = discontinuity_mask(depth, cfg.edge_missing_threshold, cfg.edge_missing_dilate);
        for (v, &miss) in d.data.iter_mut().zip(&m) {
            if miss {
                *v = 0.0;
            }
        }
    }
    if cfg.max_range > 0.0 {
        // Range is decided on the true depth, so noise cannot resurrect far pixels.
        for (v, &z) in d.data.iter_mut().zip(depth.plane(0)) {
            if z > cfg.max_range {
                *v = 0.0;
            }
        }
    }
    let mut c = color.clone();
    if cfg.color_noise > 0.0 {
        let mut z = vec![0.0f32; c.data.len()];
        normals(rng, &mut z);
        for (v, g) in c.data.iter_mut().zip(&z) {
            *v = (*v + cfg.color_noise * g).clamp(0.0, 1.0);
        }
    }
    (d, c)
}

/// Geometric faults on top of [`apply`] (each off = no change): flying
/// pixels near depth discontinuities of the EXACT depth `exact`, then the
/// colour–depth misregistration shift. Draws come from `rng` (one per pixel
/// near an edge, in scan order), its own stream so [`apply`]'s are unchanged.
pub fn faults(depth: &mut Image, exact: &Image, cfg: &SensorConfig, rng: &mut ChaCha8Rng) {
    let (w, h) = (depth.width, depth.height);
    if cfg.flying_px > 0 && cfg.flying_rate > 0.0 {
        let near = discontinuity_mask(exact, cfg.flying_threshold, cfg.flying_px);
        let e = exact.plane(0);
        let r = cfg.flying_px;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if !near[i] {
                    continue;
                }
                let (u, t): (f32, f32) = (rng.random(), rng.random());
                if u >= cfg.flying_rate || depth.data[i] <= 0.0 {
                    continue;
                }
                let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
                for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                        let z = e[yy * w + xx];
                        if z > 0.0 {
                            lo = lo.min(z);
                            hi = hi.max(z);
                        }
                    }
                }
                if hi > 0.0 {
                    depth.data[i] = lo + t * (hi - lo);
                }
            }
        }
    }
    let [dx, dy] = cfg.depth_shift_px;
    if (dx, dy) != (0, 0) {
        let src = depth.data.clone();
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let (sx, sy) = (x - dx, y - dy);
                let v = if sx >= 0 && sy >= 0 && sx < w as i32 && sy < h as i32 {
                    src[sy as usize * w + sx as usize]
                } else {
                    0.0
                };
                depth.data[y as usize * w + x as usize] = v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn step_depth() -> Image {
        let mut d = Image::filled(20, 10, 1, 2.0);
        for y in 0..10 {
            for x in 10..20 {
                d.set(0, x, y, 3.0);
            }
        }
        d
    }

    #[test]
    fn zero_knobs_are_identity() {
        let d = step_depth();
        let c = Image::filled(20, 10, 3, 0.4);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (d2, c2) = apply(&d, &c, &SensorConfig::default(), &mut rng);
        assert_eq!(d2, d);
        assert_eq!(c2, c);
    }

    #[test]
    fn missing_depth_at_edges_and_range() {
        let d = step_depth();
        let c = Image::filled(20, 10, 3, 0.4);
        let cfg = SensorConfig {
            edge_missing_threshold: 0.5,
            edge_missing_dilate: 2,
            max_range: 2.5,
            ..SensorConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (d2, _) = apply(&d, &c, &cfg, &mut rng);
        for y in 0..10 {
            for x in 0..20 {
                let v = d2.get(0, x, y);
                // Columns 9, 10 are the edge; dilated by 2 -> 7..=12 missing; >= 10 beyond range.
                let expect_missing = (7..=12).contains(&x) || x >= 10;
                assert_eq!(v == 0.0, expect_missing, "x {x} y {y} v {v}");
            }
        }
    }

    #[test]
    fn depth_noise_grows_with_z_squared() {
        let mut d = Image::filled(200, 200, 1, 1.0);
        for i in 20_000..40_000 {
            d.data[i] = 3.0;
        }
        let c = Image::filled(200, 200, 3, 0.4);
        let cfg = SensorConfig {
            depth_noise_k: 0.01,
            ..SensorConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (d2, _) = apply(&d, &c, &cfg, &mut rng);
        let sd = |a: &[f32], z: f32| {
            (a.iter().map(|v| ((v - z) as f64).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
        };
        let s1 = sd(&d2.data[..20_000], 1.0);
        let s3 = sd(&d2.data[20_000..], 3.0);
        assert!((s1 - 0.01).abs() < 0.0005, "σ(1 m) = {s1}");
        assert!((s3 - 0.09).abs() < 0.004, "σ(3 m) = {s3}");
    }
}
