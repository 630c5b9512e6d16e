//! The rasterizer value: the render backend and the memory it reuses from
//! call to call. All scratch state of a render lives here (no process-wide
//! pool, no thread-local buffers), so two rasterizers never share anything
//! and a caller sees exactly what a render keeps.

use super::bin::{self, Bins};
use super::pool::BufferPool;
use super::project::Splat;
use super::window::TileWins;
use super::{
    BackwardTimings, GradRequest, Gradients, ImageGrads, RenderOutput, RenderRequest, Saved,
    backward, check_inputs, check_saved, forward,
};
use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};

/// Which implementation renders, as `[render] backend` names it.
///
/// The CPU tile rasterizer is the reference; the `wgpu` backend runs the
/// same stages as WGSL compute kernels and is checked
/// against it (docs/RENDERING.md, "The wgpu backend"). Both names always
/// parse; [`Rasterizer::new`] reports a backend this build or machine cannot
/// run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Backend {
    /// The CPU tile rasterizer of this module (rayon, SIMD where the CPU
    /// has it; same bits for any thread count).
    #[default]
    Cpu,
    /// WGSL compute kernels on a `wgpu` adapter (cargo feature `wgpu`):
    /// projection, binning, compositing, their backward and the
    /// per-Gaussian reduction all run on the device, where the map stays
    /// between renders.
    Wgpu,
}

impl Backend {
    /// Every backend, in the order of [`Backend::name`]'s list.
    pub const ALL: [Backend; 2] = [Backend::Cpu, Backend::Wgpu];

    /// The name a config or command line gives it: `cpu` or `wgpu`.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Wgpu => "wgpu",
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Backend {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| Error::config("render.backend", unknown_backend(s)))
    }
}

/// The message for a backend name that is none of [`Backend::ALL`].
fn unknown_backend(s: &str) -> String {
    let names: Vec<&str> = Backend::ALL.iter().map(|b| b.name()).collect();
    format!("unknown backend `{s}` (one of: {})", names.join(", "))
}

impl serde::Serialize for Backend {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Backend {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        // (The config layer names the key.)
        let s = String::deserialize(d)?;
        s.parse()
            .map_err(|_| serde::de::Error::custom(unknown_backend(&s)))
    }
}

/// Renders Gaussian maps and differentiates the renders, reusing its
/// buffers from call to call.
///
/// A fresh multi-MB buffer costs more in page faults than the work written
/// into it, and a render loop (SLAM, a benchmark) renders frame after frame
/// of the same size; so a rasterizer keeps the scratch of its last render
/// (projection, compaction, binning, per-instance gradients) and a bounded
/// pool of float buffers. What a render returns ([`RenderOutput`],
/// [`Saved`], [`Gradients`]) and the upstream images given to the backward
/// can be handed back with [`Rasterizer::recycle`] when the caller is done
/// with them; a value that is simply dropped is freed. Reused buffers are
/// always fully overwritten or zero-filled first, so results never depend
/// on what was recycled.
///
/// ```
/// use vcs_slam::render::{Rasterizer, RenderRequest};
/// use vcs_slam::map::{GaussianMap, ScaleKind};
/// use vcs_slam::{Intrinsics, Pose};
///
/// let mut map = GaussianMap::new(ScaleKind::Isotropic, 0);
/// map.push([0.0, 0.0, 2.0], &[-3.0], [1.0, 0.0, 0.0, 0.0], 2.0, [1.0, 0.5, 0.0], &[], 0)?;
/// let k = Intrinsics::new(50.0, 50.0, 31.5, 23.5, 64, 48)?;
/// let mut rast = Rasterizer::default();
/// for _ in 0..3 {
///     let (out, saved) = rast.render(&map, &k, &Pose::IDENTITY, &RenderRequest::TRACKING)?;
///     assert!(out.color.as_ref().unwrap().get(0, 32, 24) > 0.5);
///     // Done with both: the next render reuses their buffers.
///     rast.recycle(saved);
///     rast.recycle(out);
/// }
/// # Ok::<(), vcs_slam::Error>(())
/// ```
pub struct Rasterizer {
    engine: Engine,
}

