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
/// per-pixel tests of [`alpha_win`] still decide).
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

    /// Per row `oy + r` of the tile with origin (`ox`, `oy`): tile-local
    /// columns `c0[r]..=c1[r]` (integer-valued) outside which no pixel can
    /// have α ≥ 1/255, and `ok[r] = false` when no pixel of the row can. All
    /// [`TILE`] rows at once on lane arrays, so it vectorises (the scalar
    /// form, one square root and two roundings per row, cost more than the
    /// α of a small splat's row).
    #[inline(always)]
    pub fn cols_tile(
        &self,
        s: &SplatRec,
        ox: usize,
        oy: usize,
    ) -> ([f32; TILE], [f32; TILE], [bool; TILE]) {
        let (x0f, x1f) = (self.x0 as f32, self.x1 as f32);
        let (oxf, oyf) = (ox as f32, oy as f32);
        let mut c0 = [0.0f32; TILE];
        let mut c1 = [0.0f32; TILE];
        let mut ok = [false; TILE];
        for r in 0..TILE {
            let dy = (oyf + r as f32) - s.py;
            let smin = 0.5 * dy * dy * self.schur;
            // σ(dx) ≤ τ ⇔ |dx − dx*| ≤ sqrt(2(τ − σmin)/Qa), dx* = −Qb dy / Qa.
            // The f32 rounding of the centre and half-width is below 1e-3 px
            // for any image under ~10k px; the margin covers it many times
            // over (a whole pixel made a third of the rows one window too
            // wide).
            let half = (2.0 * (self.tau - smin) * self.inv_qa).sqrt() + 0.25;
            let c = s.px - s.qb * dy * self.inv_qa;
            let lo = (c - half).ceil();
            let hi = (c + half).floor();
            // Degenerate numbers cannot bound the row: keep the whole box.
            let nan = lo.is_nan() | hi.is_nan();
            let reject = !nan & ((lo > hi) | (hi < x0f) | (lo > x1f));
            let a = if nan { x0f } else { lo.max(x0f) };
            let b = if nan { x1f } else { hi.min(x1f) };
            // (NaN σmin keeps the row, like NaN bounds do.)
            let off = smin > self.tau;
            let empty = a > b;
            ok[r] = !off & !reject & !empty;
            c0[r] = a - oxf;
            c1[r] = b - oxf;
        }
        (c0, c1, ok)
    }
}

/// Lanes per half window.
pub(crate) const HALF: usize = LANES / 2;

/// One window of [`LANES`] pixels of a splat: lanes `0..HALF` are tile-local
/// columns `ca..` of image row `ya`, lanes `HALF..` columns `cb..` of row
/// `yb`. A plain window is `HALF` + `HALF` consecutive pixels of one row; two
/// narrow rows of a small splat share one window (half each) instead of
/// taking one mostly idle window each. Which pixels share a window never
/// changes a pixel's result: each is decided on its own.
#[derive(Clone, Copy)]
pub(crate) struct Win {
    pub ca: usize,
    pub ya: usize,
    pub cb: usize,
    pub yb: usize,
}

impl Win {
    #[inline(always)]
    pub fn row(c: usize, y: usize) -> Self {
        Self {
            ca: c,
            ya: y,
            cb: c + HALF,
            yb: y,
        }
    }

    /// Offsets of the two halves in the padded tile state (see [`ROW`]).
    #[inline(always)]
    pub fn q(&self, oy: usize) -> (usize, usize) {
        (
            (self.ya - oy) * ROW + self.ca,
            (self.yb - oy) * ROW + self.cb,
        )
    }

    /// Unpadded tile-local index of lane `l`'s pixel.
    #[inline(always)]
    pub fn pixel(&self, oy: usize, l: usize) -> usize {
        if l < HALF {
            (self.ya - oy) * TILE + self.ca + l
        } else {
            (self.yb - oy) * TILE + self.cb + l - HALF
        }
    }
}

/// Most windows one splat can need in one tile (two per row).
pub(crate) const MAX_WINS: usize = 2 * TILE;

