//! Small memory helpers of the hot loops: short copies and fills without a
//! library call, cache prefetch hints, and cutting a buffer into disjoint
//! pieces for parallel writers. None of them changes a result.

/// `dst.copy_from_slice(src)` for short slices of runtime length without a
/// library call (at these lengths a `memcpy` call costs more than the
/// copy): whole blocks of eight, then at most seven single elements.
#[inline(always)]
pub(crate) fn copy_short<T: Copy>(dst: &mut [T], src: &[T]) {
    assert_eq!(dst.len(), src.len(), "copy_short: length mismatch");
    let mut d = dst.chunks_exact_mut(8);
    let mut s = src.chunks_exact(8);
    for (a, b) in (&mut d).zip(&mut s) {
        let a: &mut [T; 8] = a.try_into().expect("exact chunk");
        *a = *<&[T; 8]>::try_from(b).expect("exact chunk");
    }
    let (dt, st) = (d.into_remainder(), s.remainder());
    for j in 0..7 {
        if j < dt.len() {
            dt[j] = st[j];
        }
    }
}

/// `dst.fill(v)` for short slices, like [`copy_short`].
#[inline(always)]
pub(crate) fn fill_short<T: Copy>(dst: &mut [T], v: T) {
    let mut d = dst.chunks_exact_mut(8);
    for a in &mut d {
        let a: &mut [T; 8] = a.try_into().expect("exact chunk");
        *a = [v; 8];
    }
    let dt = d.into_remainder();
    for j in 0..7 {
        if j < dt.len() {
            dt[j] = v;
        }
    }
}

/// How many splats ahead the tile loops prefetch feature rows.
pub(crate) const PREFETCH_AHEAD: usize = 4;
/// How many splats ahead the tile loops prefetch records: far enough that
/// the record is in cache when the feature prefetch above reads its row.
pub(crate) const PREFETCH_RECORDS: usize = 4 * PREFETCH_AHEAD;

/// Prefetch targets: the values of x86's `_MM_HINT_T0` (level 1) and
/// `_MM_HINT_T1` (level 2).
const TO_L1: i32 = 3;
const TO_L2: i32 = 2;
#[cfg(target_arch = "x86_64")]
const _: () =
    assert!(TO_L1 == std::arch::x86_64::_MM_HINT_T0 && TO_L2 == std::arch::x86_64::_MM_HINT_T1);

/// Asks the CPU to start loading `s` into the cache level `HINT` names (a
/// hint: no effect on results, a no-op off x86-64).
#[inline(always)]
fn prefetch_to<const HINT: i32, T>(s: &[T]) {
    #[cfg(target_arch = "x86_64")]
    {
        // One hint per 64-byte line, plus the last element's line (a plain
        // counted loop: an iterator chain here compiled to a state machine
        // of a dozen instructions per hint).
        let step = (64 / std::mem::size_of::<T>().max(1)).max(1);
        let n = s.len();
        // SAFETY: prefetching never faults; every address is in bounds.
        let hint = |j: usize| unsafe {
            std::arch::x86_64::_mm_prefetch::<HINT>(s.as_ptr().add(j) as *const i8)
        };
        if n > 0 {
            let mut j = 0;
            while j < n {
                hint(j);
                j += step;
            }
            hint(n - 1);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = s;
}

/// Asks the CPU to start loading `s` into the level-1 cache.
#[inline(always)]
pub(crate) fn prefetch(s: &[f32]) {
    prefetch_to::<TO_L1, f32>(s)
}

/// Asks the CPU to start loading `s` into the level-2 cache: for data
/// needed only after a long computation, without pushing that
/// computation's working set out of the level-1 cache.
#[inline(always)]
pub(crate) fn prefetch_l2<T>(s: &[T]) {
    prefetch_to::<TO_L2, T>(s)
}

/// `v` cut into consecutive pieces of the given lengths (which must sum to
/// at most `v.len()`): disjoint slices for parallel tasks that each write
/// their own stretch.
pub(crate) fn split_lens<T>(v: &mut [T], lens: impl IntoIterator<Item = usize>) -> Vec<&mut [T]> {
    let lens = lens.into_iter();
    let mut parts = Vec::with_capacity(lens.size_hint().0);
    let mut rest = v;
    for n in lens {
        let (a, b) = std::mem::take(&mut rest).split_at_mut(n);
        parts.push(a);
        rest = b;
    }
    parts
}
