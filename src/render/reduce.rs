//! Backward, second stage: per visible splat, the fixed-order sum of its
//! instance gradient records (row-major tile order), the projection
//! backward, and the writes into the map-shaped gradients, fused into one
//! parallel pass over fixed chunks of the projected list (Gaussian-index
//! order), so no per-splat intermediate goes through memory. The pose
//! gradient is the f64 sum of the per-splat contributions in that order.

use super::bin::Bins;
use super::layout::{G_FEAT, G_O, G_PX, G_PY, G_QA, G_QB, G_QC, Layout};
use super::mem::{self, PREFETCH_AHEAD};
use super::pool::{par_zeroed, reuse_for_overwrite};
use super::project::{self, Cam, ParamGrad, SplatGrad};
use crate::map::{GaussianMap, MapGrads};
use rayon::prelude::*;

/// Splats per parallel task (fixed, so the split never depends on the pool).
const CHUNK: usize = 2048;

/// What the reduction reads.
pub(crate) struct ReduceIn<'a> {
    pub map: &'a GaussianMap,
    pub cam: &'a Cam,
    pub bins: &'a Bins,
    /// Gaussian index per projected splat (ascending).
    pub ids: &'a [u32],
    pub layout: &'a Layout,
    /// Feature index of each active upstream channel.
    pub feat_idx: &'a [usize],
    /// Per-instance gradient records, `G_FEAT + feat_idx.len()` floats each.
    pub inst_grads: &'a [f32],
}

/// One chunk's share of the map-shaped gradients: the id range from its
/// first splat's id up to the next chunk's first id.
struct Part<'a> {
    means: &'a mut [f32],
    scales: &'a mut [f32],
    quats: &'a mut [f32],
    opac: &'a mut [f32],
    colors: &'a mut [f32],
    sem: &'a mut [f32],
}

impl Part<'_> {
    /// Zeros every group's entries of the part's Gaussians `r` (local
    /// indices), given the floats per Gaussian of means, log-scales,
    /// quaternions and semantics.
    fn zero(&mut self, r: std::ops::Range<usize>, (km, ks, kq, c): (usize, usize, usize, usize)) {
        if r.is_empty() {
            return;
        }
        let (a, b) = (r.start, r.end);
        self.means[km * a..km * b].fill(0.0);
        self.scales[ks * a..ks * b].fill(0.0);
        self.quats[kq * a..kq * b].fill(0.0);
        self.opac[a..b].fill(0.0);
        self.colors[3 * a..3 * b].fill(0.0);
        self.sem[c * a..c * b].fill(0.0);
    }
}

/// Splits `v` (`k` floats per Gaussian) into the id ranges starting at `cuts`
/// (ascending, `cuts[0] = 0`; the last range runs to the end).
fn split_by_id<'a>(v: &'a mut [f32], k: usize, cuts: &[usize]) -> Vec<&'a mut [f32]> {
    let last = v.len() - cuts.last().map_or(0, |&c| c * k);
    let lens = cuts.windows(2).map(|w| (w[1] - w[0]) * k);
    mem::split_lens(v, lens.chain([last]))
}

/// A run of active channels whose gradients go to consecutive entries of
/// one feature group of [`MapGrads`]: record floats `src..src + len` (after
/// [`G_FEAT`]) to entries `dst..dst + len` of the Gaussian's colour
/// (`color = true`) or semantic row.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Seg {
    color: bool,
    src: usize,
    dst: usize,
    len: usize,
}

/// The active channels (`feat_idx`, in record order) as runs into the
/// colour and semantic rows; depth channels go through z only.
fn segments(l: &Layout, feat_idx: &[usize]) -> Vec<Seg> {
    let c = l.num_classes;
    let mut segs: Vec<Seg> = Vec::new();
    for (src, &fi) in feat_idx.iter().enumerate() {
        let (color, dst) = match (l.color, l.semantics) {
            (Some(o), _) if (o..o + 3).contains(&fi) => (true, fi - o),
            (_, Some(o)) if (o..o + c).contains(&fi) => (false, fi - o),
            _ => continue,
        };
        match segs.last_mut() {
            Some(g) if g.color == color && g.src + g.len == src && g.dst + g.len == dst => {
                g.len += 1
            }
            _ => segs.push(Seg {
                color,
                src,
                dst,
                len: 1,
            }),
        }
    }
    segs
}

