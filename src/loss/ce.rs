//! Per-pixel softmax cross entropy on planar logits, its weighted mean and
//! gradient, and the softmax backward used when SCEA reads probabilities.
//!
//! Logits are planar (`C` planes), so the kernels work one image row at a
//! time over all channels: each channel's row is a contiguous run of `w`
//! values, which keeps the inner loops vectorisable. Rows are independent;
//! sums are per-row f64 values combined in row order.

use crate::img::{Image, LabelMap};
use rayon::prelude::*;

/// `exp(x)` for `x ≤ 0` (softmax inputs after subtracting the max), within
/// ~2e-7 relative of the exact value, flushed to `exp(-87)` below -87.
/// Branch-free and libm-free so the channel loops vectorise; a pure
/// function of `x`, so results do not depend on threading.
#[inline(always)]
pub(crate) fn exp_nonpos(x: f32) -> f32 {
    // Plain compare-select (not f32::max, whose NaN rule costs extra
    // instructions); inputs are validated finite.
    let x = if x < -87.0 { -87.0 } else { x };
    // x = n·ln2 + r with |r| ≤ ln2/2. Adding 1.5·2²³ rounds to nearest and
    // leaves n in the low mantissa bits, which gives the integer for free.
    const MAGIC: f32 = 12_582_912.0;
    let big = x * std::f32::consts::LOG2_E + MAGIC;
    let n = big - MAGIC;
    let ni = big.to_bits() as i32 - MAGIC.to_bits() as i32;
    let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    p * f32::from_bits(((ni + 127) as u32) << 23)
}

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
                    *m = if s > *m { s } else { *m };
                }
            }
            // Σ exp(s − max); the exponentials are kept in the gradient rows.
            let mut sum = vec![0.0f32; w];
            for k in 0..c {
                let s = srow(k);
                match g_row.as_mut() {
                    Some(g) => {
                        let it = s.iter().zip(&mx).zip(sum.iter_mut()).zip(g[k].iter_mut());
                        for (((&sv, &m), su), gv) in it {
                            let e = exp_nonpos(sv - m);
                            *su += e;
                            *gv = e;
                        }
                    }
                    None => {
                        for ((&sv, &m), su) in s.iter().zip(&mx).zip(sum.iter_mut()) {
                            *su += exp_nonpos(sv - m);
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
                let scale: Vec<f32> = inv_sum.iter().zip(&coef).map(|(a, b)| a * b).collect();
                for k in 0..c {
                    let gk = &mut g[k];
                    if let Some(p) = p_row.as_mut() {
                        for ((pv, &gv), &is) in p[k].iter_mut().zip(gk.iter()).zip(&inv_sum) {
                            *pv = gv * is;
                        }
                    }
                    for (gv, &sc) in gk.iter_mut().zip(&scale) {
                        *gv *= sc;
                    }
                }
                for x in 0..w {
                    let l = lab[x] as usize;
                    if l != 0 {
                        g[l][x] -= coef[x];
                    }
                }
            } else if let Some(p) = p_row.as_mut() {
                for (k, pk) in p.iter_mut().enumerate() {
                    let it = pk.iter_mut().zip(srow(k)).zip(&mx).zip(&sum);
                    for (((pv, &sv), &m), &su) in it {
                        *pv = exp_nonpos(sv - m) / su;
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
        fn row(img: &Image, k: usize, n: usize, o: usize, w: usize) -> &[f32] {
            &img.data[k * n + o..k * n + o + w]
        }
        let row = |img, k| row(img, k, n, y * w, w);
        let mut dot = vec![0.0f32; w];
        for k in 0..c {
            for ((d, &p), &q) in dot.iter_mut().zip(row(probs, k)).zip(row(grad_probs, k)) {
                *d += p * q;
            }
        }
        for (k, gk) in g.iter_mut().enumerate() {
            let (pk, qk) = (row(probs, k), row(grad_probs, k));
            for (((gv, &p), &q), &d) in gk.iter_mut().zip(pk).zip(qk).zip(&dot) {
                *gv += p * (q - d);
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::exp_nonpos;

    #[test]
    fn fast_exp_is_accurate_on_the_softmax_range() {
        let mut worst = 0.0f64;
        for i in 0..=870_000 {
            let x = -(i as f32) * 1e-4;
            let exact = (x as f64).exp();
            worst = worst.max((exp_nonpos(x) as f64 - exact).abs() / exact);
        }
        assert!(worst < 3e-7, "max relative error {worst}");
        assert_eq!(exp_nonpos(0.0), 1.0);
        assert!(exp_nonpos(-1e4) > 0.0 && exp_nonpos(-1e4) < 1e-37);
    }
}
