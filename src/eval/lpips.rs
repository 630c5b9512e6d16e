//! LPIPS (Zhang et al. 2018), AlexNet trunk with the "v0.1" linear heads: the
//! perceptual distance the 3DGS SLAM papers report next to PSNR and SSIM.
//!
//! Forward pass, following the authors' `lpips` package (`net='alex'`,
//! `version='0.1'`): images in [0, 1] are mapped to [−1, 1], then shifted and
//! scaled per channel ([`SHIFT`], [`SCALE`]); AlexNet conv1..conv5 with ReLU
//! (3×3 / stride 2 max pools after conv1 and conv2) give five feature maps;
//! at every position each map is divided by its channel L2 norm (+1e-10),
//! the squared difference of the two images' normalised features is weighted
//! per channel by the layer's learned 1×1 head, averaged over positions, and
//! the five layer values are summed. 0 = identical; larger = more different.
//!
//! The weights (`assets/lpips_alex.safetensors`, embedded in the library,
//! stored as f16) are made by `tools/lpips_convert.py`; provenance, licences
//! and the effect of f16 storage are in the README.
//!
//! Convolutions are im2col + faer GEMM over fixed-size blocks of output
//! positions, each block single-threaded; blocks run in parallel and every
//! reduction runs in a fixed order, so the result has the same bits for any
//! rayon thread count.

use super::image::{check_pair, ordered_sum};
use crate::img::Image;
use crate::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// The weights file shipped with the crate, embedded at build time.
const EMBEDDED: &[u8] = include_bytes!("../../assets/lpips_alex.safetensors");
/// How the embedded file is named in errors.
const EMBEDDED_NAME: &str = "assets/lpips_alex.safetensors (embedded)";

/// The reference's `ScalingLayer`, applied after [0, 1] → [−1, 1]:
/// `x' = (x − SHIFT[c]) / SCALE[c]`, RGB order.
pub const SHIFT: [f32; 3] = [-0.030, -0.088, -0.188];
pub const SCALE: [f32; 3] = [0.458, 0.448, 0.450];

/// Added to each position's feature norm before dividing (as the reference).
const NORM_EPS: f32 = 1e-10;

/// Smallest image side (pixels) for which conv5 still has one position.
pub const LPIPS_MIN_SIDE: usize = 31;

/// AlexNet's five convolutions: (in, out, kernel, stride, padding).
const CONVS: [(usize, usize, usize, usize, usize); 5] = [
    (3, 64, 11, 4, 2),
    (64, 192, 5, 1, 2),
    (192, 384, 3, 1, 1),
    (384, 256, 3, 1, 1),
    (256, 256, 3, 1, 1),
];

/// im2col values per block (4 MiB of f32): a block of output positions holds
/// `max(1, COL_BUDGET / patch_len)` positions. Fixed, so the split (and the
/// GEMM shapes) never depend on the thread count.
const COL_BUDGET: usize = 1 << 20;

/// One convolution with its weights in GEMM layout.
struct Conv {
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    pad: usize,
    /// Column-major `cout × (k·k·cin)`: entry (o, (ky·k + kx)·cin + ci).
    w: Vec<f32>,
    bias: Vec<f32>,
}

/// A feature map, channels last: `data[(y·w + x)·c + ch]`.
struct Feat {
    w: usize,
    h: usize,
    c: usize,
    data: Vec<f32>,
}

/// The LPIPS network (AlexNet conv1..conv5 and the five linear heads).
pub struct Lpips {
    convs: Vec<Conv>,
    /// Per layer, one non-negative weight per channel.
    heads: Vec<Vec<f32>>,
}

impl std::fmt::Debug for Lpips {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Lpips(alex, v0.1)")
    }
}

/// LPIPS distance of two RGB images in [0, 1] with the embedded weights
/// (see [`Lpips::distance`]).
pub fn lpips(a: &Image, b: &Image) -> Result<f64> {
    Lpips::alex()?.distance(a, b)
}

