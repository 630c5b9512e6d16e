//! Backward orchestration: check the upstream images, run the per-tile
//! backward in parallel into per-instance records, reduce each Gaussian's
//! instances in a fixed (row-major tile) order, then the projection backward
//! and the f64 pose sum, both in Gaussian-index order.

use super::backward::{self, G_FEAT, G_O, G_PX, G_PY, G_QA, G_QB, G_QC, TileIn};
use super::bin::{TILE, TILE_PIXELS};
use super::forward::{self, R_STRIDE};
use super::project::{self, Cam, ParamGrad, SplatGrad};
use super::{BackwardTimings, GradRequest, Gradients, ImageGrads, Saved};
use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};
use rayon::prelude::*;
use std::time::Instant;

thread_local! {
    /// Per-instance gradient records of the last backward on this thread.
    static INST_SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
    /// Per-splat projection-backward results of the last backward.
    static PARAM_SCRATCH: std::cell::RefCell<Vec<ParamGrad>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// One active upstream channel: which record feature it multiplies, and its
/// plane of `∂L/∂image`.
struct Active<'a> {
    feat: usize,
    plane: &'a [f32],
}

fn collect_active<'a>(saved: &Saved, grads: &'a ImageGrads) -> Result<Vec<Active<'a>>> {
    let intr = saved.intr.expect("checked by caller");
    let (w, h) = (intr.width, intr.height);
    let l = &saved.layout;
    let groups: [(&str, &Option<Image>, Option<usize>, usize); 5] = [
        ("colour", &grads.color, l.color, 3),
        ("depth", &grads.depth, l.depth, 1),
        ("depth2", &grads.depth2, l.depth2, 1),
        ("silhouette", &grads.silhouette, l.silhouette, 1),
        ("semantics", &grads.semantics, l.semantics, l.num_classes),
    ];
    let mut out = Vec::new();
    for (name, img, off, k) in groups {
        let Some(img) = img else { continue };
        let what = format!("{name} gradient image");
        let Some(off) = off else {
            return Err(Error::invalid(
                what,
                "given, but this image was not rendered (see RenderRequest)",
            ));
        };
        img.check_shape(&what, w, h, k)?;
        img.check_finite(&what)?;
        for c in 0..k {
            out.push(Active {
                feat: off + c,
                plane: img.plane(c),
            });
        }
    }
    Ok(out)
}

