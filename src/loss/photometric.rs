//! Photometric and depth terms: masked L1 and SSIM (docs/CONVENTIONS.md §4).
//!
//! Both work on any planar [`Image`] (colour in [0, 1], depth in metres, ...)
//! and return the value together with `∂value/∂pred`, an image of the same
//! shape. Per-pixel work is f32 and parallel over rows; every reduction is a
//! per-row f64 sum followed by a sequential sum over rows, so the result has
//! the same bits for any rayon thread count.

use crate::img::Image;
use crate::{Error, Result};
use rayon::prelude::*;

/// How a masked L1 is reduced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduction {
    /// Sum over masked pixels and channels (tracking).
    Sum,
    /// Sum divided by (masked pixels × channels) (mapping); 0 if the mask is empty.
    Mean,
}

/// SSIM window half-width: the window is `2·SSIM_RADIUS + 1 = 11` pixels wide.
pub const SSIM_RADIUS: usize = 5;
/// Standard deviation of the SSIM Gaussian window, in pixels.
pub const SSIM_SIGMA: f32 = 1.5;
/// SSIM stabiliser `C1 = (0.01·L)²` with dynamic range `L = 1`.
pub const SSIM_C1: f32 = 0.01 * 0.01;
/// SSIM stabiliser `C2 = (0.03·L)²` with dynamic range `L = 1`.
pub const SSIM_C2: f32 = 0.03 * 0.03;

fn check_pair(pred: &Image, target: &Image) -> Result<()> {
    target.check_shape(
        "target image (vs prediction)",
        pred.width,
        pred.height,
        pred.channels,
    )?;
    pred.check_finite("predicted image")?;
    target.check_finite("target image")
}

/// `Σ |pred - target|` over pixels where `mask` (row-major, `width*height`,
/// `None` = all) is true, reduced by `reduction`. Returns the value and
/// `∂value/∂pred` (sign subgradient, 0 where pred == target or masked out).
pub fn l1(
    pred: &Image,
    target: &Image,
    mask: Option<&[bool]>,
    reduction: Reduction,
) -> Result<(f64, Image)> {
    let mut grad = Image::default();
    let value = l1_into(pred, target, mask, reduction, &mut grad)?;
    Ok((value, grad))
}

/// [`l1`] writing the gradient into `grad`, a caller-owned image that is
/// reshaped to `pred`'s shape and overwritten (no fresh allocation when
/// its buffer is large enough).
pub fn l1_into(
    pred: &Image,
    target: &Image,
    mask: Option<&[bool]>,
    reduction: Reduction,
    grad: &mut Image,
) -> Result<f64> {
    check_pair(pred, target)?;
    let (w, h, n) = (pred.width, pred.height, pred.plane_len());
    if let Some(m) = mask
        && m.len() != n
    {
        return Err(Error::invalid(
            "L1 mask",
            format!("{} values given for a {w}x{h} image", m.len()),
        ));
    }
    let count = mask.map_or(n, |m| m.iter().filter(|&&b| b).count());
    let denom = (count * pred.channels) as f64;
    // Gradient scale: 1 for sums, 1/(pixels·channels) for means (as f32, the
    // precision of the gradient image).
    let scale = match reduction {
        Reduction::Sum => 1.0f32,
        Reduction::Mean if count == 0 => 0.0,
        Reduction::Mean => (1.0 / denom) as f32,
    };
    reshape(grad, pred);
    if n == 0 || pred.channels == 0 {
        return Ok(0.0);
    }
    // One task per (channel, row); chunk i is channel i / h, row i % h.
    let row_sums: Vec<f64> = grad
        .data
        .par_chunks_mut(w)
        .enumerate()
        .map(|(i, g)| {
            let off = i * w;
            let (p, t) = (&pred.data[off..off + w], &target.data[off..off + w]);
            let mrow = mask.map(|m| &m[(i % h) * w..(i % h + 1) * w]);
            let mut s = 0.0f64;
            for x in 0..w {
                if mrow.is_some_and(|m| !m[x]) {
                    g[x] = 0.0;
                    continue;
                }
                let d = p[x] - t[x];
                s += d.abs() as f64;
                g[x] = if d > 0.0 {
                    scale
                } else if d < 0.0 {
                    -scale
                } else {
                    0.0
                };
            }
            s
        })
        .collect();
    let sum: f64 = row_sums.iter().sum();
    let value = match reduction {
        Reduction::Sum => sum,
        Reduction::Mean if count == 0 => 0.0,
        Reduction::Mean => sum / denom,
    };
    Ok(value)
}

