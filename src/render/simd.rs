//! Eight-lane f32 vectors for the few kernel loops the auto-vectoriser
//! compiles badly (channel accumulators that live across a loop get split
//! into scalars). Two backends with identical arithmetic: plain arrays
//! (any CPU) and AVX `__m256` (x86-64, used only after runtime detection).
//! Each operation is one IEEE add or multiply per lane (no FMA) and the
//! horizontal sum uses one fixed tree, so both give the same bits.

use std::sync::OnceLock;

/// Which build of the tile kernels runs. Every level gives the same bits
/// (same IEEE operations in the same order, no FMA); higher levels only run
/// faster.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Level {
    Portable,
    Avx2,
}

/// The best level this CPU supports, lowered by the environment variable
/// `VCS_SLAM_SIMD=portable` (any other value: the best supported), read
/// once per process.
pub(crate) fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        let best = detect();
        match std::env::var("VCS_SLAM_SIMD").as_deref() {
            Ok("portable") => Level::Portable,
            _ => best,
        }
    })
}

fn detect() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        // Every AVX2 CPU has POPCNT; the kernels' builds use both.
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt") {
            return Level::Avx2;
        }
    }
    Level::Portable
}

/// Lanes per vector.
pub(crate) const W: usize = 8;

/// A backend: vector type and its operations.
pub(crate) trait Simd: Copy {
    type V: Copy;
    fn zero() -> Self::V;
    fn splat(x: f32) -> Self::V;
    fn load(a: &[f32; W]) -> Self::V;
    fn store(v: Self::V) -> [f32; W];
    fn add(a: Self::V, b: Self::V) -> Self::V;
    fn mul(a: Self::V, b: Self::V) -> Self::V;
    /// `((v0 + v4) + (v2 + v6)) + ((v1 + v5) + (v3 + v7))`.
    fn hsum(v: Self::V) -> f32;
    fn sub(a: Self::V, b: Self::V) -> Self::V;
    fn div(a: Self::V, b: Self::V) -> Self::V;
    /// `a < b ? a : b` per lane (x86 `minps`: `b` when either is NaN).
    fn min(a: Self::V, b: Self::V) -> Self::V;
    /// `a > b ? a : b` per lane (x86 `maxps`: `b` when either is NaN).
    fn max(a: Self::V, b: Self::V) -> Self::V;
    /// Sign flipped (exact, also for zeros).
    fn neg(a: Self::V) -> Self::V;
    /// Lane masks (all bits set where true; false on NaN).
    fn ge(a: Self::V, b: Self::V) -> Self::V;
    fn gt(a: Self::V, b: Self::V) -> Self::V;
    fn le(a: Self::V, b: Self::V) -> Self::V;
    fn lt(a: Self::V, b: Self::V) -> Self::V;
    /// Bitwise `a & b`.
    fn and(a: Self::V, b: Self::V) -> Self::V;
    /// Bitwise `!a & b`.
    fn andnot(a: Self::V, b: Self::V) -> Self::V;
    /// `m ? a : b` per lane for a lane mask `m`.
    fn select(m: Self::V, a: Self::V, b: Self::V) -> Self::V;
    /// Bit `l` set where lane `l`'s sign bit is (for lane masks: where set).
    fn movemask(m: Self::V) -> u32;
    /// Lanes `0..4` from `s[qa..qa + 4]`, lanes `4..8` from `s[qb..qb + 4]`.
    fn load2(s: &[f32], qa: usize, qb: usize) -> Self::V;
    /// Writes what [`Simd::load2`] read (the two halves must not overlap).
    fn store2(s: &mut [f32], qa: usize, qb: usize, v: Self::V);
    /// Per lane the float with bits `(bits(k) − c) << 23` (wrapping), the
    /// power of two in `exp`.
    fn pow2_bits(k: Self::V, c: u32) -> Self::V;
    /// Correctly rounded square root, and rounding up / down to an integer
    /// (exact), per lane.
    fn sqrt(a: Self::V) -> Self::V;
    fn ceil(a: Self::V) -> Self::V;
    fn floor(a: Self::V) -> Self::V;
    /// The lanes of `v` whose bit is set in `m` (bits `0..8`), in lane
    /// order, stored to `out[at..]`; `out[at..at + 8]` must exist, and the
    /// values after the `m.count_ones()` selected ones are unspecified.
    /// Branch-free, so a loop over the packed lanes replaces a loop over
    /// mask bits whose exit the CPU cannot predict.
    fn compress(v: Self::V, m: u32, out: &mut [f32], at: usize);
    /// Lane `j` = the lanes of `v[j]` summed left to right,
    /// `((v[j][0] + v[j][1]) + v[j][2]) + … + v[j][7]` (what
    /// `iter().sum()` over the stored lanes gives), for eight vectors at
    /// once: a transpose, then seven vector additions.
    fn lane_sums(v: [Self::V; W]) -> Self::V;
}

