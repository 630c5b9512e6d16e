//! The `wgpu` backend against the CPU oracle (issue #18), on small scenes
//! (64×48, a few hundred Gaussians: lavapipe runs the kernels on the CPU).
//!
//! Tolerances (docs/RENDERING.md, "The wgpu backend"): every image within
//! 1e-4 of its value range (max abs), blend counts within 0.1 % (threshold
//! flips of single pixels), every gradient group and the pose within a
//! relative L2 error of 1e-3; repeated GPU runs bit-identical.
//!
//! There is no silent skip: without an adapter every test here fails
//! (`cargo test --features wgpu` asks for the backend).
#![cfg(feature = "wgpu")]

use crate::raster_support;

use glam::DVec3;
use raster_support::{BOTH, RefMap, Upstream, grads_groups, random_scene, random_upstream};
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::{
    Backend, Gradients, ImageGrads, Rasterizer, RenderOutput, RenderRequest, Saved,
};
use vcs_slam::{Image, Intrinsics, Pose};

/// Relative tolerance on images (of each output's value range).
const IMAGE_TOL: f64 = 1e-4;
/// Relative L2 tolerance on each gradient group and the pose.
const GRAD_TOL: f64 = 1e-3;
/// Share of an image's values that may be threshold flips, and their
/// largest difference (of the value range).
const FLIP_SHARE: f64 = 1e-4;
const FLIP_TOL: f64 = 1e-2;

fn gpu() -> Rasterizer {
    match Rasterizer::new(Backend::Wgpu) {
        Ok(r) => r,
        Err(e) => panic!(
            "the wgpu tests need an adapter (Mesa lavapipe: apt-get install \
             mesa-vulkan-drivers): {e}"
        ),
    }
}

fn cam() -> Intrinsics {
    Intrinsics::new(50.0, 52.0, 31.5, 23.5, 64, 48).unwrap()
}

type Run = (RenderOutput, Saved, Gradients);

fn run(
    rast: &mut Rasterizer,
    m: &GaussianMap,
    k: &Intrinsics,
    pose: &Pose,
    ig: &ImageGrads,
) -> Run {
    let (out, saved) = rast.render(m, k, pose, &RenderRequest::ALL).unwrap();
    let g = rast.render_backward(m, k, pose, &saved, ig, BOTH).unwrap();
    (out, saved, g)
}

fn images(o: &RenderOutput) -> [(&'static str, &Option<Image>); 5] {
    [
        ("colour", &o.color),
        ("depth", &o.depth),
        ("depth2", &o.depth2),
        ("silhouette", &o.silhouette),
        ("semantics", &o.semantics),
    ]
}

/// Worst differences of one comparison: per image (max abs / range), per
/// gradient group and pose (relative L2), blend counts.
#[derive(Debug, Default)]
struct Worst {
    /// Largest difference of each image outside the threshold flips.
    image: [f64; 5],
    grad: [f64; 7],
    /// Values past the image tolerance (threshold flips).
    flips: usize,
}

fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    if den == 0.0 {
        num.sqrt().abs()
    } else {
        (num / den).sqrt()
    }
}