pub(crate) fn backward(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
    grads: &ImageGrads,
    want: GradRequest,
) -> Result<(Gradients, BackwardTimings)> {
    let active = collect_active(saved, grads)?;
    let mut result = Gradients {
        params: want.params.then(|| MapGrads::zeros_like(map)),
        pose: want.pose.then_some([0.0; 6]),
    };
    if (!want.params && !want.pose) || active.is_empty() || saved.ids.is_empty() {
        return Ok((result, BackwardTimings::default()));
    }
    let t0 = Instant::now();
    let cam = Cam::new(intr, pose_cw);
    let (w, h) = (intr.width, intr.height);
    let bins = &saved.bins;
    let nact = active.len();
    let gstride = G_FEAT + nact;
    let feat_idx: Vec<usize> = active.iter().map(|a| a.feat).collect();
    let ntiles = bins.tiles_x * bins.tiles_y;
    // Reused across calls on this thread: a fresh buffer this size (tens of
    // MB) costs more in page faults than the kernel writes into it. Every
    // record is overwritten by its tile, so the old contents never matter.
    let mut inst_grads = INST_SCRATCH.with(|c| std::mem::take(&mut *c.borrow_mut()));
    // No clear: only the newly grown tail is zero-filled (50 MB memset saved).
    inst_grads.resize(bins.inst_splat.len() * gstride, 0.0);
    // Disjoint per-tile output slices, split in tile order.
    let mut slices: Vec<&mut [f32]> = Vec::with_capacity(ntiles);
    let mut rest = &mut inst_grads[..];
    for t in 0..ntiles {
        let n = (bins.tile_offsets[t + 1] - bins.tile_offsets[t]) * gstride;
        let (a, b) = rest.split_at_mut(n);
        slices.push(a);
        rest = b;
    }
    let nap = forward::padded(nact);
    slices.into_par_iter().enumerate().for_each(|(t, out)| {
        let (a, b) = (bins.tile_offsets[t], bins.tile_offsets[t + 1]);
        if a == b {
            return;
        }
        let (ox, oy) = ((t % bins.tiles_x) * TILE, (t / bins.tiles_x) * TILE);
        let mut g = vec![0.0f32; nap * TILE_PIXELS];
        let mut t_final = vec![1.0f32; TILE_PIXELS];
        let mut last = vec![0u32; TILE_PIXELS];
        let nx = TILE.min(w - ox);
        for ly in 0..TILE.min(h - oy) {
            let src = (oy + ly) * w + ox;
            let dst = ly * TILE;
            t_final[dst..dst + nx].copy_from_slice(&saved.final_t[src..src + nx]);
            last[dst..dst + nx].copy_from_slice(&saved.last[src..src + nx]);
            for (c, act) in active.iter().enumerate() {
                for x in 0..nx {
                    g[(dst + x) * nap + c] = act.plane[src + x];
                }
            }
        }
        backward::backward_tile(
            &TileIn {
                records: &saved.records[a * R_STRIDE..b * R_STRIDE],
                feats: &saved.feats,
                nfp: saved.nfp,
                active: &feat_idx,
                g: &g,
                t_final: &t_final,
                last: &last,
                ox,
                oy,
            },
            out,
        );
    });
    let t1 = Instant::now();
    let l = saved.layout;
    // Per visible splat (depth order): fixed-order sum of its instances, then
    // the projection backward. Feature sums go straight into one flat buffer
    // (no per-splat allocation).
    let nvis = bins.order.len();
    // Every splat's row is overwritten below.
    let mut dsum = super::pool::take_for_overwrite(nvis * nact);
    let mut per_splat = PARAM_SCRATCH.with(|c| std::mem::take(&mut *c.borrow_mut()));
    // Visited in Gaussian-index order (the projected list's), so the map is
    // read and the gradients written in order; each splat finds its
    // instances through its depth rank.
    let mut rank_of = vec![0u32; nvis];
    for (rank, &pos) in bins.order.iter().enumerate() {
        rank_of[pos as usize] = rank as u32;
    }
    dsum.par_chunks_mut(nact)
        .with_min_len(256)
        .enumerate()
        .map_init(
            || vec![0.0f32; gstride],
            |sum, (pos, dfeat)| {
                let rank = rank_of[pos] as usize;
                let id = saved.ids[pos] as usize;
                sum.iter_mut().for_each(|v| *v = 0.0);
                // Instances are scattered over the tiles' buffers: fetch a
                // later splat's records ahead so the misses overlap.
                let ahead = rank_of[(pos + forward::PREFETCH_AHEAD).min(nvis - 1)] as usize;
                for &slot in
                    &bins.splat_slots[bins.splat_offsets[ahead]..bins.splat_offsets[ahead + 1]]
                {
                    let s = slot as usize * gstride;
                    forward::prefetch(&inst_grads[s..s + gstride]);
                }
                for &slot in
                    &bins.splat_slots[bins.splat_offsets[rank]..bins.splat_offsets[rank + 1]]
                {
                    let r = &inst_grads[slot as usize * gstride..(slot as usize + 1) * gstride];
                    for (s, v) in sum.iter_mut().zip(r) {
                        *s += v;
                    }
                }
                dfeat.copy_from_slice(&sum[G_FEAT..]);
                let z = project::camera_point(map, id, &cam).z;
                let mut dz = 0.0;
                for (c, &fi) in feat_idx.iter().enumerate() {
                    if l.depth == Some(fi) {
                        dz += sum[G_FEAT + c];
                    }
                    if l.depth2 == Some(fi) {
                        dz += 2.0 * z * sum[G_FEAT + c];
                    }
                }
                let sg = SplatGrad {
                    px: sum[G_PX],
                    py: sum[G_PY],
                    conic: [sum[G_QA], sum[G_QB], sum[G_QC]],
                    opacity: sum[G_O],
                    z: dz,
                };
                project::project_backward(map, id, &cam, &sg)
            },
        )
        .collect_into_vec(&mut per_splat);
    if let Some(pg) = result.params.as_mut() {
        scatter_params(pg, map, &saved.ids, &per_splat, &dsum, &feat_idx, &l);
    }
    if let Some(p) = result.pose.as_mut() {
        for g in &per_splat {
            for (acc, v) in p.iter_mut().zip(&g.pose) {
                *acc += v;
            }
        }
    }
    INST_SCRATCH.with(|c| *c.borrow_mut() = inst_grads);
    PARAM_SCRATCH.with(|c| *c.borrow_mut() = per_splat);
    super::pool::give(dsum);
    let t2 = Instant::now();
    Ok((
        result,
        BackwardTimings {
            raster: (t1 - t0).as_secs_f64(),
            project: (t2 - t1).as_secs_f64(),
        },
    ))
}

