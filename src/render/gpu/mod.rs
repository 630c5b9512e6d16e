//! The `wgpu` backend (cargo feature `wgpu`): the whole rasterizer of
//! docs/CONVENTIONS.md §3 — projection, binning, compositing and their
//! backward — as WGSL compute kernels, with the map kept on the device.
//!
//! The stages (docs/RENDERING.md, "The wgpu backend"):
//! - `geom.wgsl` + `prep.wgsl`: projection of every Gaussian (EWA, 0.3 px²
//!   dilation, guard band, near plane, ceil(3√λmax) pixel box), compaction
//!   of the survivors in Gaussian order, a stable depth sort (so ties stay
//!   in index order), the packed records and feature rows, each splat's
//!   tile instances in row-major order and a stable sort by tile: the
//!   CPU's total (tile, depth, index) order, exactly;
//! - `forward.wgsl`: one workgroup per 16×16 tile, one invocation per
//!   pixel, front to back with the skip / 0.99 clamp / stop rules, every
//!   output, final T, last contributor and blend counts;
//! - `backward.wgsl`: back to front per tile, per-instance gradients summed
//!   over the tile's pixels in a fixed order in workgroup memory and
//!   written to the instance's own slot;
//! - `reduce.wgsl`: per Gaussian, its instances summed in the CPU's fixed
//!   (row-major tile) order, the projection backward, the map-shaped
//!   gradients; `pose_sum.wgsl`: the pose contributions summed by a fixed
//!   tree with compensated (Neumaier) f32 sums, finished in f64 on the host;
//! - `adam.wgsl`: the mapping optimiser's Adam step on the device's map
//!   ([`Gpu::backward_adam_step`], [`Gpu::pull_map`]).
//!
//! The sorts and prefix sums are `sort.rs`'s. No float atomics anywhere, and
//! no integer atomic decides where anything goes, so repeated runs give the
//! same bits. Three small readbacks per render (the survivor and instance
//! counts, which size the later dispatches) are the only synchronisations
//! before the images.
//!
//! The map stays on the device: each render compares the map with the copy
//! last uploaded, in 16 KiB chunks, and writes only the chunks that changed
//! (a tracking frame's renders upload nothing; a mapping step uploads what
//! the optimiser moved). Device, queue, pipelines and buffers belong to the
//! [`Gpu`] value (no globals); buffers grow and are reused.

/// Deterministic device scan and stable radix sort (for the device
/// binning: same bits on every run, ties kept in input order).
mod sort;

use super::backward::{check_finite_all, collect_active, uninit_like};
use super::layout::{G_FEAT, Layout, R_STRIDE, TILE, padded};
use super::project::Cam;
use super::rasterizer::{Scratch, Transfers};
use super::{
    Backend, BackwardTimings, ForwardTimings, GradRequest, Gradients, ImageGrads, RenderOutput,
    RenderRequest, Saved, map_error,
};
use crate::geom::{Intrinsics, Pose};
use crate::img::{self, Image};
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};
use std::sync::{Arc, Mutex};
use std::time::Instant;

const COMMON: &str = include_str!("common.wgsl");
const FORWARD: &str = include_str!("forward.wgsl");
const BACKWARD: &str = include_str!("backward.wgsl");
const GEOM: &str = include_str!("geom.wgsl");
const PREP: &str = include_str!("prep.wgsl");
const REDUCE: &str = include_str!("reduce.wgsl");
const POSE_SUM: &str = include_str!("pose_sum.wgsl");
const ADAM: &str = include_str!("adam.wgsl");

/// The device buffers, reused (grown) from call to call.
#[derive(Clone, Copy, Debug)]
enum Slot {
    /// The map's groups, packed ([`Packing`]).
    Map,
    /// The preparation's buffers (prep.wgsl bindings 2..=14, in order).
    Proj,
    Scan,
    Ids,
    Keys,
    Vals,
    RankOf,
    Offs,
    Records,
    Feats,
    InstRank,
    Inst,
    Slots,
    Tiles,
    /// Plane → feature table of the forward.
    Chans,
    /// Forward outputs: planes then final T; last contributor then blends.
    FwdF,
    FwdU,
    /// Backward inputs (active-channel table, upstream planes) and outputs.
    Gin,
    InstGrads,
    Grads,
    PoseA,
    PoseB,
    /// The device optimiser's moments and its non-finite-gradient flag.
    AdamM,
    AdamV,
    AdamBad,
    Readback,
    Params,
    UniFwd,
    UniBwd,
    UniAdam,
}
const SLOTS: usize = 30;

/// The preparation's buffers in binding order (bindings 2..=14).
const PREP_SLOTS: [Slot; 13] = [
    Slot::Proj,
    Slot::Scan,
    Slot::Ids,
    Slot::Keys,
    Slot::Vals,
    Slot::RankOf,
    Slot::Offs,
    Slot::Records,
    Slot::Feats,
    Slot::InstRank,
    Slot::Inst,
    Slot::Slots,
    Slot::Tiles,
];

/// Words per Gaussian of the projection buffer (prep.wgsl `PROJ`).
const PROJ_WORDS: u64 = 16;
/// Words of the shared `Params` uniform (geom.wgsl).
const PARAM_WORDS: usize = 48;
/// Floats compared (and uploaded when changed) at a time.
const SYNC_CHUNK: usize = 4096;

/// Where each parameter group lives in the packed device copy of a map
/// (word offsets, groups in `GROUP_NAMES` order, each `n × per` long), and
/// the map's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Packing {
    n: usize,
    ks: usize,
    ncls: usize,
    /// Where each group starts (means at 0).
    starts: [usize; 6],
    /// The packed length.
    total: usize,
}

impl Packing {
    fn of(map: &GaussianMap) -> Self {
        let n = map.len();
        let mut starts = [0; 6];
        let mut at = 0;
        for (s, (_, per)) in starts.iter_mut().zip(map.groups()) {
            *s = at;
            at += per * n;
        }
        Self {
            n,
            ks: map.scale_kind.dim(),
            ncls: map.num_classes,
            starts,
            total: at,
        }
    }