/// Gives `img` the shape of `like`, keeping its buffer (contents stale:
/// callers overwrite every value).
fn reshape(img: &mut Image, like: &Image) {
    (img.width, img.height, img.channels) = (like.width, like.height, like.channels);
    img.data.resize(like.data.len(), 0.0);
}

/// The normalised 1D SSIM window: `g[i] ∝ exp(-(i-5)²/(2·1.5²))`, `Σ g = 1`
/// (the 2D window is the outer product `g gᵀ`, as in 3DGS `create_window`).
pub fn ssim_window() -> [f32; 2 * SSIM_RADIUS + 1] {
    let mut g = [0.0f64; 2 * SSIM_RADIUS + 1];
    let s2 = 2.0 * (SSIM_SIGMA as f64).powi(2);
    for (i, v) in g.iter_mut().enumerate() {
        let d = i as f64 - SSIM_RADIUS as f64;
        *v = (-d * d / s2).exp();
    }
    let total: f64 = g.iter().sum();
    g.map(|v| (v / total) as f32)
}

/// "Same"-size separable Gaussian filter with zero padding (the 3DGS
/// `F.conv2d(padding=5)`). The window is symmetric, so this operator is its
/// own adjoint, which the SSIM backward relies on.
/// `tmp` and `dst` are caller-owned `w·h` buffers (reused across calls to
/// avoid page-faulting fresh allocations); both are overwritten.
/// `ssim_window` is exactly symmetric (computed from `(i − 5)²`).
fn blur_into(
    src: &[f32],
    w: usize,
    h: usize,
    g: &[f32; 2 * SSIM_RADIUS + 1],
    tmp: &mut [f32],
    dst: &mut [f32],
) {
    let r = SSIM_RADIUS;
    // The window is symmetric, g[r−o] = g[r+o]: each pass adds pairs
    // g[r−o]·(in[i−o] + in[i+o]), 6 multiplies per output instead of 11.
    // Horizontal pass on a zero-padded copy of the row (zero padding).
    tmp.par_chunks_mut(w)
        .zip(src.par_chunks(w))
        .for_each(|(out, row)| {
            let mut pad = vec![0.0f32; w + 2 * r];
            pad[r..r + w].copy_from_slice(row);
            for (a, &b) in out.iter_mut().zip(&pad[r..r + w]) {
                *a = g[r] * b;
            }
            for o in 1..=r {
                let (lo, hi) = (&pad[r - o..r - o + w], &pad[r + o..r + o + w]);
                for ((a, &u), &v) in out.iter_mut().zip(lo).zip(hi) {
                    *a += g[r - o] * (u + v);
                }
            }
        });
    let tmp = &*tmp;
    let row = |y: usize| &tmp[y * w..(y + 1) * w];
    // Vertical pass: rows outside the image are zero, so a pair with one
    // missing row adds only the other.
    dst.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        for (a, &b) in out.iter_mut().zip(row(y)) {
            *a = g[r] * b;
        }
        for o in 1..=r {
            let gk = g[r - o];
            match (y.checked_sub(o), (y + o < h).then_some(y + o)) {
                (Some(lo), Some(hi)) => {
                    for ((a, &u), &v) in out.iter_mut().zip(row(lo)).zip(row(hi)) {
                        *a += gk * (u + v);
                    }
                }
                (Some(one), None) | (None, Some(one)) => {
                    for (a, &u) in out.iter_mut().zip(row(one)) {
                        *a += gk * u;
                    }
                }
                (None, None) => {}
            }
        }
    });
}

/// Mean SSIM over all channels and pixels (11×11 Gaussian window, σ = 1.5,
/// zero padding, C1 = 0.01², C2 = 0.03²), and `∂ssim/∂pred`.
///
/// With `μ`, `σ²`, `σ_xy` the windowed moments of `x = pred`, `y = target`,
/// `S = (2μxμy + C1)(2σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2))`.
/// The gradient is exact for the f32 forward: with `a = ∂S/∂μx`,
/// `b = ∂S/∂E[x²]`, `c = ∂S/∂E[xy]` per pixel,
/// `∂ssim/∂x = (G*a + 2x·(G*b) + y·(G*c)) / (pixels·channels)`.
/// The mapping loss uses `1 - ssim`, i.e. the negated gradient.
pub fn ssim(pred: &Image, target: &Image) -> Result<(f64, Image)> {
    let mut grad = Image::default();
    let value = ssim_with(pred, target, &mut SsimScratch::default(), &mut grad)?;
    Ok((value, grad))
}

