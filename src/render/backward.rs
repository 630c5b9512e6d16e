//! Backward of the compositing, one tile at a time, mirroring `forward.rs`.
//!
//! Splats are visited back to front starting from the stored final
//! transmittance and last-contributor count of each pixel, and every skip
//! decision is recomputed with the same f32 expressions as the forward, so
//! the two make identical decisions. Each splat instance gets its own
//! gradient record (per-tile buffer); the per-Gaussian sums are formed later
//! in a fixed order, so nothing depends on thread scheduling.

use super::bin::{TILE, TILE_PIXELS};
use super::forward::{ALPHA_MAX, LANES, R_FEAT, R_Y0, R_Y1, Span, SplatRec, alpha_row};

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
    /// Tile-local upstream gradients of the active channels, chunk-major:
    /// pixel `p = chunk·LANES + l`, channel `c` at `g[(chunk·nact + c)·LANES + l]`.
    pub g: &'a [f32],
    pub t_final: &'a [f32],
    pub last: &'a [u32],
    pub ox: usize,
    pub oy: usize,
}

/// Writes one gradient record per instance of the tile into `out`
/// (`G_FEAT + active.len()` floats each). Like the forward, an AVX2 build of
/// the same code is used where the CPU has it (same bits: no FMA).
pub(crate) fn backward_tile(inp: &TileIn, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { backward_tile_avx2(inp, out) };
    }
    backward_tile_impl(inp, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn backward_tile_avx2(inp: &TileIn, out: &mut [f32]) {
    backward_tile_impl(inp, out)
}

#[inline(always)]
fn backward_tile_impl(inp: &TileIn, out: &mut [f32]) {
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
    let mut t = [0.0f32; TILE_PIXELS];
    t.copy_from_slice(inp.t_final);
    let mut lastf = [0.0f32; TILE_PIXELS];
    for (d, &v) in lastf.iter_mut().zip(inp.last) {
        *d = v as f32;
    }
    let mut gs = [0.0f32; TILE_PIXELS];
    let kmax = inp.last.iter().copied().max().unwrap_or(0) as usize;
    let mut dfeat = vec![0.0f32; nact * LANES];
    let mut wrow = [0.0f32; LANES];
    let mut alpha = [0.0f32; LANES];
    let mut e = [0.0f32; LANES];
    for k in (0..kmax).rev() {
        let rec = &records[k * stride..(k + 1) * stride];
        let sp = SplatRec::read(rec);
        let (px, py, qa, qb, qc, o) = (sp.px, sp.py, sp.qa, sp.qb, sp.qc, sp.o);
        let y0 = (rec[R_Y0] as usize).max(oy);
        let y1 = (rec[R_Y1] as usize).min(oy + TILE - 1);
        let span = Span::new(&sp, ox);
        let feat = &rec[R_FEAT..];
        let kk = (k + 1) as f32;
        let mut d = [[0.0f32; LANES]; 6];
        dfeat.iter_mut().for_each(|v| *v = 0.0);
        let mut touched = false;
        for y in y0..=y1 {
            let dy = y as f32 - py;
            let Some((h0, h1)) = span.chunks(&sp, ox, y) else {
                continue;
            };
            for h in h0..=h1 {
                let base = (y - oy) * TILE + h * LANES;
                let cx0 = ox + h * LANES;
                alpha_row(&sp, cx0, y, &mut alpha, &mut e);
                let lr: &[f32; LANES] = (&lastf[base..base + LANES]).try_into().unwrap();
                // Active: blended in the forward (valid and not after the last).
                let mut nact_row = 0u32;
                for l in 0..LANES {
                    let on = (alpha[l] > 0.0) & (kk <= lr[l]);
                    alpha[l] = if on { alpha[l] } else { 0.0 };
                    nact_row += on as u32;
                }
                if nact_row == 0 {
                    continue;
                }
                touched = true;
                let tr: &mut [f32; LANES] = (&mut t[base..base + LANES]).try_into().unwrap();
                let gsr: &mut [f32; LANES] = (&mut gs[base..base + LANES]).try_into().unwrap();
                let mut tk = [0.0f32; LANES];
                for l in 0..LANES {
                    let a = alpha[l];
                    tk[l] = tr[l] / (1.0 - a);
                    wrow[l] = if a > 0.0 { a * tk[l] } else { 0.0 };
                }
                // One pass over the channels: G·f for ∂L/∂α and w·G for ∂L/∂f.
                // `g` is chunk-major: the chunk's channels are contiguous.
                let mut gf = [0.0f32; LANES];
                let gchunk = &g[(base / LANES) * nact * LANES..(base / LANES + 1) * nact * LANES];
                for (c, &fi) in active.iter().enumerate() {
                    let f = feat[fi];
                    let gr: &[f32; LANES] =
                        (&gchunk[c * LANES..(c + 1) * LANES]).try_into().unwrap();
                    let df: &mut [f32; LANES] =
                        (&mut dfeat[c * LANES..(c + 1) * LANES]).try_into().unwrap();
                    for l in 0..LANES {
                        gf[l] += gr[l] * f;
                        df[l] += wrow[l] * gr[l];
                    }
                }
                let u0 = cx0 as f32;
                for l in 0..LANES {
                    let dx = u0 + l as f32 - px;
                    let a = alpha[l];
                    let on = a > 0.0;
                    let om = 1.0 - a;
                    let w = wrow[l];
                    let da = tk[l] * gf[l] - gsr[l] / om;
                    // No gradient through the 0.99 clamp.
                    let live = on & (o * e[l] < ALPHA_MAX);
                    tr[l] = if on { tk[l] } else { tr[l] };
                    gsr[l] += w * gf[l];
                    let da = if live { da } else { 0.0 };
                    let ds = -a * da;
                    d[0][l] += -ds * (qa * dx + qb * dy);
                    d[1][l] += -ds * (qc * dy + qb * dx);
                    d[2][l] += ds * 0.5 * dx * dx;
                    d[3][l] += ds * dx * dy;
                    d[4][l] += ds * 0.5 * dy * dy;
                    d[5][l] += e[l] * da;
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
            o_rec[G_FEAT + c] = dfeat[c * LANES..(c + 1) * LANES].iter().sum();
        }
    }
    // Instances after the last contributor of every pixel get zeros.
    for v in out[kmax * gstride..].iter_mut() {
        *v = 0.0;
    }
}