/// Windows covering every pixel of rows `y0..=y1` (rows of the tile at
/// origin (`ox`, `oy`)) that [`Span::cols_tile`] keeps, written to `wins`; returns how many. Wide rows
/// get consecutive plain windows from their first column, two neighbouring
/// rows that both fit in `HALF` columns share one window. (A list rather
/// than a callback, so the kernels' loop bodies stay in their AVX2 build.)
#[inline(always)]
pub(crate) fn windows(
    span: &Span,
    s: &SplatRec,
    ox: usize,
    oy: usize,
    y0: usize,
    y1: usize,
    wins: &mut [Win; MAX_WINS],
) -> usize {
    let (c0s, c1s, oks) = span.cols_tile(s, ox, oy);
    let mut n = 0;
    let mut f = |w: Win| {
        wins[n] = w;
        n += 1;
    };
    // A narrow row waiting for its next row: (y, c0, c1).
    let mut pend: Option<(usize, usize, usize)> = None;
    for y in y0..=y1 {
        let r = y - oy;
        if !oks[r] {
            continue;
        }
        // Integer-valued and within the tile: exact conversions.
        let (c0, c1) = (c0s[r] as usize, c1s[r] as usize);
        if c1 - c0 < HALF {
            if let Some((yp, p0, p1)) = pend {
                let (lo, hi) = (p0.min(c0), p1.max(c1));
                if yp + 1 == y && hi - lo < HALF {
                    f(Win {
                        ca: lo,
                        ya: yp,
                        cb: lo,
                        yb: y,
                    });
                    pend = None;
                    continue;
                }
                f(Win::row(p0, yp));
            }
            pend = Some((y, c0, c1));
            continue;
        }
        if let Some((yp, p0, _)) = pend.take() {
            f(Win::row(p0, yp));
        }
        for cx in (c0..=c1).step_by(LANES) {
            f(Win::row(cx, y));
        }
    }
    if let Some((yp, p0, _)) = pend {
        f(Win::row(p0, yp));
    }
    n
}

/// Pixel centre `u` and offsets `dx = u − px`, `dy = y − py` of each lane of
/// window `w` (tile origin column `ox`).
#[inline(always)]
pub(crate) fn win_xy(
    s: &SplatRec,
    ox: usize,
    w: &Win,
) -> ([f32; LANES], [f32; LANES], [f32; LANES]) {
    let (ua, ub) = ((ox + w.ca) as f32, (ox + w.cb) as f32);
    let (dya, dyb) = (w.ya as f32 - s.py, w.yb as f32 - s.py);
    let mut u = [0.0f32; LANES];
    let mut dx = [0.0f32; LANES];
    let mut dy = [0.0f32; LANES];
    for l in 0..LANES {
        // Integer-valued, so exact however it is formed.
        u[l] = if l < HALF {
            ua + l as f32
        } else {
            ub + (l - HALF) as f32
        };
        dx[l] = u[l] - s.px;
        dy[l] = if l < HALF { dya } else { dyb };
    }
    (u, dx, dy)
}

/// α of one splat for the pixels of a window (lane centres `u`, offsets
/// `dx`, `dy` from [`win_xy`]): `alpha[l]` is 0 where the pixel is skipped
/// (outside the pixel box, σ < 0, α < 1/255), `e[l] = exp(−σ)`. Forward and
/// backward both call this, so they make bit-identical decisions.
#[inline(always)]
pub(crate) fn alpha_win(
    s: &SplatRec,
    u: &[f32; LANES],
    dx: &[f32; LANES],
    dy: &[f32; LANES],
    alpha: &mut [f32; LANES],
    e: &mut [f32; LANES],
) {
    for l in 0..LANES {
        let sg = sigma(s.qa, s.qb, s.qc, dx[l], dy[l]);
        let ee = exp_neg(sg);
        let a = (s.o * ee).min(ALPHA_MAX);
        let valid = (u[l] >= s.bx0) & (u[l] <= s.bx1) & (sg >= 0.0) & (a >= ALPHA_MIN);
        alpha[l] = if valid { a } else { 0.0 };
        e[l] = ee;
    }
}

/// The `LANES` values of window halves at `qa` and `qb` of a padded array.
#[inline(always)]
pub(crate) fn load_win(a: &[f32], (qa, qb): (usize, usize)) -> [f32; LANES] {
    let mut v = [0.0f32; LANES];
    v[..HALF].copy_from_slice(&a[qa..qa + HALF]);
    v[HALF..].copy_from_slice(&a[qb..qb + HALF]);
    v
}

