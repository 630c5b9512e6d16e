//! The forward tile kernel: front-to-back compositing of one 16×16 tile
//! (docs/CONVENTIONS.md §3). Driven by [`super::forward`].
//!
//! Per splat the tile is processed in 8-pixel windows over its rows, with
//! branch-free masks so the loops vectorise. Per pixel, exactly:
//! `σ = ½(Qa dx² + Qc dy²) + Qb dx dy` (skip if σ < 0),
//! `α = min(0.99, o·exp(−σ))` (skip if α < 1/255),
//! `T' = T(1 − α)` (stop, not blended, if T' < 1e-4), `w = αT`, `T = T'`.

use super::layout::{FEAT_BLOCK, R_STRIDE, R_Y0, R_Y1, TILE, TILE_PIXELS, rec_row};
use super::mem::{PREFETCH_AHEAD, PREFETCH_RECORDS, prefetch};
#[cfg(target_arch = "x86_64")]
use super::simd::Level;
use super::simd::{self, Simd};
use super::window::{
    LANES, MAX_WINS, PADDED_PIXELS, ROW, Span, SplatRec, T_MIN, TileGrid, TileWins, WIN_BUF, Win,
    alpha_win, win_xy, windows,
};

/// `acc[j] += w · f[j]` over whole 8-channel blocks.
#[inline(always)]
pub(crate) fn axpy_blocks(acc: &mut [f32], w: f32, f: &[f32]) {
    for (a, b) in acc
        .chunks_exact_mut(FEAT_BLOCK)
        .zip(f.chunks_exact(FEAT_BLOCK))
    {
        let a: &mut [f32; FEAT_BLOCK] = a.try_into().unwrap();
        let b: &[f32; FEAT_BLOCK] = b.try_into().unwrap();
        for j in 0..FEAT_BLOCK {
            a[j] += w * b[j];
        }
    }
}

/// Output of one tile: `acc[p * nfp + ch]` (pixel-major, padded channels),
/// final transmittance, and the
/// number of splats of the tile list up to and including the last blended one
/// (0 = none) per pixel. The kernel overwrites every field, so one value can
/// be reused for tile after tile (no per-tile allocation).
#[derive(Default)]
pub(crate) struct TileOut {
    pub acc: Vec<f32>,
    pub t: Vec<f32>,
    pub last: Vec<u32>,
    pub blends: u64,
    /// The windows of every splat the tile visited, for the backward.
    pub wins: TileWins,
}

/// Inputs of one tile's compositing.
#[derive(Clone, Copy)]
pub(crate) struct TileIn<'a> {
    /// One packed record per splat ([`R_STRIDE`] floats each), and the
    /// tile's instances (record indices) in depth order.
    pub records: &'a [f32],
    pub inst: &'a [u32],
    /// Per-splat feature rows, `nfp` (padded) floats each.
    pub feats: &'a [f32],
    pub nfp: usize,
    /// The tile's top-left pixel.
    pub ox: usize,
    pub oy: usize,
    /// The image size.
    pub width: usize,
    pub height: usize,
}

