//! The backward tile kernel: the compositing backward of one tile, mirroring
//! [`super::forward_tile`]. Driven by [`super::backward`].
//!
//! Splats are visited back to front starting from the stored final
//! transmittance and last-contributor count of each pixel, over the pixel
//! windows in which the forward blended (replayed, not planned again), and every
//! per-pixel skip decision is recomputed with the same f32 expressions as
//! the forward, so the two make identical decisions. Each splat instance
//! gets its own gradient record (per-tile buffer); the per-Gaussian sums are
//! formed later in a fixed order, so nothing depends on thread scheduling.

use super::layout::{FEAT_BLOCK, G_FEAT, R_STRIDE, TILE, TILE_PIXELS, padded, rec_row};
use super::mem::{PREFETCH_AHEAD, PREFETCH_RECORDS, copy_short, fill_short, prefetch};
use super::simd::{self, Simd};
use super::window::{
    ALPHA_MAX, LANES, MAX_WINS, PADDED_PIXELS, ROW, SplatRec, TileGrid, TileWins, Win, alpha_win,
    win_xy,
};

/// Length of the per-pixel G·f scratch: the padded tile state rounded up
/// to a power of two.
const GFP_LEN: usize = PADDED_PIXELS.next_power_of_two();

/// Inputs of one tile's backward.
pub(crate) struct TileIn<'a> {
    /// One packed record per splat, and the tile's instances (record
    /// indices) in depth order.
    pub records: &'a [f32],
    pub inst: &'a [u32],
    /// Per-splat feature rows, `nfp` floats each: `nfeat` features, then
    /// zeros.
    pub feats: &'a [f32],
    pub nfp: usize,
    pub nfeat: usize,
    /// Feature index (within a feature row) of each active channel.
    pub active: &'a [usize],
    /// Tile-local upstream gradients of the active channels, pixel-major:
    /// channel `c` of pixel `p` at `g[p·nap + c]`, `nap` = `active.len()`
    /// padded to whole [`FEAT_BLOCK`]s (zeros).
    pub g: &'a [f32],
    pub t_final: &'a [f32],
    pub last: &'a [u32],
    /// The windows in which the forward blended, per splat of this tile.
    pub wins: &'a TileWins,
    pub ox: usize,
    pub oy: usize,
}