/// Compares a GPU run with the CPU run of the same inputs; panics past
/// the tolerances, returns the worst differences.
fn compare(name: &str, gpu: &Run, cpu: &Run) -> Worst {
    let mut w = Worst::default();
    for (i, ((what, a), (_, b))) in images(&gpu.0).into_iter().zip(images(&cpu.0)).enumerate() {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        assert_eq!(
            (a.width, a.height, a.channels),
            (b.width, b.height, b.channels)
        );
        if b.data.is_empty() {
            continue;
        }
        let (lo, hi) = b
            .data
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        let range = f64::from(hi - lo).max(1.0);
        let d = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| f64::from((x - y).abs()))
            .fold(0.0, f64::max);
        // Values past the tolerance must be threshold flips: a rounding
        // difference flipping one pixel's α ≥ 1/255 or T < 1e-4 test moves
        // it by at most about two such splats' weight (≤ 1e-2 of the
        // range), and only a handful of values may be affected.
        let flips: Vec<f64> = (a.data.iter().zip(&b.data))
            .map(|(x, y)| f64::from((x - y).abs()))
            .filter(|&e| e > IMAGE_TOL * range)
            .collect();
        let allowed = ((FLIP_SHARE * b.data.len() as f64).ceil() as usize).max(2);
        assert!(
            flips.len() <= allowed && d <= FLIP_TOL * range,
            "{name}: {what}: {} values differ by more than {IMAGE_TOL} of the range (at most \
             {allowed} threshold flips allowed), worst {d:e} (range {range})",
            flips.len()
        );
        let inner = (a.data.iter().zip(&b.data))
            .map(|(x, y)| f64::from((x - y).abs()))
            .filter(|&e| e <= IMAGE_TOL * range)
            .fold(0.0, f64::max);
        w.image[i] = inner / range;
        w.flips += flips.len();
    }
    let (bg, bc) = (gpu.1.blends(), cpu.1.blends());
    assert!(
        bg.abs_diff(bc) as f64 <= 1e-3 * bc as f64,
        "{name}: blends {bg} vs {bc}"
    );
    // A pixel box may shift by one column where px ± radius lands within
    // rounding of a pixel centre, moving a splat into or out of a border
    // tile.
    let (ia, ib) = (gpu.1.instances() as f64, cpu.1.instances() as f64);
    assert!(
        (ia - ib).abs() <= 1e-4 * ib,
        "{name}: instances {ia} vs {ib}"
    );
    let ga = grads_groups(gpu.2.params.as_ref().unwrap());
    let gb = grads_groups(cpu.2.params.as_ref().unwrap());
    for (j, (a, b)) in ga.iter().zip(&gb).enumerate() {
        w.grad[j] = rel_l2(a, b);
        assert!(
            w.grad[j] <= GRAD_TOL,
            "{name}: gradient group {j} relative L2 {:e}",
            w.grad[j]
        );
    }
    let (pa, pb) = (gpu.2.pose.unwrap(), cpu.2.pose.unwrap());
    w.grad[6] = rel_l2(&pa, &pb);
    assert!(
        w.grad[6] <= GRAD_TOL,
        "{name}: pose relative L2 {:e}",
        w.grad[6]
    );
    eprintln!(
        "{name}: blends gpu {bg} cpu {bc}; image max|Δ|/range {:?}, {} flips; grad rel L2 {:?}",
        w.image.map(|v| format!("{v:.1e}")),
        w.flips,
        w.grad.map(|v| format!("{v:.1e}"))
    );
    w
}

/// Gaussians the projection must cull or treat specially: behind the
/// camera, in front of and right at the near plane, and off-screen in the
/// guard band (projected, binned to no tile or a border tile).
fn add_edge_cases(m: &mut GaussianMap, k: &Intrinsics, pose: &Pose) {
    let wc = pose.inverse();
    let d = m.scale_kind.dim();
    let c = m.num_classes;
    let sem: Vec<f32> = (0..c).map(|i| 0.3 * i as f32 - 1.0).collect();
    let fx = f64::from(k.fx);
    for (xc, ls) in [
        (DVec3::new(0.0, 0.0, -1.0), -2.0),
        (DVec3::new(0.01, 0.0, 0.005), -3.0),
        (DVec3::new(0.0, 0.01, 0.0101), -5.0),
        (DVec3::new(0.0, 0.0, 0.2), -4.0),
        // Just outside the left and bottom image edges (guard band).
        (DVec3::new(-40.0 / fx * 2.0, 0.0, 2.0), -2.5),
        (DVec3::new(0.0, 30.0 / fx * 2.0, 2.0), -2.5),
        (DVec3::new(50.0, 0.0, 2.0), -2.0),
    ] {
        let w = wc.transform_point(xc).as_vec3().to_array();
        m.push(
            w,
            &[ls; 3][..d],
            [1.0, 0.0, 0.0, 0.0],
            1.0,
            [0.5, 0.2, 0.9],
            &sem,
            0,
        )
        .unwrap();
    }
}

