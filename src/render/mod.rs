//! The CPU tile rasterizer for 3D Gaussians: forward compositing and its
//! analytic backward (SPEC §3). This is the reference every other backend is
//! checked against.
//!
//! Pipeline: `project` (EWA, guard band, dilation) → `bin` (16×16 tiles,
//! total depth order) → `forward` (front-to-back compositing) and, in
//! reverse, `backward`.

use crate::Result;
use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::map::{GaussianMap, MapGrads};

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

pub use self::saved::Saved;

mod saved {
    /// State kept from the forward for the backward (projection, binning,
    /// final transmittance and last contributor per pixel).
    #[derive(Clone, Debug, Default)]
    pub struct Saved {
        pub(crate) _private: (),
    }
}

/// Renders `map` seen by a camera with intrinsics `intr` and world-to-camera
/// pose `pose_cw`.
pub fn render(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    request: &RenderRequest,
) -> Result<(RenderOutput, Saved)> {
    let _ = (map, intr, pose_cw, request);
    Err(crate::Error::invalid("render", "rasterizer not built yet"))
}

/// Backward pass: from `∂L/∂image` to the requested gradients. `saved` must
/// come from [`render`] with the same map, camera and pose.
pub fn render_backward(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
    grads: &ImageGrads,
    want: GradRequest,
) -> Result<Gradients> {
    let _ = (map, intr, pose_cw, saved, grads, want);
    Err(crate::Error::invalid("render", "rasterizer not built yet"))
}
