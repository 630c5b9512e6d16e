//! Rasterizer benchmarks (issue #2 item 9): forward and forward + backward
//! (parameter gradients) on (a) 320×240 with ~50k and (b) 640×480 with ~200k
//! isotropic Gaussians seeded, like SLAM does, from a synthetic room-like
//! RGB-D frame, each with C = 0 and C = 16 (and a small case, 80×60 with
//! ~3k, that lavapipe runs in reasonable time).
//!
//! Run: `cargo bench --bench raster`. Before the criterion groups it prints,
//! per configuration, blends per second and the per-stage time breakdown.
//! With `--features wgpu` the same cases also run on the `wgpu` backend
//! (group `raster_wgpu`, after its host–device traffic per iteration);
//! `RASTER_BENCH_BACKEND=cpu|wgpu` picks one.

use criterion::{Criterion, criterion_group, criterion_main};
use std::time::Duration;
use vcs_slam::img::Image;
use vcs_slam::map::gaussians::SeedOptions;
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::{Backend, GradRequest, ImageGrads, Rasterizer, RenderOutput, RenderRequest};
use vcs_slam::{Intrinsics, Pose};

/// Depth (along the optical axis) and colour of an analytic room seen from
/// the origin: floor, ceiling, four walls and two boxes.
fn room_frame(k: &Intrinsics) -> (Image, Image) {
    let (w, h) = (k.width, k.height);
    let mut depth = Image::zeros(w, h, 1);
    let mut color = Image::zeros(w, h, 3);
    // Axis-aligned boxes (min, max) in camera coordinates (y down).
    let boxes = [
        ([-0.9, 0.5, 2.2], [-0.1, 1.2, 3.0]),
        ([0.4, 0.2, 3.0], [1.3, 1.2, 3.6]),
    ];
    for v in 0..h {
        for u in 0..w {
            let d = [
                (u as f64 - k.cx as f64) / k.fx as f64,
                (v as f64 - k.cy as f64) / k.fy as f64,
                1.0,
            ];
            // Room: x in [-2, 2], y in [-1.3, 1.2], z in (-, 4.5]; t = z since d.z = 1.
            let mut best = (f64::INFINITY, 0usize);
            let planes = [(0, -2.0), (0, 2.0), (1, -1.3), (1, 1.2), (2, 4.5)];
            for (s, &(axis, off)) in planes.iter().enumerate() {
                let t = off / d[axis];
                if t > 0.0 && t < best.0 {
                    best = (t, s);
                }
            }
            for (b, (lo, hi)) in boxes.iter().enumerate() {
                let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
                for a in 0..3 {
                    let (p, q) = (lo[a] / d[a], hi[a] / d[a]);
                    t0 = t0.max(p.min(q));
                    t1 = t1.min(p.max(q));
                }
                if t0 <= t1 && t0 > 0.0 && t0 < best.0 {
                    best = (t0, 5 + b);
                }
            }
            let (z, s) = best;
            depth.set(0, u, v, z as f32);
            let p = [d[0] * z, d[1] * z, z];
            let check = (((p[0] * 4.0).floor() + (p[1] * 4.0).floor() + (p[2] * 4.0).floor())
                as i64
                & 1) as f32;
            let base = [
                [0.8, 0.3, 0.3],
                [0.3, 0.8, 0.3],
                [0.7, 0.7, 0.7],
                [0.5, 0.4, 0.3],
                [0.3, 0.3, 0.8],
                [0.9, 0.8, 0.2],
                [0.2, 0.7, 0.8],
            ][s];
            for (c, &b) in base.iter().enumerate() {
                color.set(c, u, v, b * (0.7 + 0.3 * check));
            }
        }
    }
    (color, depth)
}

