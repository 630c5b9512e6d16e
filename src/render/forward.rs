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
/// Row of the splat in the per-splat feature array (`u32` bits), so records
/// stay small whatever the channel count.
pub(crate) const R_ROW: usize = 10;
/// Floats per record.
pub(crate) const R_STRIDE: usize = 11;
/// Feature rows are padded to a multiple of this many channels (zeros), so
/// per-pixel channel loops run on whole 8-wide vectors.
pub(crate) const FEAT_BLOCK: usize = 8;

/// `n` rounded up to a whole number of [`FEAT_BLOCK`]s (at least one).
pub(crate) fn padded(n: usize) -> usize {
    n.div_ceil(FEAT_BLOCK).max(1) * FEAT_BLOCK
}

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

/// Feature row stored in a record.
#[inline(always)]
pub(crate) fn rec_row(rec: &[f32]) -> usize {
    rec[R_ROW].to_bits() as usize
}

/// How many splats ahead the tile loops prefetch feature rows.
pub(crate) const PREFETCH_AHEAD: usize = 4;

/// Asks the CPU to start loading `s` into cache (a hint: no effect on
/// results, a no-op off x86-64).
#[inline(always)]
pub(crate) fn prefetch(s: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // One hint per 64-byte line, plus the last element's line.
        for j in (0..s.len()).step_by(16).chain(s.len().checked_sub(1)) {
            // SAFETY: prefetching never faults; the address is in bounds.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(s.as_ptr().add(j) as *const i8) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = s;
}

pub(crate) const ALPHA_MAX: f32 = 0.99;
pub(crate) const ALPHA_MIN: f32 = 1.0 / 255.0;
pub(crate) const T_MIN: f32 = 1e-4;

/// `exp(−s)` for `s ≥ 0`, accurate to a few ulp, written with plain
/// arithmetic and bit operations (no libm call, no float→int cast) so it
/// vectorises on baseline x86-64 and ARM. `s` is clamped to [0, 30]; beyond
/// that α is far below 1/255 anyway.
#[inline(always)]
pub(crate) fn exp_neg(s: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5·2²³: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let x = -s.clamp(0.0, 30.0);
    let kf = x * LOG2E + MAGIC;
    let n = kf - MAGIC;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // bits(kf) = 0x4B40_0000 + n, so 2ⁿ has bits (n + 127) << 23.
    let bits = kf.to_bits().wrapping_sub(0x4B40_0000 - 127) << 23;
    f32::from_bits(bits) * p
}

/// σ of pixel offset (dx, dy) = pixel − centre.
#[inline(always)]
pub(crate) fn sigma(qa: f32, qb: f32, qc: f32, dx: f32, dy: f32) -> f32 {
    0.5 * (qa * dx * dx + qc * dy * dy) + qb * dx * dy
}

/// One splat's parameters as read from its record.
#[derive(Clone, Copy)]
pub(crate) struct SplatRec {
    pub px: f32,
    pub py: f32,
    pub qa: f32,
    pub qb: f32,
    pub qc: f32,
    pub o: f32,
    pub bx0: f32,
    pub bx1: f32,
}

impl SplatRec {
    #[inline(always)]
    pub fn read(rec: &[f32]) -> Self {
        Self {
            px: rec[R_PX],
            py: rec[R_PY],
            qa: rec[R_QA],
            qb: rec[R_QB],
            qc: rec[R_QC],
            o: rec[R_O],
            bx0: rec[R_X0],
            bx1: rec[R_X1],
        }
    }
}

/// Pixels processed together (a window of one tile row).
pub(crate) const LANES: usize = 8;
/// Row stride of the per-pixel tile state: a tile row plus one window of
/// padding, so a window may start at any column. Padding pixels are
/// "finished" (T = 0, last = 0), so they never take weight.
pub(crate) const ROW: usize = TILE + LANES;
/// Size of the padded per-pixel tile state.
pub(crate) const PADDED_PIXELS: usize = TILE * ROW;

/// Per-splat bounds of the region where α ≥ 1/255 is possible, used to skip
/// rows and chunks that no pixel of could pass (pure work saving: the
/// per-pixel tests of [`alpha_row`] still decide).
#[derive(Clone, Copy)]
pub(crate) struct Span {
    /// σ threshold ln(255·o), with slack far above f32 rounding.
    tau: f32,
    /// Schur complement det(Q)/Qa: σ_min(dy) = ½ dy² · schur.
    schur: f32,
    inv_qa: f32,
    x0: usize,
    x1: usize,
}

impl Span {
    #[inline(always)]
    pub fn new(s: &SplatRec, ox: usize) -> Self {
        Self {
            tau: (255.0 * s.o).ln() + 0.05,
            schur: (s.qa * s.qc - s.qb * s.qb) / s.qa,
            inv_qa: 1.0 / s.qa,
            x0: (s.bx0 as usize).max(ox),
            x1: (s.bx1 as usize).min(ox + TILE - 1),
        }
    }

    /// Tile-local columns `c0..=c1` of row `y` (tile origin `ox`) outside
    /// which no pixel can have α ≥ 1/255; `None` when the row cannot. The
    /// kernels cover them with windows of [`LANES`] pixels starting at `c0`
    /// (a small splat's row then costs one window, not two aligned halves).
    #[inline(always)]
    pub fn cols(&self, s: &SplatRec, ox: usize, y: usize) -> Option<(usize, usize)> {
        let dy = y as f32 - s.py;
        let smin = 0.5 * dy * dy * self.schur;
        if smin > self.tau {
            return None;
        }
        // σ(dx) ≤ τ ⇔ |dx − dx*| ≤ sqrt(2(τ − σmin)/Qa), dx* = −Qb dy / Qa.
        // The f32 rounding of the centre and half-width is below 1e-3 px for
        // any image under ~10k px; the margin covers it many times over
        // (a whole pixel made a third of the rows one window too wide).
        let half = (2.0 * (self.tau - smin) * self.inv_qa).sqrt() + 0.25;
        let c = s.px - s.qb * dy * self.inv_qa;
        let lo = (c - half).ceil();
        let hi = (c + half).floor();
        let (x0, x1) = if lo.is_nan() || hi.is_nan() {
            // Cannot bound (degenerate numbers): keep the whole box.
            (self.x0, self.x1)
        } else {
            if lo > hi || hi < self.x0 as f32 || lo > self.x1 as f32 {
                return None;
            }
            (self.x0.max(lo as usize), self.x1.min(hi as usize))
        };
        if x0 > x1 {
            return None;
        }
        Some((x0 - ox, x1 - ox))
    }
}

/// α of one splat for `LANES` pixels of a tile row starting at pixel column
/// `ox`, row `y`: `alpha[l]` is 0 where the pixel is skipped (outside the
/// pixel box, σ < 0, α < 1/255), `e[l] = exp(−σ)`. Forward and backward both
/// call this, so they make bit-identical decisions.
#[inline(always)]
pub(crate) fn alpha_row(
    s: &SplatRec,
    ox: usize,
    y: usize,
    alpha: &mut [f32; LANES],
    e: &mut [f32; LANES],
) {
    let dy = y as f32 - s.py;
    let u0 = ox as f32;
    for l in 0..LANES {
        let u = u0 + l as f32;
        let dx = u - s.px;
        let sg = sigma(s.qa, s.qb, s.qc, dx, dy);
        let ee = exp_neg(sg);
        let a = (s.o * ee).min(ALPHA_MAX);
        let valid = (u >= s.bx0) & (u <= s.bx1) & (sg >= 0.0) & (a >= ALPHA_MIN);
        alpha[l] = if valid { a } else { 0.0 };
        e[l] = ee;
    }
}

/// Output of one tile: `acc[p * nfp + ch]` (pixel-major, padded channels),
/// final transmittance, and the
/// number of splats of the tile list up to and including the last blended one
/// (0 = none) per pixel.
pub(crate) struct TileOut {
    pub acc: Vec<f32>,
    pub t: Vec<f32>,
    pub last: Vec<u32>,
    pub blends: u64,
}

/// Composites one tile. `records` are the tile's packed instances in depth
/// order ([`R_STRIDE`] floats each); `feats` holds `nfp` (padded) features per
/// feature row; `(ox, oy)` is the tile's top-left pixel and `(width, height)`
/// the image size.
///
/// On x86-64 CPUs with AVX2 the same code is compiled a second time with
/// AVX2 enabled (runtime detection; no FMA, so both paths give the same bits).
pub(crate) fn render_tile(
    records: &[f32],
    feats: &[f32],
    nfp: usize,
    ox: usize,
    oy: usize,
    width: usize,
    height: usize,
) -> TileOut {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { render_tile_avx2(records, feats, nfp, ox, oy, width, height) };
    }
    render_tile_impl(records, feats, nfp, ox, oy, width, height)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn render_tile_avx2(
    records: &[f32],
    feats: &[f32],
    nfp: usize,
    ox: usize,
    oy: usize,
    width: usize,
    height: usize,
) -> TileOut {
    render_tile_impl(records, feats, nfp, ox, oy, width, height)
}

#[inline(always)]
fn render_tile_impl(
    records: &[f32],
    feats: &[f32],
    nfp: usize,
    ox: usize,
    oy: usize,
    width: usize,
    height: usize,
) -> TileOut {
    let mut acc = vec![0.0f32; nfp * TILE_PIXELS];
    // A finished pixel (stopped, or outside the image) has T = 0 in `t`, so
    // it takes no more weight; its real final T is kept in `t_stop`.
    // Padded rows (see [`ROW`]).
    let mut t = [0.0f32; PADDED_PIXELS];
    let mut t_stop = [0.0f32; PADDED_PIXELS];
    // Last-contributor count as f32 (exact below 2²⁴) keeps the lanes uniform.
    let mut last = [0.0f32; PADDED_PIXELS];
    for (q, tv) in t.iter_mut().enumerate() {
        let (x, y) = (q % ROW, q / ROW);
        if x < TILE && ox + x < width && oy + y < height {
            *tv = 1.0;
        }
    }
    let mut blends = 0u64;
    let mut wrow = [0.0f32; LANES];
    let mut alpha = [0.0f32; LANES];
    let mut e = [0.0f32; LANES];
    let nrec = records.len() / R_STRIDE;
    for k in 0..nrec {
        // Every 16 splats: stop early once every pixel has finished.
        if k % 16 == 0 && t.iter().all(|&v| v == 0.0) {
            break;
        }
        let rec = &records[k * R_STRIDE..(k + 1) * R_STRIDE];
        let sp = SplatRec::read(rec);
        let y0 = (rec[R_Y0] as usize).max(oy);
        let y1 = (rec[R_Y1] as usize).min(oy + TILE - 1);
        let span = Span::new(&sp, ox);
        let row = rec_row(rec);
        let feat = &feats[row * nfp..(row + 1) * nfp];
        // Feature rows are in Gaussian order, records in depth order: fetch
        // a later splat's row now so its cache miss overlaps this splat.
        if k + PREFETCH_AHEAD < nrec {
            let r = rec_row(&records[(k + PREFETCH_AHEAD) * R_STRIDE..]);
            prefetch(&feats[r * nfp..(r + 1) * nfp]);
        }
        let kk = (k + 1) as f32;
        for y in y0..=y1 {
            let Some((c0, c1)) = span.cols(&sp, ox, y) else {
                continue;
            };
            for cx in (c0..=c1).step_by(LANES) {
                let q = (y - oy) * ROW + cx;
                alpha_row(&sp, ox + cx, y, &mut alpha, &mut e);
                let tr: &mut [f32; LANES] = (&mut t[q..q + LANES]).try_into().unwrap();
                let sr: &mut [f32; LANES] = (&mut t_stop[q..q + LANES]).try_into().unwrap();
                let lr: &mut [f32; LANES] = (&mut last[q..q + LANES]).try_into().unwrap();
                // Branch-free lane logic on bit masks, so it compiles to
                // vector compares and selects (exact: no arithmetic changes).
                let mut blend_m = [0u32; LANES];
                for l in 0..LANES {
                    // a = 0 (skipped) or tt = 0 (finished) give w = 0 and leave
                    // the pixel as it is; a non-finished pixel has tt ≥ 1e-4.
                    let tt = tr[l];
                    let w = alpha[l] * tt;
                    let nt = tt * (1.0 - alpha[l]);
                    let keep = ((nt >= T_MIN) as u32).wrapping_neg();
                    let hit = ((w > 0.0) as u32).wrapping_neg();
                    let stop = hit & !keep;
                    let blend = hit & keep;
                    wrow[l] = f32::from_bits(w.to_bits() & keep);
                    tr[l] = f32::from_bits(nt.to_bits() & keep);
                    sr[l] = f32::from_bits((tt.to_bits() & stop) | (sr[l].to_bits() & !stop));
                    lr[l] = f32::from_bits((kk.to_bits() & blend) | (lr[l].to_bits() & !blend));
                    blend_m[l] = blend;
                }
                let mut mask = 0u32;
                for (l, &b) in blend_m.iter().enumerate() {
                    mask |= (b & 1) << l;
                }
                blends += mask.count_ones() as u64;
                // Per blended pixel, its channels are contiguous: a few full
                // vectors per blend instead of one mostly idle lane vector per
                // channel (splats are small, so most lanes of a chunk are off).
                while mask != 0 {
                    let l = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    // Blended pixels are inside the tile (padding has T = 0).
                    let p = (y - oy) * TILE + cx + l;
                    axpy_blocks(&mut acc[p * nfp..(p + 1) * nfp], wrow[l], feat);
                }
            }
        }
    }
    let mut t_out = vec![0.0f32; TILE_PIXELS];
    let mut last_out = vec![0u32; TILE_PIXELS];
    for p in 0..TILE_PIXELS {
        let q = (p / TILE) * ROW + p % TILE;
        t_out[p] = if t[q] > 0.0 { t[q] } else { t_stop[q] };
        last_out[p] = last[q] as u32;
    }
    // Outside-image pixels report T = 1 (nothing rendered there).
    for (p, tv) in t_out.iter_mut().enumerate() {
        if ox + p % TILE >= width || oy + p / TILE >= height {
            *tv = 1.0;
        }
    }
    TileOut {
        acc,
        t: t_out,
        last: last_out,
        blends,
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
        let nfeat = 5;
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
            r[R_X0] = (r[R_PX] - 6.0).ceil().max(0.0);
            r[R_X1] = (r[R_PX] + 6.0).floor().min(15.0);
            r[R_Y0] = (r[R_PY] - 6.0).ceil().max(0.0);
            r[R_Y1] = (r[R_PY] + 6.0).floor().min(15.0);
            // Ranks in reverse so the feature lookup is exercised.
            let rank = 39 - k;
            r[R_ROW] = f32::from_bits(rank as u32);
            for j in 0..nfeat {
                feats[rank * nfp + j] = 0.1 * (j as f32 + f);
            }
            recs.extend(r);
        }
        let a = render_tile_impl(&recs, &feats, nfp, 0, 0, 16, 14);
        // SAFETY: AVX2 checked above.
        let b = unsafe { render_tile_avx2(&recs, &feats, nfp, 0, 0, 16, 14) };
        assert_eq!(a.acc, b.acc);
        assert_eq!(a.t, b.t);
        assert_eq!(a.last, b.last);
        assert!(a.last.iter().any(|&v| v > 10));
    }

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
