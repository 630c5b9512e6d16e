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

/// A given upstream image with the name its errors use.
type Named<'a> = (String, &'a Image);

/// Shape-checks the given upstream images and lists their channels. Their
/// finiteness is checked later, fused into the per-tile gather (one pass
/// over the images instead of two); [`check_finite_all`] then gives the
/// exact error. An error here first reports a non-finite value in an
/// earlier image, as a check of each image in turn would.
fn collect_active<'a>(
    saved: &Saved,
    grads: &'a ImageGrads,
) -> Result<(Vec<Active<'a>>, Vec<Named<'a>>)> {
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
    let mut named: Vec<Named> = Vec::new();
    for (name, img, off, k) in groups {
        let Some(img) = img else { continue };
        let what = format!("{name} gradient image");
        let Some(off) = off else {
            check_finite_all(&named)?;
            return Err(Error::invalid(
                what,
                "given, but this image was not rendered (see RenderRequest)",
            ));
        };
        if let Err(e) = img.check_shape(&what, w, h, k) {
            check_finite_all(&named)?;
            return Err(e);
        }
        for c in 0..k {
            out.push(Active {
                feat: off + c,
                plane: img.plane(c),
            });
        }
        named.push((what, img));
    }
    Ok((out, named))
}

/// The first non-finite value of the images, in order, as an error.
fn check_finite_all(named: &[Named]) -> Result<()> {
    named
        .iter()
        .try_for_each(|(what, img)| img.check_finite(what))
}

/// Bit 31 of `(bits & EXP) + 2²³` is set exactly for NaN and ±Inf, so an OR
/// of these over many values flags any non-finite one without a branch.
#[inline(always)]
fn non_finite_bit(v: f32) -> u32 {
    (v.to_bits() & 0x7f80_0000) + 0x0080_0000
}

/// Per-worker tile inputs, reused from tile to tile.
struct Scratch {
    g: Vec<f32>,
    t_final: Vec<f32>,
    last: Vec<u32>,
}