/// Writes one gradient record per instance of the tile into `out`
/// (`G_FEAT + active.len()` floats each). Like the forward, an AVX2 build of
/// the same code is used where the CPU has it (same bits: no FMA).
pub(crate) fn run(inp: &TileIn, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if simd::level() == simd::Level::Avx2 {
        // SAFETY: `level` only reports what the CPU supports.
        return unsafe { run_avx2(inp, out) };
    }
    run_impl::<simd::Portable>(inp, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn run_avx2(inp: &TileIn, out: &mut [f32]) {
    run_impl::<simd::Avx>(inp, out)
}

/// Per-splat channel vectors in whole 8-channel blocks: a fixed array for
/// the common small channel counts (so the compiler keeps it in registers
/// across a splat's pixels), a vector otherwise.
trait Blocks<V: Copy>: AsRef<[V]> + AsMut<[V]> {
    /// The block count, where it is fixed (0: any).
    const N: usize;
    fn filled(nb: usize, v: V) -> Self;
}

impl<V: Copy, const N: usize> Blocks<V> for [V; N] {
    const N: usize = N;
    #[inline(always)]
    fn filled(_: usize, v: V) -> Self {
        [v; N]
    }
}

impl<V: Copy> Blocks<V> for Vec<V> {
    const N: usize = 0;
    #[inline(always)]
    fn filled(nb: usize, v: V) -> Self {
        vec![v; nb]
    }
}

/// What the passes of [`tile_kernel`] keep per window of a splat.
#[derive(Clone, Copy)]
struct WinState<V> {
    win: Win,
    /// Lane mask of the active pixels.
    on: V,
    mask: u32,
    alpha: V,
    e: V,
    /// 1 / (1 − α), T before the splat, the blend weight.
    inv: V,
    tk: V,
    w: V,
}

impl<V: Copy> WinState<V> {
    fn new(z: V) -> Self {
        Self {
            win: Win::unpack(0),
            on: z,
            mask: 0,
            alpha: z,
            e: z,
            inv: z,
            tk: z,
            w: z,
        }
    }
}

#[inline(always)]
fn run_impl<S: Simd>(inp: &TileIn, out: &mut [f32]) {
    // Same code for every block count; only the scratch type differs.
    match padded(inp.active.len()) / FEAT_BLOCK {
        1 => tile_kernel::<S, [S::V; 1]>(inp, out),
        2 => tile_kernel::<S, [S::V; 2]>(inp, out),
        3 => tile_kernel::<S, [S::V; 3]>(inp, out),
        4 => tile_kernel::<S, [S::V; 4]>(inp, out),
        _ => tile_kernel::<S, Vec<S::V>>(inp, out),
    }
}

#[inline(always)]
fn tile_kernel<S: Simd, B: Blocks<S::V>>(inp: &TileIn, out: &mut [f32]) {
    let nact = inp.active.len();
    let nap = padded(nact);
    let gstride = G_FEAT + nact;
    // Every feature has an upstream gradient, in order (the usual case):
    // the active features are the feature row itself, zero padding
    // included, so no per-channel gather.
    let all_active = nact == inp.nfeat && inp.active.iter().enumerate().all(|(i, &f)| i == f);
    let TileIn {
        records,
        inst,
        feats,
        nfp,
        active,
        g,
        ox,
        oy,
        ..
    } = *inp;
    let rec_of = |k: usize| {
        let r = inst[k] as usize * R_STRIDE;
        &records[r..r + R_STRIDE]
    };
    // Padded rows as in the forward; padding has last = 0, so never active.
    let mut t = [0.0f32; PADDED_PIXELS];
    let mut lastf = [0.0f32; PADDED_PIXELS];
    for p in 0..TILE_PIXELS {
        let q = (p / TILE) * ROW + p % TILE;
        t[q] = inp.t_final[p];
        lastf[q] = inp.last[p] as f32;
    }
    let mut gs = [0.0f32; PADDED_PIXELS];
    // Pixel coordinates per padded offset `q`, and `p | q << 16` for the
    // tile pixel index `p` (both below 2¹⁶).
    let grid = TileGrid::new(ox, oy, |q, p| (p | q << 16) as u32);
    let kmax = inp.last.iter().copied().max().unwrap_or(0) as usize;
    // Per splat: its active features (padded) and ∂L/∂feature accumulators.
    // Channels past `nact` stay 0 in `fa`, so they add nothing.
    let nb = nap / FEAT_BLOCK;
    let mut fa = B::filled(nb, S::zero());
    let mut dfeat = B::filled(nb, S::zero());
    let c = S::splat;
    let mut st = [WinState::<S::V>::new(S::zero()); MAX_WINS];
    // The current splat's active pixels, packed (see [`Simd::compress`]):
    // blend weight, and tile pixel index | padded state index << 16 (as
    // `u32` bits); and G·f per padded pixel, read back per window.
    let mut bw = [0.0f32; MAX_WINS * LANES + LANES];
    let mut bpq = [0.0f32; MAX_WINS * LANES + LANES];
    // (Indexed by a value masked to 9 bits, so the bounds check is
    // provably true.)
    let mut gfp = [0.0f32; GFP_LEN];
    // Compile-time lengths where the block count is fixed, so indexing
    // by a masked pixel index needs no bounds check.
    let nap = if B::N == 0 { nap } else { B::N * FEAT_BLOCK };
    let g = &g[..nap * TILE_PIXELS];
    for k in (0..kmax).rev() {
        // The records go to a buffer of tens of MB that is not in cache:
        // fetch an earlier splat's record ahead so the stores do not wait.
        if k >= PREFETCH_RECORDS {
            let a = (k - PREFETCH_RECORDS) * gstride;
            prefetch(&out[a..a + gstride]);
        }
        let o_rec = &mut out[k * gstride..(k + 1) * gstride];
        // The forward's windows of this splat (none: nothing to do).
        let wins = inp.wins.of(k);
        if wins.is_empty() {
            fill_short(o_rec, 0.0);
            continue;
        }
        let rec = rec_of(k);
        let sp = SplatRec::read(rec);
        let (qa, qb, qc, o) = (sp.qa, sp.qb, sp.qc, sp.o);
        let row = rec_row(rec);
        let feat = &feats[row * nfp..(row + 1) * nfp];
        // Back to front: fetch the feature row of an earlier splat ahead.
        if k >= PREFETCH_RECORDS {
            prefetch(rec_of(k - PREFETCH_RECORDS));
        }
        if k >= PREFETCH_AHEAD {
            let r = rec_row(rec_of(k - PREFETCH_AHEAD));
            prefetch(&feats[r * nfp..(r + 1) * nfp]);
        }
        for (b, fv) in fa.as_mut().iter_mut().enumerate() {
            let f8: [f32; FEAT_BLOCK] = if all_active {
                feat[b * FEAT_BLOCK..(b + 1) * FEAT_BLOCK]
                    .try_into()
                    .unwrap()
            } else {
                std::array::from_fn(|j| active.get(b * FEAT_BLOCK + j).map_or(0.0, |&fi| feat[fi]))
            };
            *fv = S::load(&f8);
        }
        let kk = c((k + 1) as f32);
        let (one, zero) = (c(1.0), S::zero());
        let (qav, qbv, qcv, ov) = (c(qa), c(qb), c(qc), c(o));
        let mut d = [S::zero(); 6];
        dfeat.as_mut().iter_mut().for_each(|v| *v = S::zero());
        // Three branch-free passes over the splat's windows (disjoint
        // pixels, so the order of the per-pixel updates changes nothing,
        // and the sums below run in window order as before): α and T, then
        // the channel loops (data-dependent exits), then the ∂L/∂α terms.
        // Kept apart so the out-of-order core overlaps the windows' long
        // exp chains instead of restarting them after each mispredicted
        // loop exit. (The forward saved only the windows in which this
        // splat blended a pixel.)
        let nw = wins.len();
        let mut nb = 0;
        for (ws, &packed) in st.iter_mut().zip(wins) {
            let win = Win::unpack(packed);
            let (q0, q1) = (win.qa, win.qb);
            let xy = win_xy::<S>(&sp, &grid, &win);
            let (alpha, e) = alpha_win::<S>(&sp, &xy);
            // Active: blended in the forward (valid and not after the last).
            let later = S::le(kk, S::load2(&lastf, q0, q1));
            let on = S::and(S::gt(alpha, zero), later);
            ws.win = win;
            let alpha = S::and(alpha, on);
            let tr = S::load2(&t, q0, q1);
            // One division per lane: T before this splat and 1/(1 − α) for
            // the ∂L/∂α term below.
            let inv = S::div(one, S::sub(one, alpha));
            let tk = S::mul(tr, inv);
            S::store2(&mut t, q0, q1, S::select(on, tk, tr));
            let w = S::and(S::mul(alpha, tk), on);
            ws.mask = S::movemask(on);
            (ws.on, ws.alpha, ws.e, ws.inv, ws.tk, ws.w) = (on, alpha, e, inv, tk, w);
            let pq = S::load2(&grid.idx, q0, q1);
            S::compress(w, ws.mask, &mut bw, nb);
            S::compress(pq, ws.mask, &mut bpq, nb);
            nb += ws.mask.count_ones() as usize;
        }
        if nb == 0 {
            fill_short(o_rec, 0.0);
            continue;
        }
        // Per active pixel, one pass over its contiguous channels: G·f for
        // ∂L/∂α and w·G for ∂L/∂f, in window order and lane order within a
        // window (the order of the ∂L/∂f sums).
        for (&wl, &pq) in bw[..nb].iter().zip(&bpq[..nb]) {
            let pq = pq.to_bits() as usize;
            // Always below TILE_PIXELS and PADDED_PIXELS; the masks let
            // the compiler see it.
            let (p, q) = (pq & (TILE_PIXELS - 1), (pq >> 16) & (GFP_LEN - 1));
            let w = S::splat(wl);
            let gp = &g[p * nap..(p + 1) * nap];
            let (fb, db) = (fa.as_ref(), dfeat.as_mut());
            let mut s8 = S::zero();
            for (b, (fv, dv)) in fb.iter().zip(db.iter_mut()).enumerate() {
                let gb: &[f32; FEAT_BLOCK] =
                    gp[b * FEAT_BLOCK..(b + 1) * FEAT_BLOCK].try_into().unwrap();
                let gv = S::load(gb);
                s8 = S::add(s8, S::mul(gv, *fv));
                *dv = S::add(*dv, S::mul(w, gv));
            }
            gfp[q] = S::hsum(s8);
        }
        for ws in &st[..nw] {
            let (q0, q1) = (ws.win.qa, ws.win.qb);
            let xy = win_xy::<S>(&sp, &grid, &ws.win);
            let (dx, dy) = (xy.dx, xy.dy);
            let (alpha, e) = (ws.alpha, ws.e);
            // Inactive lanes read stale (or never written) values: masked.
            let gf = S::and(ws.on, S::load2(&gfp, q0, q1));
            let gsr = S::load2(&gs, q0, q1);
            let da = S::sub(S::mul(ws.tk, gf), S::mul(gsr, ws.inv));
            // No gradient through the 0.99 clamp.
            let live = S::and(ws.on, S::lt(S::mul(ov, e), c(ALPHA_MAX)));
            S::store2(&mut gs, q0, q1, S::add(gsr, S::mul(ws.w, gf)));
            let da = S::and(live, da);
            let ds = S::mul(S::neg(alpha), da);
            let nds = S::neg(ds);
            let half_ds = S::mul(ds, c(0.5));
            d[0] = S::add(d[0], S::mul(nds, S::add(S::mul(qav, dx), S::mul(qbv, dy))));
            d[1] = S::add(d[1], S::mul(nds, S::add(S::mul(qcv, dy), S::mul(qbv, dx))));
            d[2] = S::add(d[2], S::mul(S::mul(half_ds, dx), dx));
            d[3] = S::add(d[3], S::mul(S::mul(ds, dx), dy));
            d[4] = S::add(d[4], S::mul(S::mul(half_ds, dy), dy));
            d[5] = S::add(d[5], S::mul(e, da));
        }
        // The six sums at once (each left to right over its lanes).
        let z = S::zero();
        let sums = S::store(S::lane_sums([d[0], d[1], d[2], d[3], d[4], d[5], z, z]));
        o_rec[..G_FEAT].copy_from_slice(&sums[..G_FEAT]);
        for (dst, dv) in o_rec[G_FEAT..].chunks_mut(FEAT_BLOCK).zip(dfeat.as_ref()) {
            let n = dst.len();
            copy_short(dst, &S::store(*dv)[..n]);
        }
    }
    // Instances after the last contributor of every pixel get zeros.
    for v in out[kmax * gstride..].iter_mut() {
        *v = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::super::forward_tile::{self, TileOut, test_tile, test_tile_in};
    use super::*;

    /// The AVX2 build (intrinsics for the channel loop) and the portable
    /// build of the tile backward give the same bits, for a fixed block
    /// count (1, 3) and the any-count fallback (6 blocks).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_path_matches_portable_bits() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        for (nfeat, skip) in [(5, 1), (22, 1), (44, 1), (22, usize::MAX)] {
            let (recs, feats, nfp) = test_tile(nfeat);
            let mut fwd = TileOut::default();
            let inst: Vec<u32> = (0..(recs.len() / R_STRIDE) as u32).collect();
            forward_tile::run(&test_tile_in(&recs, &inst, &feats, nfp), &mut fwd);
            // Every channel active except one, so the gather is exercised
            // (or all of them: the feature row is used as it is).
            let active: Vec<usize> = (0..nfeat).filter(|&c| c != skip).collect();
            let nap = super::padded(active.len());
            let g: Vec<f32> = (0..nap * TILE_PIXELS)
                .map(|i| {
                    if i % nap < active.len() {
                        ((i * 7) % 13) as f32 * 0.05 - 0.3
                    } else {
                        0.0
                    }
                })
                .collect();
            let inp = TileIn {
                records: &recs,
                inst: &inst,
                feats: &feats,
                nfp,
                nfeat,
                active: &active,
                g: &g,
                t_final: &fwd.t,
                last: &fwd.last,
                wins: &fwd.wins,
                ox: 0,
                oy: 0,
            };
            let n = (recs.len() / R_STRIDE) * (G_FEAT + active.len());
            let (mut a, mut b) = (vec![f32::NAN; n], vec![f32::NAN; n]);
            run_impl::<simd::Portable>(&inp, &mut a);
            // SAFETY: AVX2 checked above.
            unsafe { run_avx2(&inp, &mut b) };
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "nfeat {nfeat}");
            assert!(a.iter().all(|v| v.is_finite()));
            assert!(a.iter().filter(|&&v| v != 0.0).count() > 100);
        }
    }
}
