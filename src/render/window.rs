//! Geometry of one splat over a 16×16 tile, shared by the forward and
//! backward kernels so both make bit-identical decisions: the α / T
//! constants, `exp(−σ)`, per-row column spans and the 8-lane pixel windows
//! that cover them.

use super::layout::{R_IQA, R_O, R_PX, R_PY, R_QA, R_QB, R_QC, R_SCHUR, R_TAU, R_X0, R_X1, TILE};
use super::simd::Simd;

pub(crate) const ALPHA_MAX: f32 = 0.99;
pub(crate) const ALPHA_MIN: f32 = 1.0 / 255.0;
pub(crate) const T_MIN: f32 = 1e-4;

/// `exp(−s)` per lane for `s ≥ 0`, accurate to a few ulp, from plain
/// arithmetic and bit operations (no libm call, no float→int cast). `s` is
/// clamped to [0, 30]; beyond that α is far below 1/255 anyway.
#[inline(always)]
pub(crate) fn exp_neg<S: Simd>(s: S::V) -> S::V {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5·2²³: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let c = S::splat;
    let x = S::neg(S::max(S::min(s, c(30.0)), c(0.0)));
    let kf = S::add(S::mul(x, c(LOG2E)), c(MAGIC));
    let n = S::sub(kf, c(MAGIC));
    let r = S::sub(S::sub(x, S::mul(n, c(LN2_HI))), S::mul(n, c(LN2_LO)));
    // Degree-6 Taylor polynomial in Estrin's form: the same terms as
    // Horner's rule with a dependency chain half as long.
    let r2 = S::mul(r, r);
    let r4 = S::mul(r2, r2);
    let lo = S::add(
        S::add(c(1.0), r),
        S::mul(r2, S::add(c(0.5), S::mul(r, c(1.0 / 6.0)))),
    );
    let hi = S::add(
        S::add(c(1.0 / 24.0), S::mul(r, c(1.0 / 120.0))),
        S::mul(r2, c(1.0 / 720.0)),
    );
    let p = S::add(lo, S::mul(r4, hi));
    // bits(kf) = 0x4B40_0000 + n, so 2ⁿ has bits (n + 127) << 23.
    S::mul(S::pow2_bits(kf, 0x4B40_0000 - 127), p)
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
    /// The pixel box's first and last column, as integers and as floats.
    pub ix0: u32,
    pub ix1: u32,
    pub bx0: f32,
    pub bx1: f32,
    /// [`span_consts`] of the splat: σ threshold ln(255·o) with slack,
    /// Schur complement det(Q)/Qa (σ_min(dy) = ½ dy² · schur), 1/Qa.
    pub tau: f32,
    pub schur: f32,
    pub inv_qa: f32,
}

/// Per-splat constants of [`Span`]: the σ threshold ln(255·o) (with slack
/// far above f32 rounding), the Schur complement det(Q)/Qa (σ_min(dy) =
/// ½ dy² · schur) and 1/Qa. Computed once per splat in the projection, not
/// per tile instance (a logarithm and two divisions).
#[inline]
pub(crate) fn span_consts(qa: f32, qb: f32, qc: f32, o: f32) -> [f32; 3] {
    [(255.0 * o).ln() + 0.05, (qa * qc - qb * qb) / qa, 1.0 / qa]
}

