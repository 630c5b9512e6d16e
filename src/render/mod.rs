//! The CPU tile rasterizer for 3D Gaussians: forward compositing and its
//! analytic backward (docs/CONVENTIONS.md §3). This is the reference every
//! other backend is checked against.
//!
//! A [`Rasterizer`] value runs the stages and owns every buffer they reuse
//! (see there); [`Backend`] names its implementation (the CPU one today).
//!
//! Stages (private modules), each a driver over a per-tile or per-splat
//! kernel:
//! - forward (`forward`): `project` (EWA, guard band, dilation) → `bin`
//!   (16×16 tiles, total depth order, packed records) → `forward_tile`
//!   (front-to-back compositing of one tile);
//! - backward (`backward`): `backward_tile` (the compositing backward of
//!   one tile) → `reduce` (fixed-order sums per Gaussian, projection
//!   backward).
//!
//! Shared data layouts live in `layout`, the splat/window geometry both
//! kernels use in `window`, small memory helpers in `mem`, the float-buffer
//! pool in `pool`.

mod backward;
mod backward_tile;
mod bin;
mod cull;
mod forward;
mod forward_tile;
#[cfg(feature = "wgpu")]
mod gpu;
mod layout;
mod mem;
mod pool;
mod project;
mod rasterizer;
mod reduce;
mod simd;
mod window;

pub use cull::visible_in_any;
pub use layout::TILE;
pub use project::{DILATION, GUARD, NEAR};
pub use rasterizer::{Backend, Rasterizer, Spare, Transfers};

use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};
use bin::Bins;
use layout::Layout;
use window::TileWins;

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

/// Result of [`Rasterizer::render_backward`].
#[derive(Clone, Debug, Default)]
pub struct Gradients {
    /// Same layout as the map's parameter groups (when requested).
    pub params: Option<MapGrads>,
    /// `∂L/∂δ` for `T_cw ← exp(δ) T_cw`, `δ = [ρ, φ]` (when requested).
    pub pose: Option<[f64; 6]>,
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
/// and last contributor per pixel). Hand it back with
/// [`Rasterizer::recycle`] when done, so the next render reuses its buffers
/// (dropping it just frees them).
#[derive(Clone, Debug, Default)]
pub struct Saved {
    pub(crate) intr: Option<Intrinsics>,
    pub(crate) pose: Pose,
    pub(crate) num_gaussians: usize,
    pub(crate) layout: Layout,
    /// Gaussian index of each projected (not culled) splat, ascending.
    pub(crate) ids: Vec<u32>,
    pub(crate) bins: Bins,
    /// Per-splat records in depth-rank order, [`layout::R_STRIDE`] floats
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
    pub(crate) wins: Vec<TileWins>,
    pub(crate) timings: ForwardTimings,
    /// The backend that rendered it (a backward runs on the same one).
    pub(crate) backend: Backend,
    /// The GPU backend's number for this render, so a backward right after
    /// it finds the render's buffers still on the device (0: none).
    #[cfg_attr(not(feature = "wgpu"), allow(dead_code))]
    pub(crate) device_token: u64,
    /// The GPU backend's visible splats and tile instances (its index
    /// buffers stay on the device).
    #[cfg_attr(not(feature = "wgpu"), allow(dead_code))]
    pub(crate) device_counts: (usize, usize),
}

impl Saved {
    /// Number of Gaussian–pixel blends the forward performed.
    pub fn blends(&self) -> u64 {
        self.blends
    }
    /// Number of splat–tile instances after binning.
    pub fn instances(&self) -> usize {
        match self.backend {
            Backend::Cpu => self.bins.inst_splat.len(),
            Backend::Wgpu => self.device_counts.1,
        }
    }
    /// Number of Gaussians that survived culling.
    pub fn visible(&self) -> usize {
        match self.backend {
            Backend::Cpu => self.ids.len(),
            Backend::Wgpu => self.device_counts.0,
        }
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

/// [`Rasterizer::render`] on a fresh CPU rasterizer: for one-shot callers
/// and tests. A render loop should hold a [`Rasterizer`] (and recycle what
/// it returns), so its buffers are reused from frame to frame.
pub fn render(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    request: &RenderRequest,
) -> Result<(RenderOutput, Saved)> {
    Rasterizer::default().render(map, intr, pose_cw, request)
}

/// The error [`GaussianMap::validate`] gives for `map`, for a map found
/// invalid by a partial check (which only ever finds what `validate`
/// finds).
pub(crate) fn map_error(map: &GaussianMap) -> Error {
    map.validate()
        .err()
        .unwrap_or_else(|| Error::invalid("gaussian map", "invalid values"))
}

/// Wall-clock seconds of the backward stages (for profiling).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BackwardTimings {
    /// Per-tile compositing backward.
    pub raster: f64,
    /// Fixed-order reduction per Gaussian and projection backward.
    pub project: f64,
}

/// [`Rasterizer::render_backward`] on a fresh CPU rasterizer (see
/// [`render`]).
pub fn render_backward(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
    grads: &ImageGrads,
    want: GradRequest,
) -> Result<Gradients> {
    Rasterizer::default().render_backward(map, intr, pose_cw, saved, grads, want)
}

/// Checks that `saved` comes from a render of `map` (its size) with `intr`
/// and `pose_cw`.
fn check_saved(
    backend: Backend,
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
) -> Result<()> {
    if saved.backend != backend {
        return Err(Error::invalid(
            "render backward",
            format!(
                "`saved` comes from a render by the `{}` backend, this rasterizer is `{}`",
                saved.backend.name(),
                backend.name()
            ),
        ));
    }
    if saved.intr != Some(*intr) || saved.pose != *pose_cw || saved.num_gaussians != map.len() {
        return Err(Error::invalid(
            "render backward",
            "`saved` comes from a render with another map size, camera or pose",
        ));
    }
    Ok(())
}
