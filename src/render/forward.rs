//! The forward stage driver: projection of every Gaussian, compaction of
//! the survivors, depth sort and tile binning, packing of the splat records
//! and feature rows, then compositing every tile (the kernel is
//! [`super::forward_tile`]) and writing each finished tile straight into the
//! output planes.

use super::bin::{self, Bins};
use super::forward_tile::{self, TileIn, TileOut};
use super::layout::{
    Layout, R_IQA, R_O, R_PX, R_PY, R_QA, R_QB, R_QC, R_ROW, R_STRIDE, R_TAU, R_X0, R_X1, R_Y0,
    R_Y1, TILE, padded,
};
use super::mem::{copy_short, fill_short, prefetch_l2, split_lens};
use super::pool::{BufferPool, reuse_for_overwrite};
use super::project::{self, Cam, Splat};
use super::rasterizer::{Recycled, Scratch};
use super::window::TileWins;
use super::{ForwardTimings, RenderOutput, RenderRequest, Saved, map_error};
use crate::Result;
use crate::geom::{Intrinsics, Pose};
use crate::img::{self, Image};
use crate::map::GaussianMap;
use rayon::prelude::*;
use std::time::Instant;

/// The forward of [`super::Rasterizer::render`] on checked inputs (see
/// there), with the CPU backend's scratch `sc`.
pub(crate) fn forward(
    sc: &mut Scratch,
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    request: &RenderRequest,
) -> Result<(RenderOutput, Saved)> {
    let (mut saved, rec) = prepare(sc, map, intr, pose_cw, request)?.into_saved(intr, pose_cw, map);
    let t2 = Instant::now();
    let (w, h) = (intr.width, intr.height);
    let (out, final_t, last, blends, wins) = rasterize(
        &mut sc.floats,
        &saved.records,
        &saved.feats,
        saved.nfp,
        &saved.bins,
        &saved.layout,
        w,
        h,
        rec,
    );
    saved.timings.raster = t2.elapsed().as_secs_f64();
    (saved.final_t, saved.last, saved.blends, saved.wins) = (final_t, last, blends, wins);
    Ok((out, saved))
}

/// Everything of a forward before the compositing: the visible splats
/// (Gaussian order), their tile binning, packed records and feature rows,
/// the previous frame's index buffers to reuse, and the seconds spent.
/// Shared by every backend (the GPU one composites these on the device).
pub(crate) struct Prepared {
    pub layout: Layout,
    pub ids: Vec<u32>,
    pub bins: Bins,
    pub records: Vec<f32>,
    pub feats: Vec<f32>,
    pub nfp: usize,
    pub rec: Recycled,
    /// Seconds of the projection and of the binning and packing.
    pub project: f64,
    pub bin: f64,
}

impl Prepared {
    /// The saved state of a render of `map` from these splats, with the
    /// projection and binning times; the backend adds what its compositing
    /// produces (final T, last contributors, blends, raster time). Also
    /// returns the index buffers to reuse.
    pub fn into_saved(
        self,
        intr: &Intrinsics,
        pose_cw: &Pose,
        map: &GaussianMap,
    ) -> (Saved, Recycled) {
        let saved = Saved {
            intr: Some(*intr),
            pose: *pose_cw,
            num_gaussians: map.len(),
            layout: self.layout,
            ids: self.ids,
            bins: self.bins,
            records: self.records,
            feats: self.feats,
            nfp: self.nfp,
            timings: ForwardTimings {
                project: self.project,
                bin: self.bin,
                raster: 0.0,
            },
            ..Default::default()
        };
        (saved, self.rec)
    }
}

