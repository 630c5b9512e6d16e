//! Recycling of the large per-frame float buffers (the renderer's packed
//! records and feature rows, rendered images, gradients). A fresh buffer of
//! tens of MB costs more in page faults than the work written into it (about
//! 1.5 µs per 4 KiB page on the reference VM), and SLAM renders frame after
//! frame of the same size. Each [`super::Rasterizer`] owns one
//! [`BufferPool`]; callers hand buffers back to it explicitly
//! ([`super::Rasterizer::recycle`]). Every buffer is zero-filled or fully
//! overwritten before use, so reuse never changes a result. The pool is
//! bounded ([`KEEP`] buffers, [`KEEP_BYTES`] in all).

use rayon::prelude::*;

/// Buffers kept at most: a forward + backward at C = 16 cycles 19
/// (records, features, five images, final T, six gradient groups, five
/// upstream images).
const KEEP: usize = 24;
/// Bytes kept at most.
const KEEP_BYTES: usize = 256 << 20;
/// Smaller buffers are left to the allocator.
const MIN_LEN: usize = 1 << 16;

/// Float buffers kept for reuse (see the module docs).
#[derive(Debug, Default)]
pub(crate) struct BufferPool {
    bufs: Vec<Vec<f32>>,
}

impl BufferPool {
    /// A vector of `len` floats with unspecified (finite, initialised)
    /// contents, for callers that overwrite every element: skips the zero
    /// fill.
    pub fn take_for_overwrite(&mut self, len: usize) -> Vec<f32> {
        let v = self.recycled(len);
        reuse_for_overwrite(v, len)
    }

    fn recycled(&mut self, len: usize) -> Vec<f32> {
        if len < MIN_LEN {
            return Vec::new();
        }
        // The smallest buffer that fits, so big ones stay for big requests.
        let best = (self.bufs.iter().enumerate())
            .filter(|(_, v)| v.capacity() >= len)
            .min_by_key(|(_, v)| v.capacity())
            .map(|(i, _)| i);
        best.map(|i| self.bufs.swap_remove(i)).unwrap_or_default()
    }

    /// Keeps `v` for reuse. When the pool is full (by count or bytes) it
    /// replaces the smallest kept buffer if `v` is bigger and fits the byte
    /// bound; otherwise `v` is dropped.
    pub fn give(&mut self, v: Vec<f32>) {
        if v.capacity() < MIN_LEN {
            return;
        }
        let bytes = |b: &Vec<f32>| b.capacity() * std::mem::size_of::<f32>();
        let p = &mut self.bufs;
        let held: usize = p.iter().map(bytes).sum();
        if p.len() < KEEP && held + bytes(&v) <= KEEP_BYTES {
            p.push(v);
        } else if let Some((i, _)) = (p.iter().enumerate())
            .min_by_key(|(_, b)| b.capacity())
            .filter(|(_, b)| {
                b.capacity() < v.capacity() && held - bytes(b) + bytes(&v) <= KEEP_BYTES
            })
        {
            p[i] = v;
        }
    }
}

/// `v` resized to `len` elements with unspecified contents (its old ones,
/// then `T::default()` where it grows), for callers that overwrite every
/// element: only growth writes anything. Without the capacity it is a
/// fresh [`par_zeroed`] vector (its pages faulted in on every core).
pub(crate) fn reuse_for_overwrite<T: Copy + Default + Send + Sync>(
    mut v: Vec<T>,
    len: usize,
) -> Vec<T> {
    if v.capacity() < len {
        return par_zeroed(len);
    }
    v.truncate(len);
    v.resize(len, T::default());
    v
}

/// A fresh vector of `len` zeros (`T::default()`), filled in parallel over
/// fixed-size chunks: for the multi-MB buffers that leave the renderer
/// (images, gradients), where a serial zero fill (or its page faults) would
/// run on one core.
pub(crate) fn par_zeroed<T: Copy + Default + Send + Sync>(len: usize) -> Vec<T> {
    let mut v = Vec::new();
    (0..len)
        .into_par_iter()
        .with_min_len(1 << 15)
        .map(|_| T::default())
        .collect_into_vec(&mut v);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recycled_and_parallel_buffers_have_the_asked_length() {
        let mut pool = BufferPool::default();
        let mut v = pool.take_for_overwrite(MIN_LEN + 5);
        assert_eq!(v.len(), MIN_LEN + 5);
        v.iter_mut().for_each(|x| *x = 7.0);
        pool.give(v);
        assert_eq!(pool.bufs.len(), 1);
        // Too big for the kept buffer: a fresh one, the kept one stays.
        assert_eq!(pool.take_for_overwrite(MIN_LEN + 9).len(), MIN_LEN + 9);
        assert_eq!(pool.bufs.len(), 1);
        assert_eq!(pool.take_for_overwrite(MIN_LEN + 3).len(), MIN_LEN + 3);
        assert!(pool.bufs.is_empty());
        // Bounded by count: the smallest kept buffer gives way to a bigger one.
        for k in 0..KEEP + 3 {
            pool.give(Vec::with_capacity(MIN_LEN + k));
        }
        assert_eq!(pool.bufs.len(), KEEP);
        assert!(pool.bufs.iter().all(|b| b.capacity() >= MIN_LEN + 3));
        for n in [0, 5, (1 << 15) + 3, 1 << 17] {
            let z = par_zeroed::<u32>(n);
            assert_eq!(z.len(), n);
            assert!(z.iter().all(|&x| x == 0));
        }
    }
}
