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
        if std::is_x86_feature_detected!("avx2") {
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
}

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
}
