//! The backward stage driver: check the upstream images, run the backward
//! tile kernel ([`super::backward_tile`]) in parallel into per-instance
//! records, reduce each Gaussian's
//! instances in a fixed (row-major tile) order, then the projection backward
//! and the f64 pose sum, both in Gaussian-index order.

use super::backward_tile::{self, TileIn};
use super::layout::{G_FEAT, TILE, TILE_PIXELS, padded};
use super::mem::{copy_short, prefetch_l2, split_lens};
use super::pool::BufferPool;
use super::project::Cam;
use super::rasterizer::Scratch;
use super::reduce;
use super::{BackwardTimings, GradRequest, Gradients, ImageGrads, Saved};
use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, NON_FINITE, non_finite_bit, non_finite_bits};
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};
use rayon::prelude::*;
use std::time::Instant;

/// One active upstream channel: which record feature it multiplies, and its
/// plane of `∂L/∂image`.
pub(crate) struct Active<'a> {
    pub feat: usize,
    pub plane: &'a [f32],
}

/// A given upstream image with the name its errors use.
pub(crate) type Named<'a> = (String, &'a Image);

/// Shape-checks the given upstream images and lists their channels. Their
/// finiteness is checked later, fused into the per-tile gather (one pass
/// over the images instead of two); [`check_finite_all`] then gives the
/// exact error. An error here first reports a non-finite value in an
/// earlier image, as a check of each image in turn would.
pub(crate) fn collect_active<'a>(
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
pub(crate) fn check_finite_all(named: &[Named]) -> Result<()> {
    named
        .iter()
        .try_for_each(|(what, img)| img.check_finite(what))
}

/// Per-worker tile inputs, reused from tile to tile.
struct TileScratch {
    g: Vec<f32>,
    t_final: Vec<f32>,
    last: Vec<u32>,
}