    /// Copies a packed buffer into six map-shaped groups (`groups_mut` of
    /// a map or its gradients).
    fn unpack(&self, packed: &[f32], groups: [&mut Vec<f32>; 6]) {
        for (dst, at) in groups.into_iter().zip(self.starts) {
            let len = dst.len();
            dst.copy_from_slice(&packed[at..at + len]);
        }
    }

    /// The map's groups with their packed offsets.
    fn groups<'a>(&self, map: &'a GaussianMap) -> [(&'a [f32], usize); 6] {
        let g = map.groups();
        std::array::from_fn(|k| (g[k].0.as_slice(), self.starts[k]))
    }
}

/// The compute pipelines of the preparation.
struct PrepKernels {
    layout: wgpu::BindGroupLayout,
    project: wgpu::ComputePipeline,
    compact: wgpu::ComputePipeline,
    count: wgpu::ComputePipeline,
    features: wgpu::ComputePipeline,
    emit: wgpu::ComputePipeline,
    finish: wgpu::ComputePipeline,
    tile_ranges: wgpu::ComputePipeline,
}

/// The counts of one device preparation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts {
    nvis: usize,
    ninst: usize,
}

/// The `wgpu` rasterizer state: device, kernels, buffers, the map copy on
/// the device, and the host buffers the outputs are read into.
pub(crate) struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    name: String,
    fwd: wgpu::ComputePipeline,
    bwd: wgpu::ComputePipeline,
    prep: PrepKernels,
    reduce: wgpu::ComputePipeline,
    pose_sum: wgpu::ComputePipeline,
    adam_check: wgpu::ComputePipeline,
    adam_step: wgpu::ComputePipeline,
    sorter: sort::Sorter,
    bufs: [Option<wgpu::Buffer>; SLOTS],
    /// Largest storage binding and buffer the device allows, bytes.
    max_binding: u64,
    /// The packed map as last uploaded, and its packing.
    shadow: Vec<f32>,
    packing: Option<Packing>,
    /// Whether device optimiser steps have moved the device copy past the
    /// host map (until [`Gpu::pull_map`]).
    ahead: bool,
    /// Host buffers (images, gradients) and the recycled index buffers.
    cpu: Box<Scratch>,
    /// Number of the last render, and of the render whose buffers are on
    /// the device (0: none).
    token: u64,
    resident: u64,
    transfers: Transfers,
    /// Errors the device reported outside a scope (instead of wgpu's
    /// default panic).
    errors: Arc<Mutex<Vec<String>>>,
}

fn device_error(msg: impl std::fmt::Display) -> Error {
    Error::invalid("wgpu backend", msg.to_string())
}

/// Feature index of every output plane, in output order.
fn plane_features(l: &Layout) -> Vec<u32> {
    let mut chans = Vec::new();
    for (off, k) in [
        (l.color, 3),
        (l.depth, 1),
        (l.depth2, 1),
        (l.silhouette, 1),
        (l.semantics, l.num_classes),
    ] {
        if let Some(o) = off {
            chans.extend((o..o + k).map(|c| c as u32));
        }
    }
    chans
}

fn u32_len(n: usize, what: &str) -> Result<u32> {
    u32::try_from(n).map_err(|_| device_error(format!("too many {what} for u32 indices: {n}")))
}

/// Workgroups for `n` invocations of `per` each, as a grid within the
/// 65535-per-dimension limit (the kernels linearise it).
fn grid(n: usize, per: usize) -> (u32, u32) {
    let g = n.div_ceil(per).max(1);
    let x = g.min(65535);
    (x as u32, g.div_ceil(x) as u32)
}

fn dispatch(
    pass: &mut wgpu::ComputePass,
    pipe: &wgpu::ComputePipeline,
    bg: &wgpu::BindGroup,
    n: usize,
) {
    if n == 0 {
        return;
    }
    let (x, y) = grid(n, 256);
    pass.set_pipeline(pipe);
    pass.set_bind_group(0, bg, &[]);
    pass.dispatch_workgroups(x, y, 1);
}

fn entry(binding: u32, buf: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buf.as_entire_binding(),
    }
}

/// The `Params` words of geom.wgsl for a render of a map packed as `pk`
/// with `cam` and feature layout `l`.
fn params(pk: &Packing, cam: &Cam, l: &Layout) -> [u32; PARAM_WORDS] {
    let mut p = [0u32; PARAM_WORDS];
    let f = |v: f32| v.to_bits();
    for (k, col) in [cam.r.x_axis, cam.r.y_axis, cam.r.z_axis, cam.t]
        .into_iter()
        .enumerate()
    {
        p[4 * k] = f(col.x);
        p[4 * k + 1] = f(col.y);
        p[4 * k + 2] = f(col.z);
    }
    let (tx, ty) = (cam.width.div_ceil(TILE), cam.height.div_ceil(TILE));
    let opt = |o: Option<usize>| o.map_or(u32::MAX, |v| v as u32);
    let words: [u32; 32] = [
        f(cam.fx),
        f(cam.fy),
        f(cam.cx),
        f(cam.cy),
        f(cam.lim_x),
        f(cam.lim_y),
        cam.width as u32,
        cam.height as u32,
        pk.n as u32,
        u32::from(pk.ks == 3),
        0,
        0,
        tx as u32,
        ty as u32,
        padded(l.nfeat) as u32,
        pk.ncls as u32,
        pk.starts[1] as u32,
        pk.starts[2] as u32,
        pk.starts[3] as u32,
        pk.starts[4] as u32,
        pk.starts[5] as u32,
        opt(l.color),
        opt(l.depth),
        opt(l.depth2),
        opt(l.silhouette),
        opt(l.semantics),
        l.nfeat as u32,
        0,
        0,
        (tx * ty).max(1).next_power_of_two().trailing_zeros().max(1),
        0,
        0,
    ];
    p[16..].copy_from_slice(&words);
    p
}
const P_NVIS: usize = 26;
const P_NINST: usize = 27;
const P_NACT: usize = 43;
const P_WANT: usize = 44;
const P_TILE_BITS: usize = 45;