/// Splits `v` (`k` floats per Gaussian) into the id ranges starting at `cuts`
/// (ascending, `cuts[0] = 0`; the last range runs to the end).
fn split_by_id<'a>(v: &'a mut [f32], k: usize, cuts: &[usize]) -> Vec<&'a mut [f32]> {
    let mut out = Vec::with_capacity(cuts.len());
    let mut rest = v;
    for w in cuts.windows(2) {
        let (a, b) = std::mem::take(&mut rest).split_at_mut((w[1] - w[0]) * k);
        out.push(a);
        rest = b;
    }
    out.push(rest);
    out
}

/// Writes each projected splat's parameter gradients (in projected-list
/// order, `ids` ascending) into `pg`, in parallel over fixed chunks of the
/// list: each chunk owns the id range up to the next chunk's first id, so
/// every element is written by exactly one task whatever the thread count.
fn scatter_params(
    pg: &mut MapGrads,
    map: &GaussianMap,
    ids: &[u32],
    per_splat: &[ParamGrad],
    dsum: &[f32],
    feat_idx: &[usize],
    l: &super::Layout,
) {
    const CHUNK: usize = 4096;
    let n = map.len();
    let nact = feat_idx.len();
    let c = map.num_classes;
    let nch = ids.len().div_ceil(CHUNK);
    let cuts: Vec<usize> = (0..nch)
        .map(|j| if j == 0 { 0 } else { ids[j * CHUNK] as usize })
        .collect();
    let k = |v: &Vec<f32>| v.len() / n;
    let (km, ks, kq, ko, kc, kx) = (
        k(&pg.means),
        k(&pg.log_scales),
        k(&pg.quats),
        k(&pg.opacity_logits),
        k(&pg.colors),
        k(&pg.semantics),
    );
    let chunks: Vec<_> = split_by_id(&mut pg.means, km, &cuts)
        .into_iter()
        .zip(split_by_id(&mut pg.log_scales, ks, &cuts))
        .zip(split_by_id(&mut pg.quats, kq, &cuts))
        .zip(split_by_id(&mut pg.opacity_logits, ko, &cuts))
        .zip(split_by_id(&mut pg.colors, kc, &cuts))
        .zip(split_by_id(&mut pg.semantics, kx, &cuts))
        .collect();
    chunks.into_par_iter().enumerate().for_each(
        |(j, (((((means, scales), quats), opac), colors), sem))| {
            let base = cuts[j];
            let end = ((j + 1) * CHUNK).min(ids.len());
            for pos in j * CHUNK..end {
                let g = &per_splat[pos];
                let i = ids[pos] as usize - base;
                means[km * i..km * (i + 1)].copy_from_slice(&g.mean[..km]);
                scales[ks * i..ks * (i + 1)].copy_from_slice(&g.log_scale[..ks]);
                quats[kq * i..kq * (i + 1)].copy_from_slice(&g.quat[..kq]);
                opac[i] = g.opacity_logit;
                // Feature gradients of the active channels (the rest stay 0).
                let dfeat = &dsum[pos * nact..(pos + 1) * nact];
                for (&fi, &v) in feat_idx.iter().zip(dfeat) {
                    if let Some(o) = l.color.filter(|&o| (o..o + 3).contains(&fi)) {
                        colors[3 * i + fi - o] = v;
                    }
                    if let Some(o) = l.semantics.filter(|&o| (o..o + c).contains(&fi)) {
                        sem[c * i + fi - o] = v;
                    }
                }
            }
        },
    );
}
