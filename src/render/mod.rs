//! The CPU tile rasterizer for 3D Gaussians: forward compositing and its
//! analytic backward (SPEC §3). This is the reference every other backend is
//! checked against.
//!
//! Pipeline: `project` (EWA, guard band, dilation) → `bin` (16×16 tiles,
//! total depth order) → `forward` (front-to-back compositing) and, in
//! reverse, `backward`.

mod backward;
mod bin;
mod forward;
mod grad;
mod project;
mod raster;
mod reduce;
mod simd;
mod window;

pub use bin::TILE;
pub use project::{DILATION, GUARD, NEAR};

use crate::geom::{Intrinsics, Pose};
use crate::img::{self, Image};
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result, pool};
use bin::Bins;
use forward::{
    R_IQA, R_O, R_PX, R_PY, R_QA, R_QB, R_QC, R_ROW, R_STRIDE, R_TAU, R_X0, R_X1, R_Y0, R_Y1,
};
use project::{Cam, Splat};
use rayon::prelude::*;
use std::time::Instant;

thread_local! {
    static PROJ_SCRATCH: std::cell::RefCell<Vec<Option<Splat>>> =
        const { std::cell::RefCell::new(Vec::new()) };
    static SPLAT_SCRATCH: std::cell::RefCell<Vec<Splat>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// Which output images to produce. Work scales with what is requested.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderRequest {
    /// RGB `Σ w c` (3 channels).
    pub color: bool,
    /// Depth `Σ w z` (not normalised by the silhouette), metres.
    pub depth: bool,
    /// Depth² `Σ w z²`.
    pub depth2: bool,
    /// Silhouette `Σ w`.
    pub silhouette: bool,
    /// Semantic logits `Σ w s` (C channels).
    pub semantics: bool,
}

impl RenderRequest {
    /// Every output.
    pub const ALL: RenderRequest = RenderRequest {
        color: true,
        depth: true,
        depth2: true,
        silhouette: true,
        semantics: true,
    };
    /// Colour, depth and silhouette: what tracking needs.
    pub const TRACKING: RenderRequest = RenderRequest {
        color: true,
        depth: true,
        depth2: false,
        silhouette: true,
        semantics: false,
    };
}

/// Rendered images (background 0). Each is `Some` exactly when requested.
#[derive(Clone, Debug, Default)]
pub struct RenderOutput {
    pub color: Option<Image>,
    pub depth: Option<Image>,
    pub depth2: Option<Image>,
    pub silhouette: Option<Image>,
    pub semantics: Option<Image>,
}

/// Upstream gradients `∂L/∂image` for any subset of the rendered images.
/// Each given image must have the shape of the corresponding output.
#[derive(Clone, Debug, Default)]
pub struct ImageGrads {
    pub color: Option<Image>,
    pub depth: Option<Image>,
    pub depth2: Option<Image>,
    pub silhouette: Option<Image>,
    pub semantics: Option<Image>,
}

/// Which gradients the backward should compute.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GradRequest {
    /// Gradients of every Gaussian parameter group.
    pub params: bool,
    /// Gradient of the pose tangent (left perturbation of `T_cw`).
    pub pose: bool,
}

/// Result of [`render_backward`].
#[derive(Clone, Debug, Default)]
pub struct Gradients {
    /// Same layout as the map's parameter groups (when requested).
    pub params: Option<MapGrads>,
    /// `∂L/∂δ` for `T_cw ← exp(δ) T_cw`, `δ = [ρ, φ]` (when requested).
    pub pose: Option<[f64; 6]>,
}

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
    fn new(req: &RenderRequest, num_classes: usize) -> Self {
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

/// Wall-clock seconds spent in each forward stage (for profiling).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForwardTimings {
    /// Projection of every Gaussian.
    pub project: f64,
    /// Depth sort, tile binning and packing of the splat records and
    /// feature rows.
    pub bin: f64,
    /// Per-tile compositing and writing the images.
    pub raster: f64,
}