/// Writes back what [`load_win`] read.
#[inline(always)]
pub(crate) fn store_win(a: &mut [f32], (qa, qb): (usize, usize), v: &[f32; LANES]) {
    a[qa..qa + HALF].copy_from_slice(&v[..HALF]);
    a[qb..qb + HALF].copy_from_slice(&v[HALF..]);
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
    let mut wins = [Win::row(0, 0); MAX_WINS];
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
        let nw = windows(&span, &sp, ox, oy, y0, y1, &mut wins);
        for win in &wins[..nw] {
            let (u, dx, dy) = win_xy(&sp, ox, win);
            alpha_win(&sp, &u, &dx, &dy, &mut alpha, &mut e);
            let qw = win.q(oy);
            let mut tr = load_win(&t, qw);
            let mut sr = load_win(&t_stop, qw);
            let mut lr = load_win(&last, qw);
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
            store_win(&mut t, qw, &tr);
            store_win(&mut t_stop, qw, &sr);
            store_win(&mut last, qw, &lr);
            let mut mask = 0u32;
            for (l, &b) in blend_m.iter().enumerate() {
                mask |= (b & 1) << l;
            }
            blends += mask.count_ones() as u64;
            // Per blended pixel, its channels are contiguous: a few full
            // vectors per blend instead of one mostly idle lane vector per
            // channel (splats are small, so most lanes of a window are off).
            while mask != 0 {
                let l = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                // Blended pixels are inside the tile (padding has T = 0).
                let p = win.pixel(oy, l);
                axpy_blocks(&mut acc[p * nfp..(p + 1) * nfp], wrow[l], feat);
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

    /// The windows of a splat cover every pixel its exact α test keeps
    /// (so the 0.25 px column margin and the row pairing lose nothing), and
    /// no pixel twice (which would blend it twice).
    #[test]
    fn windows_cover_every_kept_pixel_once() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let (ox, oy) = (32usize, 16usize);
        let mut kept = 0;
        for _ in 0..3000 {
            let px = ox as f32 - 4.0 + 24.0 * rnd();
            let py = oy as f32 - 4.0 + 24.0 * rnd();
            // Conic of a random (often thin, often tiny) ellipse.
            let (sa, sb) = (0.3 + 6.0 * rnd() * rnd(), 0.3 + 6.0 * rnd() * rnd());
            let th = std::f32::consts::TAU * rnd();
            let (c, s) = (th.cos(), th.sin());
            let (ia, ib) = (1.0 / (sa * sa), 1.0 / (sb * sb));
            let sp = SplatRec {
                px,
                py,
                qa: c * c * ia + s * s * ib,
                qb: c * s * (ia - ib),
                qc: s * s * ia + c * c * ib,
                o: 0.01 + 0.99 * rnd(),
                bx0: (px - 30.0).ceil().max(0.0),
                bx1: (px + 30.0).floor().min(200.0),
            };
            let span = Span::new(&sp, ox);
            let mut wins = [Win::row(0, 0); MAX_WINS];
            let nw = windows(&span, &sp, ox, oy, oy, oy + TILE - 1, &mut wins);
            let mut cover = [0u32; TILE_PIXELS];
            let mut lane_alpha = [0.0f32; TILE_PIXELS];
            for w in &wins[..nw] {
                let (u, dx, dy) = win_xy(&sp, ox, w);
                let (mut a, mut e) = ([0.0; LANES], [0.0; LANES]);
                alpha_win(&sp, &u, &dx, &dy, &mut a, &mut e);
                for (l, &al) in a.iter().enumerate() {
                    let col = if l < HALF { w.ca + l } else { w.cb + l - HALF };
                    if col < TILE {
                        let p = w.pixel(oy, l);
                        cover[p] += 1;
                        lane_alpha[p] = al;
                    }
                }
            }
            for y in 0..TILE {
                for x in 0..TILE {
                    let p = y * TILE + x;
                    assert!(cover[p] <= 1, "pixel covered twice");
                    // Single-pixel α from a window that starts at the pixel.
                    let w = Win::row(x, oy + y);
                    let (u, dx, dy) = win_xy(&sp, ox, &w);
                    let (mut a, mut e) = ([0.0; LANES], [0.0; LANES]);
                    alpha_win(&sp, &u, &dx, &dy, &mut a, &mut e);
                    if a[0] > 0.0 {
                        kept += 1;
                        assert_eq!(cover[p], 1, "kept pixel ({x}, {y}) not covered");
                        assert_eq!(lane_alpha[p].to_bits(), a[0].to_bits());
                    }
                }
            }
        }
        assert!(
            kept > 10_000,
            "too few kept pixels to mean anything: {kept}"
        );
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
