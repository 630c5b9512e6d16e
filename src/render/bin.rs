//! Tile binning: every projected splat is listed in each 16×16 tile its pixel
//! box touches, each tile's list ordered front to back by the total order
//! (camera depth of the centre, Gaussian index). Built with a global sort then
//! counts + prefix sums + an ordered scatter, so the result is the same for
//! any thread count.

use super::project::Splat;
use rayon::prelude::*;

/// Tile edge in pixels.
pub const TILE: usize = 16;
/// Pixels per tile.
pub const TILE_PIXELS: usize = TILE * TILE;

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

/// Bins `splats` (already culled) for a `width × height` image.
pub(crate) fn bin(splats: &[Splat], width: usize, height: usize) -> Bins {
    let tiles_x = width.div_ceil(TILE);
    let tiles_y = height.div_ceil(TILE);
    let ntiles = tiles_x * tiles_y;
    // z ≥ NEAR > 0, so the IEEE bit pattern orders like the value. `splats`
    // is in Gaussian-index order, so its position breaks ties by index.
    let mut keys: Vec<u64> = splats
        .par_iter()
        .enumerate()
        .map(|(k, s)| ((s.z.to_bits() as u64) << 32) | k as u64)
        .collect();
    // Keys are unique, so an unstable sort is deterministic.
    keys.par_sort_unstable();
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