/// A stack of opaque splats over the image centre: T falls below 1e-4 and
/// the stop rule ends the pixels' lists (and the 0.99 clamp is hit).
fn add_stack(m: &mut GaussianMap, pose: &Pose) {
    let wc = pose.inverse();
    let d = m.scale_kind.dim();
    let c = m.num_classes;
    for i in 0..12 {
        let z = 1.0 + 0.05 * i as f64;
        let w = wc
            .transform_point(DVec3::new(0.01 * i as f64, -0.005 * i as f64, z))
            .as_vec3()
            .to_array();
        let sem: Vec<f32> = (0..c).map(|j| ((i + j) % 3) as f32 - 1.0).collect();
        let col = [0.1 * (i % 5) as f32, 0.5, 1.0 - 0.07 * i as f32];
        m.push(w, &[-2.3; 3][..d], [1.0, 0.0, 0.0, 0.0], 7.0, col, &sem, 0)
            .unwrap();
    }
}

fn scene(kind: ScaleKind, c: usize, seed: u64, k: &Intrinsics, pose: &Pose) -> GaussianMap {
    let mut m = random_scene(300, c, kind, k, pose, seed);
    add_edge_cases(&mut m, k, pose);
    add_stack(&mut m, pose);
    m
}

/// Iso and aniso, C = 0 / 5 / 16, with the edge cases and a stop-rule
/// stack: every output, blend count, gradient group and the pose against
/// the CPU; then the same GPU rasterizer again, bit for bit.
#[test]
fn matches_cpu_and_repeats_bit_identically() {
    let k = cam();
    let pose = Pose::exp(&[0.05, -0.02, 0.03, 0.02, -0.04, 0.01]);
    let mut g = gpu();
    let mut cpu = Rasterizer::default();
    let mut worst = Worst::default();
    let mut seed = 10;
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        for c in [0, 5, 16] {
            seed += 1;
            let m = scene(kind, c, seed, &k, &pose);
            let (_, ig) = random_upstream(&RefMap::from_map(&m), &k, Upstream::ALL, seed);
            let a = run(&mut g, &m, &k, &pose, &ig);
            let b = run(&mut cpu, &m, &k, &pose, &ig);
            let name = format!("{kind:?} C={c}");
            let w = compare(&name, &a, &b);
            for i in 0..5 {
                worst.image[i] = worst.image[i].max(w.image[i]);
            }
            for i in 0..7 {
                worst.grad[i] = worst.grad[i].max(w.grad[i]);
            }
            // Stop rule reached somewhere: some pixel's T is at its floor.
            assert!(
                b.1.final_transmittance().iter().any(|&t| t < 1e-2),
                "{name}"
            );
            // Repeated: the same bits.
            let again = run(&mut g, &m, &k, &pose, &ig);
            assert_same_bits(&name, &a, &again);
        }
    }
    eprintln!(
        "worst: image max|Δ|/range [colour, depth, depth2, silhouette, semantics] {:?}; \
         grad rel L2 [means, log_scales, quats, opacity, colours, semantics, pose] {:?}",
        worst.image.map(|v| format!("{v:.2e}")),
        worst.grad.map(|v| format!("{v:.2e}"))
    );
}

fn assert_same_bits(name: &str, a: &Run, b: &Run) {
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for ((what, x), (_, y)) in images(&a.0).into_iter().zip(images(&b.0)) {
        assert_eq!(
            bits(&x.as_ref().unwrap().data),
            bits(&y.as_ref().unwrap().data),
            "{name}: {what} not bit-identical on repeat"
        );
    }
    assert_eq!(a.1.blends(), b.1.blends());
    let (ga, gb) = (a.2.params.as_ref().unwrap(), b.2.params.as_ref().unwrap());
    for (x, y) in [
        (&ga.means, &gb.means),
        (&ga.log_scales, &gb.log_scales),
        (&ga.quats, &gb.quats),
        (&ga.opacity_logits, &gb.opacity_logits),
        (&ga.colors, &gb.colors),
        (&ga.semantics, &gb.semantics),
    ] {
        assert_eq!(
            bits(x),
            bits(y),
            "{name}: gradients not bit-identical on repeat"
        );
    }
    let pb = |p: [f64; 6]| p.map(f64::to_bits);
    assert_eq!(
        pb(a.2.pose.unwrap()),
        pb(b.2.pose.unwrap()),
        "{name}: pose gradient"
    );
}

