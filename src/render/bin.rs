//! Tile binning: every projected splat is listed in each 16×16 tile its pixel
//! box touches, each tile's list ordered front to back by the total order
//! (camera depth of the centre, Gaussian index). Built with a global sort then
//! counts + prefix sums + an ordered scatter, so the result is the same for
//! any thread count.

use super::layout::TILE;
use super::project::Splat;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// The binning of one frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct Bins {
    pub tiles_x: usize,
    pub tiles_y: usize,
    /// `tile_offsets[t]..tile_offsets[t + 1]` are the instance slots of tile `t`.
    pub tile_offsets: Vec<usize>,
    /// Instance slot → index into `order` (the visible splat).
    pub inst_splat: Vec<u32>,
    /// Visible splats (indices into the projected list) in depth order.
    pub order: Vec<u32>,
    /// `splat_offsets[k]..splat_offsets[k + 1]` index `splat_slots`: the instance
    /// slots of `order[k]`, in row-major tile order (the fixed reduction order).
    pub splat_offsets: Vec<usize>,
    pub splat_slots: Vec<u32>,
}

#[inline]
fn tile_rect(s: &Splat) -> [usize; 4] {
    [
        s.bbox[0] as usize / TILE,
        s.bbox[1] as usize / TILE,
        s.bbox[2] as usize / TILE,
        s.bbox[3] as usize / TILE,
    ]
}

/// Ranks per binning chunk: fixed, so the parallel split never depends on
/// the thread count (the result does not depend on it either way).
const CHUNK: usize = 8192;

/// Keys per radix-sort chunk (fixed, like [`CHUNK`]).
const RADIX_CHUNK: usize = 1 << 14;

/// The total depth order as sorted keys `(bits of z) << 32 | position`,
/// left in `src` (`dst` is the sort's second buffer; both are reused from
/// frame to frame): z ≥ NEAR > 0, so the IEEE bit pattern orders like the
/// value, and `splats` is in Gaussian-index order, so its position breaks
/// ties by index. An LSD radix sort on the z bits (three stable passes of
/// 11 bits): the keys start in position order, so ties stay in it, and the
/// result is the same sorted list a comparison sort of the unique keys
/// gives.
///
/// Each pass is a parallel counting sort over fixed chunks: per-chunk digit
/// counts, a prefix over (digit, chunk) that gives every chunk its first
/// slot per digit, then each chunk scatters its keys in order. That is
/// exactly the serial stable pass, whatever the thread count.
fn depth_keys(splats: &[Splat], src: &mut Vec<AtomicU64>, dst: &mut Vec<AtomicU64>) {
    const DIGITS: usize = 1 << 11;
    let n = splats.len();
    splats
        .par_iter()
        .enumerate()
        .map(|(k, s)| AtomicU64::new(((s.z.to_bits() as u64) << 32) | k as u64))
        .collect_into_vec(src);
    // Every slot is overwritten by each pass; only the length matters.
    if dst.len() != n {
        (0..n)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|_| AtomicU64::new(0))
            .collect_into_vec(dst);
    }
    for shift in [32u32, 43, 54] {
        let digit = |k: u64| ((k >> shift) as usize) & (DIGITS - 1);
        let counts: Vec<Vec<u32>> = src
            .par_chunks(RADIX_CHUNK)
            .map(|c| {
                let mut h = vec![0u32; DIGITS];
                for k in c {
                    h[digit(k.load(Ordering::Relaxed))] += 1;
                }
                h
            })
            .collect();
        // A digit every key has: the pass would not move anything.
        if (0..DIGITS).any(|d| counts.iter().map(|c| c[d] as usize).sum::<usize>() == n) {
            continue;
        }
        let mut starts = vec![vec![0u32; DIGITS]; counts.len()];
        let mut sum = 0u32;
        for d in 0..DIGITS {
            for (st, c) in starts.iter_mut().zip(&counts) {
                st[d] = sum;
                sum += c[d];
            }
        }
        // Each slot is written by exactly one chunk; relaxed atomic stores
        // are plain stores on x86-64 and AArch64.
        let out = &*dst;
        src.par_chunks(RADIX_CHUNK)
            .zip(starts.into_par_iter())
            .for_each(|(c, mut st)| {
                for k in c {
                    let v = k.load(Ordering::Relaxed);
                    let d = digit(v);
                    out[st[d] as usize].store(v, Ordering::Relaxed);
                    st[d] += 1;
                }
            });
        std::mem::swap(src, dst);
    }
}