/// Composites one tile and writes the result into `out` (every field
/// overwritten).
///
/// On x86-64 CPUs with AVX2 the same code is compiled a second time with
/// AVX2 enabled (runtime detection, see [`super::simd::level`]; no FMA, so
/// both paths give the same bits).
pub(crate) fn run(inp: &TileIn, out: &mut TileOut) {
    #[cfg(target_arch = "x86_64")]
    if super::simd::level() == Level::Avx2 {
        // SAFETY: `level` only reports what the CPU supports.
        return unsafe { run_avx2(inp, out) };
    }
    run_impl::<simd::Portable>(inp, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn run_avx2(inp: &TileIn, out: &mut TileOut) {
    run_impl::<simd::Avx>(inp, out)
}

#[inline(always)]
fn run_impl<S: Simd>(inp: &TileIn, out: &mut TileOut) {
    // Same code for every block count; a compile-time count lets the
    // per-blend update keep the splat's features in registers, fully
    // unrolled (0 = any count, from `nfp`).
    match inp.nfp / FEAT_BLOCK {
        1 => tile_kernel::<S, 1>(inp, out),
        2 => tile_kernel::<S, 2>(inp, out),
        3 => tile_kernel::<S, 3>(inp, out),
        4 => tile_kernel::<S, 4>(inp, out),
        _ => tile_kernel::<S, 0>(inp, out),
    }
}

#[inline(always)]
fn tile_kernel<S: Simd, const NB: usize>(inp: &TileIn, out: &mut TileOut) {
    let TileIn {
        records,
        inst,
        feats,
        nfp,
        ox,
        oy,
        width,
        height,
    } = *inp;
    out.wins.wins.clear();
    out.wins.end.clear();
    out.acc.clear();
    out.acc.resize(nfp * TILE_PIXELS, 0.0);
    // A slice local to this function (its pointer and length stay in
    // registers: stores through it cannot move them), of a length known at
    // compile time for a fixed block count.
    let acc = &mut out.acc[..if NB == 0 { nfp } else { NB * FEAT_BLOCK } * TILE_PIXELS];
    // A pixel that stopped holds its final T negated in `t`, one outside
    // the image (or padding) holds 0: either way T ≤ 0, so it takes no more
    // weight, and an active pixel has T ≥ 1e-4 > 0. Padded rows (see
    // [`ROW`]).
    let mut t = [0.0f32; PADDED_PIXELS];
    // Last-contributor count as f32 (exact below 2²⁴) keeps the lanes uniform.
    let mut last = [0.0f32; PADDED_PIXELS];
    for (q, tv) in t.iter_mut().enumerate() {
        let (x, y) = (q % ROW, q / ROW);
        if x < TILE && ox + x < width && oy + y < height {
            *tv = 1.0;
        }
    }
    let mut blends = 0u64;
    // Pixel coordinates and tile pixel indices per padded offset.
    let grid = TileGrid::new(ox, oy, |_, p| p as u32);
    let mut wins = [0u32; WIN_BUF];
    // The current splat's blends, packed: weight and tile pixel index (as
    // `u32` bits), one slot per blended pixel (plus room for the last
    // window's unspecified tail, see [`Simd::compress`]).
    let mut bw = [0.0f32; MAX_WINS * LANES + LANES];
    let mut bp = [0.0f32; MAX_WINS * LANES + LANES];
    let nrec = inst.len();
    let rec_of = |k: usize| {
        let r = inst[k] as usize * R_STRIDE;
        &records[r..r + R_STRIDE]
    };
    for k in 0..nrec {
        // Every 16 splats: stop early once every pixel has finished.
        if k % 16 == 0 && t.iter().all(|&v| v <= 0.0) {
            break;
        }
        let rec = rec_of(k);
        let sp = SplatRec::read(rec);
        let y0 = (rec[R_Y0].to_bits() as usize).max(oy);
        let y1 = (rec[R_Y1].to_bits() as usize).min(oy + TILE - 1);
        let span = Span::new(&sp, ox);
        let row = rec_row(rec);
        let feat = &feats[row * nfp..(row + 1) * nfp];
        // Feature rows are in Gaussian order, records in depth order: fetch
        // a later splat's row now so its cache miss overlaps this splat.
        // Records were just written by other tasks (not in this core's
        // cache), and the feature prefetch reads a later one's row.
        if k + PREFETCH_RECORDS < nrec {
            prefetch(rec_of(k + PREFETCH_RECORDS));
        }
        if k + PREFETCH_AHEAD < nrec {
            let r = rec_row(rec_of(k + PREFETCH_AHEAD));
            prefetch(&feats[r * nfp..(r + 1) * nfp]);
        }
        // With a compile-time block count the feature row is held in
        // registers for all of this splat's blends.
        let mut fr = [[0.0f32; FEAT_BLOCK]; NB];
        for (b, fb) in fr.iter_mut().enumerate() {
            fb.copy_from_slice(&feat[b * FEAT_BLOCK..(b + 1) * FEAT_BLOCK]);
        }
        let kk = (k + 1) as f32;
        let nw = windows(&span, &sp, ox, oy, y0, y1, &mut wins);
        let (one, tmin, zero, kk) = (S::splat(1.0), S::splat(T_MIN), S::zero(), S::splat(kk));
        // Two passes (disjoint pixels, so the order of the updates changes
        // nothing): first α and T of every window, a branch-free loop in
        // which the out-of-order core overlaps the windows' long exp
        // chains, packing the blended pixels into one list; then one loop
        // over that list (one unpredictable loop exit per splat instead of
        // one per window).
        let mut nb = 0;
        for &packed in &wins[..nw] {
            let win = &Win::unpack(packed);
            let (alpha, _) = alpha_win::<S>(&sp, &win_xy::<S>(&sp, &grid, win));
            let (qa, qb) = (win.qa, win.qb);
            let tt = S::load2(&t, qa, qb);
            // Branch-free lane logic on masks (exact: no arithmetic changes).
            // α = 0 (skipped) or T ≤ 0 (finished) give w ≤ 0, no hit, and
            // leave the pixel as it is (for α = 0, T·(1 − 0) = T); a hit
            // whose new T falls below 1e-4 stops with its T kept, negated.
            let w = S::mul(alpha, tt);
            let nt = S::mul(tt, S::sub(one, alpha));
            let keep = S::ge(nt, tmin);
            let hit = S::gt(w, zero);
            let stop = S::andnot(keep, hit);
            let blend = S::and(hit, keep);
            let held = S::select(stop, S::neg(tt), tt);
            S::store2(&mut t, qa, qb, S::select(keep, nt, held));
            let lr = S::load2(&last, qa, qb);
            S::store2(&mut last, qa, qb, S::select(blend, kk, lr));
            let m = S::movemask(blend);
            S::compress(w, m, &mut bw, nb);
            S::compress(S::load2(&grid.idx, qa, qb), m, &mut bp, nb);
            nb += m.count_ones() as usize;
            // The backward replays only windows that blended a pixel here
            // (it would find every lane of the others inactive). Nearly all
            // do, so the branch predicts well; a push per window also
            // avoids a library call for a short copy per splat.
            if m != 0 {
                out.wins.wins.push(packed);
            }
        }
        out.wins.end.push(out.wins.wins.len() as u32);
        blends += nb as u64;
        // Per blended pixel, its channels are contiguous: a few full vectors
        // per blend instead of one mostly idle lane vector per channel
        // (splats are small, so most lanes of a window are off). Blended
        // pixels are inside the tile (padding has T = 0).
        for (&w, &pb) in bw[..nb].iter().zip(&bp[..nb]) {
            // Always below TILE_PIXELS; the mask lets the compiler see it.
            let p = pb.to_bits() as usize & (TILE_PIXELS - 1);
            if NB == 0 {
                axpy_blocks(&mut acc[p * nfp..(p + 1) * nfp], w, feat);
            } else {
                let a = &mut acc[p * NB * FEAT_BLOCK..(p + 1) * NB * FEAT_BLOCK];
                for (ab, fb) in a.chunks_exact_mut(FEAT_BLOCK).zip(&fr) {
                    for j in 0..FEAT_BLOCK {
                        ab[j] += w * fb[j];
                    }
                }
            }
        }
    }
    let t_out = &mut out.t;
    let last_out = &mut out.last;
    t_out.clear();
    t_out.resize(TILE_PIXELS, 0.0);
    last_out.clear();
    last_out.resize(TILE_PIXELS, 0);
    for p in 0..TILE_PIXELS {
        let q = (p / TILE) * ROW + p % TILE;
        t_out[p] = t[q].abs();
        last_out[p] = last[q] as u32;
    }
    // Outside-image pixels report T = 1 (nothing rendered there).
    for (p, tv) in t_out.iter_mut().enumerate() {
        if ox + p % TILE >= width || oy + p / TILE >= height {
            *tv = 1.0;
        }
    }
    out.blends = blends;
}

/// A hand-made tile of 40 overlapping splats (records, feature rows, `nfp`)
/// for the tests that compare kernel builds bit for bit.
#[cfg(test)]
pub(crate) fn test_tile(nfeat: usize) -> (Vec<f32>, Vec<f32>, usize) {
    use super::layout::{
        R_IQA, R_O, R_PX, R_PY, R_QA, R_QB, R_QC, R_ROW, R_TAU, R_X0, R_X1, R_Y0, R_Y1, padded,
    };
    let nfp = padded(nfeat);
    let mut recs = Vec::new();
    let mut feats = vec![0.0f32; 40 * nfp];
    for k in 0..40 {
        let f = k as f32;
        let mut r = vec![0.0f32; R_STRIDE];
        r[R_PX] = 3.0 + (f * 1.37) % 12.0;
        r[R_PY] = 2.0 + (f * 2.11) % 13.0;
        r[R_QA] = 0.2 + 0.01 * f;
        r[R_QB] = 0.03 * ((k % 5) as f32 - 2.0);
        r[R_QC] = 0.3 - 0.004 * f;
        r[R_O] = 0.3 + 0.017 * f;
        let int = |v: f32| f32::from_bits(v as u32);
        r[R_X0] = int((r[R_PX] - 6.0).ceil().max(0.0));
        r[R_X1] = int((r[R_PX] + 6.0).floor().min(15.0));
        r[R_Y0] = int((r[R_PY] - 6.0).ceil().max(0.0));
        r[R_Y1] = int((r[R_PY] + 6.0).floor().min(15.0));
        let sc = super::window::span_consts(r[R_QA], r[R_QB], r[R_QC], r[R_O]);
        r[R_TAU..R_IQA + 1].copy_from_slice(&sc);
        // Ranks in reverse so the feature lookup is exercised.
        let rank = 39 - k;
        r[R_ROW] = f32::from_bits(rank as u32);
        for j in 0..nfeat {
            feats[rank * nfp + j] = 0.1 * (j as f32 + f);
        }
        recs.extend(r);
    }
    (recs, feats, nfp)
}

/// [`TileIn`] of [`test_tile`]'s tile: origin (0, 0) in a 16×14 image.
#[cfg(test)]
pub(crate) fn test_tile_in<'a>(
    records: &'a [f32],
    inst: &'a [u32],
    feats: &'a [f32],
    nfp: usize,
) -> TileIn<'a> {
    TileIn {
        records,
        inst,
        feats,
        nfp,
        ox: 0,
        oy: 0,
        width: 16,
        height: 14,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 build and the baseline build of the tile kernel give the
    /// same bits (no FMA contraction in either).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_path_matches_baseline_bits() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        for nfeat in [5, 22, 40] {
            let (recs, feats, nfp) = test_tile(nfeat);
            let mut a = TileOut::default();
            let inst: Vec<u32> = (0..(recs.len() / R_STRIDE) as u32).collect();
            let inp = test_tile_in(&recs, &inst, &feats, nfp);
            run_impl::<simd::Portable>(&inp, &mut a);
            let mut b = TileOut::default();
            // SAFETY: AVX2 checked above.
            unsafe { run_avx2(&inp, &mut b) };
            assert_eq!(a.acc, b.acc);
            assert_eq!(a.t, b.t);
            assert_eq!(a.last, b.last);
            assert!(a.last.iter().any(|&v| v > 10));
        }
    }
}