/// State kept from the forward for the backward (projection, binning, packed
/// splat records and feature rows, each tile's windows, final transmittance
/// and last contributor per pixel).
#[derive(Clone, Debug, Default)]
pub struct Saved {
    pub(crate) intr: Option<Intrinsics>,
    pub(crate) pose: Pose,
    pub(crate) num_gaussians: usize,
    pub(crate) layout: Layout,
    /// Gaussian index of each projected (not culled) splat, ascending.
    pub(crate) ids: Vec<u32>,
    pub(crate) bins: Bins,
    /// Per-splat records in depth-rank order, [`forward::R_STRIDE`] floats
    /// each (tile instances index them through `bins.inst_splat`).
    pub(crate) records: Vec<f32>,
    /// Features of each projected splat (same order as `ids`), `nfp` floats each
    /// (layout order, zero padded).
    pub(crate) feats: Vec<f32>,
    pub(crate) nfp: usize,
    pub(crate) final_t: Vec<f32>,
    pub(crate) last: Vec<u32>,
    pub(crate) blends: u64,
    /// Per tile, the pixel windows in which the forward blended, per splat.
    pub(crate) wins: Vec<forward::TileWins>,
    pub(crate) timings: ForwardTimings,
}

impl Drop for Saved {
    fn drop(&mut self) {
        // The big float buffers go back for the next frame's forward.
        pool::give(std::mem::take(&mut self.records));
        pool::give(std::mem::take(&mut self.feats));
        pool::give(std::mem::take(&mut self.final_t));
        // The index buffers go to the next render, whose binning, culling
        // and rasterizer reuse their capacity.
        *RECYCLED.lock().unwrap_or_else(|e| e.into_inner()) = Some(Recycled {
            ids: std::mem::take(&mut self.ids),
            bins: std::mem::take(&mut self.bins),
            last: std::mem::take(&mut self.last),
            wins: std::mem::take(&mut self.wins),
        });
    }
}

/// The index buffers of the last dropped [`Saved`]. A render loop (SLAM, a
/// benchmark) would otherwise allocate them fresh every frame, and the
/// allocator returns freed multi-MB blocks to the system: about 2,000 page
/// faults per frame at 640×480 with 200k Gaussians. Every element is
/// overwritten before use, so reuse never changes a result.
#[derive(Default)]
pub(crate) struct Recycled {
    pub ids: Vec<u32>,
    pub bins: Bins,
    pub last: Vec<u32>,
    pub wins: Vec<forward::TileWins>,
}

static RECYCLED: std::sync::Mutex<Option<Recycled>> = std::sync::Mutex::new(None);

impl Saved {
    /// Number of Gaussian–pixel blends the forward performed.
    pub fn blends(&self) -> u64 {
        self.blends
    }
    /// Number of splat–tile instances after binning.
    pub fn instances(&self) -> usize {
        self.bins.inst_splat.len()
    }
    /// Number of Gaussians that survived culling.
    pub fn visible(&self) -> usize {
        self.ids.len()
    }
    /// Final transmittance per pixel (row-major), `1 − silhouette`.
    pub fn final_transmittance(&self) -> &[f32] {
        &self.final_t
    }
    /// Time spent in each forward stage.
    pub fn timings(&self) -> ForwardTimings {
        self.timings
    }
}

/// Checks the map's group lengths, the intrinsics and the pose. The map's
/// values are checked by the callers where they read them
/// ([`map_error`] names the first bad one).
fn check_inputs(map: &GaussianMap, intr: &Intrinsics, pose_cw: &Pose) -> Result<()> {
    if !map.lengths_ok() {
        return Err(map_error(map));
    }
    intr.validate()?;
    if !pose_cw.is_finite() {
        return Err(Error::invalid("render", "pose T_cw is not finite"));
    }
    if map.len() >= u32::MAX as usize / 2 {
        return Err(Error::invalid(
            "render",
            "too many Gaussians for u32 indices",
        ));
    }
    Ok(())
}

