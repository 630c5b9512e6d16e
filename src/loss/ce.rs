//! Per-pixel softmax cross entropy on planar logits, its weighted mean and
//! gradient, and the softmax backward used when SCEA reads probabilities.
//!
//! Logits are planar (`C` planes), so the kernels work one image row at a
//! time over all channels: each channel's row is a contiguous run of `w`
//! values, which keeps the inner loops vectorisable. Rows are independent;
//! sums are per-row f64 values combined in row order.

use crate::img::{Image, LabelMap};
use rayon::prelude::*;

/// Splits planar data into, per row `y`, the `C` mutable row slices
/// `[plane c][row y]`, so that a row task can write every channel.
pub(crate) fn rows_by_channel(data: &mut [f32], w: usize, h: usize) -> Vec<Vec<&mut [f32]>> {
    let mut rows: Vec<Vec<&mut [f32]>> = (0..h).map(|_| Vec::new()).collect();
    if w == 0 || h == 0 {
        return rows;
    }
    for plane in data.chunks_mut(w * h) {
        for (y, row) in plane.chunks_mut(w).enumerate() {
            rows[y].push(row);
        }
    }
    rows
}

/// Output of [`fidelity`].
pub(crate) struct Fidelity {
    /// `CE_p` per pixel (0 where unlabelled).
    pub ce: Vec<f32>,
    /// `Σ_p w_p·CE_p` over labelled pixels (f64, rows in order).
    pub sum_wce: f64,
    /// `softmax(logits)` when asked for.
    pub probs: Option<Image>,
}

/// Cross entropy of `softmax(logits)` against `labels` per labelled pixel
/// (label 0 = unlabelled is excluded; labels must be < C, checked by the
/// caller). With `weight = None` every `w_p = 1` (bit-identical to weights
/// of exactly 1). When `grad` is given it receives
/// `∂/∂logits [(1/n_lab) Σ_p w_p CE_p] = (w_p/n_lab)(softmax − onehot)`,
/// and 0 at unlabelled pixels (or everywhere if `n_lab == 0`).
pub(crate) fn fidelity(
    logits: &Image,
    labels: &LabelMap,
    weight: Option<&[f32]>,
    n_lab: usize,
    grad: Option<&mut Image>,
    want_probs: bool,
) -> Fidelity {
    let (w, h, c, n) = (
        logits.width,
        logits.height,
        logits.channels,
        logits.plane_len(),
    );
    let mut ce = vec![0.0f32; n];
    let mut probs = want_probs.then(|| Image::zeros(w, h, c));
    if n == 0 || c == 0 {
        return Fidelity {
            ce,
            sum_wce: 0.0,
            probs,
        };
    }
    let inv_n = if n_lab == 0 {
        0.0
    } else {
        (1.0 / n_lab as f64) as f32
    };
    let mut grad_rows: Vec<Option<Vec<&mut [f32]>>> = match grad {
        Some(g) => rows_by_channel(&mut g.data, w, h)
            .into_iter()
            .map(Some)
            .collect(),
        None => (0..h).map(|_| None).collect(),
    };
    let mut prob_rows: Vec<Option<Vec<&mut [f32]>>> = match probs.as_mut() {
        Some(p) => rows_by_channel(&mut p.data, w, h)
            .into_iter()
            .map(Some)
            .collect(),
        None => (0..h).map(|_| None).collect(),
    };
    let row_sums: Vec<f64> = ce
        .par_chunks_mut(w)
        .zip(grad_rows.par_iter_mut())
        .zip(prob_rows.par_iter_mut())
        .enumerate()
        .map(|(y, ((ce_row, g_row), p_row))| {
            let lab = &labels.data[y * w..(y + 1) * w];
            let srow = |k: usize| &logits.data[k * n + y * w..k * n + (y + 1) * w];
            let mut mx = vec![f32::NEG_INFINITY; w];
            for k in 0..c {
                for (m, &s) in mx.iter_mut().zip(srow(k)) {
                    *m = m.max(s);
                }
            }
            // Σ exp(s − max); the exponentials are kept in the gradient rows.
            let mut sum = vec![0.0f32; w];
            for k in 0..c {
                let s = srow(k);
                match g_row.as_mut() {
                    Some(g) => {
                        for x in 0..w {
                            let e = (s[x] - mx[x]).exp();
                            sum[x] += e;
                            g[k][x] = e;
                        }
                    }
                    None => {
                        for x in 0..w {
                            sum[x] += (s[x] - mx[x]).exp();
                        }
                    }
                }
            }
            let mut acc = 0.0f64;
            for x in 0..w {
                let l = lab[x] as usize;
                if l != 0 {
                    let v = mx[x] + sum[x].ln() - logits.data[l * n + y * w + x];
                    ce_row[x] = v;
                    let wp = weight.map_or(1.0, |wt| wt[y * w + x]);
                    acc += wp as f64 * v as f64;
                }
            }
            if let Some(g) = g_row.as_mut() {
                let mut coef = vec![0.0f32; w];
                for x in 0..w {
                    if lab[x] != 0 {
                        coef[x] = weight.map_or(1.0, |wt| wt[y * w + x]) * inv_n;
                    }
                }
                let inv_sum: Vec<f32> = sum.iter().map(|s| 1.0 / s).collect();
                for k in 0..c {
                    let gk = &mut g[k];
                    if let Some(p) = p_row.as_mut() {
                        for x in 0..w {
                            p[k][x] = gk[x] * inv_sum[x];
                        }
                    }
                    for x in 0..w {
                        gk[x] *= inv_sum[x] * coef[x];
                    }
                }
                for x in 0..w {
                    let l = lab[x] as usize;
                    if l != 0 {
                        g[l][x] -= coef[x];
                    }
                }
            } else if let Some(p) = p_row.as_mut() {
                for k in 0..c {
                    let s = srow(k);
                    for x in 0..w {
                        p[k][x] = (s[x] - mx[x]).exp() / sum[x];
                    }
                }
            }
            acc
        })
        .collect();
    Fidelity {
        ce,
        sum_wce: row_sums.iter().sum(),
        probs,
    }
}

/// Adds the softmax backward of `grad_probs` (= `∂L/∂P`) into `grad`
/// (= `∂L/∂logits`): `g_k += P_k (gP_k − Σ_j P_j gP_j)`.
pub(crate) fn softmax_backward_add(probs: &Image, grad_probs: &Image, grad: &mut Image) {
    let (w, h, c, n) = (probs.width, probs.height, probs.channels, probs.plane_len());
    let mut rows = rows_by_channel(&mut grad.data, w, h);
    rows.par_iter_mut().enumerate().for_each(|(y, g)| {
        let at = |img: &Image, k: usize, x: usize| img.data[k * n + y * w + x];
        let mut dot = vec![0.0f32; w];
        for k in 0..c {
            for (x, d) in dot.iter_mut().enumerate() {
                *d += at(probs, k, x) * at(grad_probs, k, x);
            }
        }
        for (k, gk) in g.iter_mut().enumerate() {
            for (x, v) in gk.iter_mut().enumerate() {
                *v += at(probs, k, x) * (at(grad_probs, k, x) - dot[x]);
            }
        }
    });
}