impl Lpips {
    /// The network with the weights embedded in the library, parsed once.
    pub fn alex() -> Result<&'static Lpips> {
        static NET: OnceLock<Lpips> = OnceLock::new();
        if let Some(n) = NET.get() {
            return Ok(n);
        }
        let n = Self::from_safetensors(EMBEDDED, EMBEDDED_NAME)?;
        Ok(NET.get_or_init(|| n))
    }

    /// Loads a weights file in the layout `tools/lpips_convert.py` writes.
    /// Errors name `path` (missing file, not safetensors, missing or
    /// misshapen tensor, unsupported dtype, non-finite value).
    pub fn from_file(path: &Path) -> Result<Lpips> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_safetensors(&bytes, &path.display().to_string())
    }

    /// Parses safetensors bytes: tensors `conv{i}.weight` `[out, in, k, k]`,
    /// `conv{i}.bias` `[out]`, `lin{i}.weight` `[out]` for i = 1..5, f16 or
    /// f32, nothing else. `name` names the source in errors.
    pub fn from_safetensors(bytes: &[u8], name: &str) -> Result<Lpips> {
        let bad = |msg: String| Error::parse(name, None, msg);
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| bad(format!("not a valid safetensors file: {e}")))?;
        let get = |key: &str, shape: &[usize]| -> Result<Vec<f32>> {
            let t = st
                .tensor(key)
                .map_err(|_| bad(format!("missing tensor `{key}`")))?;
            if t.shape() != shape {
                return Err(bad(format!(
                    "tensor `{key}` has shape {:?}, expected {shape:?}",
                    t.shape()
                )));
            }
            let v: Vec<f32> = match t.dtype() {
                safetensors::Dtype::F16 => t
                    .data()
                    .chunks_exact(2)
                    .map(|b| f16_to_f32(u16::from_le_bytes([b[0], b[1]])))
                    .collect(),
                safetensors::Dtype::F32 => t
                    .data()
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
                d => {
                    return Err(bad(format!("tensor `{key}` is {d:?}, expected F16 or F32")));
                }
            };
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("tensor `{key}`: value {i} is not finite")));
            }
            Ok(v)
        };
        let expected = 3 * CONVS.len();
        if st.len() != expected {
            let mut names = st.names();
            names.sort_unstable();
            return Err(bad(format!(
                "{} tensors ({}), expected {expected}: conv1..5.weight/bias and lin1..5.weight",
                st.len(),
                names.join(", ")
            )));
        }
        let mut convs = Vec::with_capacity(CONVS.len());
        let mut heads = Vec::with_capacity(CONVS.len());
        for (l, &(cin, cout, k, stride, pad)) in CONVS.iter().enumerate() {
            let i = l + 1;
            let oihw = get(&format!("conv{i}.weight"), &[cout, cin, k, k])?;
            let bias = get(&format!("conv{i}.bias"), &[cout])?;
            heads.push(get(&format!("lin{i}.weight"), &[cout])?);
            // OIHW → column-major cout × (ky, kx, ci), the im2col patch order.
            let kk = k * k * cin;
            let mut w = vec![0.0f32; cout * kk];
            for o in 0..cout {
                for ci in 0..cin {
                    for ky in 0..k {
                        for kx in 0..k {
                            let col = (ky * k + kx) * cin + ci;
                            w[o + col * cout] = oihw[((o * cin + ci) * k + ky) * k + kx];
                        }
                    }
                }
            }
            convs.push(Conv {
                cin,
                cout,
                k,
                stride,
                pad,
                w,
                bias,
            });
        }
        Ok(Lpips { convs, heads })
    }

    /// LPIPS distance of two RGB images in [0, 1] (planar, same size, both
    /// sides ≥ [`LPIPS_MIN_SIDE`]); values outside [0, 1] are used as given,
    /// as the reference does. Errors on a size or channel mismatch, a too
    /// small image or a non-finite value.
    pub fn distance(&self, a: &Image, b: &Image) -> Result<f64> {
        check_pair("LPIPS input", a, b)?;
        if a.channels != 3 {
            return Err(Error::invalid(
                "LPIPS input",
                format!("{} channels, expected 3 (RGB)", a.channels),
            ));
        }
        if a.width.min(a.height) < LPIPS_MIN_SIDE {
            return Err(Error::invalid(
                "LPIPS input",
                format!(
                    "{}x{} is too small (both sides must be ≥ {LPIPS_MIN_SIDE} px)",
                    a.width, a.height
                ),
            ));
        }
        let (fa, fb) = rayon::join(|| self.features(a), || self.features(b));
        let mut total = 0.0;
        for ((x, y), w) in fa.iter().zip(&fb).zip(&self.heads) {
            total += layer_distance(x, y, w);
        }
        Ok(total)
    }

    /// The five ReLU feature maps of one image.
    fn features(&self, img: &Image) -> Vec<Feat> {
        let input = scaled_input(img);
        let mut out: Vec<Feat> = Vec::with_capacity(self.convs.len());
        for (l, conv) in self.convs.iter().enumerate() {
            let y = match l {
                0 => conv.forward(&input),
                // AlexNet max-pools conv1's and conv2's outputs.
                1 | 2 => conv.forward(&max_pool(&out[l - 1])),
                _ => conv.forward(&out[l - 1]),
            };
            out.push(y);
        }
        out
    }
}