/// C = 101 semantic channels (more than any fixed per-thread array would
/// hold), a partial upstream (semantics only) and a backward after another
/// render replaced the device buffers.
#[test]
fn many_classes_partial_upstream_and_stale_device_buffers() {
    let k = cam();
    let pose = Pose::IDENTITY;
    let m = scene(ScaleKind::Anisotropic, 101, 99, &k, &pose);
    let other = scene(ScaleKind::Anisotropic, 101, 98, &k, &pose);
    let up = Upstream {
        color: false,
        depth: false,
        depth2: false,
        silhouette: true,
        semantics: true,
    };
    let (_, ig) = random_upstream(&RefMap::from_map(&m), &k, up, 5);
    let mut g = gpu();
    let mut cpu = Rasterizer::default();
    let req = RenderRequest::ALL;
    let (out, saved) = g.render(&m, &k, &pose, &req).unwrap();
    // Another render in between: its buffers replace this one's.
    let _ = g.render(&other, &k, &pose, &req).unwrap();
    let gg = g.render_backward(&m, &k, &pose, &saved, &ig, BOTH).unwrap();
    let b = run(&mut cpu, &m, &k, &pose, &ig);
    compare("aniso C=101", &(out, saved, gg), &b);
}

/// A render from one backend is refused by the other's backward (with an
/// error naming both), and an empty map renders zeros on the GPU.
#[test]
fn saved_state_is_tied_to_its_backend_and_empty_map_works() {
    let k = cam();
    let m = scene(ScaleKind::Isotropic, 2, 3, &k, &Pose::IDENTITY);
    let mut g = gpu();
    let mut cpu = Rasterizer::default();
    let (_, ig) = random_upstream(&RefMap::from_map(&m), &k, Upstream::ALL, 1);
    let (_, saved) = cpu
        .render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL)
        .unwrap();
    let e = g
        .render_backward(&m, &k, &Pose::IDENTITY, &saved, &ig, BOTH)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cpu") && e.contains("wgpu"), "{e}");
    let empty = GaussianMap::new(ScaleKind::Isotropic, 3);
    let (out, s) = g
        .render(&empty, &k, &Pose::IDENTITY, &RenderRequest::ALL)
        .unwrap();
    assert!(out.color.unwrap().data.iter().all(|&v| v == 0.0));
    assert!(s.final_transmittance().iter().all(|&t| t == 1.0));
    assert!(g.device_name().is_some());
}