/// The state of each backend.
enum Engine {
    Cpu(Box<Scratch>),
    #[cfg(feature = "wgpu")]
    Wgpu(Box<super::gpu::Gpu>),
}

impl Default for Rasterizer {
    /// A CPU rasterizer.
    fn default() -> Self {
        Self {
            engine: Engine::Cpu(Box::default()),
        }
    }
}

impl std::fmt::Debug for Rasterizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rasterizer")
            .field("backend", &self.backend())
            .finish_non_exhaustive()
    }
}

impl Rasterizer {
    /// A rasterizer of the given backend, with no buffers yet. For
    /// [`Backend::Wgpu`] this opens the first adapter `wgpu` offers (high
    /// performance preferred; `WGPU_BACKEND=vulkan|metal|dx12` restricts the
    /// APIs searched) and compiles the kernels. Errors (never falls back to the
    /// CPU) when this build has no `wgpu` feature, when no adapter is
    /// found, or when the device refuses the kernels.
    pub fn new(backend: Backend) -> Result<Self> {
        let engine = match backend {
            Backend::Cpu => Engine::Cpu(Box::default()),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => Engine::Wgpu(Box::new(super::gpu::Gpu::new()?)),
            #[cfg(not(feature = "wgpu"))]
            Backend::Wgpu => {
                return Err(Error::config(
                    "render.backend",
                    "`wgpu` needs a build with the cargo feature `wgpu` \
                     (cargo build --release --features wgpu); this one has only `cpu`",
                ));
            }
        };
        Ok(Self { engine })
    }

    /// Which backend renders.
    pub fn backend(&self) -> Backend {
        match self.engine {
            Engine::Cpu(_) => Backend::Cpu,
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(_) => Backend::Wgpu,
        }
    }

    /// The device a [`Backend::Wgpu`] rasterizer runs on (adapter name and
    /// type), `None` for the CPU backend.
    pub fn device_name(&self) -> Option<String> {
        match &self.engine {
            Engine::Cpu(_) => None,
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => Some(g.adapter_name().to_string()),
        }
    }

    /// Bytes moved to and from the device and the seconds spent on it
    /// since this rasterizer was made (zeros for the CPU backend).
    pub fn transfers(&self) -> Transfers {
        match &self.engine {
            Engine::Cpu(_) => Transfers::default(),
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => g.transfers(),
        }
    }

    /// Renders `map` seen by a camera with intrinsics `intr` and
    /// world-to-camera pose `pose_cw`. Images are `intr.width × intr.height`,
    /// background 0, with pixel centres at integer coordinates; depth images
    /// are in metres along the optical axis (docs/CONVENTIONS.md §1, §3).
    /// Returns the images and the state the backward needs. Errors on an
    /// invalid map, intrinsics or pose.
    pub fn render(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        request: &RenderRequest,
    ) -> Result<(RenderOutput, Saved)> {
        check_inputs(map, intr, pose_cw)?;
        match &mut self.engine {
            Engine::Cpu(sc) => forward::forward(sc, map, intr, pose_cw, request),
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => g.forward(map, intr, pose_cw, request),
        }
    }

    /// [`Rasterizer::render`] for a caller that needs no backward: the
    /// saved state goes straight back to this rasterizer.
    pub fn render_images(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        request: &RenderRequest,
    ) -> Result<RenderOutput> {
        let (out, saved) = self.render(map, intr, pose_cw, request)?;
        self.recycle(saved);
        Ok(out)
    }

    /// Backward pass: from `∂L/∂image` to the requested gradients. `saved`
    /// must come from [`Rasterizer::render`] with the same map, camera and
    /// pose. Every given upstream image must have been rendered and have the
    /// rendered shape. Errors on invalid intrinsics or pose, a map of another
    /// size, non-finite geometry (means, log-scales, quaternions, opacity
    /// logits) or a zero quaternion; colours and semantic logits are not
    /// read here (the gradients use the values `render` checked and saved).
    pub fn render_backward(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        saved: &Saved,
        grads: &ImageGrads,
        want: GradRequest,
    ) -> Result<Gradients> {
        self.render_backward_timed(map, intr, pose_cw, saved, grads, want)
            .map(|(g, _)| g)
    }