/// Planar [0, 1] RGB → channels-last network input, `((2x − 1) − SHIFT) / SCALE`.
fn scaled_input(img: &Image) -> Feat {
    let n = img.plane_len();
    let mut data = vec![0.0f32; n * 3];
    for c in 0..3 {
        let p = img.plane(c);
        for (i, &v) in p.iter().enumerate() {
            data[i * 3 + c] = (2.0 * v - 1.0 - SHIFT[c]) / SCALE[c];
        }
    }
    Feat {
        w: img.width,
        h: img.height,
        c: 3,
        data,
    }
}

impl Conv {
    /// Convolution + bias + ReLU of a channels-last map.
    fn forward(&self, x: &Feat) -> Feat {
        debug_assert_eq!(x.c, self.cin);
        let (k, s, p) = (self.k, self.stride, self.pad);
        let ow = (x.w + 2 * p - k) / s + 1;
        let oh = (x.h + 2 * p - k) / s + 1;
        let kk = k * k * self.cin;
        let block = (COL_BUDGET / kk).max(1);
        let cout = self.cout;
        let mut out = vec![0.0f32; ow * oh * cout];
        let w = MatRef::from_column_major_slice(&self.w, cout, kk);
        out.par_chunks_mut(block * cout)
            .enumerate()
            .for_each(|(bi, dst)| {
                let p0 = bi * block;
                let np = dst.len() / cout;
                let mut col = vec![0.0f32; kk * np];
                for (j, patch) in col.chunks_exact_mut(kk).enumerate() {
                    let (oy, ox) = ((p0 + j) / ow, (p0 + j) % ow);
                    self.patch(x, oy * s, ox * s, patch);
                }
                let rhs = MatRef::from_column_major_slice(&col, kk, np);
                let mut d = MatMut::from_column_major_slice_mut(dst, cout, np);
                matmul(&mut d, Accum::Replace, w, rhs, 1.0f32, Par::Seq);
                for px in dst.chunks_exact_mut(cout) {
                    for (v, b) in px.iter_mut().zip(&self.bias) {
                        *v = (*v + b).max(0.0);
                    }
                }
            });
        Feat {
            w: ow,
            h: oh,
            c: cout,
            data: out,
        }
    }

    /// The zero-padded `k × k × cin` patch whose top-left corner is at padded
    /// coordinates (y0, x0), in (ky, kx, ci) order. `patch` arrives zeroed.
    fn patch(&self, x: &Feat, y0: usize, x0: usize, patch: &mut [f32]) {
        let (k, p, c) = (self.k, self.pad, self.cin);
        // Input columns x0 − p + kx that lie inside [0, w).
        let kx0 = p.saturating_sub(x0);
        let kx1 = (x.w + p - x0).min(k);
        if kx0 >= kx1 {
            return;
        }
        let ix0 = x0 + kx0 - p;
        let run = (kx1 - kx0) * c;
        for ky in 0..k {
            let iy = y0 + ky;
            if iy < p || iy - p >= x.h {
                continue;
            }
            let src = ((iy - p) * x.w + ix0) * c;
            let dst = (ky * k + kx0) * c;
            patch[dst..dst + run].copy_from_slice(&x.data[src..src + run]);
        }
    }
}

