//! SCEA: surface-coupled edge alignment (paper §III-C.2, docs/CONVENTIONS.md §4).
//!
//! Building blocks on single planes (row-major `w×h` slices):
//! - [`sobel`]: 3×3 Sobel responses with **replicate** padding (the value at
//!   the nearest border pixel is used outside the image), unnormalised kernels
//!   `Gx = [-1 0 1; -2 0 2; -1 0 1]` (x to the right) and `Gy = Gxᵀ` (y down),
//!   applied as correlation (like `F.conv2d`).
//! - [`sobel_adjoint`]: the exact adjoint, which turns `∂L/∂Gx`, `∂L/∂Gy`
//!   into `∂L/∂I`.
//! - [`channel_max_edges`]: `E_S`, the per-pixel maximum over channels of
//!   `E = sqrt(Gx² + Gy² + ε)`, with the arg-max channel (lowest index on ties)
//!   that carries its subgradient.
//!
//! The loss itself, `L_edge = mean(E_S · max(0, τ_d − Ê_D))`, is assembled in
//! [`super::semantic`].

use crate::img::Image;
use rayon::prelude::*;

/// Sobel responses `(Gx, Gy)` of a `w×h` plane, replicate padding.
pub fn sobel(src: &[f32], w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
    let (mut gx, mut gy) = (Vec::new(), Vec::new());
    sobel_into(src, w, h, &mut gx, &mut gy);
    (gx, gy)
}

/// [`sobel`] into caller-owned buffers (resized to `w·h`, overwritten).
pub fn sobel_into(src: &[f32], w: usize, h: usize, gx: &mut Vec<f32>, gy: &mut Vec<f32>) {
    gx.resize(w * h, 0.0);
    gy.resize(w * h, 0.0);
    if w == 0 || h == 0 {
        return;
    }
    gx.par_chunks_mut(w)
        .zip(gy.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (rx, ry))| sobel_row(src, w, h, y, rx, ry));
}

/// Sobel responses of row `y` of `src` into `rx`, `ry` (length `w`).
#[inline]
fn sobel_row(src: &[f32], w: usize, h: usize, y: usize, rx: &mut [f32], ry: &mut [f32]) {
    let row = |yy: usize| &src[yy * w..(yy + 1) * w];
    let (r0, r1, r2) = (row(y.saturating_sub(1)), row(y), row((y + 1).min(h - 1)));
    let at = |x: usize, xl: usize, xr: usize| {
        (
            (r0[xr] - r0[xl]) + 2.0 * (r1[xr] - r1[xl]) + (r2[xr] - r2[xl]),
            (r2[xl] + 2.0 * r2[x] + r2[xr]) - (r0[xl] + 2.0 * r0[x] + r0[xr]),
        )
    };
    // Interior without clamping (windows keep it free of bounds checks and
    // vectorisable), then the two border columns.
    if w >= 3 {
        let it = (r0.windows(3).zip(r1.windows(3)).zip(r2.windows(3)))
            .zip(rx[1..w - 1].iter_mut().zip(ry[1..w - 1].iter_mut()));
        for (((a, b), c), (ox, oy)) in it {
            *ox = (a[2] - a[0]) + 2.0 * (b[2] - b[0]) + (c[2] - c[0]);
            *oy = (c[0] + 2.0 * c[1] + c[2]) - (a[0] + 2.0 * a[1] + a[2]);
        }
    }
    for x in [0, w - 1] {
        (rx[x], ry[x]) = at(x, x.saturating_sub(1), (x + 1).min(w - 1));
    }
}

const KX: [[f32; 3]; 3] = [[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]];
const KY: [[f32; 3]; 3] = [[-1.0, -2.0, -1.0], [0.0, 0.0, 0.0], [1.0, 2.0, 1.0]];

/// Adds the adjoint of [`sobel`] at the listed pixels into `out`:
/// for each `(p, ∂L/∂Gx(p), ∂L/∂Gy(p))`, every tap `(dx, dy)` adds
/// `KX·gx + KY·gy` to the (replicate-clamped) pixel it read. Pixels are
/// processed in the order given, so the result is deterministic; the cost
/// is 9 updates per listed pixel, independent of how many are zero.
pub fn sobel_adjoint_scatter(
    points: impl IntoIterator<Item = (usize, f32, f32)>,
    w: usize,
    h: usize,
    out: &mut [f32],
) {
    for (p, gx, gy) in points {
        scatter_taps(p, gx, gy, w, h, 0, out);
    }
}