pub(crate) fn backward(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    saved: &Saved,
    grads: &ImageGrads,
    want: GradRequest,
) -> Result<(Gradients, BackwardTimings)> {
    let (active, named) = collect_active(saved, grads)?;
    if (!want.params && !want.pose) || active.is_empty() || saved.ids.is_empty() {
        check_finite_all(&named)?;
        let result = Gradients {
            params: want.params.then(|| MapGrads::zeros_like(map)),
            pose: want.pose.then_some([0.0; 6]),
        };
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
    let new_scratch = || Scratch {
        // Padding channels (≥ nact) stay zero: only active ones are written.
        g: vec![0.0f32; nap * TILE_PIXELS],
        t_final: vec![1.0f32; TILE_PIXELS],
        last: vec![0u32; TILE_PIXELS],
    };
    let flags = slices
        .into_par_iter()
        .enumerate()
        .map_init(new_scratch, |sc, (t, out)| {
            let (a, b) = (bins.tile_offsets[t], bins.tile_offsets[t + 1]);
            let (ox, oy) = ((t % bins.tiles_x) * TILE, (t / bins.tiles_x) * TILE);
            let nx = TILE.min(w - ox);
            let ny = TILE.min(h - oy);
            let mut flag = 0u32;
            if a == b {
                // Nothing to differentiate, but its upstream pixels are
                // still checked for finiteness.
                for act in &active {
                    for ly in 0..ny {
                        let src = (oy + ly) * w + ox;
                        let row = &act.plane[src..src + nx];
                        flag |= row.iter().fold(0, |f, &v| f | non_finite_bit(v));
                    }
                }
                return flag;
            }
            if nx < TILE || ny < TILE {
                // Pixels outside the image: no gradient, T = 1, no splat.
                sc.g.fill(0.0);
                sc.t_final.fill(1.0);
                sc.last.fill(0);
            }
            for ly in 0..ny {
                let src = (oy + ly) * w + ox;
                let dst = ly * TILE;
                sc.t_final[dst..dst + nx].copy_from_slice(&saved.final_t[src..src + nx]);
                sc.last[dst..dst + nx].copy_from_slice(&saved.last[src..src + nx]);
                // Planar rows to the pixel-major tile buffer, one channel at
                // a time (contiguous loads, stores into the cached tile).
                let g = &mut sc.g[dst * nap..(dst + nx) * nap];
                for (c, act) in active.iter().enumerate() {
                    let row = &act.plane[src..src + nx];
                    for (p, &v) in g.chunks_exact_mut(nap).zip(row) {
                        p[c] = v;
                        flag |= non_finite_bit(v);
                    }
                }
            }
            backward::backward_tile(
                &TileIn {
                    records: &saved.records[a * R_STRIDE..b * R_STRIDE],
                    feats: &saved.feats,
                    nfp: saved.nfp,
                    active: &feat_idx,
                    g: &sc.g,
                    t_final: &sc.t_final,
                    last: &sc.last,
                    ox,
                    oy,
                },
                out,
            );
            flag
        })
        .reduce(|| 0, |a, b| a | b);
    if flags & 0x8000_0000 != 0 {
        INST_SCRATCH.with(|c| *c.borrow_mut() = inst_grads);
        check_finite_all(&named)?;
        // The fused check and `check_finite` test the same pixels.
        return Err(Error::invalid(
            "render backward",
            "non-finite upstream gradient",
        ));
    }
    let t1 = Instant::now();
    let mut result = Gradients {
        params: want.params.then(|| par_zeros_like(map)),
        pose: want.pose.then_some([0.0; 6]),
    };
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

/// [`MapGrads::zeros_like`], zero-filled in parallel (tens of MB).
fn par_zeros_like(map: &GaussianMap) -> MapGrads {
    let z = |v: &Vec<f32>| super::pool::par_zeroed(v.len());
    MapGrads {
        means: z(&map.means),
        log_scales: z(&map.log_scales),
        quats: z(&map.quats),
        opacity_logits: z(&map.opacity_logits),
        colors: z(&map.colors),
        semantics: z(&map.semantics),
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::ScaleKind;
    use crate::render::{RenderRequest, render, render_backward};

    /// The finiteness check fused into the tile gather reports exactly what
    /// checking each upstream image in turn would: for NaN/±Inf in covered,
    /// empty and partial edge tiles, in every image, and ahead of a later
    /// image's shape error or when no gradient is wanted.
    #[test]
    fn fused_upstream_check_matches_check_finite() {
        let k = Intrinsics::new(30.0, 30.0, 19.5, 17.0, 40, 35).unwrap();
        let mut m = GaussianMap::new(ScaleKind::Isotropic, 2);
        // Splats near the top-left only, so most tiles are empty.
        for i in 0..6 {
            let f = i as f32;
            m.push(
                [-0.4 + 0.05 * f, -0.3 + 0.04 * f, 1.0],
                &[-3.5],
                [1.0, 0.0, 0.0, 0.0],
                0.5,
                [0.2, 0.5, 0.1 * f],
                &[f, -f],
                0,
            )
            .unwrap();
        }
        // One in the partial bottom-right tile.
        m.push(
            [0.583, 0.533, 1.0],
            &[-3.5],
            [1.0, 0.0, 0.0, 0.0],
            0.5,
            [0.3; 3],
            &[1.0, 2.0],
            0,
        )
        .unwrap();
        let (out, saved) = render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap();
        // Tiles 0 and 8 (partial corner) have splats, 2 and 6 (partial) none.
        let n = |t: usize| saved.bins.tile_offsets[t + 1] - saved.bins.tile_offsets[t];
        assert!(n(0) > 0 && n(8) > 0 && n(2) == 0 && n(6) == 0);
        let filled = |o: &Option<Image>| {
            o.as_ref().map(|im| {
                let mut g = im.clone();
                for (i, v) in g.data.iter_mut().enumerate() {
                    *v = (i % 7) as f32 * 0.1 - 0.3;
                }
                g
            })
        };
        let base = ImageGrads {
            color: filled(&out.color),
            depth: filled(&out.depth),
            semantics: filled(&out.semantics),
            ..Default::default()
        };
        let want = GradRequest {
            params: true,
            pose: true,
        };
        let run = |g: &ImageGrads, want| {
            render_backward(&m, &k, &Pose::IDENTITY, &saved, g, want).map(|_| ())
        };
        run(&base, want).unwrap();
        // (x, y): covered tiles, empty tiles (one partial), the partial corner.
        for (x, y) in [(0, 0), (5, 4), (35, 5), (39, 34), (33, 32), (3, 33)] {
            for which in 0..3 {
                for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                    let mut g = base.clone();
                    let (img, name) = match which {
                        0 => (g.color.as_mut().unwrap(), "colour"),
                        1 => (g.depth.as_mut().unwrap(), "depth"),
                        _ => (g.semantics.as_mut().unwrap(), "semantics"),
                    };
                    let c = img.channels - 1;
                    img.set(c, x, y, bad);
                    let expect = img
                        .check_finite(&format!("{name} gradient image"))
                        .unwrap_err()
                        .to_string();
                    for w in [want, GradRequest::default()] {
                        let e = run(&g, w).unwrap_err().to_string();
                        assert_eq!(e, expect);
                    }
                    // An earlier image's bad value wins over a later shape error.
                    if which == 0 {
                        g.semantics = Some(Image::zeros(3, 3, 2));
                        assert_eq!(run(&g, want).unwrap_err().to_string(), expect);
                    }
                }
            }
        }
        // A later image's shape error still wins over nothing bad earlier.
        let mut g = base.clone();
        g.semantics = Some(Image::zeros(3, 3, 2));
        assert!(run(&g, want).unwrap_err().to_string().contains("semantics"));
    }
}