/// Fills `params` (when given) and returns the pose gradient (when
/// `want_pose`). Every entry of `params` is written (zeros for culled
/// Gaussians and for channels without an upstream gradient), so it may come
/// uninitialised from the pool. Also returns whether any Gaussian of the map
/// has bad geometry ([`GaussianMap::geometry_bad`]: checked here, chunk by
/// chunk, where the splats' parameters are read anyway).
pub(crate) fn reduce(
    inp: &ReduceIn,
    rank_scratch: &mut Vec<u32>,
    params: Option<&mut MapGrads>,
    want_pose: bool,
) -> (Option<[f64; 6]>, bool) {
    let map = inp.map;
    let bins = inp.bins;
    let ids = inp.ids;
    let l = inp.layout;
    let nvis = bins.order.len();
    let nact = inp.feat_idx.len();
    let gstride = G_FEAT + nact;
    let c = map.num_classes;
    // Visited in Gaussian-index order (the projected list's), so the map is
    // read and the gradients written in order; each splat finds its
    // instances through its depth rank.
    // (`rank_scratch` is the rasterizer's: a fresh buffer this size every
    // frame costs its page faults again. `order` is a permutation, so every
    // entry is written.)
    let mut rank_of = reuse_for_overwrite(std::mem::take(rank_scratch), nvis);
    for (rank, &pos) in bins.order.iter().enumerate() {
        rank_of[pos as usize] = rank as u32;
    }
    let segs = segments(l, inp.feat_idx);
    // Rows the runs fill completely need no zeros first (the usual case:
    // every channel has an upstream gradient). The runs are disjoint.
    let covers = |color: bool, n: usize| {
        segs.iter()
            .filter(|g| g.color == color)
            .map(|g| g.len)
            .sum::<usize>()
            == n
    };
    let (col_full, sem_full) = (covers(true, 3), covers(false, c));
    // The depth channels among the active ones (position, is depth²), in
    // channel order: their gradients reach z.
    let zch: Vec<(usize, bool)> = (inp.feat_idx.iter().enumerate())
        .filter_map(|(c, &fi)| {
            (l.depth == Some(fi) || l.depth2 == Some(fi)).then_some((c, l.depth2 == Some(fi)))
        })
        .collect();
    let nch = nvis.div_ceil(CHUNK);
    let cuts: Vec<usize> = (0..nch)
        .map(|j| if j == 0 { 0 } else { ids[j * CHUNK] as usize })
        .collect();
    let n = map.len();
    let k = |v: &Vec<f32>| v.len() / n.max(1);
    let (km, ks, kq) = (3, map.scale_kind.dim(), 4);
    let parts: Vec<Option<Part>> = match params {
        Some(pg) => {
            debug_assert_eq!(
                (k(&pg.means), k(&pg.log_scales), k(&pg.quats)),
                (km, ks, kq)
            );
            let mut m = split_by_id(&mut pg.means, km, &cuts).into_iter();
            let mut s = split_by_id(&mut pg.log_scales, ks, &cuts).into_iter();
            let mut q = split_by_id(&mut pg.quats, kq, &cuts).into_iter();
            let mut o = split_by_id(&mut pg.opacity_logits, 1, &cuts).into_iter();
            let mut co = split_by_id(&mut pg.colors, 3, &cuts).into_iter();
            let mut se = split_by_id(&mut pg.semantics, c, &cuts).into_iter();
            (0..nch)
                .map(|_| {
                    Some(Part {
                        means: m.next()?,
                        scales: s.next()?,
                        quats: q.next()?,
                        opac: o.next()?,
                        colors: co.next()?,
                        sem: se.next()?,
                    })
                })
                .collect()
        }
        None => (0..nch).map(|_| None).collect(),
    };
    // Per-splat pose contributions, summed in order afterwards (f64).
    let mut poses: Vec<[f64; 6]> = if want_pose {
        par_zeroed(nvis)
    } else {
        Vec::new()
    };
    let pose_parts: Vec<&mut [[f64; 6]]> = if want_pose {
        poses.chunks_mut(CHUNK).collect()
    } else {
        (0..nch).map(|_| &mut [][..]).collect()
    };
    let bad = parts
        .into_par_iter()
        .zip(pose_parts)
        .enumerate()
        .map(|(j, (mut part, pose_out))| {
            let mut sum = vec![0.0f32; gstride];
            let base = cuts[j];
            let end = ((j + 1) * CHUNK).min(nvis);
            // Next id of this part not yet written.
            let mut next = 0;
            for pos in j * CHUNK..end {
                let g = splat_grad(inp, &rank_of, &zch, pos, &mut sum);
                if let Some(p) = part.as_mut() {
                    let i = ids[pos] as usize - base;
                    // Culled Gaussians between the visible ones: zeros.
                    p.zero(next..i, (km, ks, kq, c));
                    next = i + 1;
                    p.means[km * i..km * (i + 1)].copy_from_slice(&g.mean);
                    mem::copy_short(&mut p.scales[ks * i..ks * (i + 1)], &g.log_scale[..ks]);
                    p.quats[kq * i..kq * (i + 1)].copy_from_slice(&g.quat);
                    p.opac[i] = g.opacity_logit;
                    // Feature gradients of the active channels, zeros elsewhere.
                    let (col, sem) = (
                        &mut p.colors[3 * i..3 * (i + 1)],
                        &mut p.sem[c * i..c * (i + 1)],
                    );
                    if !col_full {
                        mem::fill_short(col, 0.0);
                    }
                    if !sem_full {
                        mem::fill_short(sem, 0.0);
                    }
                    for g in &segs {
                        let v = &sum[G_FEAT + g.src..G_FEAT + g.src + g.len];
                        let row = if g.color { &mut *col } else { &mut *sem };
                        mem::copy_short(&mut row[g.dst..g.dst + g.len], v);
                    }
                }
                if want_pose {
                    pose_out[pos - j * CHUNK] = g.pose;
                }
            }
            if let Some(p) = part.as_mut() {
                let n = p.opac.len();
                p.zero(next..n, (km, ks, kq, c));
            }
            // The chunk's id range: every Gaussian is in one.
            let id_end = cuts.get(j + 1).copied().unwrap_or(n);
            map.geometry_bad(base..id_end)
        })
        .reduce(|| false, |a, b| a | b);
    *rank_scratch = rank_of;
    let pose = want_pose.then(|| {
        let mut acc = [0.0f64; 6];
        for g in &poses {
            for (a, v) in acc.iter_mut().zip(g) {
                *a += v;
            }
        }
        acc
    });
    (pose, bad)
}