/// The taps of one point of [`sobel_adjoint_scatter`] that land in the rows
/// `out` holds, which start at row `y0` (taps elsewhere are skipped; the
/// kept ones are added in the same order as for a full image).
#[inline]
fn scatter_taps(p: usize, gx: f32, gy: f32, w: usize, h: usize, y0: usize, out: &mut [f32]) {
    let (x, y) = (p % w, p / w);
    let xs = [x.saturating_sub(1), x, (x + 1).min(w - 1)];
    let ys = [y.saturating_sub(1), y, (y + 1).min(h - 1)];
    let rows = out.len() / w;
    for (j, &yy) in ys.iter().enumerate() {
        if yy < y0 || yy >= y0 + rows {
            continue;
        }
        for (i, &xx) in xs.iter().enumerate() {
            out[(yy - y0) * w + xx] += KX[j][i] * gx + KY[j][i] * gy;
        }
    }
}

/// `∂L/∂I` from dense `∂L/∂Gx` and `∂L/∂Gy` (the adjoint of [`sobel`]).
pub fn sobel_adjoint(gx: &[f32], gy: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; w * h];
    if w > 0 && h > 0 {
        sobel_adjoint_scatter((0..w * h).map(|p| (p, gx[p], gy[p])), w, h, &mut out);
    }
    out
}

/// Sobel responses of one pixel (same arithmetic as [`sobel_row`]).
#[inline]
fn sobel_at(src: &[f32], w: usize, h: usize, x: usize, y: usize) -> (f32, f32) {
    let row = |yy: usize| &src[yy * w..(yy + 1) * w];
    let (r0, r1, r2) = (row(y.saturating_sub(1)), row(y), row((y + 1).min(h - 1)));
    let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
    (
        (r0[xr] - r0[xl]) + 2.0 * (r1[xr] - r1[xl]) + (r2[xr] - r2[xl]),
        (r2[xl] + 2.0 * r2[x] + r2[xr]) - (r0[xl] + 2.0 * r0[x] + r0[xr]),
    )
}

/// Sobel magnitude `E = sqrt(Gx² + Gy² + ε)`. ε > 0 keeps `E` differentiable
/// where the image is flat: there `∂E/∂Gx = Gx/E = 0`.
#[inline]
pub fn magnitude(gx: f32, gy: f32, eps: f32) -> f32 {
    (gx * gx + gy * gy + eps).sqrt()
}

/// Result of [`channel_max_edges`]; every field is a `w×h` plane.
#[derive(Clone, Debug, Default)]
pub struct ChannelMaxEdges {
    /// `E_S(p) = max_c E(I_c)(p)`; 0 for an image with no channels.
    pub magnitude: Vec<f32>,
    /// The arg-max channel (lowest index on ties).
    pub channel: Vec<u32>,
    /// `Gx` of the arg-max channel.
    pub gx: Vec<f32>,
    /// `Gy` of the arg-max channel.
    pub gy: Vec<f32>,
}

/// Per-pixel max over channels of the Sobel magnitude of each channel.
/// Channels are scanned in index order and only a strictly larger value
/// replaces the best, so ties go to the lowest channel index.
pub fn channel_max_edges(img: &Image, eps: f32) -> ChannelMaxEdges {
    let mut out = ChannelMaxEdges::default();
    channel_max_edges_into(img, eps, &mut out);
    out
}

/// [`channel_max_edges`] into a caller-owned result (planes resized to
/// `w·h` and overwritten), so repeated calls reuse its buffers.
pub fn channel_max_edges_into(img: &Image, eps: f32, out: &mut ChannelMaxEdges) {
    let (w, h, n) = (img.width, img.height, img.plane_len());
    out.magnitude.resize(n, 0.0);
    out.channel.resize(n, 0);
    out.gx.resize(n, 0.0);
    out.gy.resize(n, 0.0);
    if n == 0 || img.channels == 0 {
        out.magnitude.fill(0.0);
        out.channel.fill(0);
        out.gx.fill(0.0);
        out.gy.fill(0.0);
        return;
    }
    out.magnitude
        .par_chunks_mut(w)
        .zip(out.channel.par_chunks_mut(w))
        .zip(out.gx.par_chunks_mut(w))
        .zip(out.gy.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (((rm, rc), rx), ry))| {
            // Compare q = Gx² + Gy² + ε (sqrt is monotone); only a strictly
            // larger q replaces the best, so ties go to the lowest channel.
            let mut tx = vec![0.0f32; w];
            let mut ty = vec![0.0f32; w];
            rm.fill(f32::NEG_INFINITY);
            for c in 0..img.channels {
                sobel_row(img.plane(c), w, h, y, &mut tx, &mut ty);
                let cc = c as u32;
                let it = rm.iter_mut().zip(rc.iter_mut()).zip(&tx).zip(&ty);
                for (((m, k), &gx), &gy) in it {
                    let q = gx * gx + gy * gy + eps;
                    let better = q > *m;
                    *m = if better { q } else { *m };
                    *k = if better { cc } else { *k };
                }
            }
            // Responses of the winning channel, recomputed once per pixel.
            for x in 0..w {
                let plane = img.plane(rc[x] as usize);
                let (gx, gy) = sobel_at(plane, w, h, x, y);
                (rx[x], ry[x]) = (gx, gy);
                rm[x] = rm[x].sqrt();
            }
        });
}