/// Per 8-bit lane mask, the indices of its set bits in order, one byte each
/// (unused bytes 0): the permutation [`Simd::compress`] applies.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
static COMPRESS_LUT: [u64; 256] = {
    let mut t = [0u64; 256];
    let mut m = 0;
    while m < 256 {
        let (mut l, mut n, mut v) = (0, 0, 0u64);
        while l < W {
            if m >> l & 1 == 1 {
                v |= (l as u64) << (8 * n);
                n += 1;
            }
            l += 1;
        }
        t[m] = v;
        m += 1;
    }
    t
};

/// Plain arrays; the compiler vectorises what it can.
#[derive(Clone, Copy)]
pub(crate) struct Portable;

impl Simd for Portable {
    type V = [f32; W];
    #[inline(always)]
    fn zero() -> Self::V {
        [0.0; W]
    }
    #[inline(always)]
    fn splat(x: f32) -> Self::V {
        [x; W]
    }
    #[inline(always)]
    fn load(a: &[f32; W]) -> Self::V {
        *a
    }
    #[inline(always)]
    fn store(v: Self::V) -> [f32; W] {
        v
    }
    #[inline(always)]
    fn add(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| a[j] + b[j])
    }
    #[inline(always)]
    fn mul(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| a[j] * b[j])
    }
    #[inline(always)]
    fn hsum(v: Self::V) -> f32 {
        ((v[0] + v[4]) + (v[2] + v[6])) + ((v[1] + v[5]) + (v[3] + v[7]))
    }
    #[inline(always)]
    fn sub(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| a[j] - b[j])
    }
    #[inline(always)]
    fn div(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| a[j] / b[j])
    }
    #[inline(always)]
    fn min(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| if a[j] < b[j] { a[j] } else { b[j] })
    }
    #[inline(always)]
    fn max(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| if a[j] > b[j] { a[j] } else { b[j] })
    }
    #[inline(always)]
    fn neg(a: Self::V) -> Self::V {
        std::array::from_fn(|j| -a[j])
    }
    #[inline(always)]
    fn ge(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| mask(a[j] >= b[j]))
    }
    #[inline(always)]
    fn gt(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| mask(a[j] > b[j]))
    }
    #[inline(always)]
    fn le(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| mask(a[j] <= b[j]))
    }
    #[inline(always)]
    fn lt(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| mask(a[j] < b[j]))
    }
    #[inline(always)]
    fn and(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| f32::from_bits(a[j].to_bits() & b[j].to_bits()))
    }
    #[inline(always)]
    fn andnot(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| f32::from_bits(!a[j].to_bits() & b[j].to_bits()))
    }
    #[inline(always)]
    fn select(m: Self::V, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|j| {
            let m = m[j].to_bits();
            f32::from_bits((a[j].to_bits() & m) | (b[j].to_bits() & !m))
        })
    }
    #[inline(always)]
    fn movemask(m: Self::V) -> u32 {
        let mut bits = 0u32;
        for (l, v) in m.iter().enumerate() {
            bits |= (v.to_bits() >> 31) << l;
        }
        bits
    }
    #[inline(always)]
    fn load2(s: &[f32], qa: usize, qb: usize) -> Self::V {
        let mut v = [0.0f32; W];
        v[..W / 2].copy_from_slice(&s[qa..qa + W / 2]);
        v[W / 2..].copy_from_slice(&s[qb..qb + W / 2]);
        v
    }
    #[inline(always)]
    fn store2(s: &mut [f32], qa: usize, qb: usize, v: Self::V) {
        s[qa..qa + W / 2].copy_from_slice(&v[..W / 2]);
        s[qb..qb + W / 2].copy_from_slice(&v[W / 2..]);
    }
    #[inline(always)]
    fn pow2_bits(k: Self::V, c: u32) -> Self::V {
        std::array::from_fn(|j| f32::from_bits(k[j].to_bits().wrapping_sub(c) << 23))
    }
    #[inline(always)]
    fn sqrt(a: Self::V) -> Self::V {
        a.map(f32::sqrt)
    }
    #[inline(always)]
    fn ceil(a: Self::V) -> Self::V {
        a.map(f32::ceil)
    }
    #[inline(always)]
    fn floor(a: Self::V) -> Self::V {
        a.map(f32::floor)
    }
    #[inline(always)]
    fn compress(v: Self::V, m: u32, out: &mut [f32], at: usize) {
        let out = &mut out[at..at + W];
        let mut n = 0;
        for (l, &x) in v.iter().enumerate() {
            out[n] = x;
            // At most `l` lanes precede lane `l`, so `n` stays below `W`.
            n += (m >> l & 1) as usize;
        }
    }
    #[inline(always)]
    fn lane_sums(v: [Self::V; W]) -> Self::V {
        std::array::from_fn(|j| {
            let mut s = v[j][0];
            for &x in &v[j][1..] {
                s += x;
            }
            s
        })
    }
}

