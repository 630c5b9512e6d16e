//! Procedural solid textures, band-limited by the pixel footprint.
//!
//! Every pattern is a function of the 3D hit point (room frame, metres), so no
//! UV mapping is needed. Each frequency component fades to its mean once its
//! wavelength drops below ~4 footprints (Nyquist with margin), so distant or
//! grazing surfaces do not alias; supersampling then smooths object edges.
//! Base wavelengths of 5–40 cm give photometric tracking gradients at
//! 1–5 m.

use glam::Vec3;

/// A pattern in [0, 1] that mixes a material's two albedos.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Texture {
    /// Fractal value noise, base wavelength `scale` metres, 4 octaves.
    Noise { scale: f32 },
    /// Checkerboard of `scale`-metre squares in the plane facing the normal, with noise.
    Checker { scale: f32 },
    /// Stripes of period `scale` metres along world `axis` (0 = x, 1 = y, 2 = z), with noise.
    Stripes { scale: f32, axis: u8 },
    /// Wood-like: stretched noise rings along `axis`.
    Grain { scale: f32, axis: u8 },
}

#[inline]
fn hash3(x: i32, y: i32, z: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ (z as u32).wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// Trilinear value noise with smoothstep weights, in [0, 1), mean ≈ 0.5.
#[inline]
pub fn value_noise(p: Vec3) -> f32 {
    let f = p.floor();
    let (ix, iy, iz) = (f.x as i32, f.y as i32, f.z as i32);
    let r = p - f;
    let (u, v, w) = (smooth(r.x), smooth(r.y), smooth(r.z));
    let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let c00 = l(hash3(ix, iy, iz), hash3(ix + 1, iy, iz), u);
    let c10 = l(hash3(ix, iy + 1, iz), hash3(ix + 1, iy + 1, iz), u);
    let c01 = l(hash3(ix, iy, iz + 1), hash3(ix + 1, iy, iz + 1), u);
    let c11 = l(hash3(ix, iy + 1, iz + 1), hash3(ix + 1, iy + 1, iz + 1), u);
    l(l(c00, c10, v), l(c01, c11, v), w)
}

/// Weight in [0, 1] of a component of wavelength `lambda` seen with `footprint`.
#[inline]
fn band(lambda: f32, footprint: f32) -> f32 {
    ((lambda / footprint.max(1e-6) - 4.0) * 0.25).clamp(0.0, 1.0)
}

/// Band-limited fractal noise in [0, 1].
#[inline]
fn fbm(p: Vec3, scale: f32, footprint: f32) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut lambda = scale;
    let mut norm = 0.0;
    for octave in 0..4 {
        let w = band(lambda, footprint);
        let q = p / lambda + Vec3::splat(octave as f32 * 17.3);
        sum += amp * (w * value_noise(q) + (1.0 - w) * 0.5);
        norm += amp;
        amp *= 0.5;
        lambda *= 0.5;
    }
    sum / norm
}

/// Band-limited square wave of period `lambda` in [-1, 1]: a sine sharpened
/// until its edge is about one footprint wide, faded out below Nyquist.
#[inline]
fn square(x: f32, lambda: f32, footprint: f32) -> f32 {
    let s = (std::f32::consts::TAU * x / lambda).sin();
    let gain = lambda / (std::f32::consts::PI * footprint.max(1e-6));
    (s * gain.max(1.0)).clamp(-1.0, 1.0) * band(lambda, footprint)
}

impl Texture {
    /// Pattern value in [0, 1] at room-frame point `p` with surface normal `n`;
    /// `footprint` = metres covered by one (sub)pixel there.
    #[inline]
    pub fn eval(&self, p: Vec3, n: Vec3, footprint: f32) -> f32 {
        match *self {
            Texture::Noise { scale } => fbm(p, scale, footprint),
            Texture::Checker { scale } => {
                let a = n.abs();
                // The two in-plane axes of the dominant normal direction; the
                // small offset keeps planes off the cell boundaries.
                let (x, y) = if a.z >= a.x && a.z >= a.y {
                    (p.x, p.y)
                } else if a.x >= a.y {
                    (p.y, p.z)
                } else {
                    (p.x, p.z)
                };
                let off = 0.137 * scale;
                let c = square(x + off, 2.0 * scale, footprint)
                    * square(y + off, 2.0 * scale, footprint);
                let nz = fbm(p, scale * 0.5, footprint);
                (0.5 + 0.4 * c + 0.25 * (nz - 0.5)).clamp(0.0, 1.0)
            }
            Texture::Stripes { scale, axis } => {
                let x = p[axis as usize];
                let s = square(x + 0.21 * scale, scale, footprint);
                let nz = fbm(p, scale * 0.7, footprint);
                (0.5 + 0.35 * s + 0.3 * (nz - 0.5)).clamp(0.0, 1.0)
            }
            Texture::Grain { scale, axis } => {
                let mut q = p / scale;
                q[axis as usize] *= 0.15;
                let ring = (value_noise(q) * 8.0).fract();
                let w = band(scale / 8.0, footprint);
                let nz = fbm(p, scale * 0.5, footprint);
                (0.3 + 0.4 * (w * ring + (1.0 - w) * 0.5) + 0.3 * nz).clamp(0.0, 1.0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_in_range_and_deterministic() {
        for i in 0..1000 {
            let p = Vec3::new(i as f32 * 0.137, i as f32 * -0.071, i as f32 * 0.029);
            let v = value_noise(p);
            assert!((0.0..1.0).contains(&v));
            assert_eq!(v, value_noise(p));
        }
    }

    #[test]
    fn band_limit_fades_to_mean() {
        // With a footprint much larger than the wavelength the pattern is flat.
        let t = Texture::Checker { scale: 0.05 };
        let vals: Vec<f32> = (0..50)
            .map(|i| t.eval(Vec3::new(i as f32 * 0.013, 0.3, 0.0), Vec3::Z, 1.0))
            .collect();
        let spread = vals.iter().cloned().fold(f32::MIN, f32::max)
            - vals.iter().cloned().fold(f32::MAX, f32::min);
        assert!(spread < 1e-3, "spread {spread}");
        // With a fine footprint it has contrast.
        let vals: Vec<f32> = (0..50)
            .map(|i| t.eval(Vec3::new(i as f32 * 0.013, 0.3, 0.0), Vec3::Z, 0.002))
            .collect();
        let spread = vals.iter().cloned().fold(f32::MIN, f32::max)
            - vals.iter().cloned().fold(f32::MAX, f32::min);
        assert!(spread > 0.5, "spread {spread}");
    }
}