/// Work planes of [`ssim_with`], owned by the caller and reused across
/// calls (a call then allocates and page-faults nothing).
#[derive(Default)]
pub struct SsimScratch {
    bufs: Vec<Vec<f32>>,
}

/// [`ssim`] with caller-owned work planes; the gradient goes into `grad`,
/// reshaped to `pred`'s shape and overwritten.
pub fn ssim_with(
    pred: &Image,
    target: &Image,
    scratch: &mut SsimScratch,
    grad: &mut Image,
) -> Result<f64> {
    check_pair(pred, target)?;
    let (w, h, n) = (pred.width, pred.height, pred.plane_len());
    if n == 0 || pred.channels == 0 {
        return Err(Error::invalid(
            "SSIM input",
            format!(
                "SSIM of an empty {w}x{h}x{} image is undefined",
                pred.channels
            ),
        ));
    }
    let g = ssim_window();
    let scale = (1.0 / (n * pred.channels) as f64) as f32;
    reshape(grad, pred);
    let mut total = 0.0f64;
    // Work planes, shared by all channels; every one is overwritten before
    // it is read.
    let bufs = &mut scratch.bufs;
    bufs.resize_with(12, Vec::new);
    bufs.iter_mut().for_each(|b| b.resize(n, 0.0));
    let [tmp, xx, yy, xy, mx, my, exx, eyy, exy, da, db, dc] = &mut bufs[..] else {
        unreachable!("12 buffers sized above")
    };
    for c in 0..pred.channels {
        let (x, y) = (pred.plane(c), target.plane(c));
        for i in 0..n {
            (xx[i], yy[i], xy[i]) = (x[i] * x[i], y[i] * y[i], x[i] * y[i]);
        }
        blur_into(x, w, h, &g, tmp, mx);
        blur_into(y, w, h, &g, tmp, my);
        blur_into(xx, w, h, &g, tmp, exx);
        blur_into(yy, w, h, &g, tmp, eyy);
        blur_into(xy, w, h, &g, tmp, exy);
        let (mx, my, exx, eyy, exy) = (&*mx, &*my, &*exx, &*eyy, &*exy);
        let row_sums: Vec<f64> = da
            .par_chunks_mut(w)
            .zip(db.par_chunks_mut(w))
            .zip(dc.par_chunks_mut(w))
            .enumerate()
            .map(|(row, ((ra, rb), rc))| {
                let mut s = 0.0f64;
                for i in 0..w {
                    let p = row * w + i;
                    let (mux, muy) = (mx[p], my[p]);
                    let sxx = exx[p] - mux * mux;
                    let syy = eyy[p] - muy * muy;
                    let sxy = exy[p] - mux * muy;
                    let a1 = 2.0 * mux * muy + SSIM_C1;
                    let a2 = 2.0 * sxy + SSIM_C2;
                    let b1 = mux * mux + muy * muy + SSIM_C1;
                    let b2 = sxx + syy + SSIM_C2;
                    let inv = 1.0 / (b1 * b2);
                    let sv = a1 * a2 * inv;
                    s += sv as f64;
                    // Partials of S wrt (μx, σx², σxy) ...
                    let d_mu = 2.0 * muy * a2 * inv - sv * 2.0 * mux / b1;
                    let d_sxx = -sv / b2;
                    let d_sxy = 2.0 * a1 * inv;
                    // ... turned into partials wrt (μx, E[x²], E[xy]):
                    // σx² = E[x²] − μx², σxy = E[xy] − μxμy.
                    ra[i] = (d_mu - 2.0 * mux * d_sxx - muy * d_sxy) * scale;
                    rb[i] = d_sxx * scale;
                    rc[i] = d_sxy * scale;
                }
                s
            })
            .collect();
        total += row_sums.iter().sum::<f64>();
        // The product planes are free now: reuse them for the blurred partials.
        let (ga, gb, gc) = (&mut *xx, &mut *yy, &mut *xy);
        blur_into(da, w, h, &g, tmp, ga);
        blur_into(db, w, h, &g, tmp, gb);
        blur_into(dc, w, h, &g, tmp, gc);
        let (ga, gb, gc) = (&*ga, &*gb, &*gc);
        grad.plane_mut(c)
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(row, out)| {
                for (i, o) in out.iter_mut().enumerate() {
                    let p = row * w + i;
                    *o = ga[p] + 2.0 * x[p] * gb[p] + y[p] * gc[p];
                }
            });
    }
    Ok(total / (n * pred.channels) as f64)
}