/// Renders `map` seen by a camera with intrinsics `intr` and world-to-camera
/// pose `pose_cw`. Images are `intr.width × intr.height`, background 0, with
/// pixel centres at integer coordinates; depth images are in metres along the
/// optical axis. Errors on an invalid map, intrinsics or pose.
pub fn render(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    request: &RenderRequest,
) -> Result<(RenderOutput, Saved)> {
    // The map's values are checked in the passes that read them anyway,
    // so it is not scanned separately (22 MB at 640×480 with 200k Gaussians
    // and C = 16): the geometry of each chunk right before it is projected
    // (projection must not see NaN), the colours and semantic logits of the
    // visible splats as they are packed and of the culled ones in the
    // compaction.
    check_inputs(map, intr, pose_cw)?;
    let t0 = Instant::now();
    let cam = Cam::new(intr, pose_cw);
    let layout = Layout::new(request, map.num_classes);
    let (want_col, want_sem) = (layout.color.is_some(), layout.semantics.is_some());
    let features_bad = |id: usize| map.features_bad(id, want_col, want_sem);
    // Scratch reused across frames on this thread (fresh multi-MB vectors
    // cost more in page faults than the projection itself).
    let mut projected = PROJ_SCRATCH.with(|c| std::mem::take(&mut *c.borrow_mut()));
    let mut splats = SPLAT_SCRATCH.with(|c| std::mem::take(&mut *c.borrow_mut()));
    // Every entry is overwritten below; only growth writes anything here.
    projected.resize(map.len(), None);
    // Projection, and the survivors counted per fixed chunk while the chunk
    // is still in cache.
    const PCHUNK: usize = 1024;
    let (counts, geometry_bad): (Vec<usize>, Vec<bool>) = projected
        .par_chunks_mut(PCHUNK)
        .enumerate()
        .map(|(j, out)| {
            if map.geometry_bad(j * PCHUNK..j * PCHUNK + out.len()) {
                out.fill(None);
                return (0, true);
            }
            project::project_chunk(map, j * PCHUNK, &cam, out);
            (out.iter().filter(|s| s.is_some()).count(), false)
        })
        .unzip();
    if geometry_bad.iter().any(|&b| b) {
        return Err(map_error(map));
    }
    let mut rec = RECYCLED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .take()
        .unwrap_or_default();
    // Compaction in one parallel pass over the same chunks: each lists its
    // survivors (Gaussian order) and their splats in its own stretch of
    // `ids` and `splats`, so every entry of both is written.
    let nids = counts.iter().sum();
    let mut ids = pool::reuse_for_overwrite(std::mem::take(&mut rec.ids), nids);
    splats = pool::reuse_for_overwrite(splats, nids);
    let culled_bad = split_lens(&mut ids, counts.iter().copied())
        .into_par_iter()
        .zip(split_lens(&mut splats, counts.iter().copied()))
        .zip(projected.par_chunks(PCHUNK))
        .enumerate()
        .map(|(j, ((oi, os), ch))| {
            let kept = (ch.iter().enumerate()).filter_map(|(i, s)| s.map(|s| (i, s)));
            for ((o, d), (i, s)) in oi.iter_mut().zip(os.iter_mut()).zip(kept) {
                *o = (j * PCHUNK + i) as u32;
                *d = s;
            }
            // The culled Gaussians' colours and semantic logits.
            (ch.iter().enumerate())
                .filter(|(_, s)| s.is_none())
                .fold(false, |f, (i, _)| f | features_bad(j * PCHUNK + i))
        })
        .reduce(|| false, |a, b| a | b);
    // Groups the request does not render are not read at all: scanned.
    let unread = |want: bool, v: &[f32]| !want && img::first_non_finite(v).is_some();
    let bad = culled_bad || unread(want_col, &map.colors) || unread(want_sem, &map.semantics);
    let t1 = Instant::now();
    let (w, h) = (intr.width, intr.height);
    let mut bins = std::mem::take(&mut rec.bins);
    // Every float of every record is written by the binning.
    let mut records = pool::take_for_overwrite(splats.len() * R_STRIDE);
    bin::bin_into(
        &splats,
        w,
        h,
        &mut bins,
        &mut records,
        R_STRIDE,
        pack_record,
    );
    let nfp = forward::padded(layout.nfeat);
    let (feats, packed_bad) = pack_features(map, &layout, &ids, &splats, nfp);
    if bad || packed_bad {
        return Err(map_error(map));
    }
    let t2 = Instant::now();
    let (out, final_t, last, blends, wins) =
        raster::rasterize(&records, &feats, nfp, &bins, &layout, w, h, rec);
    PROJ_SCRATCH.with(|c| *c.borrow_mut() = projected);
    SPLAT_SCRATCH.with(|c| *c.borrow_mut() = splats);
    let t3 = Instant::now();
    let saved = Saved {
        intr: Some(*intr),
        pose: *pose_cw,
        num_gaussians: map.len(),
        layout,
        ids,
        bins,
        records,
        feats,
        nfp,
        final_t,
        last,
        blends,
        wins,
        timings: ForwardTimings {
            project: (t1 - t0).as_secs_f64(),
            bin: (t2 - t1).as_secs_f64(),
            raster: (t3 - t2).as_secs_f64(),
        },
    };
    Ok((out, saved))
}

