//! The `wgpu` backend (cargo feature `wgpu`): the compositing forward and
//! backward of docs/CONVENTIONS.md §3 as WGSL compute kernels.
//!
//! Split of the work (docs/RENDERING.md, "The wgpu backend"):
//! - host: projection, tile binning with the total (tile, depth, index)
//!   order and record packing — the CPU stages themselves
//!   ([`super::forward::prepare`]), so both backends composite the very
//!   same records in the very same order;
//! - device (`forward.wgsl`): one workgroup per 16×16 tile, one invocation
//!   per pixel, front to back with the skip / 0.99 clamp / stop rules;
//!   every output (colour, depth, depth², silhouette, C semantic channels),
//!   final T, last contributor and blend counts;
//! - device (`backward.wgsl`): back to front per tile, per-instance
//!   gradients summed over the tile's pixels in a fixed order in workgroup
//!   memory (rows, then the row sums) and written to the instance's own
//!   slot (the CPU kernel's layout);
//! - host: the fixed-order per-Gaussian reduction, projection backward and
//!   f64 pose sum ([`super::reduce`]), as on the CPU.
//!
//! No float atomics anywhere, so repeated runs give the same bits. The
//! device, queue, pipelines and buffers belong to the [`Gpu`] value (no
//! globals); buffers grow and are reused. A render's records, feature rows,
//! index lists, final T and last-contributor map stay on the device, so a
//! backward right after its render uploads only the upstream images.

use super::backward::{check_finite_all, collect_active, uninit_like};
use super::forward::prepare;
use super::layout::G_FEAT;
use super::project::Cam;
use super::rasterizer::{Recycled, Scratch, Transfers};
use super::{
    Backend, BackwardTimings, GradRequest, Gradients, ImageGrads, RenderOutput, RenderRequest,
    Saved, map_error, reduce,
};
use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};
use std::sync::{Arc, Mutex};
use std::time::Instant;

const COMMON: &str = include_str!("common.wgsl");
const FORWARD: &str = include_str!("forward.wgsl");
const BACKWARD: &str = include_str!("backward.wgsl");

/// The device buffers, reused (grown) from call to call.
#[derive(Clone, Copy)]
enum Slot {
    /// Packed splat records (u32 words) and feature rows.
    Records,
    Feats,
    /// Tile offsets, instances, the forward's plane → feature table.
    Idx,
    /// Forward outputs: planes then final T; last contributor then blends.
    FwdF,
    FwdU,
    /// Backward inputs (active-channel table, upstream planes) and output.
    Gin,
    InstGrads,
    Readback,
    UniFwd,
    UniBwd,
}
const SLOTS: usize = 10;

/// The `wgpu` rasterizer state: device, kernels, buffers, and the CPU
/// scratch of the host stages.
pub(crate) struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    name: String,
    fwd: wgpu::ComputePipeline,
    bwd: wgpu::ComputePipeline,
    bufs: [Option<wgpu::Buffer>; SLOTS],
    /// Largest storage binding and buffer the device allows, bytes.
    max_binding: u64,
    /// The host stages' scratch (projection, binning, reduction, pool).
    cpu: Box<Scratch>,
    /// Number of the last render, and of the render whose buffers are on
    /// the device.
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

/// What a render needs on the device, built from its [`Saved`].
struct Staged {
    idx: Vec<u32>,
    inst_base: u32,
    chan_base: u32,
    nout: usize,
}