/// A SLAM-seeded room frame: the map the system seeds from frame 0 of the
/// synthetic test sequence (one Gaussian per valid pixel, semantic logits
/// from the labels), rendered from frame 1's pose with the loss-like
/// upstream of a tracking step, against the CPU.
#[test]
fn slam_seeded_room_frame_matches_cpu() {
    use slam_common::{CLASSES, frame, intrinsics, trajectory};
    use vcs_slam::map::gaussians::SeedOptions;
    let k = intrinsics(64, 48);
    let f0 = frame(0, &k, &trajectory(0));
    let mut m = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    m.seed_from_rgbd(
        &f0.color,
        &f0.depth,
        f0.labels.as_ref(),
        &k,
        &trajectory(0).inverse(),
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    assert!(m.len() > 2000, "{}", m.len());
    let pose = trajectory(1).inverse();
    let (_, ig) = random_upstream(&RefMap::from_map(&m), &k, Upstream::ALL, 4);
    let a = run(&mut gpu(), &m, &k, &pose, &ig);
    let b = run(&mut Rasterizer::default(), &m, &k, &pose, &ig);
    compare("seeded room frame", &a, &b);
}

/// A map and image large enough that every sort, scan and dispatch runs
/// over many workgroups (20k Gaussians, 160×120, ~100k tile instances,
/// depth ties broken by index): images, blends and gradients against the
/// CPU.
#[test]
fn large_scene_matches_cpu() {
    let k = Intrinsics::new(120.0, 125.0, 79.5, 59.5, 160, 120).unwrap();
    let pose = Pose::exp(&[0.02, 0.01, -0.03, 0.01, 0.02, -0.01]);
    let mut m = random_scene(20_000, 3, ScaleKind::Anisotropic, &k, &pose, 41);
    // Exact depth ties: copies of the first Gaussians at the same depth.
    for i in 0..500 {
        let mean = m.mean(i);
        let ls: [f32; 3] = m.log_scales[3 * i..3 * i + 3].try_into().unwrap();
        m.push(
            mean,
            &ls,
            [1.0, 0.0, 0.0, 0.0],
            0.5,
            [0.2, 0.4, 0.6],
            &[0.0, 1.0, -1.0],
            0,
        )
        .unwrap();
    }
    add_edge_cases(&mut m, &k, &pose);
    add_stack(&mut m, &pose);
    let (_, ig) = random_upstream(&RefMap::from_map(&m), &k, Upstream::ALL, 8);
    let a = run(&mut gpu(), &m, &k, &pose, &ig);
    let b = run(&mut Rasterizer::default(), &m, &k, &pose, &ig);
    assert!(b.1.instances() > 50_000, "{}", b.1.instances());
    assert_eq!(a.1.visible(), b.1.visible());
    compare("large aniso C=3", &a, &b);
}

/// The map stays on the device: a second render of the same map uploads
/// no map data, an edit uploads only the chunks it touched, growth uploads
/// it all; every render equals a fresh rasterizer's, bit for bit.
#[test]
fn map_stays_on_the_device_and_edits_are_uploaded() {
    let k = cam();
    let pose = Pose::IDENTITY;
    let mut m = scene(ScaleKind::Isotropic, 4, 21, &k, &pose);
    let map_bytes = 4
        * (m.means.len()
            + m.log_scales.len()
            + m.quats.len()
            + m.opacity_logits.len()
            + m.colors.len()
            + m.semantics.len()) as u64;
    let (_, ig) = random_upstream(&RefMap::from_map(&m), &k, Upstream::ALL, 2);
    let mut g = gpu();
    let fresh = |m: &GaussianMap| run(&mut gpu(), m, &k, &pose, &ig);
    let up = |g: &Rasterizer| g.transfers().upload_bytes;
    let first = run(&mut g, &m, &k, &pose, &ig);
    let u0 = up(&g);
    assert!(u0 >= map_bytes, "{u0} < {map_bytes}");
    // Same map: only parameters and the upstream images move.
    let again = run(&mut g, &m, &k, &pose, &ig);
    let ig_bytes: u64 = [
        &ig.color,
        &ig.depth,
        &ig.depth2,
        &ig.silhouette,
        &ig.semantics,
    ]
    .iter()
    .filter_map(|i| i.as_ref())
    .map(|i| 4 * i.data.len() as u64)
    .sum();
    let d1 = up(&g) - u0;
    assert!(d1 < ig_bytes + 4096, "re-render uploaded {d1} bytes");
    assert_same_bits("re-render", &first, &again);
    // One colour edited: one chunk (≤ 16 KiB) of map data.
    m.colors[7] = 0.123;
    let edited = run(&mut g, &m, &k, &pose, &ig);
    let d2 = up(&g) - u0 - d1;
    assert!(d2 < ig_bytes + 4096 + 16384, "an edit uploaded {d2} bytes");
    assert_same_bits("edited", &edited, &fresh(&m));
    // Growth: a new packing, everything again.
    m.push(
        [0.0, 0.0, 2.0],
        &[-3.0],
        [1.0, 0.0, 0.0, 0.0],
        1.0,
        [0.9; 3],
        &[0.5; 4],
        0,
    )
    .unwrap();
    let u3 = up(&g);
    let grown = run(&mut g, &m, &k, &pose, &ig);
    assert!(up(&g) - u3 >= map_bytes);
    assert_same_bits("grown", &grown, &fresh(&m));
}

/// The device optimiser: three mapping-like steps with the Adam step on
/// the device equal, to rounding, three steps of the host `MapAdam` on the
/// same device's gradients; editing the host map while steps are pending is
/// an error; `pull_map` brings the result back and the CPU backend refuses.
#[test]
fn device_adam_matches_host_adam_on_the_same_gradients() {
    use vcs_slam::optim::{AdamSettings, DeviceAdam, MapAdam, MapLearningRates};
    let k = cam();
    let pose = Pose::exp(&[0.01, 0.02, -0.01, 0.0, 0.01, 0.0]);
    let m0 = scene(ScaleKind::Anisotropic, 5, 31, &k, &pose);
    let (_, ig) = random_upstream(&RefMap::from_map(&m0), &k, Upstream::ALL, 9);
    let lrs = MapLearningRates::default();
    let settings = AdamSettings::default();
    let req = RenderRequest::ALL;
    let want = vcs_slam::render::GradRequest {
        params: true,
        pose: false,
    };
    // Host optimiser on the GPU's gradients.
    let mut host = m0.clone();
    let mut g = gpu();
    let mut opt = MapAdam::new(&host, &lrs, settings);
    for _ in 0..3 {
        let (_, saved) = g.render(&host, &k, &pose, &req).unwrap();
        let gr = g
            .render_backward(&host, &k, &pose, &saved, &ig, want)
            .unwrap();
        opt.step(&mut host, gr.params.as_ref().unwrap()).unwrap();
    }
    // Device optimiser.
    let mut dev = m0.clone();
    let mut g = gpu();
    let mut adam = DeviceAdam::new(&lrs, settings);
    for i in 0..3 {
        let (_, saved) = g.render(&dev, &k, &pose, &req).unwrap();
        g.backward_adam_step(&dev, &k, &pose, &saved, &ig, &mut adam)
            .unwrap();
        if i == 1 {
            let mut edited = dev.clone();
            edited.colors[0] += 0.5;
            let e = g.render(&edited, &k, &pose, &req).unwrap_err().to_string();
            assert!(e.contains("pull_map"), "{e}");
        }
    }
    assert_eq!(adam.steps(), 3);
    assert_eq!(dev.means, m0.means, "the host map waits for pull_map");
    g.pull_map(&mut dev).unwrap();
    let groups = |m: &GaussianMap| {
        [
            m.means.clone(),
            m.log_scales.clone(),
            m.quats.clone(),
            m.opacity_logits.clone(),
            m.colors.clone(),
            m.semantics.clone(),
        ]
    };
    let lr = [
        lrs.means,
        lrs.log_scales,
        lrs.quats,
        lrs.opacity_logits,
        lrs.colors,
        lrs.semantics,
    ];
    let mut moved = 0;
    for (j, ((a, b), o)) in groups(&dev)
        .iter()
        .zip(groups(&host))
        .zip(groups(&m0))
        .enumerate()
    {
        let d = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        moved += a.iter().zip(&o).filter(|(x, y)| x != y).count();
        // A step moves a parameter by at most ~3 lr; the two optimisers
        // differ by the device's rounding of √ and ÷ only.
        assert!(f64::from(d) <= 1e-4 * lr[j], "group {j}: max |Δ| {d:e}");
    }
    assert!(moved > 1000, "{moved}");
    // Rendering after the pull equals a fresh render.
    let (a, _) = g.render(&dev, &k, &pose, &req).unwrap();
    let (b, _) = gpu().render(&dev, &k, &pose, &req).unwrap();
    assert_eq!(a.color.unwrap().data, b.color.unwrap().data);
    let mut cpu = Rasterizer::default();
    let (_, saved) = cpu.render(&dev, &k, &pose, &req).unwrap();
    let e = cpu
        .backward_adam_step(&dev, &k, &pose, &saved, &ig, &mut adam)
        .unwrap_err()
        .to_string();
    assert!(e.contains("MapAdam"), "{e}");
}

#[path = "../slam/slam_common.rs"]
mod slam_common;

/// A short SLAM run (seeding, tracking, densification, mapping with
/// semantics, pruning) on the synthetic test sequence, against the CPU
/// run. The gradients differ in their last bits only (the tests above), but
/// the loop amplifies any difference (Adam normalises steps, densification
/// thresholds flip), so the bound is relative to the loop's own
/// sensitivity: CPU runs on input depths changed by about one f32 ulp
/// (×(1 ± 2⁻²²)). The `wgpu` run may drift from the CPU run by at most
/// twice the larger of those runs' drifts plus 1 mm / 0.05°. (Small:
/// lavapipe is slow.)
#[test]
fn short_slam_run_matches_cpu_within_the_loops_own_sensitivity() {
    use slam_common::{CLASSES, frame, intrinsics, trajectory};
    use vcs_slam::slam::{SlamConfig, System};
    let intr = intrinsics(32, 24);
    let run = |backend: &str, perturb: f32| {
        let cfg = SlamConfig::resolve(
            None,
            None,
            &[
                "tracking.iterations=6".into(),
                "mapping.iterations=4".into(),
                "mapping.every=2".into(),
                "mapping.keyframe_every=2".into(),
                "seed=7".into(),
                format!("render.backend={backend}"),
            ],
        )
        .unwrap();
        assert_eq!(cfg.render.backend.name(), backend);
        let mut sys = System::new(cfg, intr, CLASSES).unwrap();
        for i in 0..5 {
            let mut f = frame(i, &intr, &trajectory(i));
            for v in &mut f.depth.data {
                *v *= 1.0 + perturb;
            }
            sys.process(&f).unwrap();
        }
        let x = sys.rasterizer().transfers();
        (sys.trajectory_cw().to_vec(), sys.map().len(), x)
    };
    let drift = |a: &[Pose], b: &[Pose]| {
        assert_eq!(a.len(), b.len());
        let (mut dt, mut dr) = (0.0f64, 0.0f64);
        for (a, b) in a.iter().zip(b) {
            let (ca, cb) = (
                a.inverse().transform_point(DVec3::ZERO),
                b.inverse().transform_point(DVec3::ZERO),
            );
            dt = dt.max((ca - cb).length());
            let (za, zb) = (
                a.inverse().transform_point(DVec3::Z) - ca,
                b.inverse().transform_point(DVec3::Z) - cb,
            );
            dr = dr.max(za.angle_between(zb).to_degrees());
        }
        (dt, dr)
    };
    let (tg, ng, x) = run("wgpu", 0.0);
    let (tc, nc, _) = run("cpu", 0.0);
    // The loop's sensitivity from the depths scaled up and down by one ulp
    // (one sample of a chaotic loop's spread underestimates it).
    let (mut pt, mut pr) = (0.0f64, 0.0f64);
    let mut np = Vec::new();
    for perturb in [2f32.powi(-22), -(2f32.powi(-22))] {
        let (tp, n, _) = run("cpu", perturb);
        let (t, r) = drift(&tp, &tc);
        (pt, pr) = (pt.max(t), pr.max(r));
        np.push(n);
    }
    let (gt, gr) = drift(&tg, &tc);
    eprintln!(
        "SLAM 5 frames 32x24: wgpu vs cpu max |Δcentre| {gt:.2e} m, max Δaxis {gr:.2e}°, \
         maps {ng} / {nc}; perturbed cpu vs cpu (largest of ±1 ulp) {pt:.2e} m, {pr:.2e}°, \
         maps {np:?}; transfers {x:?}"
    );
    assert!(
        gt <= 2.0 * pt + 1e-3 && gr <= 2.0 * pr + 0.05,
        "{gt} m, {gr}°"
    );
    assert!(x.upload_bytes > 0 && x.download_bytes > 0);
}