    /// [`Rasterizer::render_backward`] that also reports where the time went.
    pub fn render_backward_timed(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        saved: &Saved,
        grads: &ImageGrads,
        want: GradRequest,
    ) -> Result<(Gradients, BackwardTimings)> {
        // Colours and semantic logits reach the gradients only through the
        // feature rows in `saved` (checked by `render`); the backward reads
        // the map's geometry, which the reduction checks as it goes (no
        // separate scan of the map).
        check_inputs(map, intr, pose_cw)?;
        check_saved(self.backend(), map, intr, pose_cw, saved)?;
        match &mut self.engine {
            Engine::Cpu(sc) => backward::backward(sc, map, intr, pose_cw, saved, grads, want),
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => g.backward(map, intr, pose_cw, saved, grads, want),
        }
    }

    /// Whether [`Rasterizer::backward_adam_step`] can keep the optimiser on
    /// the device (the [`Backend::Wgpu`] backend).
    pub fn optimises_on_device(&self) -> bool {
        self.backend() == Backend::Wgpu
    }

    /// A mapping step with the optimiser on the device ([`Backend::Wgpu`]):
    /// the backward of `saved` to the parameters (as
    /// [`Rasterizer::render_backward`]), then one step of `adam` applied to
    /// the device's copy of `map`; no gradients come back. The host `map`
    /// stays as it was until [`Rasterizer::pull_map`] brings the result
    /// back; renders in between draw the device's copy. Editing the host map
    /// before that is an error (renders compare it with the last upload), as
    /// is a non-finite gradient (the step then changes nothing), or a CPU
    /// rasterizer (its optimiser is [`crate::optim::MapAdam`]).
    pub fn backward_adam_step(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        saved: &Saved,
        grads: &ImageGrads,
        adam: &mut crate::optim::DeviceAdam,
    ) -> Result<BackwardTimings> {
        check_inputs(map, intr, pose_cw)?;
        check_saved(self.backend(), map, intr, pose_cw, saved)?;
        match &mut self.engine {
            Engine::Cpu(_) => {
                let _ = (grads, adam);
                Err(Error::invalid(
                    "backward_adam_step",
                    "the CPU backend keeps the map on the host: use MapAdam::step",
                ))
            }
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => g.backward_adam_step(map, intr, pose_cw, saved, grads, adam),
        }
    }

    /// Brings the result of [`Rasterizer::backward_adam_step`]s into `map`
    /// (a no-op when none are pending, and for the CPU backend).
    pub fn pull_map(&mut self, map: &mut GaussianMap) -> Result<()> {
        match &mut self.engine {
            Engine::Cpu(_) => {
                let _ = map;
                Ok(())
            }
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => g.pull_map(map),
        }
    }

    /// Takes back buffers the caller is done with — a [`Saved`], a
    /// [`RenderOutput`], [`ImageGrads`], [`Gradients`], [`MapGrads`] or an
    /// [`Image`] — for the next renders to reuse (the float pool is bounded;
    /// what does not fit is freed).
    pub fn recycle(&mut self, spare: impl Into<Spare>) {
        let spare = spare.into();
        match &mut self.engine {
            Engine::Cpu(sc) => sc.take(spare),
            #[cfg(feature = "wgpu")]
            Engine::Wgpu(g) => g.scratch().take(spare),
        }
    }
}

/// Host–device traffic of a GPU rasterizer, summed over its renders and
/// backwards (see [`Rasterizer::transfers`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Transfers {
    /// Bytes written to the device, and wall-clock seconds of those writes
    /// (queued copies, timed until the device has them).
    pub upload_bytes: u64,
    pub upload_s: f64,
    /// Bytes read back from the device, and seconds from the kernels'
    /// submission to the data being on the host (kernel time included).
    pub download_bytes: u64,
    pub download_s: f64,
    /// Kernel launches (forward and backward dispatch batches).
    pub submits: u64,
}

/// Buffers handed back to a [`Rasterizer`] (see [`Rasterizer::recycle`]);
/// made from the values a render returns.
#[derive(Debug, Default)]
pub struct Spare {
    floats: Vec<Vec<f32>>,
    index: Option<Recycled>,
}

