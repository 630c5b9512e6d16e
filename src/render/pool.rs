//! Recycling of the large per-frame float buffers (packed records, feature
//! rows, per-splat sums). A fresh buffer of tens of MB costs more in page
//! faults than the work written into it, and SLAM renders frame after frame
//! of the same size. Every buffer is zero-filled or fully overwritten before
//! use, so reuse never changes a result.

use std::sync::Mutex;

/// Buffers kept at most (a forward keeps two alive in its `Saved`).
const KEEP: usize = 6;
/// Smaller buffers are left to the allocator.
const MIN_LEN: usize = 1 << 16;

static POOL: Mutex<Vec<Vec<f32>>> = Mutex::new(Vec::new());

/// A vector of `len` zeros, in a recycled allocation when one is big enough.
pub(crate) fn take_zeroed(len: usize) -> Vec<f32> {
    let mut v = recycled(len);
    v.clear();
    v.resize(len, 0.0);
    v
}

/// A vector of `len` floats with unspecified (finite, initialised) contents,
/// for callers that overwrite every element: skips the zero fill.
pub(crate) fn take_for_overwrite(len: usize) -> Vec<f32> {
    let mut v = recycled(len);
    v.truncate(len);
    v.resize(len, 0.0);
    v
}

fn recycled(len: usize) -> Vec<f32> {
    if len >= MIN_LEN {
        let mut p = POOL.lock().unwrap_or_else(|e| e.into_inner());
        // The smallest buffer that fits, so big ones stay for big requests.
        let best = p
            .iter()
            .enumerate()
            .filter(|(_, v)| v.capacity() >= len)
            .min_by_key(|(_, v)| v.capacity())
            .map(|(i, _)| i);
        best.map(|i| p.swap_remove(i)).unwrap_or_default()
    } else {
        Vec::new()
    }
}

/// Hands `v` back for reuse (dropped when the pool is full and `v` is not
/// bigger than what it holds).
pub(crate) fn give(v: Vec<f32>) {
    if v.capacity() < MIN_LEN {
        return;
    }
    let mut p = POOL.lock().unwrap_or_else(|e| e.into_inner());
    if p.len() < KEEP {
        p.push(v);
    } else if let Some((i, _)) = p
        .iter()
        .enumerate()
        .min_by_key(|(_, b)| b.capacity())
        .filter(|(_, b)| b.capacity() < v.capacity())
    {
        p[i] = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recycled_buffers_come_back_zeroed() {
        let mut v = take_zeroed(MIN_LEN + 5);
        v.iter_mut().for_each(|x| *x = 7.0);
        give(v);
        let w = take_zeroed(MIN_LEN + 3);
        assert_eq!(w.len(), MIN_LEN + 3);
        assert!(w.iter().all(|&x| x == 0.0));
        give(w);
        assert_eq!(take_for_overwrite(MIN_LEN + 9).len(), MIN_LEN + 9);
    }
}