/// A lane mask value: all bits set for `true`.
#[inline(always)]
fn mask(b: bool) -> f32 {
    f32::from_bits((b as u32).wrapping_neg())
}

/// AVX registers. Only instantiated inside `#[target_feature(enable =
/// "avx2")]` kernels that run after `is_x86_feature_detected!("avx2")`, so
/// the intrinsics below always execute on a CPU that has them.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Avx, Simd, W};
    use std::arch::x86_64::*;

    // SAFETY (every block below): see [`Avx`]: only reached on AVX2 CPUs.
    impl Simd for Avx {
        type V = __m256;
        #[inline(always)]
        fn zero() -> Self::V {
            unsafe { _mm256_setzero_ps() }
        }
        #[inline(always)]
        fn splat(x: f32) -> Self::V {
            unsafe { _mm256_set1_ps(x) }
        }
        #[inline(always)]
        fn load(a: &[f32; W]) -> Self::V {
            unsafe { _mm256_loadu_ps(a.as_ptr()) }
        }
        #[inline(always)]
        fn store(v: Self::V) -> [f32; W] {
            let mut a = [0.0f32; W];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) };
            a
        }
        #[inline(always)]
        fn add(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_add_ps(a, b) }
        }
        #[inline(always)]
        fn mul(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_mul_ps(a, b) }
        }
        #[inline(always)]
        fn hsum(v: Self::V) -> f32 {
            unsafe {
                // (v0 + v4, v1 + v5, v2 + v6, v3 + v7)
                let h = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
                // ((v0 + v4) + (v2 + v6), (v1 + v5) + (v3 + v7), ..)
                let h2 = _mm_add_ps(h, _mm_movehl_ps(h, h));
                _mm_cvtss_f32(_mm_add_ss(h2, _mm_movehdup_ps(h2)))
            }
        }
        #[inline(always)]
        fn sub(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_sub_ps(a, b) }
        }
        #[inline(always)]
        fn div(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_div_ps(a, b) }
        }
        #[inline(always)]
        fn min(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_min_ps(a, b) }
        }
        #[inline(always)]
        fn max(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_max_ps(a, b) }
        }
        #[inline(always)]
        fn neg(a: Self::V) -> Self::V {
            unsafe { _mm256_xor_ps(a, _mm256_set1_ps(-0.0)) }
        }
        #[inline(always)]
        fn ge(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(a, b) }
        }
        #[inline(always)]
        fn gt(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(a, b) }
        }
        #[inline(always)]
        fn le(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(a, b) }
        }
        #[inline(always)]
        fn lt(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(a, b) }
        }
        #[inline(always)]
        fn and(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_and_ps(a, b) }
        }
        #[inline(always)]
        fn andnot(a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm256_andnot_ps(a, b) }
        }
        #[inline(always)]
        fn select(m: Self::V, a: Self::V, b: Self::V) -> Self::V {
            // Lane masks are all-or-nothing, so the sign bit decides alone.
            unsafe { _mm256_blendv_ps(b, a, m) }
        }
        #[inline(always)]
        fn movemask(m: Self::V) -> u32 {
            unsafe { _mm256_movemask_ps(m) as u32 }
        }
        #[inline(always)]
        fn load2(s: &[f32], qa: usize, qb: usize) -> Self::V {
            let (a, b) = (&s[qa..qa + W / 2], &s[qb..qb + W / 2]);
            unsafe { _mm256_loadu2_m128(b.as_ptr(), a.as_ptr()) }
        }
        #[inline(always)]
        fn store2(s: &mut [f32], qa: usize, qb: usize, v: Self::V) {
            // Bounds first (both halves), then the two 16-byte stores.
            let _ = (&s[qa..qa + W / 2], &s[qb..qb + W / 2]);
            let p = s.as_mut_ptr();
            unsafe { _mm256_storeu2_m128(p.add(qb), p.add(qa), v) }
        }
        #[inline(always)]
        fn pow2_bits(k: Self::V, c: u32) -> Self::V {
            unsafe {
                let i = _mm256_sub_epi32(_mm256_castps_si256(k), _mm256_set1_epi32(c as i32));
                _mm256_castsi256_ps(_mm256_slli_epi32::<23>(i))
            }
        }
        #[inline(always)]
        fn sqrt(a: Self::V) -> Self::V {
            unsafe { _mm256_sqrt_ps(a) }
        }
        #[inline(always)]
        fn ceil(a: Self::V) -> Self::V {
            unsafe { _mm256_round_ps::<{ _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC }>(a) }
        }
        #[inline(always)]
        fn floor(a: Self::V) -> Self::V {
            unsafe { _mm256_round_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(a) }
        }
        #[inline(always)]
        fn compress(v: Self::V, m: u32, out: &mut [f32], at: usize) {
            let out = &mut out[at..at + W];
            let perm = super::COMPRESS_LUT[(m & 0xff) as usize];
            unsafe {
                let idx = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(perm as i64));
                _mm256_storeu_ps(out.as_mut_ptr(), _mm256_permutevar8x32_ps(v, idx));
            }
        }
        #[inline(always)]
        fn lane_sums(v: [Self::V; W]) -> Self::V {
            unsafe {
                // 8×8 transpose: `col[i]` lane `j` = `v[j]` lane `i`.
                // (Written out: a closure would not inherit the caller's AVX2
                // target feature and would compile to calls.)
                let t = [
                    _mm256_unpacklo_ps(v[0], v[1]),
                    _mm256_unpackhi_ps(v[0], v[1]),
                    _mm256_unpacklo_ps(v[2], v[3]),
                    _mm256_unpackhi_ps(v[2], v[3]),
                    _mm256_unpacklo_ps(v[4], v[5]),
                    _mm256_unpackhi_ps(v[4], v[5]),
                    _mm256_unpacklo_ps(v[6], v[7]),
                    _mm256_unpackhi_ps(v[6], v[7]),
                ];
                // Per 128-bit half: rows 0..4 (or 4..8) of column i (or i + 4).
                let s = [
                    _mm256_shuffle_ps::<0x44>(t[0], t[2]),
                    _mm256_shuffle_ps::<0xEE>(t[0], t[2]),
                    _mm256_shuffle_ps::<0x44>(t[1], t[3]),
                    _mm256_shuffle_ps::<0xEE>(t[1], t[3]),
                    _mm256_shuffle_ps::<0x44>(t[4], t[6]),
                    _mm256_shuffle_ps::<0xEE>(t[4], t[6]),
                    _mm256_shuffle_ps::<0x44>(t[5], t[7]),
                    _mm256_shuffle_ps::<0xEE>(t[5], t[7]),
                ];
                let col = [
                    _mm256_permute2f128_ps::<0x20>(s[0], s[4]),
                    _mm256_permute2f128_ps::<0x20>(s[1], s[5]),
                    _mm256_permute2f128_ps::<0x20>(s[2], s[6]),
                    _mm256_permute2f128_ps::<0x20>(s[3], s[7]),
                    _mm256_permute2f128_ps::<0x31>(s[0], s[4]),
                    _mm256_permute2f128_ps::<0x31>(s[1], s[5]),
                    _mm256_permute2f128_ps::<0x31>(s[2], s[6]),
                    _mm256_permute2f128_ps::<0x31>(s[3], s[7]),
                ];
                let mut acc = col[0];
                for c in &col[1..] {
                    acc = _mm256_add_ps(acc, *c);
                }
                acc
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both backends give the same bits for the same sequence of operations.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn backends_agree_bitwise() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        fn run<S: Simd>(xs: &[[f32; W]]) -> (Vec<f32>, [f32; W]) {
            let mut acc = S::zero();
            let mut sums = Vec::new();
            for (i, x) in xs.iter().enumerate() {
                let v = S::load(x);
                acc = S::add(acc, S::mul(S::splat(0.37 * i as f32 - 1.1), v));
                sums.push(S::hsum(S::mul(v, acc)));
            }
            (sums, S::store(acc))
        }
        let xs: Vec<[f32; W]> = (0..200)
            .map(|i| std::array::from_fn(|j| ((i * 31 + j * 17) % 97) as f32 * 0.013 - 0.6))
            .collect();
        let (a, b) = (run::<Portable>(&xs), run::<Avx>(&xs));
        assert_eq!(
            a.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            b.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(a.1.map(f32::to_bits), b.1.map(f32::to_bits));
        assert!(a.0.iter().any(|&v| v != 0.0));
    }

    /// Runs the generic check `$f::<S>()` on the portable backend, and on
    /// the AVX2 one where the CPU has it.
    macro_rules! on_both_backends {
        ($f:ident) => {{
            $f::<Portable>();
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") {
                #[target_feature(enable = "avx2")]
                unsafe fn on_avx() {
                    $f::<Avx>()
                }
                // SAFETY: AVX2 checked above.
                unsafe { on_avx() }
            }
        }};
    }

    /// `compress` keeps exactly the selected lanes, in lane order, for every
    /// mask (the AVX2 table included).
    #[test]
    fn compress_selects_lanes_in_order() {
        fn check<S: Simd>() {
            let v = S::load(&std::array::from_fn(|l| f32::from_bits(100 + l as u32)));
            for m in 0..256u32 {
                let mut out = [f32::NAN; 2 * W];
                S::compress(v, m, &mut out, 5);
                let got: Vec<u32> = out[5..5 + m.count_ones() as usize]
                    .iter()
                    .map(|x| x.to_bits())
                    .collect();
                let want: Vec<u32> = (0..W as u32)
                    .filter(|l| m >> l & 1 == 1)
                    .map(|l| 100 + l)
                    .collect();
                assert_eq!(got, want, "mask {m:#010b}");
                assert!(out[..5].iter().all(|x| x.is_nan()), "wrote before `at`");
            }
        }
        on_both_backends!(check);
    }

    /// `lane_sums` is the left-to-right sum of each vector's lanes, as
    /// `iter().sum()` gives it (signed zeros included).
    #[test]
    fn lane_sums_are_left_to_right_sums() {
        fn check<S: Simd>() {
            for case in 0..50 {
                let rows: [[f32; W]; W] = std::array::from_fn(|j| {
                    std::array::from_fn(|i| match (case + 3 * j + 5 * i) % 7 {
                        0 => -0.0,
                        1 => 1.0e7,
                        2 => -1.0e7,
                        _ => ((case * 31 + j * 17 + i * 7) % 101) as f32 * 0.013 - 0.6,
                    })
                });
                let got = S::store(S::lane_sums(rows.map(|r| S::load(&r))));
                for (j, r) in rows.iter().enumerate() {
                    let want: f32 = r.iter().sum();
                    assert_eq!(got[j].to_bits(), want.to_bits(), "case {case} row {j}");
                }
            }
        }
        on_both_backends!(check);
    }

    /// Every operation of the two backends gives the same bits, on values
    /// that include signed zeros, infinities, NaN and equal pairs (where
    /// `min`/`max` must follow x86's operand order).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn every_op_agrees_bitwise() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        #[target_feature(enable = "avx2")]
        unsafe fn on_avx(a: [f32; W], b: [f32; W], l: usize) -> Vec<u32> {
            ops::<Avx>(a, b, l)
        }
        fn ops<S: Simd>(a: [f32; W], b: [f32; W], l: usize) -> Vec<u32> {
            let (x, y) = (S::load(&a), S::load(&b));
            let m = S::lt(x, y);
            let mut buf = [0.0f32; 3 * W];
            S::store2(&mut buf, 1, 2 * W + 3, y);
            let vs = [
                S::add(x, y),
                S::sub(x, y),
                S::mul(x, y),
                S::div(x, y),
                S::min(x, y),
                S::max(x, y),
                S::neg(x),
                S::ge(x, y),
                S::gt(x, y),
                S::le(x, y),
                m,
                S::and(x, y),
                S::andnot(x, y),
                S::select(m, x, y),
                S::load2(&buf, 1, 2 * W + 3),
                S::pow2_bits(S::add(x, S::splat(12_582_912.0)), 0x4B40_0000 - 127),
                S::sqrt(x),
                S::ceil(x),
                S::floor(x),
            ];
            let mut bits: Vec<u32> = vs
                .iter()
                .flat_map(|v| S::store(*v).map(f32::to_bits))
                .collect();
            bits.push(S::movemask(m));
            bits.push(S::hsum(y).to_bits());
            // Compress every mask of a pattern that varies with the case:
            // the selected lanes, in order (the tail is unspecified).
            for mm in [S::movemask(m), (l * 37 + 11) as u32 & 0xff, 0xff, 0] {
                let mut out = [0.0f32; W + 3];
                S::compress(x, mm, &mut out, 3);
                let n = mm.count_ones() as usize;
                bits.extend(out[3..3 + n].iter().map(|v| v.to_bits()));
                S::compress(y, mm, &mut out, 0);
                bits.extend(out[..n].iter().map(|v| v.to_bits()));
            }
            bits.extend(buf.map(f32::to_bits));
            bits
        }
        let special = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            3.0,
        ];
        for i in 0..64 {
            let a: [f32; W] = std::array::from_fn(|j| {
                if (i + j) % 3 == 0 {
                    special[(i * 5 + j) % special.len()]
                } else {
                    ((i * 37 + j * 11) % 23) as f32 * 0.7 - 8.0
                }
            });
            let b: [f32; W] = std::array::from_fn(|j| {
                if (i + 2 * j) % 4 == 0 {
                    special[(i + 3 * j) % special.len()]
                } else if j % 3 == 0 {
                    a[j]
                } else {
                    ((i * 13 + j * 29) % 19) as f32 * 0.9 - 7.0
                }
            });
            let l = i % W;
            // SAFETY: AVX2 checked above.
            assert_eq!(
                ops::<Portable>(a, b, l),
                unsafe { on_avx(a, b, l) },
                "case {i}"
            );
        }
    }
}