/// Opens the first high-performance adapter with every limit it allows
/// (large maps need storage bindings beyond the 128 MiB default, the
/// preparation 14 storage buffers): device, queue, adapter name, limits.
fn open_device() -> Result<(wgpu::Device, wgpu::Queue, String, wgpu::Limits)> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
    }))
    .map_err(|e| {
        Error::config(
            "render.backend",
            format!(
                "`wgpu`: no GPU adapter found ({e}); without a GPU, Mesa's lavapipe \
                 provides a Vulkan device on the CPU (Debian: apt-get install \
                 mesa-vulkan-drivers)"
            ),
        )
    })?;
    let info = adapter.get_info();
    let name = format!("{} ({:?}, {:?})", info.name, info.device_type, info.backend);
    let limits = adapter.limits();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("vcs-slam"),
        required_limits: limits.clone(),
        ..Default::default()
    }))
    .map_err(|e| {
        Error::config(
            "render.backend",
            format!("`wgpu`: adapter {name} refused a device: {e}"),
        )
    })?;
    Ok((device, queue, name, limits))
}

impl Gpu {
    /// Opens the adapter and compiles the kernels (see
    /// [`super::Rasterizer::new`]).
    pub fn new() -> Result<Self> {
        let (device, queue, name, limits) = open_device()?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = |label: &str, parts: &[&str]| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(parts.join("\n").into()),
            })
        };
        let pipeline =
            |m: &wgpu::ShaderModule, layout: Option<&wgpu::PipelineLayout>, entry: &str| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout,
                    module: m,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                })
            };
        let fwd = pipeline(&module("forward", &[COMMON, FORWARD]), None, "forward");
        let bwd = pipeline(&module("backward", &[COMMON, BACKWARD]), None, "backward");
        let reduce = pipeline(&module("reduce", &[GEOM, REDUCE]), None, "reduce");
        let pose_sum = pipeline(&module("pose_sum", &[POSE_SUM]), None, "pose_sum");
        let am = module("adam", &[ADAM]);
        let adam_check = pipeline(&am, None, "check");
        let adam_step = pipeline(&am, None, "step");
        // One explicit layout for every preparation kernel, so one bind
        // group serves them all.
        let storage = |binding: u32| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: false },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        entries.extend((1..=14).map(storage));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("prep"),
            entries: &entries,
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("prep"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pm = module("prep", &[GEOM, PREP]);
        let prep = PrepKernels {
            project: pipeline(&pm, Some(&pl), "project_all"),
            compact: pipeline(&pm, Some(&pl), "compact"),
            count: pipeline(&pm, Some(&pl), "count"),
            features: pipeline(&pm, Some(&pl), "features"),
            emit: pipeline(&pm, Some(&pl), "emit"),
            finish: pipeline(&pm, Some(&pl), "finish"),
            tile_ranges: pipeline(&pm, Some(&pl), "tile_ranges"),
            layout,
        };
        let sorter = sort::Sorter::new(&device);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::config(
                "render.backend",
                format!("`wgpu`: adapter {name} rejected the kernels: {e}"),
            ));
        }
        let max_binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        Ok(Self {
            device,
            queue,
            name,
            fwd,
            bwd,
            prep,
            reduce,
            pose_sum,
            adam_check,
            adam_step,
            sorter,
            bufs: Default::default(),
            max_binding,
            shadow: Vec::new(),
            packing: None,
            ahead: false,
            cpu: Box::default(),
            token: 0,
            resident: 0,
            transfers: Transfers::default(),
            errors,
        })
    }

    pub fn adapter_name(&self) -> &str {
        &self.name
    }

    pub fn transfers(&self) -> Transfers {
        self.transfers
    }

    /// The host buffers (for [`super::Rasterizer::recycle`]).
    pub fn scratch(&mut self) -> &mut Scratch {
        &mut self.cpu
    }

    /// The buffer of `slot`, at least `bytes` long (grown to a power of
    /// two; contents unspecified after growth).
    fn ensure(&mut self, slot: Slot, bytes: u64) -> Result<()> {
        let bytes = bytes.max(16);
        if bytes > self.max_binding {
            return Err(device_error(format!(
                "a buffer of {bytes} bytes exceeds the device's limit of {} bytes \
                 (render a smaller map or image)",
                self.max_binding
            )));
        }
        let have = self.bufs[slot as usize].as_ref().map_or(0, |b| b.size());
        if have >= bytes {
            return Ok(());
        }
        let size = bytes.next_power_of_two().min(self.max_binding);
        let usage = match slot {
            Slot::Readback => wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            Slot::Params | Slot::UniFwd | Slot::UniBwd | Slot::UniAdam => {
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST
            }
            _ => {
                wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_DST
                    | wgpu::BufferUsages::COPY_SRC
            }
        };
        self.bufs[slot as usize] = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size,
            usage,
            mapped_at_creation: false,
        }));
        if matches!(slot, Slot::Map) {
            // The device copy is gone: everything is uploaded again.
            self.packing = None;
        }
        Ok(())
    }

    fn buf(&self, slot: Slot) -> &wgpu::Buffer {
        self.bufs[slot as usize]
            .as_ref()
            .expect("ensured before use")
    }

    /// Writes `data` at byte `offset` of `slot` (which must be large
    /// enough), counting the bytes.
    fn upload(&mut self, slot: Slot, offset: u64, data: &[u8]) {
        if data.is_empty() {
            return;
        }
        self.queue.write_buffer(self.buf(slot), offset, data);
        self.transfers.upload_bytes += data.len() as u64;
    }

    /// The first error the device reported since the last check.
    fn take_error(&self) -> Result<()> {
        let mut v = self
            .errors
            .lock()
            .map_err(|_| device_error("error sink poisoned"))?;
        match v.drain(..).next() {
            Some(e) => Err(device_error(e)),
            None => Ok(()),
        }
    }

    /// Submits `enc` after appending copies of `(slot, byte offset, bytes)`
    /// into the readback buffer, waits, and returns the copied bytes as u32
    /// words, one vector per copy.
    fn submit_and_read(
        &mut self,
        mut enc: wgpu::CommandEncoder,
        copies: &[(Slot, u64, u64)],
    ) -> Result<Vec<Vec<u32>>> {
        let total: u64 = copies.iter().map(|c| c.2).sum();
        self.ensure(Slot::Readback, total)?;
        let mut off = 0;
        for &(slot, at, bytes) in copies {
            if bytes > 0 {
                enc.copy_buffer_to_buffer(self.buf(slot), at, self.buf(Slot::Readback), off, bytes);
            }
            off += bytes;
        }
        let t0 = Instant::now();
        self.queue.submit([enc.finish()]);
        self.transfers.submits += 1;
        let rb = self.buf(Slot::Readback).clone();
        let mut out = Vec::with_capacity(copies.len());
        if total > 0 {
            let (tx, rx) = std::sync::mpsc::channel();
            rb.map_async(wgpu::MapMode::Read, 0..total, move |r| {
                let _ = tx.send(r);
            });
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(device_error)?;
            rx.recv()
                .map_err(|_| device_error("readback never completed"))?
                .map_err(device_error)?;
            {
                let view = rb.get_mapped_range(0..total);
                let mut off = 0usize;
                for &(_, _, bytes) in copies {
                    let b = &view[off..off + bytes as usize];
                    out.push(bytemuck::pod_collect_to_vec::<u8, u32>(b));
                    off += bytes as usize;
                }
            }
            rb.unmap();
        } else {
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(device_error)?;
            out.resize(copies.len(), Vec::new());
        }
        self.transfers.download_bytes += total;
        self.transfers.download_s += t0.elapsed().as_secs_f64();
        self.take_error()?;
        Ok(out)
    }

    /// Checks the map's values (as the CPU backend does: every group, also
    /// those this render does not read) and brings the device copy up to
    /// date, uploading only the chunks that differ from the last upload.
    /// Returns whether anything was uploaded.
    fn sync_map(&mut self, map: &GaussianMap) -> Result<bool> {
        if map.geometry_bad(0..map.len())
            || img::first_non_finite(&map.colors).is_some()
            || img::first_non_finite(&map.semantics).is_some()
        {
            return Err(map_error(map));
        }
        let t0 = Instant::now();
        let pk = Packing::of(map);
        let fresh = self.packing != Some(pk);
        // Pending device optimiser steps: the host map must be the one
        // last uploaded (checked before anything is written).
        let edited = || {
            Error::invalid(
                "wgpu backend",
                "the map was edited while device optimiser steps were pending \
                 (Rasterizer::pull_map brings their result to the host first)",
            )
        };
        if self.ahead && fresh {
            return Err(edited());
        }
        self.ensure(Slot::Map, 4 * pk.total as u64)?;
        if fresh {
            self.shadow.clear();
            self.shadow.resize(pk.total, 0.0);
        }
        let mut changed = false;
        for (src, at) in pk.groups(map) {
            for (k, chunk) in src.chunks(SYNC_CHUNK).enumerate() {
                let o = at + k * SYNC_CHUNK;
                let old = &mut self.shadow[o..o + chunk.len()];
                let same = bytemuck::cast_slice::<f32, u32>(old)
                    == bytemuck::cast_slice::<f32, u32>(chunk);
                if fresh || !same {
                    if self.ahead {
                        return Err(edited());
                    }
                    old.copy_from_slice(chunk);
                    self.queue.write_buffer(
                        self.buf(Slot::Map),
                        4 * o as u64,
                        bytemuck::cast_slice(chunk),
                    );
                    self.transfers.upload_bytes += 4 * chunk.len() as u64;
                    changed = true;
                }
            }
        }
        self.packing = Some(pk);
        self.transfers.upload_s += t0.elapsed().as_secs_f64();
        Ok(changed)
    }

    /// A bind group of `pipe`'s (derived) layout with `slots` at their
    /// binding numbers.
    fn bind(
        &self,
        pipe: &wgpu::ComputePipeline,
        label: &str,
        slots: &[(u32, Slot)],
    ) -> wgpu::BindGroup {
        let entries: Vec<_> = slots.iter().map(|&(b, s)| entry(b, self.buf(s))).collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &pipe.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// Copies the device's map into `map` (after device optimiser steps;
    /// see [`super::Rasterizer::pull_map`]).
    pub fn pull_map(&mut self, map: &mut GaussianMap) -> Result<()> {
        if !self.ahead {
            return Ok(());
        }
        let pk = Packing::of(map);
        if self.packing != Some(pk) {
            return Err(Error::invalid(
                "wgpu backend",
                "pull_map: the map's size or channels changed since the device steps",
            ));
        }
        let enc = self.device.create_command_encoder(&Default::default());
        let got = self.submit_and_read(enc, &[(Slot::Map, 0, 4 * pk.total as u64)])?;
        let packed: &[f32] = bytemuck::cast_slice(&got[0]);
        self.shadow.copy_from_slice(packed);
        pk.unpack(packed, map.groups_mut());
        self.ahead = false;
        Ok(())
    }

    /// Records one Adam step of `adam` on the device map from the `Grads`
    /// buffer (fresh moments at its first step), and the non-finite check.
    fn record_adam(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        pk: &Packing,
        adam: &mut crate::optim::DeviceAdam,
    ) -> Result<()> {
        let total = pk.total;
        let bytes = 4 * total as u64;
        self.ensure(Slot::AdamM, bytes)?;
        self.ensure(Slot::AdamV, bytes)?;
        self.ensure(Slot::AdamBad, 16)?;
        self.ensure(Slot::UniAdam, 160)?;
        if adam.steps() == 0 {
            enc.clear_buffer(self.buf(Slot::AdamM), 0, Some(bytes));
            enc.clear_buffer(self.buf(Slot::AdamV), 0, Some(bytes));
        }
        let (sizes, hyper) = adam.next_step();
        let mut words = [0u32; 40];
        // Group starts, then the total: the `starts` vectors.
        for (w, o) in words.iter_mut().zip(pk.starts) {
            *w = o as u32;
        }
        words[6] = total as u32;
        for (g, (step, on)) in sizes.iter().enumerate() {
            words[8 + 4 * g] = step.to_bits();
            words[8 + 4 * g + 1] = if *on { 1.0f32 } else { 0.0 }.to_bits();
        }
        for (k, h) in hyper.iter().enumerate() {
            words[32 + k] = h.to_bits();
        }
        self.upload(Slot::UniAdam, 0, bytemuck::cast_slice(&words));
        self.upload(Slot::AdamBad, 0, bytemuck::cast_slice(&[u32::MAX]));
        let check = self.bind(
            &self.adam_check,
            "adam check",
            &[(0, Slot::UniAdam), (2, Slot::Grads), (5, Slot::AdamBad)],
        );
        let step = self.bind(
            &self.adam_step,
            "adam step",
            &[
                (0, Slot::UniAdam),
                (1, Slot::Map),
                (2, Slot::Grads),
                (3, Slot::AdamM),
                (4, Slot::AdamV),
                (5, Slot::AdamBad),
            ],
        );
        let mut pass = enc.begin_compute_pass(&Default::default());
        dispatch(&mut pass, &self.adam_check, &check, total);
        dispatch(&mut pass, &self.adam_step, &step, total);
        self.ahead = true;
        Ok(())
    }

    /// The error for the flag of [`Gpu::record_adam`]'s check, if set.
    fn adam_error(pk: &Packing, flag: u32) -> Result<()> {
        if flag == u32::MAX {
            return Ok(());
        }
        let e = flag as usize;
        let names = crate::map::gaussians::GROUP_NAMES;
        let starts = pk.starts;
        let g = starts.iter().rposition(|&s| s <= e).unwrap_or(0);
        Err(Error::invalid(
            "gradient",
            format!(
                "group `{}`: non-finite value at index {} (device optimiser; nothing changed)",
                names[g],
                e - starts[g]
            ),
        ))
    }

    /// One device optimiser step from the backward of `saved` (see
    /// [`super::Rasterizer::backward_adam_step`]).
    #[allow(clippy::too_many_arguments)]
    pub fn backward_adam_step(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        saved: &Saved,
        grads: &ImageGrads,
        adam: &mut crate::optim::DeviceAdam,
    ) -> Result<BackwardTimings> {
        let want = GradRequest {
            params: true,
            pose: false,
        };
        self.backward_into(map, intr, pose_cw, saved, grads, want, Some(adam))
            .map(|(_, t)| t)
    }

    /// The bind group of the preparation kernels (after every buffer of
    /// this step is ensured).
    fn prep_group(&self) -> wgpu::BindGroup {
        let mut entries = vec![
            entry(0, self.buf(Slot::Params)),
            entry(1, self.buf(Slot::Map)),
        ];
        for (k, &s) in PREP_SLOTS.iter().enumerate() {
            entries.push(entry(k as u32 + 2, self.buf(s)));
        }
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("prep"),
            layout: &self.prep.layout,
            entries: &entries,
        })
    }

    /// Projection, binning and the forward compositing on the device, for
    /// a map already synced: leaves everything a backward needs on the
    /// device and returns the counts and the seconds of each stage.
    fn prepare_and_composite(
        &mut self,
        pk: &Packing,
        p: &mut [u32; PARAM_WORDS],
        l: &Layout,
        cam: &Cam,
    ) -> Result<(Counts, ForwardTimings)> {
        let n = pk.n;
        let (w, h) = (cam.width, cam.height);
        let hw = w * h;
        let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let ntiles = tiles_x * tiles_y;
        let nfp = padded(l.nfeat);
        let chans = plane_features(l);
        let nout = chans.len();
        u32_len((nout + 1) * hw, "output floats")?;
        let t0 = Instant::now();
        // 1: projection, survivor scan.
        self.ensure(Slot::Params, 4 * PARAM_WORDS as u64)?;
        self.ensure(Slot::Proj, 4 * PROJ_WORDS * n as u64)?;
        self.ensure(Slot::Scan, 4 * (n as u64 + 1))?;
        for s in PREP_SLOTS {
            self.ensure(s, 16)?;
        }
        p[P_NVIS] = 0;
        p[P_NINST] = 0;
        self.upload(Slot::Params, 0, bytemuck::cast_slice(&p[..]));
        let bg = self.prep_group();
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            dispatch(&mut pass, &self.prep.project, &bg, n);
        }
        let scan = self.buf(Slot::Scan).clone();
        self.sorter.scan(&self.device, &mut enc, &scan, n as u32)?;
        let got = self.submit_and_read(enc, &[(Slot::Scan, 4 * n as u64, 4)])?;
        let nvis = got[0][0] as usize;
        let t1 = Instant::now();
        // 2: compaction, depth sort, records, feature rows, instance scan.
        u32_len(nvis * nfp.max(R_STRIDE), "feature floats")?;
        self.ensure(Slot::Ids, 4 * nvis as u64)?;
        self.ensure(Slot::Keys, 4 * nvis as u64)?;
        self.ensure(Slot::Vals, 4 * nvis as u64)?;
        self.ensure(Slot::RankOf, 4 * nvis as u64)?;
        self.ensure(Slot::Offs, 4 * (nvis as u64 + 1))?;
        self.ensure(Slot::Records, 4 * (nvis * R_STRIDE) as u64)?;
        self.ensure(Slot::Feats, 4 * (nvis * nfp) as u64)?;
        p[P_NVIS] = nvis as u32;
        self.upload(Slot::Params, 0, bytemuck::cast_slice(&p[..]));
        let bg = self.prep_group();
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            dispatch(&mut pass, &self.prep.compact, &bg, n);
        }
        let (keys, vals) = (self.buf(Slot::Keys).clone(), self.buf(Slot::Vals).clone());
        self.sorter
            .sort_pairs(&self.device, &mut enc, &keys, &vals, nvis as u32, 32)?;
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            dispatch(&mut pass, &self.prep.count, &bg, nvis);
            dispatch(&mut pass, &self.prep.features, &bg, nvis);
        }
        let offs = self.buf(Slot::Offs).clone();
        self.sorter
            .scan(&self.device, &mut enc, &offs, nvis as u32)?;
        let got = self.submit_and_read(enc, &[(Slot::Offs, 4 * nvis as u64, 4)])?;
        let ninst = got[0][0] as usize;
        // 3: instances, tile sort, tile ranges.
        u32_len(ninst, "tile instances")?;
        self.ensure(Slot::Keys, 4 * ninst as u64)?;
        self.ensure(Slot::Vals, 4 * ninst as u64)?;
        self.ensure(Slot::InstRank, 4 * ninst as u64)?;
        self.ensure(Slot::Inst, 4 * ninst as u64)?;
        self.ensure(Slot::Slots, 4 * ninst as u64)?;
        self.ensure(Slot::Tiles, 4 * (ntiles as u64 + 1))?;
        p[P_NINST] = ninst as u32;
        self.upload(Slot::Params, 0, bytemuck::cast_slice(&p[..]));
        let bg = self.prep_group();
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            dispatch(&mut pass, &self.prep.emit, &bg, nvis);
        }
        let (keys, vals) = (self.buf(Slot::Keys).clone(), self.buf(Slot::Vals).clone());
        self.sorter.sort_pairs(
            &self.device,
            &mut enc,
            &keys,
            &vals,
            ninst as u32,
            p[P_TILE_BITS],
        )?;
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            dispatch(&mut pass, &self.prep.finish, &bg, ninst);
            dispatch(&mut pass, &self.prep.tile_ranges, &bg, ntiles + 1);
        }
        self.submit_and_read(enc, &[])?;
        let t2 = Instant::now();
        // 4: compositing.
        self.ensure(Slot::Chans, 4 * nout as u64)?;
        self.upload(Slot::Chans, 0, bytemuck::cast_slice(&chans));
        let fwd_params: [u32; 8] = [
            w as u32,
            h as u32,
            tiles_x as u32,
            nfp as u32,
            nout as u32,
            0,
            0,
            0,
        ];
        self.ensure(Slot::UniFwd, 32)?;
        self.upload(Slot::UniFwd, 0, bytemuck::cast_slice(&fwd_params));
        self.ensure(Slot::FwdF, 4 * ((nout + 1) * hw) as u64)?;
        self.ensure(Slot::FwdU, 4 * (2 * hw) as u64)?;
        let bg = self.bind(
            &self.fwd,
            "forward",
            &[
                (0, Slot::UniFwd),
                (1, Slot::Records),
                (2, Slot::Feats),
                (3, Slot::Tiles),
                (4, Slot::FwdF),
                (5, Slot::FwdU),
                (8, Slot::Inst),
                (9, Slot::Chans),
            ],
        );
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.fwd);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(tiles_x as u32, tiles_y as u32, 1);
        }
        self.queue.submit([enc.finish()]);
        self.transfers.submits += 1;
        Ok((
            Counts { nvis, ninst },
            ForwardTimings {
                project: (t1 - t0).as_secs_f64(),
                bin: (t2 - t1).as_secs_f64(),
                raster: 0.0,
            },
        ))
    }

    /// The forward of [`super::Rasterizer::render`] on checked inputs.
    pub fn forward(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        request: &RenderRequest,
    ) -> Result<(RenderOutput, Saved)> {
        self.sync_map(map)?;
        let pk = Packing::of(map);
        let cam = Cam::new(intr, pose_cw);
        let l = Layout::new(request, map.num_classes);
        let mut p = params(&pk, &cam, &l);
        let (counts, mut timings) = self.prepare_and_composite(&pk, &mut p, &l, &cam)?;
        self.token += 1;
        self.resident = self.token;
        let t2 = Instant::now();
        let (w, h) = (intr.width, intr.height);
        let hw = w * h;
        let nout = plane_features(&l).len();
        // Planes and final T; of the per-pixel words only the blend counts
        // (the last contributors stay on the device for the backward).
        let (fbytes, ubytes) = (4 * ((nout + 1) * hw) as u64, 4 * hw as u64);
        let enc = self.device.create_command_encoder(&Default::default());
        let mut got = self.submit_and_read(
            enc,
            &[(Slot::FwdF, 0, fbytes), (Slot::FwdU, 4 * hw as u64, ubytes)],
        )?;
        let blends = got.pop().unwrap_or_default();
        let f = got.pop().unwrap_or_default();
        let f: &[f32] = bytemuck::cast_slice(&f);
        // Planes in output order: each image's channels are consecutive.
        let mut at = 0;
        let mut image = |on: Option<usize>, k: usize, pool: &mut Scratch| {
            on.map(|_| {
                let mut data = pool.floats.take_for_overwrite(k * hw);
                data.copy_from_slice(&f[at * hw..(at + k) * hw]);
                at += k;
                Image {
                    width: w,
                    height: h,
                    channels: k,
                    data,
                }
            })
        };
        let out = RenderOutput {
            color: image(l.color, 3, &mut self.cpu),
            depth: image(l.depth, 1, &mut self.cpu),
            depth2: image(l.depth2, 1, &mut self.cpu),
            silhouette: image(l.silhouette, 1, &mut self.cpu),
            semantics: image(l.semantics, l.num_classes, &mut self.cpu),
        };
        let mut final_t = self.cpu.floats.take_for_overwrite(hw);
        final_t.copy_from_slice(&f[nout * hw..(nout + 1) * hw]);
        timings.raster = t2.elapsed().as_secs_f64();
        let saved = Saved {
            intr: Some(*intr),
            pose: *pose_cw,
            num_gaussians: map.len(),
            layout: l,
            nfp: padded(l.nfeat),
            final_t,
            blends: blends.iter().map(|&b| u64::from(b)).sum(),
            timings,
            backend: Backend::Wgpu,
            device_token: self.token,
            device_counts: (counts.nvis, counts.ninst),
            ..Default::default()
        };
        Ok((out, saved))
    }

    /// The backward of [`super::Rasterizer::render_backward_timed`] on
    /// checked inputs (`saved` from this backend).
    pub fn backward(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        saved: &Saved,
        grads: &ImageGrads,
        want: GradRequest,
    ) -> Result<(Gradients, BackwardTimings)> {
        self.backward_into(map, intr, pose_cw, saved, grads, want, None)
    }

    /// [`Gpu::backward`], or with `adam` the parameter gradients left on
    /// the device and one optimiser step applied there instead.
    #[allow(clippy::too_many_arguments)]
    fn backward_into(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        saved: &Saved,
        grads: &ImageGrads,
        want: GradRequest,
        adam: Option<&mut crate::optim::DeviceAdam>,
    ) -> Result<(Gradients, BackwardTimings)> {
        let (active, named) = collect_active(saved, grads)?;
        check_finite_all(&named)?;
        let (nvis, ninst) = saved.device_counts;
        if (!want.params && !want.pose) || active.is_empty() || ninst == 0 {
            if let Some(adam) = adam {
                // Zero gradients still move Adam's moments and parameters
                // (`sync_map` checks the map).
                self.sync_map(map)?;
                let pk = Packing::of(map);
                self.ensure(Slot::Grads, 4 * pk.total as u64)?;
                let mut enc = self.device.create_command_encoder(&Default::default());
                enc.clear_buffer(self.buf(Slot::Grads), 0, Some(4 * pk.total as u64));
                self.record_adam(&mut enc, &pk, adam)?;
                let got = self.submit_and_read(enc, &[(Slot::AdamBad, 0, 4)])?;
                Self::adam_error(&pk, got[0][0])?;
                return Ok((Gradients::default(), BackwardTimings::default()));
            }
            if map.geometry_bad(0..map.len()) {
                return Err(map_error(map));
            }
            let result = Gradients {
                params: want.params.then(|| MapGrads::zeros_like(map)),
                pose: want.pose.then_some([0.0; 6]),
            };
            return Ok((result, BackwardTimings::default()));
        }
        let t0 = Instant::now();
        let changed = self.sync_map(map)?;
        let pk = Packing::of(map);
        let cam = Cam::new(intr, pose_cw);
        let l = saved.layout;
        let mut p = params(&pk, &cam, &l);
        if changed || self.resident != saved.device_token || saved.device_token == 0 {
            // Another render (or a map edit) replaced this render's state on
            // the device: rebuild it (the same kernels on the same inputs
            // give the same bits).
            let (counts, _) = self.prepare_and_composite(&pk, &mut p, &l, &cam)?;
            if counts != (Counts { nvis, ninst }) {
                return Err(Error::invalid(
                    "render backward",
                    "the map changed since the render `saved` comes from",
                ));
            }
            self.resident = saved.device_token;
        }
        p[P_NVIS] = nvis as u32;
        p[P_NINST] = ninst as u32;
        let (w, h) = (intr.width, intr.height);
        let hw = w * h;
        let n = pk.n;
        let nact = active.len();
        let gstride = G_FEAT + nact;
        let nout = plane_features(&l).len();
        // Active-channel table, then the upstream planes (as bits).
        let gwords = nact + nact * hw;
        u32_len(ninst * gstride, "gradient floats")?;
        u32_len(gwords, "upstream floats")?;
        let t1 = Instant::now();
        self.ensure(Slot::Gin, 4 * gwords as u64)?;
        let table: Vec<u32> = active.iter().map(|a| a.feat as u32).collect();
        self.upload(Slot::Gin, 0, bytemuck::cast_slice(&table));
        for (c, a) in active.iter().enumerate() {
            self.upload(
                Slot::Gin,
                4 * (nact + c * hw) as u64,
                bytemuck::cast_slice(a.plane),
            );
        }
        let bwd_params: [u32; 8] = [
            w as u32,
            h as u32,
            w.div_ceil(TILE) as u32,
            saved.nfp as u32,
            nact as u32,
            0,
            nact as u32,
            (nout * hw) as u32,
        ];
        self.ensure(Slot::UniBwd, 32)?;
        self.upload(Slot::UniBwd, 0, bytemuck::cast_slice(&bwd_params));
        p[P_NACT] = nact as u32;
        p[P_WANT] = u32::from(want.params) | u32::from(want.pose) << 1;
        self.upload(Slot::Params, 0, bytemuck::cast_slice(&p[..]));
        self.transfers.upload_s += t1.elapsed().as_secs_f64();
        self.ensure(Slot::InstGrads, 4 * (ninst * gstride) as u64)?;
        self.ensure(Slot::Grads, 4 * pk.total as u64)?;
        // Pose slots only when the pose is wanted (the binding needs a
        // buffer either way).
        let pose_words = if want.pose { n } else { 0 };
        self.ensure(Slot::PoseA, 48 * pose_words as u64)?;
        self.ensure(Slot::PoseB, 48 * pose_words.div_ceil(256) as u64)?;
        let bg_bwd = self.bind(
            &self.bwd,
            "backward",
            &[
                (0, Slot::UniBwd),
                (1, Slot::Records),
                (2, Slot::Feats),
                (3, Slot::Tiles),
                (4, Slot::Gin),
                (5, Slot::InstGrads),
                (6, Slot::FwdF),
                (7, Slot::FwdU),
                (8, Slot::Inst),
            ],
        );
        let bg_red = self.bind(
            &self.reduce,
            "reduce",
            &[
                (0, Slot::Params),
                (1, Slot::Map),
                (2, Slot::Scan),
                (3, Slot::RankOf),
                (4, Slot::Offs),
                (5, Slot::Slots),
                (6, Slot::InstGrads),
                (7, Slot::Gin),
                (8, Slot::Grads),
                (9, Slot::PoseA),
            ],
        );
        // The pose tree's levels: entries n → ⌈n/256⌉ → … → 1, alternating
        // between the two buffers, each level with its own uniform.
        let mut levels = Vec::new();
        let mut len = n;
        let mut from_a = true;
        while want.pose && len > 1 {
            let uni = wgpu::util::DeviceExt::create_buffer_init(
                &self.device,
                &wgpu::util::BufferInitDescriptor {
                    label: Some("pose level"),
                    contents: bytemuck::cast_slice(&[len as u32, 0, 0, 0]),
                    usage: wgpu::BufferUsages::UNIFORM,
                },
            );
            let (src, dst) = if from_a {
                (Slot::PoseA, Slot::PoseB)
            } else {
                (Slot::PoseB, Slot::PoseA)
            };
            let layout = self.pose_sum.get_bind_group_layout(0);
            let bg = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("pose level"),
                layout: &layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: uni.as_entire_binding(),
                    },
                    entry(1, self.buf(src)),
                    entry(2, self.buf(dst)),
                ],
            });
            len = len.div_ceil(256);
            levels.push((bg, len));
            from_a = !from_a;
        }
        let pose_slot = if from_a { Slot::PoseA } else { Slot::PoseB };
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.bwd);
            pass.set_bind_group(0, &bg_bwd, &[]);
            pass.dispatch_workgroups(w.div_ceil(TILE) as u32, h.div_ceil(TILE) as u32, 1);
            dispatch(&mut pass, &self.reduce, &bg_red, n);
            pass.set_pipeline(&self.pose_sum);
            for (bg, outs) in &levels {
                pass.set_bind_group(0, bg, &[]);
                pass.dispatch_workgroups(outs.div_ceil(64) as u32, 1, 1);
            }
        }
        let mut copies = Vec::new();
        let on_device = adam.is_some();
        if let Some(adam) = adam {
            self.record_adam(&mut enc, &pk, adam)?;
            copies.push((Slot::AdamBad, 0, 4));
        } else if want.params {
            copies.push((Slot::Grads, 0, 4 * pk.total as u64));
        }
        if want.pose {
            copies.push((pose_slot, 0, 48));
        }
        let got = self.submit_and_read(enc, &copies)?;
        let t2 = Instant::now();
        let mut result = Gradients::default();
        let mut got = got.into_iter();
        if on_device {
            Self::adam_error(&pk, got.next().unwrap_or_default()[0])?;
        } else if want.params {
            let words = got.next().unwrap_or_default();
            let packed: &[f32] = bytemuck::cast_slice(&words);
            let mut g = uninit_like(&mut self.cpu.floats, map);
            pk.unpack(packed, g.groups_mut());
            result.params = Some(g);
        }
        if want.pose {
            let words = got.next().unwrap_or_default();
            let v: &[f32] = bytemuck::cast_slice(&words);
            result.pose = Some(std::array::from_fn(|k| {
                f64::from(v[2 * k]) + f64::from(v[2 * k + 1])
            }));
        }
        Ok((
            result,
            BackwardTimings {
                raster: (t2 - t0).as_secs_f64(),
                project: t2.elapsed().as_secs_f64(),
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::ScaleKind;
    use crate::render::forward::prepare;
    use rand::{Rng, SeedableRng};

    /// A random anisotropic map in front of the camera, with exact depth
    /// ties, large splats spanning many tiles and off-screen ones.
    fn random_map(n: usize, intr: &Intrinsics, seed: u64) -> GaussianMap {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut m = GaussianMap::new(ScaleKind::Anisotropic, 2);
        for i in 0..n {
            let z = if i % 7 == 3 {
                2.0
            } else {
                rng.random_range(0.5..5.0f32)
            };
            let u = rng.random_range(-10.0..intr.width as f32 + 10.0);
            let v = rng.random_range(-10.0..intr.height as f32 + 10.0);
            let x = (u - intr.cx) * z / intr.fx;
            let y = (v - intr.cy) * z / intr.fy;
            let big = if i % 97 == 0 { 2.5 } else { 0.0 };
            let ls: Vec<f32> = (0..3)
                .map(|_| rng.random_range(-5.0..-2.5f32) + big)
                .collect();
            let q = [
                1.0,
                rng.random_range(-0.5..0.5),
                0.3,
                rng.random_range(-0.5..0.5),
            ];
            m.push(
                [x, y, z],
                &ls,
                q,
                rng.random_range(-2.0..4.0),
                [0.5; 3],
                &[0.1, -0.2],
                0,
            )
            .unwrap();
        }
        m
    }

    /// Reads `words` u32 of `slot` back.
    fn read(g: &mut Gpu, slot: Slot, words: usize) -> Vec<u32> {
        let enc = g.device.create_command_encoder(&Default::default());
        g.submit_and_read(enc, &[(slot, 0, 4 * words as u64)])
            .unwrap()
            .remove(0)
    }

    /// The device binning is the CPU's, exactly: survivors, depth ranks
    /// (ties by index), records' pixel boxes, each tile's instance list in
    /// depth order, and each splat's instance slots in row-major tile order.
    #[test]
    fn device_binning_equals_the_cpu_binning() {
        let intr = Intrinsics::new(110.0, 115.0, 79.5, 59.5, 160, 120).unwrap();
        let pose = Pose::exp(&[0.02, -0.01, 0.03, 0.01, 0.02, -0.02]);
        let mut g = match Gpu::new() {
            Ok(g) => g,
            Err(e) => panic!("the wgpu tests need an adapter (Mesa lavapipe): {e}"),
        };
        for (n, seed) in [(300, 1), (1000, 2), (5000, 3)] {
            let map = random_map(n, &intr, seed);
            let req = RenderRequest::ALL;
            let mut sc = Scratch::default();
            let cpu = prepare(&mut sc, &map, &intr, &pose, &req).unwrap();
            g.forward(&map, &intr, &pose, &req).unwrap();
            let (nvis, ninst) = (cpu.ids.len(), cpu.bins.inst_splat.len());
            let b = &cpu.bins;
            assert_eq!(read(&mut g, Slot::Ids, nvis), cpu.ids, "n {n}: survivors");
            let rank_of = read(&mut g, Slot::RankOf, nvis);
            let mut order = vec![0u32; nvis];
            for (pos, &r) in rank_of.iter().enumerate() {
                order[r as usize] = pos as u32;
            }
            assert_eq!(order, b.order, "n {n}: depth order");
            let tiles: Vec<usize> = read(&mut g, Slot::Tiles, b.tile_offsets.len())
                .into_iter()
                .map(|v| v as usize)
                .collect();
            assert_eq!(tiles, b.tile_offsets, "n {n}: tile offsets");
            assert_eq!(
                read(&mut g, Slot::Inst, ninst),
                b.inst_splat,
                "n {n}: tile lists"
            );
            let offs: Vec<usize> = read(&mut g, Slot::Offs, nvis + 1)
                .into_iter()
                .map(|v| v as usize)
                .collect();
            assert_eq!(offs, b.splat_offsets, "n {n}: instance ranges");
            assert_eq!(
                read(&mut g, Slot::Slots, ninst),
                b.splat_slots,
                "n {n}: slots"
            );
        }
    }
}