/// Projection, compaction, binning and packing of [`forward`] (see there),
/// on checked inputs.
pub(crate) fn prepare(
    sc: &mut Scratch,
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    request: &RenderRequest,
) -> Result<Prepared> {
    // The map's values are checked in the passes that read them anyway,
    // so it is not scanned separately (22 MB at 640×480 with 200k Gaussians
    // and C = 16): the geometry of each chunk right before it is projected
    // (projection must not see NaN), the colours and semantic logits of the
    // visible splats as they are packed and of the culled ones in the
    // compaction.
    let t0 = Instant::now();
    let cam = Cam::new(intr, pose_cw);
    let layout = Layout::new(request, map.num_classes);
    let (want_col, want_sem) = (layout.color.is_some(), layout.semantics.is_some());
    let features_bad = |id: usize| map.features_bad(id, want_col, want_sem);
    // Scratch reused across frames (fresh multi-MB vectors cost more in
    // page faults than the projection itself).
    let mut projected = std::mem::take(&mut sc.projected);
    let mut splats = std::mem::take(&mut sc.splats);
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
    let mut rec = std::mem::take(&mut sc.index);
    // Compaction in one parallel pass over the same chunks: each lists its
    // survivors (Gaussian order) and their splats in its own stretch of
    // `ids` and `splats`, so every entry of both is written.
    let nids = counts.iter().sum();
    let mut ids = reuse_for_overwrite(std::mem::take(&mut rec.ids), nids);
    splats = reuse_for_overwrite(splats, nids);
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
    let mut records = sc.floats.take_for_overwrite(splats.len() * R_STRIDE);
    bin::bin_into(
        &mut sc.bin,
        &splats,
        w,
        h,
        &mut bins,
        &mut records,
        R_STRIDE,
        pack_record,
    );
    let nfp = padded(layout.nfeat);
    let (feats, packed_bad) = pack_features(&mut sc.floats, map, &layout, &ids, &splats, nfp);
    if bad || packed_bad {
        return Err(map_error(map));
    }
    sc.projected = projected;
    sc.splats = splats;
    let t2 = Instant::now();
    Ok(Prepared {
        layout,
        ids,
        bins,
        records,
        feats,
        nfp,
        rec,
        project: (t1 - t0).as_secs_f64(),
        bin: (t2 - t1).as_secs_f64(),
    })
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
    pool: &mut BufferPool,
    map: &GaussianMap,
    layout: &Layout,
    ids: &[u32],
    splats: &[Splat],
    nfp: usize,
) -> (Vec<f32>, bool) {
    // Every row is fully written below (features, then zero padding).
    let mut feats = pool.take_for_overwrite(splats.len() * nfp);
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
                copy_short(&mut f[o..o + c], &map.semantics[c * id..c * (id + 1)]);
                bits |= img::non_finite_bits(&f[o..o + c]);
            }
            // The layout's features are exactly 0..nfeat.
            fill_short(&mut f[nfeat..], 0.0);
            bits
        })
        .reduce(|| 0, |a, b| a | b);
    (feats, flags & img::NON_FINITE != 0)
}

/// Tiles per raster task: a run of tiles along one tile row, small enough
/// that the last task leaves little idle time, large enough that the
/// per-task row slices stay cheap.
const TASK_TILES: usize = 8;

/// One raster task: tiles `tx0..tx1` of tile row `ty`, and its own pixel
/// columns of that row's pixel rows in every plane (so tasks write disjoint
/// memory and nothing depends on the thread count).
struct Task<'a> {
    ty: usize,
    tx0: usize,
    tx1: usize,
    /// `rows[plane * ny + ly]`: plane 0 is the final transmittance, plane
    /// `1 + i` output channel `i`; `ny` is the tile row's pixel row count.
    rows: Vec<&'a mut [f32]>,
    last: Vec<&'a mut [u32]>,
    /// A previous frame's window lists, one per tile of the task while they
    /// last, whose capacity the task's tiles reuse.
    old_wins: Vec<TileWins>,
}

/// Splits every pixel row of `plane` (`w` wide) at the task column cuts and
/// hands each piece to `put(task index, piece)`.
fn split_rows<'a, T>(
    plane: &'a mut [T],
    w: usize,
    tasks_x: usize,
    mut put: impl FnMut(usize, &'a mut [T]),
) {
    for (y, row) in plane.chunks_mut(w).enumerate() {
        let mut rest = row;
        for k in 0..tasks_x {
            let n = (TASK_TILES * TILE).min(rest.len());
            let (a, b) = std::mem::take(&mut rest).split_at_mut(n);
            put((y / TILE) * tasks_x + k, a);
            rest = b;
        }
    }
}