/// Sums splat `pos`'s instance records into `sum` (row-major tile order)
/// and runs its projection backward.
#[inline]
fn splat_grad(
    inp: &ReduceIn,
    rank_of: &[u32],
    zch: &[(usize, bool)],
    pos: usize,
    sum: &mut [f32],
) -> ParamGrad {
    let bins = inp.bins;
    let ig = inp.inst_grads;
    let gstride = sum.len();
    let nvis = rank_of.len();
    let rank = rank_of[pos] as usize;
    let id = inp.ids[pos] as usize;
    mem::fill_short(sum, 0.0);
    // Instances are scattered over the tiles' buffers: fetch a later
    // splat's records ahead so the misses overlap.
    let ahead = rank_of[(pos + PREFETCH_AHEAD).min(nvis - 1)] as usize;
    for &slot in &bins.splat_slots[bins.splat_offsets[ahead]..bins.splat_offsets[ahead + 1]] {
        let s = slot as usize * gstride;
        mem::prefetch(&ig[s..s + gstride]);
    }
    for &slot in &bins.splat_slots[bins.splat_offsets[rank]..bins.splat_offsets[rank + 1]] {
        let r = &ig[slot as usize * gstride..(slot as usize + 1) * gstride];
        for (s, v) in sum.iter_mut().zip(r) {
            *s += v;
        }
    }
    let z = project::camera_point(inp.map, id, inp.cam).z;
    let mut dz = 0.0;
    for &(c, squared) in zch {
        dz += if squared {
            2.0 * z * sum[G_FEAT + c]
        } else {
            sum[G_FEAT + c]
        };
    }
    let sg = SplatGrad {
        px: sum[G_PX],
        py: sum[G_PY],
        conic: [sum[G_QA], sum[G_QB], sum[G_QC]],
        opacity: sum[G_O],
        z: dz,
    };
    project::project_backward(inp.map, id, inp.cam, &sg)
}