impl From<Saved> for Spare {
    fn from(s: Saved) -> Self {
        Spare {
            floats: vec![s.records, s.feats, s.final_t],
            index: Some(Recycled {
                ids: s.ids,
                bins: s.bins,
                last: s.last,
                wins: s.wins,
            }),
        }
    }
}

impl From<Image> for Spare {
    fn from(im: Image) -> Self {
        Spare {
            floats: vec![im.data],
            index: None,
        }
    }
}

/// The planes of up to five optional images.
fn images(v: [Option<Image>; 5]) -> Spare {
    Spare {
        floats: v.into_iter().flatten().map(|im| im.data).collect(),
        index: None,
    }
}

impl From<RenderOutput> for Spare {
    fn from(o: RenderOutput) -> Self {
        images([o.color, o.depth, o.depth2, o.silhouette, o.semantics])
    }
}

impl From<ImageGrads> for Spare {
    fn from(g: ImageGrads) -> Self {
        images([g.color, g.depth, g.depth2, g.silhouette, g.semantics])
    }
}

impl From<MapGrads> for Spare {
    fn from(g: MapGrads) -> Self {
        Spare {
            floats: vec![
                g.means,
                g.log_scales,
                g.quats,
                g.opacity_logits,
                g.colors,
                g.semantics,
            ],
            index: None,
        }
    }
}

impl From<Gradients> for Spare {
    fn from(g: Gradients) -> Self {
        g.params.map(Spare::from).unwrap_or_default()
    }
}

/// The CPU backend's reusable memory. Every buffer is fully overwritten (or
/// zero-filled where it grows) before use, so reuse never changes a result.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    /// Large float buffers: records, feature rows, images, gradients.
    pub floats: BufferPool,
    /// The index buffers of the last recycled [`Saved`].
    pub index: Recycled,
    /// Per Gaussian, its splat or `None` (culled).
    pub projected: Vec<Option<Splat>>,
    /// The surviving splats, in Gaussian order.
    pub splats: Vec<Splat>,
    /// The binning's sort and scatter buffers.
    pub bin: bin::Scratch,
    /// Per-instance gradient records of the last backward.
    pub inst_grads: Vec<f32>,
    /// Depth rank per projected splat, of the last reduction.
    pub rank_of: Vec<u32>,
}

impl Scratch {
    /// Keeps `spare`'s buffers for reuse (see [`Rasterizer::recycle`]).
    fn take(&mut self, spare: Spare) {
        for v in spare.floats {
            self.floats.give(v);
        }
        if let Some(index) = spare.index {
            self.index = index;
        }
    }
}

/// The index buffers of a [`Saved`], for the next render's culling, binning
/// and compositing to reuse: a render loop would otherwise allocate them
/// fresh every frame, and the allocator returns freed multi-MB blocks to the
/// system (about 2,000 page faults per frame at 640×480 with 200k
/// Gaussians).
#[derive(Debug, Default)]
pub(crate) struct Recycled {
    pub ids: Vec<u32>,
    pub bins: Bins,
    pub last: Vec<u32>,
    pub wins: Vec<TileWins>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Backend names parse back, an unknown one is a config error naming
    /// the key and the choices.
    #[test]
    fn backend_names_round_trip() {
        for b in Backend::ALL {
            assert_eq!(b.name().parse::<Backend>().unwrap(), b);
        }
        assert_eq!(
            Rasterizer::new(Backend::Cpu).unwrap().backend(),
            Backend::Cpu
        );
        let e = "cuda".parse::<Backend>().unwrap_err().to_string();
        assert!(
            e.contains("render.backend") && e.contains("cpu") && e.contains("wgpu"),
            "{e}"
        );
    }

    /// Without the `wgpu` feature, asking for it is an error naming the
    /// key and the feature (not a panic, not a CPU rasterizer).
    #[test]
    #[cfg(not(feature = "wgpu"))]
    fn wgpu_without_feature_is_a_clear_error() {
        let e = Rasterizer::new(Backend::Wgpu).unwrap_err().to_string();
        assert!(e.contains("render.backend") && e.contains("feature"), "{e}");
    }
}