/// The backward of [`super::Rasterizer::render_backward_timed`] on checked
/// inputs (see there), with the CPU backend's scratch `sc`.
pub(crate) fn backward(
    sc: &mut Scratch,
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
        // (Otherwise the reduction checks the geometry as it reads it.)
        if map.geometry_bad(0..map.len()) {
            return Err(super::map_error(map));
        }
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
    // The rasterizer's, reused across calls: a fresh buffer this size (tens
    // of MB) costs more in page faults than the kernel writes into it. Every
    // record is overwritten by its tile, so the old contents never matter.
    let mut inst_grads = std::mem::take(&mut sc.inst_grads);
    // No clear: only the newly grown tail is zero-filled (50 MB memset saved).
    inst_grads.resize(bins.inst_splat.len() * gstride, 0.0);
    // Disjoint per-tile output slices, split in tile order.
    let slices = split_lens(
        &mut inst_grads,
        bins.tile_offsets
            .windows(2)
            .map(|o| (o[1] - o[0]) * gstride),
    );
    let nap = padded(nact);
    let new_scratch = || TileScratch {
        // Padding channels (≥ nact) stay zero: only active ones are written.
        g: vec![0.0f32; nap * TILE_PIXELS],
        t_final: vec![1.0f32; TILE_PIXELS],
        last: vec![0u32; TILE_PIXELS],
    };
    let flags = slices
        .into_par_iter()
        .enumerate()
        .map_init(new_scratch, |ts, (t, out)| {
            let (a, b) = (bins.tile_offsets[t], bins.tile_offsets[t + 1]);
            let (ox, oy) = ((t % bins.tiles_x) * TILE, (t / bins.tiles_x) * TILE);
            let nx = TILE.min(w - ox);
            let ny = TILE.min(h - oy);
            let mut flag = 0u32;
            // The next tile (usually this worker's next one) reads its
            // upstream rows from memory: start fetching them into L2 now,
            // so its gather below does not wait on memory.
            if t + 1 < ntiles {
                let (nox, noy) = (
                    ((t + 1) % bins.tiles_x) * TILE,
                    ((t + 1) / bins.tiles_x) * TILE,
                );
                let (nnx, nny) = (TILE.min(w - nox), TILE.min(h - noy));
                for ly in 0..nny {
                    let src = (noy + ly) * w + nox;
                    for act in &active {
                        prefetch_l2(&act.plane[src..src + nnx]);
                    }
                    prefetch_l2(&saved.final_t[src..src + nnx]);
                    prefetch_l2(&saved.last[src..src + nnx]);
                }
            }
            if a == b {
                // Nothing to differentiate, but its upstream pixels are
                // still checked for finiteness.
                for act in &active {
                    for ly in 0..ny {
                        let src = (oy + ly) * w + ox;
                        let row = &act.plane[src..src + nx];
                        flag |= non_finite_bits(row);
                    }
                }
                return flag;
            }
            if nx < TILE || ny < TILE {
                // Pixels outside the image: no gradient, T = 1, no splat.
                ts.g.fill(0.0);
                ts.t_final.fill(1.0);
                ts.last.fill(0);
            }
            for ly in 0..ny {
                let src = (oy + ly) * w + ox;
                let dst = ly * TILE;
                copy_short(
                    &mut ts.t_final[dst..dst + nx],
                    &saved.final_t[src..src + nx],
                );
                copy_short(&mut ts.last[dst..dst + nx], &saved.last[src..src + nx]);
                // Planar rows to the pixel-major tile buffer, one channel at
                // a time (contiguous loads, stores into the cached tile).
                let g = &mut ts.g[dst * nap..(dst + nx) * nap];
                for (c, act) in active.iter().enumerate() {
                    let row = &act.plane[src..src + nx];
                    for (p, &v) in g.chunks_exact_mut(nap).zip(row) {
                        p[c] = v;
                        flag |= non_finite_bit(v);
                    }
                }
            }
            backward_tile::run(
                &TileIn {
                    records: &saved.records,
                    inst: &bins.inst_splat[a..b],
                    feats: &saved.feats,
                    nfp: saved.nfp,
                    nfeat: saved.layout.nfeat,
                    active: &feat_idx,
                    g: &ts.g,
                    t_final: &ts.t_final,
                    last: &ts.last,
                    wins: &saved.wins[t],
                    ox,
                    oy,
                },
                out,
            );
            flag
        })
        .reduce(|| 0, |a, b| a | b);
    if flags & NON_FINITE != 0 {
        sc.inst_grads = inst_grads;
        check_finite_all(&named)?;
        // The fused check and `check_finite` test the same pixels.
        return Err(Error::invalid(
            "render backward",
            "non-finite upstream gradient",
        ));
    }
    let t1 = Instant::now();
    let mut result = Gradients {
        params: want.params.then(|| uninit_like(&mut sc.floats, map)),
        pose: want.pose.then_some([0.0; 6]),
    };
    let (pose, geometry_bad) = reduce::reduce(
        &reduce::ReduceIn {
            map,
            cam: &cam,
            bins,
            ids: &saved.ids,
            layout: &saved.layout,
            feat_idx: &feat_idx,
            inst_grads: &inst_grads,
        },
        &mut sc.rank_of,
        result.params.as_mut(),
        want.pose,
    );
    if geometry_bad {
        sc.inst_grads = inst_grads;
        return Err(super::map_error(map));
    }
    if let Some(p) = pose {
        result.pose = Some(p);
    }
    sc.inst_grads = inst_grads;
    let t2 = Instant::now();
    Ok((
        result,
        BackwardTimings {
            raster: (t1 - t0).as_secs_f64(),
            project: (t2 - t1).as_secs_f64(),
        },
    ))
}

/// Gradient arrays shaped like `map` with unspecified contents (tens of
/// MB, from `pool`): [`reduce::reduce`] writes every entry.
pub(crate) fn uninit_like(pool: &mut BufferPool, map: &GaussianMap) -> MapGrads {
    let mut z = |v: &Vec<f32>| pool.take_for_overwrite(v.len());
    MapGrads {
        means: z(&map.means),
        log_scales: z(&map.log_scales),
        quats: z(&map.quats),
        opacity_logits: z(&map.opacity_logits),
        colors: z(&map.colors),
        semantics: z(&map.semantics),
    }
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
