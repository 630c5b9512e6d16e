//! Backward of the compositing, one tile at a time, mirroring `forward.rs`.
//!
//! Splats are visited back to front starting from the stored final
//! transmittance and last-contributor count of each pixel, and every skip
//! decision is recomputed with the same f32 expressions as the forward, so
//! the two make identical decisions. Each splat instance gets its own
//! gradient record (per-tile buffer); the per-Gaussian sums are formed later
//! in a fixed order, so nothing depends on thread scheduling.

use super::bin::{TILE, TILE_PIXELS};
use super::forward::{FEAT_BLOCK, PREFETCH_AHEAD, R_STRIDE, R_Y0, R_Y1, prefetch, rec_row};
use super::window::{
    ALPHA_MAX, LANES, MAX_WINS, PADDED_PIXELS, ROW, Span, SplatRec, Win, alpha_win, load_win,
    store_win, win_xy, windows,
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
    /// Per-splat feature rows, `nfp` floats each.
    pub feats: &'a [f32],
    pub nfp: usize,
    /// Feature index (within a feature row) of each active channel.
    pub active: &'a [usize],
    /// Tile-local upstream gradients of the active channels, pixel-major:
    /// channel `c` of pixel `p` at `g[p·nap + c]`, `nap` = `active.len()`
    /// padded to whole [`FEAT_BLOCK`]s (zeros).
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

/// Fixed-order sum of one 8-lane vector (same tree on every build).
#[inline(always)]
fn hsum(v: &[f32; FEAT_BLOCK]) -> f32 {
    ((v[0] + v[4]) + (v[2] + v[6])) + ((v[1] + v[5]) + (v[3] + v[7]))
}

/// Per-splat channel scratch in whole 8-channel blocks: a fixed array for
/// the common small channel counts (so the compiler keeps it in registers
/// across a splat's pixels), a vector otherwise.
trait Blocks: AsRef<[[f32; FEAT_BLOCK]]> + AsMut<[[f32; FEAT_BLOCK]]> {
    fn zeros(nb: usize) -> Self;
    #[inline(always)]
    fn blocks(&self) -> &[[f32; FEAT_BLOCK]] {
        self.as_ref()
    }
    #[inline(always)]
    fn blocks_mut(&mut self) -> &mut [[f32; FEAT_BLOCK]] {
        self.as_mut()
    }
}

impl<const N: usize> Blocks for [[f32; FEAT_BLOCK]; N] {
    #[inline(always)]
    fn zeros(_: usize) -> Self {
        [[0.0; FEAT_BLOCK]; N]
    }
}

impl Blocks for Vec<[f32; FEAT_BLOCK]> {
    #[inline(always)]
    fn zeros(nb: usize) -> Self {
        vec![[0.0; FEAT_BLOCK]; nb]
    }
}

#[inline(always)]
fn backward_tile_impl(inp: &TileIn, out: &mut [f32]) {
    // Same code for every block count; only the scratch type differs.
    match super::forward::padded(inp.active.len()) / FEAT_BLOCK {
        1 => tile_kernel::<[[f32; FEAT_BLOCK]; 1]>(inp, out),
        2 => tile_kernel::<[[f32; FEAT_BLOCK]; 2]>(inp, out),
        3 => tile_kernel::<[[f32; FEAT_BLOCK]; 3]>(inp, out),
        4 => tile_kernel::<[[f32; FEAT_BLOCK]; 4]>(inp, out),
        _ => tile_kernel::<Vec<[f32; FEAT_BLOCK]>>(inp, out),
    }
}

#[inline(always)]
fn tile_kernel<B: Blocks>(inp: &TileIn, out: &mut [f32]) {
    let nact = inp.active.len();
    let nap = super::forward::padded(nact);
    let gstride = G_FEAT + nact;
    let TileIn {
        records,
        feats,
        nfp,
        active,
        g,
        ox,
        oy,
        ..
    } = *inp;
    // Padded rows as in the forward; padding has last = 0, so never active.
    let mut t = [0.0f32; PADDED_PIXELS];
    let mut lastf = [0.0f32; PADDED_PIXELS];
    for p in 0..TILE_PIXELS {
        let q = (p / TILE) * ROW + p % TILE;
        t[q] = inp.t_final[p];
        lastf[q] = inp.last[p] as f32;
    }
    let mut gs = [0.0f32; PADDED_PIXELS];
    let kmax = inp.last.iter().copied().max().unwrap_or(0) as usize;
    // Per splat: its active features (padded) and ∂L/∂feature accumulators.
    // Channels past `nact` stay 0 in `fa`, so they add nothing.
    let mut fa = B::zeros(nap / FEAT_BLOCK);
    let mut dfeat = B::zeros(nap / FEAT_BLOCK);
    let mut wrow = [0.0f32; LANES];
    let mut alpha = [0.0f32; LANES];
    let mut e = [0.0f32; LANES];
    let mut wins = [Win::row(0, 0); MAX_WINS];
    for k in (0..kmax).rev() {
        let rec = &records[k * R_STRIDE..(k + 1) * R_STRIDE];
        let sp = SplatRec::read(rec);
        let (qa, qb, qc, o) = (sp.qa, sp.qb, sp.qc, sp.o);
        let y0 = (rec[R_Y0] as usize).max(oy);
        let y1 = (rec[R_Y1] as usize).min(oy + TILE - 1);
        let span = Span::new(&sp, ox);
        let row = rec_row(rec);
        let feat = &feats[row * nfp..(row + 1) * nfp];
        // Back to front: fetch the feature row of an earlier splat ahead.
        if k >= PREFETCH_AHEAD {
            let r = rec_row(&records[(k - PREFETCH_AHEAD) * R_STRIDE..]);
            prefetch(&feats[r * nfp..(r + 1) * nfp]);
        }
        let fab = fa.blocks_mut();
        for (c, &fi) in active.iter().enumerate() {
            fab[c / FEAT_BLOCK][c % FEAT_BLOCK] = feat[fi];
        }
        let kk = (k + 1) as f32;
        let mut d = [[0.0f32; LANES]; 6];
        dfeat
            .blocks_mut()
            .iter_mut()
            .for_each(|b| *b = [0.0; FEAT_BLOCK]);
        let mut touched = false;
        let nw = windows(&span, &sp, ox, oy, y0, y1, &mut wins);
        for win in &wins[..nw] {
            let qw = win.q(oy);
            let lr = load_win(&lastf, qw);
            // No pixel of the window blended this splat or a later one:
            // nothing to do, skip the α evaluation.
            if !lr.iter().any(|&v| kk <= v) {
                continue;
            }
            let (u, dx, dy) = win_xy(&sp, ox, win);
            alpha_win(&sp, &u, &dx, &dy, &mut alpha, &mut e);
            // Active: blended in the forward (valid and not after the last).
            let mut on_m = [0u32; LANES];
            for l in 0..LANES {
                let on = (((alpha[l] > 0.0) & (kk <= lr[l])) as u32).wrapping_neg();
                alpha[l] = f32::from_bits(alpha[l].to_bits() & on);
                on_m[l] = on;
            }
            let mut mask = 0u32;
            for (l, &b) in on_m.iter().enumerate() {
                mask |= (b & 1) << l;
            }
            if mask == 0 {
                continue;
            }
            touched = true;
            let mut tr = load_win(&t, qw);
            let mut gsr = load_win(&gs, qw);
            let mut tk = [0.0f32; LANES];
            let mut inv = [0.0f32; LANES];
            for l in 0..LANES {
                let a = alpha[l];
                // One division per lane: T before this splat and
                // 1/(1 − α) for the ∂L/∂α term below.
                inv[l] = 1.0 / (1.0 - a);
                tk[l] = tr[l] * inv[l];
                wrow[l] = if a > 0.0 { a * tk[l] } else { 0.0 };
            }
            // Per active pixel, one pass over its contiguous channels:
            // G·f for ∂L/∂α and w·G for ∂L/∂f (inactive lanes keep gf = 0).
            let mut gf = [0.0f32; LANES];
            while mask != 0 {
                let l = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let p = win.pixel(oy, l);
                let w = wrow[l];
                let mut s8 = [0.0f32; FEAT_BLOCK];
                for ((gb, fb), db) in g[p * nap..(p + 1) * nap]
                    .chunks_exact(FEAT_BLOCK)
                    .zip(fa.blocks())
                    .zip(dfeat.blocks_mut())
                {
                    let gb: &[f32; FEAT_BLOCK] = gb.try_into().unwrap();
                    for j in 0..FEAT_BLOCK {
                        s8[j] += gb[j] * fb[j];
                        db[j] += w * gb[j];
                    }
                }
                gf[l] = hsum(&s8);
            }
            for l in 0..LANES {
                let (dx, dy) = (dx[l], dy[l]);
                let a = alpha[l];
                let on = a > 0.0;
                let w = wrow[l];
                let da = tk[l] * gf[l] - gsr[l] * inv[l];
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
            store_win(&mut t, qw, &tr);
            store_win(&mut gs, qw, &gsr);
        }
        let o_rec = &mut out[k * gstride..(k + 1) * gstride];
        if !touched {
            o_rec.iter_mut().for_each(|v| *v = 0.0);
            continue;
        }
        for (q, dq) in d.iter().enumerate() {
            o_rec[q] = dq.iter().sum();
        }
        let db = dfeat.blocks();
        for (c, v) in o_rec[G_FEAT..].iter_mut().enumerate() {
            *v = db[c / FEAT_BLOCK][c % FEAT_BLOCK];
        }
    }
    // Instances after the last contributor of every pixel get zeros.
    for v in out[kmax * gstride..].iter_mut() {
        *v = 0.0;
    }
}
