//! The data layouts the stages share: tile geometry, the packed splat
//! record the binning writes and both tile kernels read, the per-instance
//! gradient record the backward kernel writes and the reduction reads, and
//! where each requested output lives in a feature row. Constants only (and
//! the feature layout built from a request), so every stage depends on this
//! module and it on none of the stages.

use super::RenderRequest;

/// Tile edge in pixels.
pub const TILE: usize = 16;
/// Pixels per tile.
pub const TILE_PIXELS: usize = TILE * TILE;

/// Record layout of a packed splat (f32 each; one record per visible splat,
/// shared by all its tile instances).
pub(crate) const R_PX: usize = 0;
pub(crate) const R_PY: usize = 1;
pub(crate) const R_QA: usize = 2;
pub(crate) const R_QB: usize = 3;
pub(crate) const R_QC: usize = 4;
pub(crate) const R_O: usize = 5;
/// The pixel box (first and last column, first and last row), as `u32`
/// bits.
pub(crate) const R_X0: usize = 6;
pub(crate) const R_X1: usize = 7;
pub(crate) const R_Y0: usize = 8;
pub(crate) const R_Y1: usize = 9;
/// Row of the splat in the per-splat feature array (`u32` bits), so records
/// stay small whatever the channel count.
pub(crate) const R_ROW: usize = 10;
/// The splat's [`super::window::span_consts`] (σ threshold, Schur complement, 1/Qa).
pub(crate) const R_TAU: usize = 11;
pub(crate) const R_SCHUR: usize = 12;
pub(crate) const R_IQA: usize = 13;
/// Floats per record.
pub(crate) const R_STRIDE: usize = 14;
/// Feature rows are padded to a multiple of this many channels (zeros), so
/// per-pixel channel loops run on whole 8-wide vectors.
pub(crate) const FEAT_BLOCK: usize = 8;

/// `n` rounded up to a whole number of [`FEAT_BLOCK`]s (at least one).
pub(crate) fn padded(n: usize) -> usize {
    n.div_ceil(FEAT_BLOCK).max(1) * FEAT_BLOCK
}

/// Feature row stored in a record.
#[inline(always)]
pub(crate) fn rec_row(rec: &[f32]) -> usize {
    rec[R_ROW].to_bits() as usize
}

/// Gradient record of one splat instance: ∂L/∂(px, py, Qa, Qb, Qc, o), then
/// ∂L/∂feature for each active channel.
pub(crate) const G_PX: usize = 0;
pub(crate) const G_PY: usize = 1;
pub(crate) const G_QA: usize = 2;
pub(crate) const G_QB: usize = 3;
pub(crate) const G_QC: usize = 4;
pub(crate) const G_O: usize = 5;
pub(crate) const G_FEAT: usize = 6;

/// Where each requested output lives among a splat record's features.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Layout {
    pub color: Option<usize>,
    pub depth: Option<usize>,
    pub depth2: Option<usize>,
    pub silhouette: Option<usize>,
    pub semantics: Option<usize>,
    pub num_classes: usize,
    pub nfeat: usize,
}

impl Layout {
    pub fn new(req: &RenderRequest, num_classes: usize) -> Self {
        let mut l = Layout {
            num_classes,
            ..Default::default()
        };
        let mut n = 0;
        let mut take = |on: bool, k: usize| {
            on.then(|| {
                n += k;
                n - k
            })
        };
        l.color = take(req.color, 3);
        l.depth = take(req.depth, 1);
        l.depth2 = take(req.depth2, 1);
        l.silhouette = take(req.silhouette, 1);
        l.semantics = take(req.semantics, num_classes);
        l.nfeat = n;
        l
    }
}