/// A binning's temporary buffers, kept by the rasterizer for the next one:
/// fresh multi-MB vectors every frame cost their page faults again (the
/// allocator hands freed memory back to the system), about 2,000 per frame
/// at 640×480 with 200k Gaussians.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    src: Vec<AtomicU64>,
    dst: Vec<AtomicU64>,
    rects: Vec<[u32; 4]>,
    inst: Vec<AtomicU32>,
}

/// [`bin_into`] a fresh [`Bins`].
#[cfg(test)]
pub(crate) fn bin(splats: &[Splat], width: usize, height: usize) -> Bins {
    let mut out = Bins::default();
    let mut recs = vec![0.0; splats.len()];
    bin_into(
        &mut Scratch::default(),
        splats,
        width,
        height,
        &mut out,
        &mut recs,
        1,
        |r, pos, _| r[0] = f32::from_bits(pos),
    );
    out
}

/// Bins `splats` (already culled) for a `width × height` image into `out`,
/// reusing the capacity of its vectors (and of `sc`):
/// every element is overwritten, so their old contents never matter.
///
/// After the depth sort this is a parallel counting sort: fixed chunks of
/// depth ranks count their instances per tile, a prefix over (tile, chunk)
/// gives every chunk its first slot in each tile, and each chunk then
/// writes its instances. The slots come out exactly as a serial pass over
/// the ranks in depth order would assign them.
///
/// `records` gets one record of `stride` floats per depth rank, written by
/// `fill(record, position, splat)` in the pass that reads each splat for
/// its tile rectangle anyway (so the splats are read at random once, not
/// twice).
#[allow(clippy::too_many_arguments)]
pub(crate) fn bin_into<F>(
    sc: &mut Scratch,
    splats: &[Splat],
    width: usize,
    height: usize,
    out: &mut Bins,
    records: &mut [f32],
    stride: usize,
    fill: F,
) where
    F: Fn(&mut [f32], u32, &Splat) + Sync,
{
    assert!(
        stride > 0 && records.len() == splats.len() * stride,
        "one record of `stride` > 0 floats per splat"
    );
    let tiles_x = width.div_ceil(TILE);
    let tiles_y = height.div_ceil(TILE);
    let ntiles = tiles_x * tiles_y;
    depth_keys(splats, &mut sc.src, &mut sc.dst);
    // Order, tile rectangle and record per depth rank (one read of each
    // splat).
    sc.src
        .par_iter()
        .zip(records.par_chunks_mut(stride))
        .map(|(k, rec)| {
            let k = k.load(Ordering::Relaxed);
            let pos = (k & 0xffff_ffff) as u32;
            let s = &splats[pos as usize];
            fill(rec, pos, s);
            let [x0, x1, y0, y1] = tile_rect(s);
            (pos, [x0 as u32, x1 as u32, y0 as u32, y1 as u32])
        })
        .unzip_into_vecs(&mut out.order, &mut sc.rects);
    let rects = &sc.rects;
    let n_of = |r: &[u32; 4]| ((r[1] - r[0] + 1) * (r[3] - r[2] + 1)) as usize;
    // Per chunk: instances per tile, and in total.
    let (counts, totals): (Vec<Vec<u32>>, Vec<usize>) = rects
        .par_chunks(CHUNK)
        .map(|rs| {
            let mut c = vec![0u32; ntiles];
            let mut n = 0;
            for r in rs {
                n += n_of(r);
                for ty in r[2]..=r[3] {
                    let row = ty as usize * tiles_x;
                    for tx in r[0]..=r[1] {
                        c[row + tx as usize] += 1;
                    }
                }
            }
            (c, n)
        })
        .unzip();
    // Instance ranges per rank: a running sum, each chunk from its base.
    let splat_offsets = &mut out.splat_offsets;
    splat_offsets.clear();
    splat_offsets.resize(rects.len() + 1, 0);
    let mut base = 0;
    let bases: Vec<usize> = totals
        .iter()
        .map(|&n| {
            base += n;
            base - n
        })
        .collect();
    let total = base;
    splat_offsets[1..]
        .par_chunks_mut(CHUNK)
        .zip(rects.par_chunks(CHUNK))
        .zip(bases.par_iter())
        .for_each(|((out, rs), &b)| {
            let mut acc = b;
            for (o, r) in out.iter_mut().zip(rs) {
                acc += n_of(r);
                *o = acc;
            }
        });
    // Tile offsets, and each chunk's first slot in every tile (tile-major,
    // chunks in depth order within a tile).
    let tile_offsets = &mut out.tile_offsets;
    tile_offsets.clear();
    tile_offsets.resize(ntiles + 1, 0);
    let mut cursors: Vec<Vec<u32>> = vec![vec![0u32; ntiles]; counts.len()];
    let mut slot = 0usize;
    for t in 0..ntiles {
        tile_offsets[t] = slot;
        for (cur, c) in cursors.iter_mut().zip(&counts) {
            cur[t] = slot as u32;
            slot += c[t] as usize;
        }
    }
    tile_offsets[ntiles] = slot;
    debug_assert_eq!(slot, total);
    // Each slot is written by exactly one chunk; relaxed atomic stores are
    // plain stores on x86-64 and keep the scattered writes safe. Only the
    // length matters (every slot is written below).
    if sc.inst.len() != total {
        (0..total)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|_| AtomicU32::new(0))
            .collect_into_vec(&mut sc.inst);
    }
    let inst = &sc.inst;
    // Every entry is written below (each chunk fills its own stretch).
    out.splat_slots = super::pool::reuse_for_overwrite(std::mem::take(&mut out.splat_slots), total);
    // Chunk j owns splat_slots[splat_offsets[j·CHUNK]..] up to the next chunk.
    let lens = (0..cursors.len()).map(|j| {
        let end = ((j + 1) * CHUNK).min(rects.len());
        splat_offsets[end] - splat_offsets[j * CHUNK]
    });
    super::mem::split_lens(&mut out.splat_slots, lens)
        .into_par_iter()
        .zip(cursors.into_par_iter())
        .enumerate()
        .for_each(|(j, (slots, mut cur))| {
            let mut i = 0;
            for (rank, r) in rects.iter().enumerate().skip(j * CHUNK).take(CHUNK) {
                for ty in r[2]..=r[3] {
                    let row = ty as usize * tiles_x;
                    for tx in r[0]..=r[1] {
                        let t = row + tx as usize;
                        let s = cur[t];
                        cur[t] += 1;
                        inst[s as usize].store(rank as u32, Ordering::Relaxed);
                        slots[i] = s;
                        i += 1;
                    }
                }
            }
        });
    inst.par_iter()
        .with_min_len(1 << 14)
        .map(|a| a.load(Ordering::Relaxed))
        .collect_into_vec(&mut out.inst_splat);
    out.tiles_x = tiles_x;
    out.tiles_y = tiles_y;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The straightforward serial binning (global sort, serial count and
    /// scatter in depth order) the parallel one must reproduce exactly.
    fn reference_bin(splats: &[Splat], width: usize, height: usize) -> Bins {
        let tiles_x = width.div_ceil(TILE);
        let tiles_y = height.div_ceil(TILE);
        let ntiles = tiles_x * tiles_y;
        // A comparison sort of the unique keys (checks the radix sort too).
        let mut keys: Vec<u64> = (splats.iter().enumerate())
            .map(|(k, s)| ((s.z.to_bits() as u64) << 32) | k as u64)
            .collect();
        keys.sort_unstable();
        let order: Vec<u32> = keys.par_iter().map(|k| (k & 0xffff_ffff) as u32).collect();
        let mut counts = vec![0usize; ntiles + 1];
        let mut splat_offsets = Vec::with_capacity(order.len() + 1);
        splat_offsets.push(0);
        for &k in &order {
            let [tx0, tx1, ty0, ty1] = tile_rect(&splats[k as usize]);
            for ty in ty0..=ty1 {
                for tx in tx0..=tx1 {
                    counts[ty * tiles_x + tx + 1] += 1;
                }
            }
            let n = (tx1 - tx0 + 1) * (ty1 - ty0 + 1);
            splat_offsets.push(splat_offsets.last().copied().unwrap_or(0) + n);
        }
        for t in 0..ntiles {
            counts[t + 1] += counts[t];
        }
        let tile_offsets = counts;
        let total = tile_offsets[ntiles];
        let mut cursor = tile_offsets[..ntiles].to_vec();
        let mut inst_splat = vec![0u32; total];
        let mut splat_slots = vec![0u32; total];
        let mut j = 0;
        for (rank, &k) in order.iter().enumerate() {
            let [tx0, tx1, ty0, ty1] = tile_rect(&splats[k as usize]);
            for ty in ty0..=ty1 {
                for tx in tx0..=tx1 {
                    let t = ty * tiles_x + tx;
                    let slot = cursor[t];
                    cursor[t] += 1;
                    inst_splat[slot] = rank as u32;
                    splat_slots[j] = slot as u32;
                    j += 1;
                }
            }
        }
        Bins {
            tiles_x,
            tiles_y,
            tile_offsets,
            inst_splat,
            order,
            splat_offsets,
            splat_slots,
        }
    }

    fn splat(z: f32, bbox: [u32; 4]) -> Splat {
        Splat {
            z,
            px: 0.0,
            py: 0.0,
            conic: [1.0, 0.0, 1.0],
            opacity: 0.5,
            bbox,
            span: [0.0; 3],
        }
    }

    #[test]
    fn parallel_binning_matches_serial_reference() {
        let (w, h) = (211usize, 150usize);
        let mut prev = Bins::default();
        let mut sc = Scratch::default();
        for n in [0usize, 1, 7, CHUNK - 1, 3 * CHUNK + 123, CHUNK, 5] {
            // Pseudo-random boxes and depths, with repeated depths (ties).
            let mut state = 12345u64 + n as u64;
            let mut next = |m: u32| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 33) as u32) % m
            };
            let splats: Vec<Splat> = (0..n)
                .map(|_| {
                    let (x0, y0) = (next(w as u32), next(h as u32));
                    let x1 = (x0 + next(40)).min(w as u32 - 1);
                    let y1 = (y0 + next(40)).min(h as u32 - 1);
                    // Depths over 12 octaves, so every radix digit varies.
                    let z = (0.5 + next(300) as f32 * 0.01) * (1u32 << next(12)) as f32;
                    splat(z, [x0, x1, y0, y1])
                })
                .collect();
            // Each binning reuses the buffers of the one before (a different
            // size, stale contents): they must not show in the result.
            let mut recs = vec![0.0; splats.len()];
            bin_into(
                &mut sc,
                &splats,
                w,
                h,
                &mut prev,
                &mut recs,
                1,
                |r, pos, _| r[0] = f32::from_bits(pos),
            );
            // Each rank's record was filled from its own splat.
            let got: Vec<u32> = recs.iter().map(|r| r.to_bits()).collect();
            assert_eq!(got, prev.order);
            let a = prev.clone();
            let b = reference_bin(&splats, w, h);
            assert_eq!(
                bin(&splats, w, h).inst_splat,
                b.inst_splat,
                "n = {n}, fresh"
            );
            assert_eq!((a.tiles_x, a.tiles_y), (b.tiles_x, b.tiles_y));
            assert_eq!(a.tile_offsets, b.tile_offsets, "n = {n}");
            assert_eq!(a.order, b.order);
            assert_eq!(a.inst_splat, b.inst_splat, "n = {n}");
            assert_eq!(a.splat_offsets, b.splat_offsets);
            assert_eq!(a.splat_slots, b.splat_slots, "n = {n}");
        }
    }
}