/// Composites every tile and writes each finished tile straight into the
/// requested images, the final transmittance and the last-contributor map
/// (while its accumulator is still in cache), in parallel over fixed runs
/// of tiles, one reused tile buffer per worker. Returns the images, final T,
/// last contributor and the blend count. `rec` holds a previous frame's
/// buffers to reuse (its last-contributor map and window lists).
#[allow(clippy::too_many_arguments)]
pub(crate) fn rasterize(
    pool: &mut BufferPool,
    records: &[f32],
    feats: &[f32],
    nfp: usize,
    bins: &Bins,
    layout: &Layout,
    w: usize,
    h: usize,
    rec: Recycled,
) -> (RenderOutput, Vec<f32>, Vec<u32>, u64, Vec<TileWins>) {
    // Every pixel of these is written by its tile below.
    let mut mk = |off: Option<usize>, k: usize| {
        off.map(|o| {
            let data = pool.take_for_overwrite(w * h * k);
            (
                o,
                Image {
                    width: w,
                    height: h,
                    channels: k,
                    data,
                },
            )
        })
    };
    let mut imgs = [
        mk(layout.color, 3),
        mk(layout.depth, 1),
        mk(layout.depth2, 1),
        mk(layout.silhouette, 1),
        mk(layout.semantics, layout.num_classes),
    ];
    let mut final_t = pool.take_for_overwrite(w * h);
    // Every pixel of it is written by its tile below.
    let mut last = reuse_for_overwrite(rec.last, w * h);
    let mut old_wins = rec.wins.into_iter();
    let (tiles_x, tiles_y) = (bins.tiles_x, bins.tiles_y);
    let tasks_x = tiles_x.div_ceil(TASK_TILES);
    // Row slices per task: final T and every image channel, per pixel row.
    let planes = 1 + imgs
        .iter()
        .flatten()
        .map(|(_, im)| im.channels)
        .sum::<usize>();
    let mut tasks: Vec<Task> = (0..tiles_y * tasks_x)
        .map(|i| {
            let tx0 = (i % tasks_x) * TASK_TILES;
            Task {
                ty: i / tasks_x,
                tx0,
                tx1: (tx0 + TASK_TILES).min(tiles_x),
                rows: Vec::with_capacity(planes * TILE),
                last: Vec::with_capacity(TILE),
                old_wins: (&mut old_wins)
                    .take(TASK_TILES.min(tiles_x - tx0))
                    .collect(),
            }
        })
        .collect();
    // Feature channel of each output plane, in `Task::rows` order.
    let mut chans = Vec::new();
    split_rows(&mut final_t, w, tasks_x, |k, r| tasks[k].rows.push(r));
    for (o, img) in imgs.iter_mut().flatten() {
        for (c, plane) in img.data.chunks_mut(w * h).enumerate() {
            chans.push(*o + c);
            split_rows(plane, w, tasks_x, |k, r| tasks[k].rows.push(r));
        }
    }
    split_rows(&mut last, w, tasks_x, |k, r| tasks[k].last.push(r));
    // Per task (tasks are in tile order): blends and each tile's windows.
    let per_task: Vec<(u64, Vec<TileWins>)> = tasks
        .into_par_iter()
        .with_max_len(1)
        .map_init(TileOut::default, |to, mut task| {
            let oy = task.ty * TILE;
            let ny = TILE.min(h - oy);
            let mut blends = 0u64;
            let mut wins = Vec::with_capacity(task.tx1 - task.tx0);
            let mut old = std::mem::take(&mut task.old_wins).into_iter();
            // Lengths of the last tile's window lists.
            let (mut nw, mut ne) = (0, 0);
            for tx in task.tx0..task.tx1 {
                // This tile's window lists: a previous frame's buffers, or
                // ones as large as the last tile's.
                to.wins = old.next().unwrap_or_else(|| TileWins {
                    wins: Vec::with_capacity(nw),
                    end: Vec::with_capacity(ne),
                });
                let t = task.ty * tiles_x + tx;
                let (a, b) = (bins.tile_offsets[t], bins.tile_offsets[t + 1]);
                let ox = tx * TILE;
                // The tile's pixels in the output planes are written right
                // after it is composited: start fetching those lines now
                // (into L2), so the write-out does not wait on memory.
                let lx = (tx - task.tx0) * TILE;
                let nx = TILE.min(w - ox);
                for r in &task.rows {
                    prefetch_l2(&r[lx..lx + nx]);
                }
                for r in &task.last {
                    prefetch_l2(&r[lx..lx + nx]);
                }
                let inp = TileIn {
                    records,
                    inst: &bins.inst_splat[a..b],
                    feats,
                    nfp,
                    ox,
                    oy,
                    width: w,
                    height: h,
                };
                forward_tile::run(&inp, to);
                blends += to.blends;
                // Hand the tile's windows over without copying them.
                (nw, ne) = (to.wins.wins.len(), to.wins.end.len());
                wins.push(std::mem::take(&mut to.wins));
                for ly in 0..ny {
                    let src = ly * TILE;
                    copy_short(&mut task.rows[ly][lx..lx + nx], &to.t[src..src + nx]);
                    copy_short(&mut task.last[ly][lx..lx + nx], &to.last[src..src + nx]);
                    // Pixel-major accumulator to planar rows, one channel at
                    // a time (contiguous stores, loads from the cached tile).
                    let px = &to.acc[src * nfp..(src + nx) * nfp];
                    for (i, &ch) in chans.iter().enumerate() {
                        let dst = &mut task.rows[(i + 1) * ny + ly][lx..lx + nx];
                        for (v, p) in dst.iter_mut().zip(px.chunks_exact(nfp)) {
                            *v = p[ch];
                        }
                    }
                }
            }
            (blends, wins)
        })
        .collect();
    let blends = per_task.iter().map(|p| p.0).sum();
    let wins = per_task.into_iter().flat_map(|p| p.1).collect();
    let [color, depth, depth2, silhouette, semantics] = imgs.map(|v| v.map(|(_, img)| img));
    let out = RenderOutput {
        color,
        depth,
        depth2,
        silhouette,
        semantics,
    };
    (out, final_t, last, blends, wins)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{GaussianMap, ScaleKind};
    use crate::render::{RenderRequest, render};
    use crate::{Intrinsics, Pose};

    /// The banded writer gives the same bits as compositing each tile on its
    /// own and copying it out pixel by pixel, for partial tiles, several
    /// tasks per tile row and one or two threads.
    #[test]
    fn banded_write_matches_per_tile_reference() {
        let (w, h) = (150usize, 37usize);
        let k = Intrinsics::new(90.0, 90.0, 74.5, 18.0, w, h).unwrap();
        let mut m = GaussianMap::new(ScaleKind::Isotropic, 3);
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut rnd = || rng.random::<f32>();
        for _ in 0..400 {
            let z = 1.0 + 2.0 * rnd();
            let (x, y) = ((rnd() - 0.5) * 1.8 * z, (rnd() - 0.5) * 0.5 * z);
            let sem = [rnd(), -rnd(), 2.0 * rnd()];
            let col = [rnd(), rnd(), rnd()];
            m.push(
                [x, y, z],
                &[-3.5 + rnd()],
                [1.0, 0.0, 0.0, 0.0],
                2.0 * rnd(),
                col,
                &sem,
                0,
            )
            .unwrap();
        }
        let run = |n: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap();
            pool.install(|| render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap())
        };
        let (out, saved) = run(2);
        let (out1, saved1) = run(1);
        let bins = &saved.bins;
        assert!(bins.tiles_x > TASK_TILES && h % TILE != 0);
        let l = &saved.layout;
        let imgs = [
            (l.color, &out.color, &out1.color),
            (l.depth, &out.depth, &out1.depth),
            (l.depth2, &out.depth2, &out1.depth2),
            (l.silhouette, &out.silhouette, &out1.silhouette),
            (l.semantics, &out.semantics, &out1.semantics),
        ];
        let mut blends = 0;
        let mut to = TileOut::default();
        for t in 0..bins.tiles_x * bins.tiles_y {
            let (ox, oy) = ((t % bins.tiles_x) * TILE, (t / bins.tiles_x) * TILE);
            let (a, b) = (bins.tile_offsets[t], bins.tile_offsets[t + 1]);
            let inst = &bins.inst_splat[a..b];
            let inp = TileIn {
                records: &saved.records,
                inst,
                feats: &saved.feats,
                nfp: saved.nfp,
                ox,
                oy,
                width: w,
                height: h,
            };
            forward_tile::run(&inp, &mut to);
            blends += to.blends;
            for p in 0..TILE * TILE {
                let (x, y) = (ox + p % TILE, oy + p / TILE);
                if x >= w || y >= h {
                    continue;
                }
                let q = y * w + x;
                assert_eq!(saved.final_t[q].to_bits(), to.t[p].to_bits());
                assert_eq!(saved.last[q], to.last[p]);
                for (off, img, img1) in imgs {
                    let (Some(o), Some(img), Some(img1)) = (off, img, img1) else {
                        panic!("every image was requested");
                    };
                    for c in 0..img.channels {
                        let v = to.acc[p * saved.nfp + o + c].to_bits();
                        assert_eq!(img.get(c, x, y).to_bits(), v, "tile {t} pixel {p}");
                        assert_eq!(img1.get(c, x, y).to_bits(), v);
                    }
                }
            }
        }
        assert_eq!(saved.blends, blends);
        assert_eq!(saved1.blends, blends);
        assert!(blends > 1000);
        assert_eq!(saved.last, saved1.last);
    }

    /// The buffers a recycled `Saved`, output and gradients hand to the
    /// rasterizer's next render (ids, bins, last contributor, window lists,
    /// float buffers) never show in its results: a render after one of a
    /// bigger scene and image, and after one of a smaller, give the same
    /// bits, backward included.
    #[test]
    fn recycled_index_buffers_never_leak_into_results() {
        use crate::render::{GradRequest, ImageGrads, Rasterizer};
        use rand::{Rng, SeedableRng};
        let scene = |w: usize, h: usize, n: usize, seed: u64| {
            let k = Intrinsics::new(
                0.8 * w as f32,
                0.8 * w as f32,
                w as f32 / 2.0,
                h as f32 / 2.0,
                w,
                h,
            )
            .unwrap();
            let mut m = GaussianMap::new(ScaleKind::Isotropic, 2);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut rnd = || rng.random::<f32>();
            for _ in 0..n {
                let z = 1.0 + 3.0 * rnd();
                let (x, y) = ((rnd() - 0.5) * z, (rnd() - 0.5) * 0.8 * z);
                let (col, sem) = ([rnd(), rnd(), rnd()], [rnd(), -rnd()]);
                m.push(
                    [x, y, z],
                    &[-4.0 + rnd()],
                    [1.0, 0.0, 0.0, 0.0],
                    2.0 * rnd() - 1.0,
                    col,
                    &sem,
                    0,
                )
                .unwrap();
            }
            (m, k)
        };
        let (big, kb) = scene(200, 150, 6000, 1);
        let (small, ks) = scene(40, 30, 50, 2);
        let (m, k) = scene(120, 90, 1500, 3);
        let want = GradRequest {
            params: true,
            pose: true,
        };
        let run = |r: &mut Rasterizer| {
            let (out, saved) = r
                .render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL)
                .unwrap();
            let g = ImageGrads {
                color: out.color.clone(),
                semantics: out.semantics.clone(),
                depth: out.depth.clone(),
                ..Default::default()
            };
            let gr = r
                .render_backward(&m, &k, &Pose::IDENTITY, &saved, &g, want)
                .unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let p = gr.params.as_ref().unwrap();
            let result = (
                [&out.color, &out.depth, &out.semantics].map(|i| bits(&i.as_ref().unwrap().data)),
                [
                    bits(&p.means),
                    bits(&p.colors),
                    bits(&p.semantics),
                    bits(&saved.final_t),
                ],
                saved.last.clone(),
                gr.pose.unwrap().map(f64::to_bits),
            );
            r.recycle(saved);
            r.recycle(out);
            r.recycle(g);
            r.recycle(gr);
            result
        };
        let mut rast = Rasterizer::default();
        let mut results = Vec::new();
        for (other, ko) in [(&big, &kb), (&small, &ks), (&big, &kb)] {
            // The other scene's buffers go back to the rasterizer.
            let (o, s) = (rast.render(other, ko, &Pose::IDENTITY, &RenderRequest::ALL)).unwrap();
            rast.recycle(s);
            rast.recycle(o);
            results.push(run(&mut rast));
        }
        // And a fresh rasterizer gives the same bits.
        results.push(run(&mut Rasterizer::default()));
        assert!(results[0].2.iter().any(|&l| l > 0), "nothing blended");
        assert!(results.windows(2).all(|r| r[0] == r[1]));
    }

    /// Buffers recycled into the rasterizer's pool (here: NaN-filled ones of every
    /// size a render and backward ask for) never show in the results: each
    /// is fully overwritten or zero-filled. Sizes are above the pool's
    /// minimum so they really are recycled.
    #[test]
    fn recycled_buffers_never_leak_into_results() {
        use crate::render::{GradRequest, ImageGrads, Rasterizer};
        let (w, h) = (320usize, 240usize);
        let k = Intrinsics::new(250.0, 250.0, 159.5, 119.5, w, h).unwrap();
        let mut m = GaussianMap::new(ScaleKind::Isotropic, 3);
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut rnd = || rng.random::<f32>();
        // 70k Gaussians: even the one-float-per-Gaussian groups are pooled.
        for i in 0..70_000 {
            // Every 50th behind the camera (culled: its gradients are zeros).
            let z = if i % 50 == 7 { -1.0 } else { 1.0 + 3.0 * rnd() };
            let (x, y) = ((rnd() - 0.5) * 1.3 * z, (rnd() - 0.5) * z);
            m.push(
                [x, y, z],
                &[-5.0 + rnd()],
                [1.0, 0.0, 0.0, 0.0],
                2.0 * rnd() - 1.0,
                [rnd(), rnd(), rnd()],
                &[rnd(), -rnd(), rnd()],
                0,
            )
            .unwrap();
        }
        let want = GradRequest {
            params: true,
            pose: true,
        };
        let run = |r: &mut Rasterizer| {
            let (out, saved) = r
                .render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL)
                .unwrap();
            let up = |o: &Option<crate::img::Image>| {
                o.as_ref().map(|im| {
                    let mut g = im.clone();
                    for (i, v) in g.data.iter_mut().enumerate() {
                        *v = ((i % 11) as f32 - 5.0) * 0.02;
                    }
                    g
                })
            };
            let g = ImageGrads {
                color: up(&out.color),
                depth: up(&out.depth),
                depth2: up(&out.depth2),
                silhouette: up(&out.silhouette),
                semantics: up(&out.semantics),
            };
            let gr = r
                .render_backward(&m, &k, &Pose::IDENTITY, &saved, &g, want)
                .unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let imgs = [
                &out.color,
                &out.depth,
                &out.depth2,
                &out.silhouette,
                &out.semantics,
            ];
            let mut all: Vec<Vec<u32>> = imgs
                .iter()
                .map(|i| bits(&i.as_ref().unwrap().data))
                .collect();
            all.push(bits(&saved.final_t));
            // And with only the colour gradient given: the other feature
            // groups must come out as zeros.
            let g_col = ImageGrads {
                color: g.color.clone(),
                ..Default::default()
            };
            let gr_col = r
                .render_backward(&m, &k, &Pose::IDENTITY, &saved, &g_col, want)
                .unwrap();
            for p in [gr.params.as_ref().unwrap(), gr_col.params.as_ref().unwrap()] {
                for v in [
                    &p.means,
                    &p.log_scales,
                    &p.quats,
                    &p.opacity_logits,
                    &p.colors,
                    &p.semantics,
                ] {
                    all.push(bits(v));
                }
            }
            let sizes = [saved.records.len(), saved.feats.len()];
            (all, gr.pose.unwrap().map(f64::to_bits), sizes)
        };
        let mut rast = Rasterizer::default();
        let (first, pose, [nrec, nfeat]) = run(&mut rast);
        let mut sizes: Vec<usize> = first.iter().map(|v| v.len()).collect();
        sizes.extend([nrec, nfeat]);
        assert!(sizes.iter().all(|&n| n >= 1 << 16), "{sizes:?}");
        assert!(first[0].iter().any(|&b| b != 0), "nothing rendered");
        for _ in 0..2 {
            for &n in &sizes {
                rast.recycle(Image {
                    width: n,
                    height: 1,
                    channels: 1,
                    data: vec![f32::NAN; n],
                });
            }
            let (again, pose2, _) = run(&mut rast);
            assert_eq!(first, again);
            assert_eq!(pose, pose2);
        }
    }
}