/// Feature index of every output plane, in output order.
fn plane_features(l: &super::layout::Layout) -> Vec<u32> {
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

impl Gpu {
    /// Opens the adapter and compiles the kernels (see
    /// [`super::Rasterizer::new`]).
    pub fn new() -> Result<Self> {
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
        // Everything the adapter allows: large maps need storage bindings
        // beyond the 128 MiB default.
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
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = |src: &str, entry: &str| {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(entry),
                source: wgpu::ShaderSource::Wgsl(format!("{COMMON}\n{src}").into()),
            });
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let fwd = pipeline(FORWARD, "forward");
        let bwd = pipeline(BACKWARD, "backward");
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
            bufs: Default::default(),
            max_binding,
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

    /// The host stages' scratch (for [`super::Rasterizer::recycle`]).
    pub fn scratch(&mut self) -> &mut Scratch {
        &mut self.cpu
    }

    /// The buffer of `slot`, at least `bytes` long (grown to a power of
    /// two; contents unspecified).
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
            Slot::UniFwd | Slot::UniBwd => {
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

    /// Submits `enc` after appending copies of `(slot, bytes)` into the
    /// readback buffer, waits, and returns the copied bytes as u32 words,
    /// one vector per copy.
    fn submit_and_read(
        &mut self,
        mut enc: wgpu::CommandEncoder,
        copies: &[(Slot, u64)],
    ) -> Result<Vec<Vec<u32>>> {
        let total: u64 = copies.iter().map(|c| c.1).sum();
        self.ensure(Slot::Readback, total)?;
        let mut off = 0;
        for &(slot, bytes) in copies {
            if bytes > 0 {
                enc.copy_buffer_to_buffer(self.buf(slot), 0, self.buf(Slot::Readback), off, bytes);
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
                for &(_, bytes) in copies {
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

    /// Puts the index lists, records and feature rows of a render on the
    /// device (always, for a fresh render; for a backward only when another
    /// render has replaced them since).
    fn stage(&mut self, saved_records: &[f32], feats: &[f32], staged: &Staged) -> Result<()> {
        let t0 = Instant::now();
        self.ensure(Slot::Records, 4 * saved_records.len() as u64)?;
        self.ensure(Slot::Feats, 4 * feats.len() as u64)?;
        self.ensure(Slot::Idx, 4 * staged.idx.len() as u64)?;
        self.upload(Slot::Records, 0, bytemuck::cast_slice(saved_records));
        self.upload(Slot::Feats, 0, bytemuck::cast_slice(feats));
        self.upload(Slot::Idx, 0, bytemuck::cast_slice(&staged.idx));
        self.transfers.upload_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The index list of a render: tile offsets, instances, plane → feature.
    fn staged(saved: &Saved) -> Result<Staged> {
        let bins = &saved.bins;
        let chans = plane_features(&saved.layout);
        let ninst = bins.inst_splat.len();
        let mut idx = Vec::with_capacity(bins.tile_offsets.len() + ninst + chans.len());
        u32_len(
            ninst + bins.tile_offsets.len() + chans.len(),
            "tile instances",
        )?;
        idx.extend(bins.tile_offsets.iter().map(|&o| o as u32));
        let inst_base = idx.len() as u32;
        idx.extend_from_slice(&bins.inst_splat);
        let chan_base = idx.len() as u32;
        let nout = chans.len();
        idx.extend(chans);
        Ok(Staged {
            idx,
            inst_base,
            chan_base,
            nout,
        })
    }

    /// The forward of [`super::Rasterizer::render`] on checked inputs.
    pub fn forward(
        &mut self,
        map: &GaussianMap,
        intr: &Intrinsics,
        pose_cw: &Pose,
        request: &RenderRequest,
    ) -> Result<(RenderOutput, Saved)> {
        let (mut saved, rec) =
            prepare(&mut self.cpu, map, intr, pose_cw, request)?.into_saved(intr, pose_cw, map);
        let t2 = Instant::now();
        let (w, h) = (intr.width, intr.height);
        let hw = w * h;
        self.token += 1;
        saved.backend = Backend::Wgpu;
        saved.device_token = self.token;
        // The previous frame's last-contributor map is reused below; its
        // window lists are a CPU-backend thing, kept for a later reuse.
        let Recycled { mut last, wins, .. } = rec;
        self.cpu.index.wins = wins;
        let staged = Self::staged(&saved)?;
        let nout = staged.nout;
        u32_len((nout + 1) * hw, "output floats")?;
        self.stage(&saved.records, &saved.feats, &staged)?;
        self.resident = self.token;
        let params: [u32; 8] = [
            w as u32,
            h as u32,
            saved.bins.tiles_x as u32,
            saved.nfp as u32,
            nout as u32,
            staged.inst_base,
            staged.chan_base,
            0,
        ];
        self.ensure(Slot::UniFwd, 32)?;
        self.upload(Slot::UniFwd, 0, bytemuck::cast_slice(&params));
        let (fbytes, ubytes) = (4 * ((nout + 1) * hw) as u64, 4 * (2 * hw) as u64);
        self.ensure(Slot::FwdF, fbytes)?;
        self.ensure(Slot::FwdU, ubytes)?;
        let layout = self.fwd.get_bind_group_layout(0);
        let bg = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("forward"),
            layout: &layout,
            entries: &[
                entry(0, self.buf(Slot::UniFwd)),
                entry(1, self.buf(Slot::Records)),
                entry(2, self.buf(Slot::Feats)),
                entry(3, self.buf(Slot::Idx)),
                entry(4, self.buf(Slot::FwdF)),
                entry(5, self.buf(Slot::FwdU)),
            ],
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.fwd);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(saved.bins.tiles_x as u32, saved.bins.tiles_y as u32, 1);
        }
        let mut got = self.submit_and_read(enc, &[(Slot::FwdF, fbytes), (Slot::FwdU, ubytes)])?;
        let u = got.pop().unwrap_or_default();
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
        let l = saved.layout;
        let out = RenderOutput {
            color: image(l.color, 3, &mut self.cpu),
            depth: image(l.depth, 1, &mut self.cpu),
            depth2: image(l.depth2, 1, &mut self.cpu),
            silhouette: image(l.silhouette, 1, &mut self.cpu),
            semantics: image(l.semantics, l.num_classes, &mut self.cpu),
        };
        let mut final_t = self.cpu.floats.take_for_overwrite(hw);
        final_t.copy_from_slice(&f[nout * hw..(nout + 1) * hw]);
        last.clear();
        last.extend_from_slice(&u[..hw]);
        saved.final_t = final_t;
        saved.last = last;
        saved.blends = u[hw..2 * hw].iter().map(|&b| u64::from(b)).sum();
        saved.timings.raster = t2.elapsed().as_secs_f64();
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
        let (active, named) = collect_active(saved, grads)?;
        check_finite_all(&named)?;
        let ninst = saved.bins.inst_splat.len();
        if (!want.params && !want.pose) || active.is_empty() || ninst == 0 {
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
        let (w, h) = (intr.width, intr.height);
        let hw = w * h;
        let nact = active.len();
        let gstride = G_FEAT + nact;
        let staged = Self::staged(saved)?;
        let nout = staged.nout;
        if self.resident != saved.device_token || saved.device_token == 0 {
            // Another render replaced this one's buffers: put them back.
            self.stage(&saved.records, &saved.feats, &staged)?;
            let t1 = Instant::now();
            self.ensure(Slot::FwdF, 4 * ((nout + 1) * hw) as u64)?;
            self.ensure(Slot::FwdU, 4 * (2 * hw) as u64)?;
            self.upload(
                Slot::FwdF,
                4 * (nout * hw) as u64,
                bytemuck::cast_slice(&saved.final_t),
            );
            self.upload(Slot::FwdU, 0, bytemuck::cast_slice(&saved.last));
            self.transfers.upload_s += t1.elapsed().as_secs_f64();
            self.resident = saved.device_token;
        }
        // Active-channel table, then the upstream planes (as bits).
        let t1 = Instant::now();
        let gwords = nact + nact * hw;
        u32_len(ninst * gstride, "gradient floats")?;
        u32_len(gwords, "upstream floats")?;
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
        self.transfers.upload_s += t1.elapsed().as_secs_f64();
        let params: [u32; 8] = [
            w as u32,
            h as u32,
            saved.bins.tiles_x as u32,
            saved.nfp as u32,
            nact as u32,
            staged.inst_base,
            nact as u32,
            (nout * hw) as u32,
        ];
        self.ensure(Slot::UniBwd, 32)?;
        self.upload(Slot::UniBwd, 0, bytemuck::cast_slice(&params));
        let gbytes = 4 * (ninst * gstride) as u64;
        self.ensure(Slot::InstGrads, gbytes)?;
        let layout = self.bwd.get_bind_group_layout(0);
        let bg = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("backward"),
            layout: &layout,
            entries: &[
                entry(0, self.buf(Slot::UniBwd)),
                entry(1, self.buf(Slot::Records)),
                entry(2, self.buf(Slot::Feats)),
                entry(3, self.buf(Slot::Idx)),
                entry(4, self.buf(Slot::Gin)),
                entry(5, self.buf(Slot::InstGrads)),
                entry(6, self.buf(Slot::FwdF)),
                entry(7, self.buf(Slot::FwdU)),
            ],
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.bwd);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(saved.bins.tiles_x as u32, saved.bins.tiles_y as u32, 1);
        }
        let got = self.submit_and_read(enc, &[(Slot::InstGrads, gbytes)])?;
        let mut inst_grads = std::mem::take(&mut self.cpu.inst_grads);
        inst_grads.clear();
        inst_grads.extend_from_slice(bytemuck::cast_slice(&got[0]));
        let t2 = Instant::now();
        let cam = Cam::new(intr, pose_cw);
        let feat_idx: Vec<usize> = active.iter().map(|a| a.feat).collect();
        let mut result = Gradients {
            params: want.params.then(|| uninit_like(&mut self.cpu.floats, map)),
            pose: want.pose.then_some([0.0; 6]),
        };
        let (pose, geometry_bad) = reduce::reduce(
            &reduce::ReduceIn {
                map,
                cam: &cam,
                bins: &saved.bins,
                ids: &saved.ids,
                layout: &saved.layout,
                feat_idx: &feat_idx,
                inst_grads: &inst_grads,
            },
            &mut self.cpu.rank_of,
            result.params.as_mut(),
            want.pose,
        );
        self.cpu.inst_grads = inst_grads;
        if geometry_bad {
            return Err(map_error(map));
        }
        if let Some(p) = pose {
            result.pose = Some(p);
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

fn entry(binding: u32, buf: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buf.as_entire_binding(),
    }
}
