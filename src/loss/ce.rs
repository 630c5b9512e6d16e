//! Per-pixel softmax cross entropy on planar logits, its weighted mean and
//! gradient, and the row pass that finishes that gradient together with the
//! softmax backward of the SCEA term.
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

/// Where [`fidelity`] writes. Every slice is overwritten in full (callers
/// may pass stale buffers); `ce` is `w·h`, `grad` and `probs` `C·w·h`.
pub(crate) struct FidelityOut<'a> {
    /// `CE_p` per pixel (0 where unlabelled).
    pub ce: &'a mut [f32],
    /// Without `defer`: `grad_scale·∂/∂logits [(1/n_lab) Σ_p w_p CE_p]`.
    /// With `defer`: `exp(s − max)` per channel, for [`finish_grad_row`].
    pub grad: Option<&'a mut [f32]>,
    /// `softmax(logits)`; needs `grad` (the exponentials live there).
    pub probs: Option<&'a mut [f32]>,
    /// Per-pixel `(Σ⁻¹·coef, coef)` with `coef = w_p/n_lab` (0 unlabelled):
    /// the gradient is finished later, fused with the edge term's backward.
    pub defer: Option<(&'a mut [f32], &'a mut [f32])>,
    /// Factor on the finished gradient (the caller's loss weight).
    pub grad_scale: f32,
}

/// Cross entropy of `softmax(logits)` against `labels` per labelled pixel
/// (label 0 = unlabelled is excluded; labels must be < C, checked by the
/// caller), written into `out`; returns `Σ_p w_p·CE_p` (f64, rows in
/// order). With `weight = None` every `w_p = 1` (bit-identical to weights
/// of exactly 1). The gradient is `(w_p/n_lab)(softmax − onehot)`, 0 at
/// unlabelled pixels (or everywhere if `n_lab == 0`). One row task walks
/// the row's C channel runs while they are in cache.
pub(crate) fn fidelity(
    logits: &Image,
    labels: &LabelMap,
    weight: Option<&[f32]>,
    n_lab: usize,
    out: FidelityOut,
) -> f64 {
    let (w, h, c, n) = (
        logits.width,
        logits.height,
        logits.channels,
        logits.plane_len(),
    );
    let FidelityOut {
        ce,
        grad,
        probs,
        defer,
        grad_scale,
    } = out;
    if n == 0 || c == 0 {
        ce.fill(0.0);
        return 0.0;
    }
    assert!(
        probs.is_none() || grad.is_some(),
        "probs need the grad rows"
    );
    let inv_n = if n_lab == 0 {
        0.0
    } else {
        (1.0 / n_lab as f64) as f32
    };
    fn opt_rows(d: Option<&mut [f32]>, w: usize, h: usize) -> Vec<Option<Vec<&mut [f32]>>> {
        match d {
            Some(d) => rows_by_channel(d, w, h).into_iter().map(Some).collect(),
            None => (0..h).map(|_| None).collect(),
        }
    }
    let mut grad_rows = opt_rows(grad, w, h);
    let mut prob_rows = opt_rows(probs, w, h);
    let mut defer_rows: Vec<Option<(&mut [f32], &mut [f32])>> = match defer {
        Some((sc, cf)) => sc.chunks_mut(w).zip(cf.chunks_mut(w)).map(Some).collect(),
        None => (0..h).map(|_| None).collect(),
    };
    let row_sums: Vec<f64> = ce
        .par_chunks_mut(w)
        .zip(grad_rows.par_iter_mut())
        .zip(prob_rows.par_iter_mut())
        .zip(defer_rows.par_iter_mut())
        .enumerate()
        .map(|(y, (((ce_row, g_row), p_row), d_row))| {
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
                ce_row[x] = 0.0;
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
                if let Some(p) = p_row.as_mut() {
                    for (pk, gk) in p.iter_mut().zip(g.iter()) {
                        for ((pv, &gv), &is) in pk.iter_mut().zip(gk.iter()).zip(&inv_sum) {
                            *pv = gv * is;
                        }
                    }
                }
                match d_row.as_mut() {
                    Some((sc, cf)) => {
                        sc.copy_from_slice(&scale);
                        cf.copy_from_slice(&coef);
                    }
                    None => finish_grad_row(g, lab, &scale, &coef, None, grad_scale),
                }
            }
            acc
        })
        .collect();
    row_sums.iter().sum()
}

/// Upstream gradient `q = ∂L_edge/∂source` of one row (C runs of `w`) and
/// how it reaches the logits.
pub(crate) enum EdgeUpstream<'a> {
    /// The source was `P = softmax(logits)` (the row's C runs of `P`):
    /// `g_k += P_k (q_k − Σ_j P_j q_j)`.
    Probs(&'a [&'a [f32]], &'a [Vec<f32>]),
    /// The source was the logits: `g_k += q_k`.
    Logits(&'a [Vec<f32>]),
}

/// Finishes one row of the logit gradient from the exponentials `e_k` that
/// [`fidelity`] left in `g`: `g_k = ((e_k·scale − [k = label]·coef) + edge
/// backward)·grad_scale`, the operations (and their order) of the separate
/// passes it replaces, so the bits are unchanged.
pub(crate) fn finish_grad_row(
    g: &mut [&mut [f32]],
    lab: &[u16],
    scale: &[f32],
    coef: &[f32],
    edge: Option<EdgeUpstream>,
    grad_scale: f32,
) {
    for gk in g.iter_mut() {
        for (gv, &sc) in gk.iter_mut().zip(scale) {
            *gv *= sc;
        }
    }
    for x in 0..lab.len() {
        let l = lab[x] as usize;
        if l != 0 {
            g[l][x] -= coef[x];
        }
    }
    match edge {
        Some(EdgeUpstream::Probs(p, q)) => {
            let mut dot = vec![0.0f32; lab.len()];
            for (pk, qk) in p.iter().zip(q) {
                for ((d, &pv), &qv) in dot.iter_mut().zip(pk.iter()).zip(qk) {
                    *d += pv * qv;
                }
            }
            for ((gk, pk), qk) in g.iter_mut().zip(p).zip(q) {
                for (((gv, &pv), &qv), &d) in gk.iter_mut().zip(pk.iter()).zip(qk).zip(&dot) {
                    *gv += pv * (qv - d);
                }
            }
        }
        Some(EdgeUpstream::Logits(q)) => {
            for (gk, qk) in g.iter_mut().zip(q) {
                for (gv, &qv) in gk.iter_mut().zip(qk) {
                    *gv += qv;
                }
            }
        }
        None => {}
    }
    if grad_scale != 1.0 {
        for gk in g.iter_mut() {
            for gv in gk.iter_mut() {
                *gv *= grad_scale;
            }
        }
    }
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