impl SplatRec {
    #[inline(always)]
    pub fn read(rec: &[f32]) -> Self {
        let (ix0, ix1) = (rec[R_X0].to_bits(), rec[R_X1].to_bits());
        Self {
            ix0,
            ix1,
            px: rec[R_PX],
            py: rec[R_PY],
            qa: rec[R_QA],
            qb: rec[R_QB],
            qc: rec[R_QC],
            o: rec[R_O],
            bx0: ix0 as f32,
            bx1: ix1 as f32,
            tau: rec[R_TAU],
            schur: rec[R_SCHUR],
            inv_qa: rec[R_IQA],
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
    /// The splat's pixel box clipped to the tile's columns (image columns).
    x0: usize,
    x1: usize,
}

impl Span {
    #[inline(always)]
    pub fn new(s: &SplatRec, ox: usize) -> Self {
        Self {
            x0: (s.ix0 as usize).max(ox),
            x1: (s.ix1 as usize).min(ox + TILE - 1),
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
            let smin = 0.5 * dy * dy * s.schur;
            // σ(dx) ≤ τ ⇔ |dx − dx*| ≤ sqrt(2(τ − σmin)/Qa), dx* = −Qb dy / Qa.
            // The f32 rounding of the centre and half-width is below 1e-3 px
            // for any image under ~10k px; the margin covers it many times
            // over (a whole pixel made a third of the rows one window too
            // wide).
            let half = (2.0 * (s.tau - smin) * s.inv_qa).sqrt() + 0.25;
            let c = s.px - s.qb * dy * s.inv_qa;
            let lo = (c - half).ceil();
            let hi = (c + half).floor();
            // Degenerate numbers cannot bound the row: keep the whole box.
            let nan = lo.is_nan() | hi.is_nan();
            let reject = !nan & ((lo > hi) | (hi < x0f) | (lo > x1f));
            let a = if nan { x0f } else { lo.max(x0f) };
            let b = if nan { x1f } else { hi.min(x1f) };
            // (NaN σmin keeps the row, like NaN bounds do.)
            let off = smin > s.tau;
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

/// One window of [`LANES`] pixels of a splat: lanes `0..HALF` are the
/// pixels at offsets `qa..qa + HALF` of the padded tile state (see [`ROW`]),
/// lanes `HALF..` those at `qb..`. [`windows`] makes the halves start at
/// multiples of `HALF` columns and pairs consecutive halves, of one row or
/// of two. Which pixels share a window never changes a pixel's result: each
/// is decided on its own.
#[derive(Clone, Copy)]
pub(crate) struct Win {
    pub qa: usize,
    pub qb: usize,
}

impl Win {
    /// `LANES` consecutive pixels of tile row `r` from tile column `c`.
    #[inline(always)]
    #[cfg(test)]
    pub fn row(c: usize, r: usize) -> Self {
        Self {
            qa: r * ROW + c,
            qb: r * ROW + c + HALF,
        }
    }

    /// The window as one `u32` (offsets are below 2¹⁶); [`Win::unpack`]
    /// inverts it.
    #[inline(always)]
    #[cfg(test)]
    pub fn pack(&self) -> u32 {
        self.qa as u32 | (self.qb as u32) << 16
    }

    /// The window [`Win::pack`] stored.
    #[inline(always)]
    pub fn unpack(v: u32) -> Self {
        Self {
            qa: (v & 0xffff) as usize,
            qb: (v >> 16) as usize,
        }
    }

    /// Tile row and column of lane `l`'s pixel.
    #[cfg(test)]
    pub fn pixel(&self, l: usize) -> (usize, usize) {
        let q = if l < HALF {
            self.qa + l
        } else {
            self.qb + l - HALF
        };
        (q / ROW, q % ROW)
    }
}

/// Per offset `q` of the padded tile state of the tile with origin (`ox`,
/// `oy`): the image column and row of the pixel centre (exact integers as
/// f32), and the bits of `index(q, p)` for `p` the unpadded tile pixel index
/// (`y · TILE + x`; padding columns give values past their row, which only
/// lanes that never take weight see). Built once per tile, so a window's
/// coordinates are two loads instead of conversions and shuffles.
pub(crate) struct TileGrid {
    pub u: [f32; PADDED_PIXELS],
    pub v: [f32; PADDED_PIXELS],
    pub idx: [f32; PADDED_PIXELS],
}

impl TileGrid {
    #[inline(always)]
    pub fn new(ox: usize, oy: usize, index: impl Fn(usize, usize) -> u32) -> Self {
        let mut g = Self {
            u: [0.0; PADDED_PIXELS],
            v: [0.0; PADDED_PIXELS],
            idx: [0.0; PADDED_PIXELS],
        };
        for q in 0..PADDED_PIXELS {
            let (y, x) = (q / ROW, q % ROW);
            g.u[q] = (ox + x) as f32;
            g.v[q] = (oy + y) as f32;
            g.idx[q] = f32::from_bits(index(q, y * TILE + x));
        }
        g
    }
}

/// Most windows one splat can need in one tile (two per row).
pub(crate) const MAX_WINS: usize = 2 * TILE;
/// Size of the buffer [`windows`] writes: room for the last row's four
/// slots past the last window.
pub(crate) const WIN_BUF: usize = MAX_WINS + HALF / 2;

/// Windows covering every pixel of rows `y0..=y1` (rows of the tile at
/// origin (`ox`, `oy`)) that [`Span::cols_tile`] keeps, written packed (see
/// [`Win::pack`]) to `wins[..n]`; returns `n` (what follows is scratch).
///
/// Every kept row is cut into aligned half windows (columns `4h..4h + 3`
/// from the half holding its first kept column to the one holding its
/// last) and consecutive halves, of any rows, are paired into windows; an
/// odd last half is paired with a half of the padding columns, whose pixels
/// are finished. Branch-free apart from the row loop, and the halves are
/// 16-byte aligned in the padded tile state. (A list rather than a
/// callback, so the kernels' loop bodies stay in their AVX2 build.)
#[inline(always)]
pub(crate) fn windows(
    span: &Span,
    s: &SplatRec,
    ox: usize,
    oy: usize,
    y0: usize,
    y1: usize,
    wins: &mut [u32; WIN_BUF],
) -> usize {
    let (c0s, c1s, oks) = span.cols_tile(s, ox, oy);
    // Per row, on lane arrays (so it vectorises): its first half as its
    // offset `row · ROW + column` in the padded state, and its half count
    // (0 for a rejected row). For a kept row the columns are integers in
    // 0..TILE, so every value below is an exact small integer, read out of
    // the float's bits (adding 2²³ puts it in the low mantissa bits). A
    // rejected row's first half may be any bits: its four slots are
    // written but never counted.
    const INT_MAGIC: f32 = 8_388_608.0;
    const INT_BITS: u32 = 0x4B00_0000;
    let mut first = [0u32; TILE];
    let mut count = [0u32; TILE];
    for r in 0..TILE {
        let h0 = (c0s[r] * 0.25).floor().min((TILE / HALF - 1) as f32);
        let h1 = (c1s[r] * 0.25).floor();
        let cnt = if oks[r] { h1 - h0 + 1.0 } else { 0.0 };
        let word = h0 * HALF as f32 + (r * ROW) as f32;
        first[r] = (word + INT_MAGIC).to_bits().wrapping_sub(INT_BITS);
        count[r] = (cnt + INT_MAGIC).to_bits().wrapping_sub(INT_BITS);
    }
    // Halves as 16-bit offsets, written as little-endian bytes straight
    // into `wins`, two halves per window (no copy): four slots per row are
    // always written (one 8-byte pattern: the first half and the next
    // three, `HALF` columns apart) and the count only advances over the
    // row's real ones.
    let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut wins[..]);
    let mut n = 0;
    for r in y0 - oy..=y1 - oy {
        let pat = u64::from(first[r] & 0xffff)
            .wrapping_mul(0x0001_0001_0001_0001)
            .wrapping_add(0x000C_0008_0004_0000);
        bytes[2 * n..2 * n + 8].copy_from_slice(&pat.to_le_bytes());
        n += count[r] as usize;
    }
    // The partner of an odd last half: row 0, first padding column.
    bytes[2 * n..2 * n + 2].copy_from_slice(&(TILE as u16).to_le_bytes());
    let nw = n.div_ceil(2);
    if cfg!(target_endian = "big") {
        for w in &mut wins[..nw] {
            *w = u32::from_le(*w);
        }
    }
    nw
}

/// Per lane of window `w` (of the tile `grid` describes): the pixel
/// centre's column `u` and the offsets `dx = u − px`, `dy = y − py` from
/// the splat centre, in pixels.
pub(crate) struct WinXy<V> {
    pub u: V,
    pub dx: V,
    pub dy: V,
}

#[inline(always)]
pub(crate) fn win_xy<S: Simd>(s: &SplatRec, grid: &TileGrid, w: &Win) -> WinXy<S::V> {
    let u = S::load2(&grid.u, w.qa, w.qb);
    WinXy {
        u,
        dx: S::sub(u, S::splat(s.px)),
        dy: S::sub(S::load2(&grid.v, w.qa, w.qb), S::splat(s.py)),
    }
}

/// α of one splat for the pixels of a window, and `exp(−σ)`: α is 0 where
/// the pixel is skipped (outside the pixel box, σ < 0, α < 1/255). Forward
/// and backward both call this, so they make bit-identical decisions.
#[inline(always)]
pub(crate) fn alpha_win<S: Simd>(s: &SplatRec, p: &WinXy<S::V>) -> (S::V, S::V) {
    let c = S::splat;
    let (dx, dy) = (p.dx, p.dy);
    // σ = ½(Qa dx² + Qc dy²) + Qb dx dy
    let quad = S::add(
        S::mul(S::mul(c(s.qa), dx), dx),
        S::mul(S::mul(c(s.qc), dy), dy),
    );
    let sg = S::add(S::mul(c(0.5), quad), S::mul(S::mul(c(s.qb), dx), dy));
    let e = exp_neg::<S>(sg);
    let a = S::min(S::mul(c(s.o), e), c(ALPHA_MAX));
    let in_box = S::and(S::ge(p.u, c(s.bx0)), S::le(p.u, c(s.bx1)));
    let valid = S::and(in_box, S::and(S::ge(sg, c(0.0)), S::ge(a, c(ALPHA_MIN))));
    (S::and(valid, a), e)
}

/// The pixel windows ([`Win::pack`]ed) in which the forward blended at
/// least one pixel, for each splat of one tile, in tile-list order: splat `k`'s are
/// `wins[end[k − 1]..end[k]]` (`end[−1]` = 0). Splats after an early stop
/// have no entry. The backward replays them instead of planning again
/// (same windows by construction, so the same bits).
#[derive(Clone, Debug, Default)]
pub(crate) struct TileWins {
    pub wins: Vec<u32>,
    pub end: Vec<u32>,
}

impl TileWins {
    /// Windows of splat `k` (which the forward must have visited).
    #[inline(always)]
    pub fn of(&self, k: usize) -> &[u32] {
        let a = if k == 0 { 0 } else { self.end[k - 1] as usize };
        &self.wins[a..self.end[k] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::super::layout::TILE_PIXELS;
    use super::super::simd::Portable;
    use super::*;

    /// The windows of a splat cover every pixel its exact α test keeps
    /// (so the 0.25 px column margin and the half alignment lose nothing), and
    /// no pixel twice (which would blend it twice).
    #[test]
    fn windows_cover_every_kept_pixel_once() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12345);
        let mut rnd = || rng.random::<f32>();
        let (ox, oy) = (32usize, 16usize);
        let grid = TileGrid::new(ox, oy, |_, p| p as u32);
        let mut kept = 0;
        for _ in 0..3000 {
            let px = ox as f32 - 4.0 + 24.0 * rnd();
            let py = oy as f32 - 4.0 + 24.0 * rnd();
            // Conic of a random (often thin, often tiny) ellipse.
            let (sa, sb) = (0.3 + 6.0 * rnd() * rnd(), 0.3 + 6.0 * rnd() * rnd());
            let th = std::f32::consts::TAU * rnd();
            let (c, s) = (th.cos(), th.sin());
            let (ia, ib) = (1.0 / (sa * sa), 1.0 / (sb * sb));
            let (qa, qb, qc) = (
                c * c * ia + s * s * ib,
                c * s * (ia - ib),
                s * s * ia + c * c * ib,
            );
            let o = 0.01 + 0.99 * rnd();
            let [tau, schur, inv_qa] = span_consts(qa, qb, qc, o);
            let (x0, x1) = ((px - 30.0).ceil().max(0.0), (px + 30.0).floor().min(200.0));
            let sp = SplatRec {
                px,
                py,
                qa,
                qb,
                qc,
                o,
                ix0: x0 as u32,
                ix1: x1 as u32,
                bx0: x0,
                bx1: x1,
                tau,
                schur,
                inv_qa,
            };
            let span = Span::new(&sp, ox);
            let mut wins = [0u32; WIN_BUF];
            // Every other splat: a random band of rows (as a bbox clipped
            // to the tile gives).
            let (r0, r1) = if rnd() < 0.5 {
                (0, TILE - 1)
            } else {
                let r0 = ((rnd() * TILE as f32) as usize).min(TILE - 1);
                let r1 = r0 + ((rnd() * (TILE - r0) as f32) as usize).min(TILE - 1 - r0);
                (r0, r1)
            };
            let nw = windows(&span, &sp, ox, oy, oy + r0, oy + r1, &mut wins);
            let mut cover = [0u32; TILE_PIXELS];
            let mut lane_alpha = [0.0f32; TILE_PIXELS];
            for &packed in &wins[..nw] {
                let w = &Win::unpack(packed);
                assert_eq!(w.pack(), packed);
                let (a, _) = alpha_win::<Portable>(&sp, &win_xy::<Portable>(&sp, &grid, w));
                for (l, &al) in a.iter().enumerate() {
                    let (y, x) = w.pixel(l);
                    if x < TILE {
                        let p = y * TILE + x;
                        assert_eq!(grid.idx[y * ROW + x].to_bits() as usize, p);
                        cover[p] += 1;
                        lane_alpha[p] = al;
                    }
                }
            }
            for y in 0..TILE {
                for x in 0..TILE {
                    let p = y * TILE + x;
                    assert!(cover[p] <= 1, "pixel covered twice");
                    if y < r0 || y > r1 {
                        assert_eq!(cover[p], 0, "row outside the band covered");
                        continue;
                    }
                    // Single-pixel α from a window that starts at the pixel.
                    let w = Win::row(x, y);
                    let (a, _) = alpha_win::<Portable>(&sp, &win_xy::<Portable>(&sp, &grid, &w));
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
            let a = exp_neg::<Portable>([s; LANES])[0] as f64;
            let b = (-(s as f64)).exp();
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 5e-7, "relative error {worst}");
        assert_eq!(exp_neg::<Portable>([0.0; LANES]), [1.0; LANES]);
    }
}