/// The error [`GaussianMap::validate`] gives for `map`, for a map found
/// invalid by a partial check (which only ever finds what `validate`
/// finds).
pub(crate) fn map_error(map: &GaussianMap) -> Error {
    map.validate()
        .err()
        .unwrap_or_else(|| Error::invalid("gaussian map", "invalid values"))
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

/// Writes the packed record of the splat at `pos` of the projected list
/// (records are in depth-rank order, the order of [`Bins::inst_splat`]'s
/// indices, so a tile's records are read in ascending memory order).
fn pack_record(rec: &mut [f32], pos: u32, s: &Splat) {
    rec[R_PX] = s.px;
    rec[R_PY] = s.py;
    rec[R_QA] = s.conic[0];
    rec[R_QB] = s.conic[1];
    rec[R_QC] = s.conic[2];
    rec[R_O] = s.opacity;
    rec[R_X0] = f32::from_bits(s.bbox[0]);
    rec[R_X1] = f32::from_bits(s.bbox[1]);
    rec[R_Y0] = f32::from_bits(s.bbox[2]);
    rec[R_Y1] = f32::from_bits(s.bbox[3]);
    rec[R_ROW] = f32::from_bits(pos);
    rec[R_TAU..R_IQA + 1].copy_from_slice(&s.span);
}

/// Features of each projected splat, one padded row of `nfp` per position
/// in the projected (Gaussian-index) list, so the map is read in order, and
/// whether any packed colour or semantic logit is non-finite (tested on the
/// copies, branch-free).
fn pack_features(
    map: &GaussianMap,
    layout: &Layout,
    ids: &[u32],
    splats: &[Splat],
    nfp: usize,
) -> (Vec<f32>, bool) {
    // Every row is fully written below (features, then zero padding).
    let mut feats = pool::take_for_overwrite(splats.len() * nfp);
    let c = map.num_classes;
    let nfeat = layout.nfeat;
    let flags = feats
        .par_chunks_mut(nfp)
        .with_min_len(1024)
        .zip(splats.par_iter().zip(ids.par_iter()))
        .map(|(f, (s, &id))| {
            let id = id as usize;
            let mut bits = 0;
            if let Some(o) = layout.color {
                f[o..o + 3].copy_from_slice(&map.colors[3 * id..3 * id + 3]);
                bits |= img::non_finite_bits(&f[o..o + 3]);
            }
            if let Some(o) = layout.depth {
                f[o] = s.z;
            }
            if let Some(o) = layout.depth2 {
                f[o] = s.z * s.z;
            }
            if let Some(o) = layout.silhouette {
                f[o] = 1.0;
            }
            if let Some(o) = layout.semantics {
                forward::copy_short(&mut f[o..o + c], &map.semantics[c * id..c * (id + 1)]);
                bits |= img::non_finite_bits(&f[o..o + c]);
            }
            // The layout's features are exactly 0..nfeat.
            forward::fill_short(&mut f[nfeat..], 0.0);
            bits
        })
        .reduce(|| 0, |a, b| a | b);
    (feats, flags & img::NON_FINITE != 0)
}

/// Wall-clock seconds of the backward stages (for profiling).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BackwardTimings {
    /// Per-tile compositing backward.
    pub raster: f64,
    /// Fixed-order reduction per Gaussian and projection backward.
    pub project: f64,
}

/// Backward pass: from `∂L/∂image` to the requested gradients. `saved` must
/// come from [`render`] with the same map, camera and pose. Every given
/// upstream image must have been rendered and have the rendered shape.
/// Errors on invalid intrinsics or pose, a map of another size, non-finite
/// geometry (means, log-scales, quaternions, opacity logits) or a zero
/// quaternion; colours and semantic logits are not read here (the
/// gradients use the values `render` checked and saved).
pub fn render_backward(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
    grads: &ImageGrads,
    want: GradRequest,
) -> Result<Gradients> {
    render_backward_timed(map, intr, pose_cw, saved, grads, want).map(|(g, _)| g)
}

/// [`render_backward`] that also reports where the time went.
pub fn render_backward_timed(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
    grads: &ImageGrads,
    want: GradRequest,
) -> Result<(Gradients, BackwardTimings)> {
    // Colours and semantic logits reach the gradients only through the
    // feature rows in `saved` (checked by `render`); the backward reads the
    // map's geometry, which the reduction checks as it goes (no separate
    // scan of the map).
    check_inputs(map, intr, pose_cw)?;
    if saved.intr != Some(*intr) || saved.pose != *pose_cw || saved.num_gaussians != map.len() {
        return Err(Error::invalid(
            "render backward",
            "`saved` comes from a render with another map size, camera or pose",
        ));
    }
    grad::backward(map, intr, pose_cw, saved, grads, want)
}