/// Normaliser floor of `Ê_D = E_D / (max E_D + 1e-8)` (paper's ε).
pub const EDGE_NORM_EPS: f32 = 1e-8;

/// Work planes of [`edge_term`], reused across calls; after a call they
/// hold that call's `E_S` (with arg-max channel and responses), `Ê_D` and
/// hinge `max(0, τ_d − Ê_D)`.
#[derive(Default)]
pub(crate) struct EdgeScratch {
    pub sem: ChannelMaxEdges,
    pub ehat: Vec<f32>,
    hinge: Vec<f32>,
    dgx: Vec<f32>,
    dgy: Vec<f32>,
    ed: Vec<f32>,
}

/// Output of [`edge_term`] (the planes stay in its [`EdgeScratch`]).
pub(crate) struct EdgeTerm {
    /// `L_edge = (1/N) Σ_p E_S(p)·max(0, τ_d − Ê_D(p))` over all `N` pixels.
    pub value: f64,
    /// `scale/N`, the factor of [`EdgeScratch::source_grad_row`].
    pub coef: f32,
    /// `scale·∂L_edge/∂D` through `Ê_D`, when asked for (otherwise `Ê_D` is
    /// a constant: stop-gradient).
    pub grad_depth: Option<Vec<f32>>,
}

/// SCEA on a semantic `source` (probabilities or logits, C planes) and the
/// rendered `depth` (1 plane, m). `eps` is the ε of the Sobel magnitude.
/// Subgradients: the max over channels goes to the arg-max channel, the max
/// over pixels in `Ê_D` to the first arg-max pixel, the hinge is 0 at
/// `τ_d = Ê_D`. The source gradient is formed row by row afterwards by
/// [`EdgeScratch::source_grad_row`].
pub(crate) fn edge_term(
    source: &Image,
    depth: &Image,
    tau: f32,
    eps: f32,
    scale: f32,
    depth_grad: bool,
    sc: &mut EdgeScratch,
) -> EdgeTerm {
    let (w, h, n) = (depth.width, depth.height, depth.plane_len());
    sobel_into(&depth.data, w, h, &mut sc.dgx, &mut sc.dgy);
    sc.ed.clear();
    sc.ed.extend(
        sc.dgx
            .iter()
            .zip(&sc.dgy)
            .map(|(&a, &b)| magnitude(a, b, eps)),
    );
    let ed = &sc.ed;
    // First pixel holding the maximum (strict comparison, row-major order).
    let (mut arg, mut emax) = (0usize, 0.0f32);
    for (p, &e) in ed.iter().enumerate() {
        if e > emax || p == 0 {
            (arg, emax) = (p, e);
        }
    }
    let den = emax + EDGE_NORM_EPS;
    sc.ehat.clear();
    sc.ehat.extend(ed.iter().map(|&e| e / den));
    sc.hinge.clear();
    sc.hinge.extend(sc.ehat.iter().map(|&e| (tau - e).max(0.0)));
    channel_max_edges_into(source, eps, &mut sc.sem);
    let (sem, hinge, ehat) = (&sc.sem, &sc.hinge, &sc.ehat);
    let row_sums: Vec<f64> = (0..h)
        .into_par_iter()
        .map(|y| {
            (y * w..(y + 1) * w)
                .map(|p| sem.magnitude[p] as f64 * hinge[p] as f64)
                .sum::<f64>()
        })
        .collect();
    let value = if n == 0 {
        0.0
    } else {
        row_sums.iter().sum::<f64>() / n as f64
    };
    let coef = if n == 0 {
        0.0
    } else {
        (scale as f64 / n as f64) as f32
    };
    let grad_depth = (depth_grad && n > 0).then(|| {
        let (dgx, dgy) = (&sc.dgx, &sc.dgy);
        // ∂/∂Ê_D(p) = −coef·E_S(p) where the hinge is open.
        let g_hat: Vec<f32> = (0..n)
            .map(|p| {
                if tau - ehat[p] > 0.0 {
                    -coef * sem.magnitude[p]
                } else {
                    0.0
                }
            })
            .collect();
        // Ê_D(p) = E_D(p)/den with den = E_D(arg) + ε.
        let mut g_e: Vec<f32> = g_hat.iter().map(|&g| g / den).collect();
        let through_max: f64 = g_hat
            .iter()
            .zip(ed)
            .map(|(&g, &e)| g as f64 * e as f64)
            .sum::<f64>()
            / (den as f64 * den as f64);
        g_e[arg] -= through_max as f32;
        let gx: Vec<f32> = (0..n).map(|p| g_e[p] * dgx[p] / ed[p]).collect();
        let gy: Vec<f32> = (0..n).map(|p| g_e[p] * dgy[p] / ed[p]).collect();
        sobel_adjoint(&gx, &gy, w, h)
    });
    EdgeTerm {
        value,
        coef,
        grad_depth,
    }
}