/// A map seeded from the room frame (one Gaussian per pixel), thinned evenly
/// to `count` Gaussians.
fn room_map(w: usize, h: usize, count: usize, c: usize) -> (GaussianMap, Intrinsics) {
    let f = 0.8 * w as f32;
    let k = Intrinsics::new(f, f, (w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0, w, h).unwrap();
    let (color, depth) = room_frame(&k);
    let mut m = GaussianMap::new(ScaleKind::Isotropic, c);
    m.seed_from_rgbd(
        &color,
        &depth,
        None,
        &k,
        &Pose::IDENTITY,
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    let total = m.len();
    let keep: Vec<bool> = (0..total)
        .map(|i| (i + 1) * count / total > i * count / total)
        .collect();
    m.retain(&keep);
    // Give the semantic logits some values (speed does not depend on them).
    for (i, v) in m.semantics.iter_mut().enumerate() {
        *v = ((i * 7) % 11) as f32 * 0.1;
    }
    (m, k)
}

fn upstream(out: &RenderOutput) -> ImageGrads {
    let fill = |o: &Option<Image>| {
        o.as_ref().map(|im| {
            let mut g = im.clone();
            for (i, v) in g.data.iter_mut().enumerate() {
                *v = ((i % 13) as f32 - 6.0) * 0.01;
            }
            g
        })
    };
    ImageGrads {
        color: fill(&out.color),
        depth: fill(&out.depth),
        depth2: fill(&out.depth2),
        silhouette: fill(&out.silhouette),
        semantics: fill(&out.semantics),
    }
}

const PARAMS: GradRequest = GradRequest {
    params: true,
    pose: false,
};

struct Case {
    name: String,
    map: GaussianMap,
    k: Intrinsics,
    req: RenderRequest,
}

/// `RASTER_BENCH_ONLY=<substring>` restricts the cases (for profiling).
fn cases() -> Vec<Case> {
    let only = std::env::var("RASTER_BENCH_ONLY").unwrap_or_default();
    let mut v = Vec::new();
    for (tag, w, h, n) in [
        // Small enough for lavapipe (the `wgpu` backend on the CPU).
        ("s_80x60_3k", 80, 60, 3_000),
        ("a_320x240_50k", 320, 240, 50_000),
        ("b_640x480_200k", 640, 480, 200_000),
    ] {
        for c in [0usize, 16] {
            if !format!("{tag}_C{c}").contains(&only) {
                continue;
            }
            let (map, k) = room_map(w, h, n, c);
            let req = RenderRequest {
                semantics: c > 0,
                ..RenderRequest::ALL
            };
            v.push(Case {
                name: format!("{tag}_C{c}"),
                map,
                k,
                req,
            });
        }
    }
    v
}

/// CPU seconds used by this process so far (user + system, Linux
/// `/proc/self/stat`; 0 elsewhere). On a shared machine wall time includes
/// waiting for a core, CPU time does not.
fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let Some(rest) = s.rsplit(')').next() else {
        return 0.0;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // Fields 14 and 15 of the full line (utime, stime) are 11 and 12 here.
    (tick(11) + tick(12)) / 100.0
}

/// Minor page faults of this process so far (Linux `/proc/self/stat`; 0
/// elsewhere): fresh multi-MB buffers cost about 1.5 µs per 4 KiB page here.
fn minor_faults() -> u64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0;
    };
    let Some(rest) = s.rsplit(')').next() else {
        return 0;
    };
    // Field 10 of the full line (minflt) is 7 here.
    rest.split_whitespace()
        .nth(7)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Median-of-N stage breakdown (`RASTER_BENCH_REPS`, default 5), printed
/// once per case, with the fastest run's stages next to it.
fn breakdown(rast: &mut Rasterizer, cs: &[Case]) {
    let reps: usize = std::env::var("RASTER_BENCH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5)
        .max(1);
    for cs in cs {
        let mut rows = Vec::new();
        let cpu0 = cpu_seconds();
        let wall0 = std::time::Instant::now();
        for _ in 0..reps {
            // Page faults of this run's render + backward (the first run's
            // include the one-off growth of the reused buffers).
            let f0 = minor_faults();
            let mut faults = 0;
            let t = std::time::Instant::now();
            let (out, saved) = rast
                .render(&cs.map, &cs.k, &Pose::IDENTITY, &cs.req)
                .unwrap();
            let fwd = t.elapsed().as_secs_f64();
            faults += minor_faults() - f0;
            let g = upstream(&out);
            let f0 = minor_faults();
            let t = std::time::Instant::now();
            let (gr, bt) = rast
                .render_backward_timed(&cs.map, &cs.k, &Pose::IDENTITY, &saved, &g, PARAMS)
                .unwrap();
            let bwd = t.elapsed().as_secs_f64();
            faults += minor_faults() - f0;
            let ft = saved.timings();
            rows.push((
                fwd,
                bwd,
                ft,
                bt,
                saved.blends(),
                saved.instances(),
                saved.visible(),
                faults,
            ));
            // As a render loop does: everything back for the next run.
            rast.recycle(saved);
            rast.recycle(out);
            rast.recycle(g);
            rast.recycle(gr);
        }
        let cpu = (cpu_seconds() - cpu0) / reps as f64;
        let wall = wall0.elapsed().as_secs_f64() / reps as f64;
        rows.sort_by(|a, b| (a.0 + a.1).partial_cmp(&(b.0 + b.1)).unwrap());
        let (f0, b0, ft0, bt0, ..) = rows[0];
        eprintln!(
            "{} fastest of {reps}: forward {:.1} ms (project {:.1}, bin+pack {:.1}, raster {:.1}) | \
             backward {:.1} ms (tiles {:.1}, reduce+project {:.1}) | total {:.1} ms",
            cs.name,
            f0 * 1e3,
            ft0.project * 1e3,
            ft0.bin * 1e3,
            ft0.raster * 1e3,
            b0 * 1e3,
            bt0.raster * 1e3,
            bt0.project * 1e3,
            (f0 + b0) * 1e3
        );
        let (fwd, bwd, ft, bt, blends, inst, vis, faults) = rows[reps / 2];
        eprintln!(
            "{}: {} Gaussians, {vis} visible, {inst} tile instances, {blends} blends | forward {:.1} ms \
             (project {:.1}, bin+pack {:.1}, raster {:.1}) = {:.0} M blends/s | backward {:.1} ms \
             (tiles {:.1}, reduce+project {:.1}) | total {:.1} ms | mean per fwd+bwd: wall {:.1} ms, \
             CPU {:.1} ms | {faults} page faults in the median fwd+bwd",
            cs.name,
            cs.map.len(),
            fwd * 1e3,
            ft.project * 1e3,
            ft.bin * 1e3,
            ft.raster * 1e3,
            blends as f64 / fwd / 1e6,
            bwd * 1e3,
            bt.raster * 1e3,
            bt.project * 1e3,
            (fwd + bwd) * 1e3,
            wall * 1e3,
            cpu * 1e3
        );
    }
}

/// `RASTER_BENCH_BACKEND=cpu|wgpu` runs one backend only (default: every
/// backend this build has).
fn wanted(b: Backend) -> bool {
    std::env::var("RASTER_BENCH_BACKEND").map_or(true, |v| v == b.name())
}

fn bench(c: &mut Criterion) {
    if !wanted(Backend::Cpu) {
        return;
    }
    let cs = cases();
    // One rasterizer, as a render loop holds, each iteration handing back
    // what it got (the steady state of a SLAM loop).
    let mut rast = Rasterizer::default();
    breakdown(&mut rast, &cs);
    group(c, "raster", &mut rast, &cs);
}

/// The same cases on the `wgpu` backend (`--features wgpu`), and its
/// host–device traffic per forward + backward.
#[cfg(feature = "wgpu")]
fn bench_wgpu(c: &mut Criterion) {
    if !wanted(Backend::Wgpu) {
        return;
    }
    let cs = cases();
    let mut rast = Rasterizer::new(Backend::Wgpu).expect("the wgpu bench needs an adapter");
    println!("wgpu device: {}", rast.device_name().unwrap_or_default());
    for cs in &cs {
        let before = rast.transfers();
        let t = std::time::Instant::now();
        let (out, saved) = rast
            .render(&cs.map, &cs.k, &Pose::IDENTITY, &cs.req)
            .unwrap();
        let up = upstream(&out);
        let g = rast
            .render_backward(&cs.map, &cs.k, &Pose::IDENTITY, &saved, &up, PARAMS)
            .unwrap();
        let wall = t.elapsed().as_secs_f64();
        let x = rast.transfers();
        println!(
            "{} (wgpu): fwd+bwd {:.1} ms; up {:.2} MB in {:.1} ms, down {:.2} MB in {:.1} ms \
             (download time includes the kernels)",
            cs.name,
            wall * 1e3,
            (x.upload_bytes - before.upload_bytes) as f64 / 1e6,
            (x.upload_s - before.upload_s) * 1e3,
            (x.download_bytes - before.download_bytes) as f64 / 1e6,
            (x.download_s - before.download_s) * 1e3,
        );
        rast.recycle(saved);
        rast.recycle(out);
        rast.recycle(g);
    }
    group(c, "raster_wgpu", &mut rast, &cs);
}

fn group(c: &mut Criterion, name: &str, rast: &mut Rasterizer, cs: &[Case]) {
    let mut g = c.benchmark_group(name);
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for cs in cs {
        g.bench_function(format!("forward/{}", cs.name), |b| {
            b.iter(|| {
                let (out, saved) = rast
                    .render(&cs.map, &cs.k, &Pose::IDENTITY, &cs.req)
                    .unwrap();
                rast.recycle(saved);
                rast.recycle(out);
            })
        });
        let out = rast
            .render_images(&cs.map, &cs.k, &Pose::IDENTITY, &cs.req)
            .unwrap();
        let up = upstream(&out);
        g.bench_function(format!("forward_backward/{}", cs.name), |b| {
            b.iter(|| {
                let (out, saved) = rast
                    .render(&cs.map, &cs.k, &Pose::IDENTITY, &cs.req)
                    .unwrap();
                let gr =
                    (rast.render_backward(&cs.map, &cs.k, &Pose::IDENTITY, &saved, &up, PARAMS))
                        .unwrap();
                rast.recycle(saved);
                rast.recycle(out);
                rast.recycle(gr);
            })
        });
    }
    g.finish();
}

#[cfg(feature = "wgpu")]
criterion_group!(benches, bench, bench_wgpu);
#[cfg(not(feature = "wgpu"))]
criterion_group!(benches, bench);
criterion_main!(benches);
