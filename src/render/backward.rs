//! Backward of the compositing, one tile at a time, mirroring `forward.rs`.
//!
//! Splats are visited back to front starting from the stored final
//! transmittance and last-contributor count of each pixel, and every skip
//! decision is recomputed with the same f32 expressions as the forward, so
//! the two make identical decisions. Each splat instance gets its own
//! gradient record (per-tile buffer); the per-Gaussian sums are formed later
//! in a fixed order, so nothing depends on thread scheduling.

use super::bin::{TILE, TILE_PIXELS};
use super::forward::{
    ALPHA_MAX, ALPHA_MIN, R_FEAT, R_O, R_PX, R_PY, R_QA, R_QB, R_QC, R_X0, R_X1, R_Y0, R_Y1,
    exp_neg, sigma,
};

/// Gradient record of one splat instance: ∂L/∂(px, py, Qa, Qb, Qc, o), then
/// ∂L/∂feature for each active channel.
pub(crate) const G_PX: usize = 0;
pub(crate) const G_PY: usize = 1;
pub(crate) const G_QA: usize = 2;
pub(crate) const G_QB: usize = 3;
pub(crate) const G_QC: usize = 4;
pub(crate) const G_O: usize = 5;
pub(crate) const G_FEAT: usize = 6;

/// Inputs of one tile's backward.
pub(crate) struct TileIn<'a> {
    pub records: &'a [f32],
    pub stride: usize,
    /// Feature index (within a record's features) of each active channel.
    pub active: &'a [usize],
    /// Tile-local upstream gradients `g[c * 256 + p]` of the active channels.
    pub g: &'a [f32],
    pub t_final: &'a [f32],
    pub last: &'a [u32],
    pub ox: usize,
    pub oy: usize,
}

/// Writes one gradient record per instance of the tile into `out`
/// (`G_FEAT + active.len()` floats each).
pub(crate) fn backward_tile(inp: &TileIn, out: &mut [f32]) {
    let nact = inp.active.len();
    let gstride = G_FEAT + nact;
    let TileIn {
        records,
        stride,
        active,
        g,
        ox,
        oy,
        ..
    } = *inp;
    let mut t = inp.t_final.to_vec();
    let mut gs = vec![0.0f32; TILE_PIXELS];
    let kmax = inp.last.iter().copied().max().unwrap_or(0) as usize;
    let mut dfeat = vec![0.0f32; nact * TILE];
    let mut gf = [0.0f32; TILE];
    let mut wrow = [0.0f32; TILE];
    let mut act = [false; TILE];
    let mut av = [0.0f32; TILE];
    let mut ev = [0.0f32; TILE];
    for k in (0..kmax).rev() {
        let rec = &records[k * stride..(k + 1) * stride];
        let (px, py) = (rec[R_PX], rec[R_PY]);
        let (qa, qb, qc, o) = (rec[R_QA], rec[R_QB], rec[R_QC], rec[R_O]);
        let (bx0, bx1) = (rec[R_X0], rec[R_X1]);
        let y0 = (rec[R_Y0] as usize).max(oy);
        let y1 = (rec[R_Y1] as usize).min(oy + TILE - 1);
        let feat = &rec[R_FEAT..];
        let kk = k as u32 + 1;
        let mut d = [[0.0f32; TILE]; 6];
        dfeat.iter_mut().for_each(|v| *v = 0.0);
        let mut touched = false;
        for y in y0..=y1 {
            let row = (y - oy) * TILE;
            let dy = y as f32 - py;
            let lr = &inp.last[row..row + TILE];
            let mut nact_row = 0u32;
            for l in 0..TILE {
                let u = (ox + l) as f32;
                let dx = u - px;
                let s = sigma(qa, qb, qc, dx, dy);
                let e = exp_neg(s);
                let a = (o * e).min(ALPHA_MAX);
                let on = (kk <= lr[l]) & (u >= bx0) & (u <= bx1) & (s >= 0.0) & (a >= ALPHA_MIN);
                act[l] = on;
                av[l] = a;
                ev[l] = e;
                nact_row += on as u32;
            }
            if nact_row == 0 {
                continue;
            }
            touched = true;
            gf.iter_mut().for_each(|v| *v = 0.0);
            for (c, &fi) in active.iter().enumerate() {
                let f = feat[fi];
                let gr = &g[c * TILE_PIXELS + row..c * TILE_PIXELS + row + TILE];
                for l in 0..TILE {
                    gf[l] += gr[l] * f;
                }
            }
            let tr = &mut t[row..row + TILE];
            let gsr = &mut gs[row..row + TILE];
            for l in 0..TILE {
                let u = (ox + l) as f32;
                let dx = u - px;
                let a = av[l];
                let om = 1.0 - a;
                let tk = tr[l] / om;
                let w = a * tk;
                let da = tk * gf[l] - gsr[l] / om;
                let on = act[l];
                let live = on & (o * ev[l] < ALPHA_MAX);
                tr[l] = if on { tk } else { tr[l] };
                gsr[l] += if on { w * gf[l] } else { 0.0 };
                wrow[l] = if on { w } else { 0.0 };
                let da = if live { da } else { 0.0 };
                let ds = -a * da;
                d[0][l] += -ds * (qa * dx + qb * dy);
                d[1][l] += -ds * (qc * dy + qb * dx);
                d[2][l] += ds * 0.5 * dx * dx;
                d[3][l] += ds * dx * dy;
                d[4][l] += ds * 0.5 * dy * dy;
                d[5][l] += ev[l] * da;
            }
            for c in 0..nact {
                let gr = &g[c * TILE_PIXELS + row..c * TILE_PIXELS + row + TILE];
                let df = &mut dfeat[c * TILE..(c + 1) * TILE];
                for l in 0..TILE {
                    df[l] += wrow[l] * gr[l];
                }
            }
        }
        let o_rec = &mut out[k * gstride..(k + 1) * gstride];
        if !touched {
            o_rec.iter_mut().for_each(|v| *v = 0.0);
            continue;
        }
        for (q, dq) in d.iter().enumerate() {
            o_rec[q] = dq.iter().sum();
        }
        for c in 0..nact {
            o_rec[G_FEAT + c] = dfeat[c * TILE..(c + 1) * TILE].iter().sum();
        }
    }
    // Instances after the last contributor of every pixel get zeros.
    for v in out[kmax * gstride..].iter_mut() {
        *v = 0.0;
    }
}