impl EdgeScratch {
    /// Row `y` of `coef·∂L_edge/∂source` (C planes of a `w×h` source), added
    /// into `out` (C runs of `w`, zeroed by the caller). Only a pixel's
    /// arg-max channel gets a gradient, so the row gathers from the open-hinge
    /// pixels of rows `y−1..=y+1`, in pixel order, the taps that land on it:
    /// the same additions in the same order as scattering the whole image.
    pub fn source_grad_row(&self, coef: f32, w: usize, h: usize, y: usize, out: &mut [Vec<f32>]) {
        if out.is_empty() {
            return;
        }
        let sem = &self.sem;
        for p in y.saturating_sub(1) * w..(y + 1).min(h - 1) * w + w {
            if self.hinge[p] > 0.0 {
                let k = coef * self.hinge[p] / sem.magnitude[p];
                let row = &mut out[sem.channel[p] as usize];
                scatter_taps(p, k * sem.gx[p], k * sem.gy[p], w, h, y, row);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `<A x, g> == <x, Aᵀ g>` on an odd-sized image, borders included.
    #[test]
    fn sobel_adjoint_is_the_transpose() {
        let (w, h) = (5, 4);
        let x: Vec<f32> = (0..w * h).map(|i| ((i * 37 % 11) as f32) * 0.1).collect();
        let gx: Vec<f32> = (0..w * h).map(|i| ((i * 13 % 7) as f32) - 3.0).collect();
        let gy: Vec<f32> = (0..w * h).map(|i| ((i * 29 % 5) as f32) - 2.0).collect();
        let (ax, ay) = sobel(&x, w, h);
        let lhs: f64 = (0..w * h)
            .map(|i| (ax[i] * gx[i] + ay[i] * gy[i]) as f64)
            .sum();
        let at = sobel_adjoint(&gx, &gy, w, h);
        let rhs: f64 = (0..w * h).map(|i| (x[i] * at[i]) as f64).sum();
        assert!(
            (lhs - rhs).abs() < 1e-4 * lhs.abs().max(1.0),
            "{lhs} vs {rhs}"
        );
    }

    #[test]
    fn sobel_of_a_ramp_is_eight_times_the_slope() {
        let (w, h) = (6, 5);
        let x: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 * 0.5).collect();
        let (gx, gy) = sobel(&x, w, h);
        // Interior columns: (x+1) − (x−1) = 2·0.5, times 1+2+1.
        assert_eq!(gx[2 * w + 2], 4.0);
        // Replicate padding halves the difference at the border.
        assert_eq!(gx[2 * w], 2.0);
        assert!(gy.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn single_pixel_image() {
        let (gx, gy) = sobel(&[3.0], 1, 1);
        assert_eq!((gx[0], gy[0]), (0.0, 0.0));
        // Every tap clamps onto the one pixel: the adjoint of Gx is Σ taps = 0.
        assert_eq!(sobel_adjoint(&[1.0], &[1.0], 1, 1), vec![0.0]);
    }
}