/// 3×3 max pool, stride 2, no padding (floor), channels last.
fn max_pool(x: &Feat) -> Feat {
    let (ow, oh, c) = ((x.w - 3) / 2 + 1, (x.h - 3) / 2 + 1, x.c);
    let mut data = vec![f32::NEG_INFINITY; ow * oh * c];
    data.par_chunks_mut(ow * c)
        .enumerate()
        .for_each(|(oy, row)| {
            for (ox, out) in row.chunks_exact_mut(c).enumerate() {
                for dy in 0..3 {
                    for dx in 0..3 {
                        let i = ((2 * oy + dy) * x.w + 2 * ox + dx) * c;
                        for (o, &v) in out.iter_mut().zip(&x.data[i..i + c]) {
                            *o = o.max(v);
                        }
                    }
                }
            }
        });
    Feat {
        w: ow,
        h: oh,
        c,
        data,
    }
}

/// Mean over positions of `Σ_c w_c (a_c/‖a‖ − b_c/‖b‖)²` (norms over channels).
fn layer_distance(a: &Feat, b: &Feat, w: &[f32]) -> f64 {
    let c = a.c;
    let n = a.w * a.h;
    let sum = ordered_sum(n, |i| {
        let (x, y) = (&a.data[i * c..(i + 1) * c], &b.data[i * c..(i + 1) * c]);
        let nx = x.iter().map(|v| v * v).sum::<f32>().sqrt() + NORM_EPS;
        let ny = y.iter().map(|v| v * v).sum::<f32>().sqrt() + NORM_EPS;
        let mut d = 0.0f32;
        for ((&u, &v), &wc) in x.iter().zip(y).zip(w) {
            let e = u / nx - v / ny;
            d += wc * e * e;
        }
        d as f64
    });
    sum / n as f64
}

/// IEEE 754 binary16 → f32 (exact: every f16 is an f32).
fn f16_to_f32(h: u16) -> f32 {
    let sign = ((h as u32) & 0x8000) << 16;
    let exp = ((h >> 10) & 0x1f) as u32;
    let man = (h & 0x3ff) as u32;
    match exp {
        // Zero and subnormals: man · 2⁻²⁴.
        0 => {
            let v = man as f32 * (1.0 / 16_777_216.0);
            if sign != 0 { -v } else { v }
        }
        0x1f => f32::from_bits(sign | 0x7f80_0000 | (man << 13)),
        _ => f32::from_bits(sign | ((exp + 112) << 23) | (man << 13)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f16_conversion_is_exact_for_every_pattern() {
        for h in 0..=u16::MAX {
            let v = f16_to_f32(h);
            let s = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
            let (e, m) = (((h >> 10) & 0x1f) as i32, (h & 0x3ff) as f64);
            if e == 0x1f {
                assert!(
                    if m == 0.0 {
                        v.is_infinite()
                    } else {
                        v.is_nan()
                    },
                    "{h:#x}"
                );
                continue;
            }
            let want = if e == 0 {
                s * m * 2f64.powi(-24)
            } else {
                s * (1.0 + m / 1024.0) * 2f64.powi(e - 15)
            };
            assert_eq!(v as f64, want, "{h:#x}");
            assert_eq!(v.is_sign_negative(), s < 0.0, "{h:#x}");
        }
    }

    #[test]
    fn patch_matches_direct_indexing() {
        // A 7×5 map with 2 channels; 3×3 kernel, padding 1, stride 2.
        let x = Feat {
            w: 7,
            h: 5,
            c: 2,
            data: (0..70).map(|v| v as f32 + 1.0).collect(),
        };
        let conv = Conv {
            cin: 2,
            cout: 1,
            k: 3,
            stride: 2,
            pad: 1,
            w: vec![],
            bias: vec![],
        };
        for (y0, x0) in [(0, 0), (0, 6), (4, 2), (4, 6), (2, 3)] {
            let mut got = vec![0.0; 18];
            conv.patch(&x, y0, x0, &mut got);
            for ky in 0..3 {
                for kx in 0..3 {
                    for ci in 0..2 {
                        let (iy, ix) = (y0 as i64 + ky as i64 - 1, x0 as i64 + kx as i64 - 1);
                        let want = if (0..5).contains(&iy) && (0..7).contains(&ix) {
                            x.data[((iy * 7 + ix) * 2) as usize + ci]
                        } else {
                            0.0
                        };
                        assert_eq!(got[(ky * 3 + kx) * 2 + ci], want, "{y0} {x0} {ky} {kx}");
                    }
                }
            }
        }
    }
}
