//! Front-to-back compositing of one 16×16 tile (SPEC §3).
//!
//! Per splat the tile is processed row by row, 16 pixel lanes at a time, with
//! branch-free masks so the loops vectorise. Per pixel, exactly:
//! `σ = ½(Qa dx² + Qc dy²) + Qb dx dy` (skip if σ < 0),
//! `α = min(0.99, o·exp(−σ))` (skip if α < 1/255),
//! `T' = T(1 − α)` (stop, not blended, if T' < 1e-4), `w = αT`, `T = T'`.

use super::bin::{TILE, TILE_PIXELS};

/// Record layout of a packed splat instance (f32 each).
pub(crate) const R_PX: usize = 0;
pub(crate) const R_PY: usize = 1;
pub(crate) const R_QA: usize = 2;
pub(crate) const R_QB: usize = 3;
pub(crate) const R_QC: usize = 4;
pub(crate) const R_O: usize = 5;
pub(crate) const R_X0: usize = 6;
pub(crate) const R_X1: usize = 7;
pub(crate) const R_Y0: usize = 8;
pub(crate) const R_Y1: usize = 9;
/// First feature value; features follow in output-channel order.
pub(crate) const R_FEAT: usize = 10;

pub(crate) const ALPHA_MAX: f32 = 0.99;
pub(crate) const ALPHA_MIN: f32 = 1.0 / 255.0;
pub(crate) const T_MIN: f32 = 1e-4;

/// `exp(−s)` for `s ≥ 0`, accurate to a few ulp, written with plain
/// arithmetic (no libm call) so it vectorises on baseline x86-64 and ARM.
/// `s` is clamped to [0, 30]; beyond that α is far below 1/255 anyway.
#[inline(always)]
pub(crate) fn exp_neg(s: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const MAGIC: f32 = 12_582_912.0; // 1.5·2²³: adding it rounds to an integer
    let x = -s.clamp(0.0, 30.0);
    let n = (x * LOG2E + MAGIC) - MAGIC;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let bits = ((n as i32 + 127) as u32) << 23;
    f32::from_bits(bits) * p
}

/// σ of pixel offset (dx, dy) = pixel − centre.
#[inline(always)]
pub(crate) fn sigma(qa: f32, qb: f32, qc: f32, dx: f32, dy: f32) -> f32 {
    0.5 * (qa * dx * dx + qc * dy * dy) + qb * dx * dy
}

/// Output of one tile: `acc[ch * 256 + p]`, final transmittance, and the
/// number of splats of the tile list up to and including the last blended one
/// (0 = none) per pixel.
pub(crate) struct TileOut {
    pub acc: Vec<f32>,
    pub t: Vec<f32>,
    pub last: Vec<u32>,
    pub blends: u64,
}

/// Composites one tile. `records` are the tile's packed instances in depth
/// order (`stride` floats each, `nfeat` features); `(ox, oy)` is its top-left
/// pixel and `(width, height)` the image size.
pub(crate) fn render_tile(
    records: &[f32],
    stride: usize,
    nfeat: usize,
    ox: usize,
    oy: usize,
    width: usize,
    height: usize,
) -> TileOut {
    let mut acc = vec![0.0f32; nfeat * TILE_PIXELS];
    let mut t = vec![1.0f32; TILE_PIXELS];
    let mut last = vec![0u32; TILE_PIXELS];
    // 1 = pixel finished (stopped, or outside the image).
    let mut done = [0u32; TILE_PIXELS];
    let mut ndone = 0usize;
    for (p, d) in done.iter_mut().enumerate() {
        if ox + p % TILE >= width || oy + p / TILE >= height {
            *d = 1;
            ndone += 1;
        }
    }
    let mut blends = 0u64;
    let mut wrow = [0.0f32; TILE];
    let nrec = records.len() / stride.max(1);
    for k in 0..nrec {
        if ndone == TILE_PIXELS {
            break;
        }
        let rec = &records[k * stride..(k + 1) * stride];
        let (px, py) = (rec[R_PX], rec[R_PY]);
        let (qa, qb, qc, o) = (rec[R_QA], rec[R_QB], rec[R_QC], rec[R_O]);
        let (bx0, bx1) = (rec[R_X0], rec[R_X1]);
        let y0 = (rec[R_Y0] as usize).max(oy);
        let y1 = (rec[R_Y1] as usize).min(oy + TILE - 1);
        let feat = &rec[R_FEAT..R_FEAT + nfeat];
        let kk = k as u32 + 1;
        for y in y0..=y1 {
            let row = (y - oy) * TILE;
            let dy = y as f32 - py;
            let tr = &mut t[row..row + TILE];
            let dr = &mut done[row..row + TILE];
            let lr = &mut last[row..row + TILE];
            let mut nstop = 0u32;
            let mut nblend = 0u32;
            for l in 0..TILE {
                let u = (ox + l) as f32;
                let dx = u - px;
                let s = sigma(qa, qb, qc, dx, dy);
                let a = (o * exp_neg(s)).min(ALPHA_MAX);
                let tt = tr[l];
                let nt = tt * (1.0 - a);
                let valid = (u >= bx0) & (u <= bx1) & (dr[l] == 0) & (s >= 0.0) & (a >= ALPHA_MIN);
                let stop = valid & (nt < T_MIN);
                let blend = valid & !(nt < T_MIN);
                wrow[l] = if blend { a * tt } else { 0.0 };
                tr[l] = if blend { nt } else { tt };
                lr[l] = if blend { kk } else { lr[l] };
                dr[l] |= stop as u32;
                nstop += stop as u32;
                nblend += blend as u32;
            }
            ndone += nstop as usize;
            if nblend == 0 {
                continue;
            }
            blends += nblend as u64;
            for (ch, &f) in feat.iter().enumerate() {
                let a = &mut acc[ch * TILE_PIXELS + row..ch * TILE_PIXELS + row + TILE];
                for l in 0..TILE {
                    a[l] += wrow[l] * f;
                }
            }
        }
    }
    TileOut {
        acc,
        t,
        last,
        blends,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_matches_std() {
        let mut worst = 0.0f64;
        for i in 0..=300_000 {
            let s = i as f32 * 1e-4;
            let a = exp_neg(s) as f64;
            let b = (-(s as f64)).exp();
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 5e-7, "relative error {worst}");
        assert_eq!(exp_neg(0.0), 1.0);
    }
}
