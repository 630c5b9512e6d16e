//! Invariants of the rasterizer (issue #2 item 6), determinism across thread
//! counts (item 5) and input validation.

use crate::raster_support;

use glam::{DQuat, DVec3};
use raster_support::*;
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::{
    GradRequest, Gradients, ImageGrads, RenderOutput, RenderRequest, render, render_backward,
};
use vcs_slam::{Image, Intrinsics, Pose};

fn cam() -> Intrinsics {
    Intrinsics::new(50.0, 52.0, 31.5, 23.5, 64, 48).unwrap()
}

fn planar(o: &RenderOutput, c: usize) -> Vec<f64> {
    fast_planar(o, c, 64 * 48)
}

fn full(map: &GaussianMap, k: &Intrinsics, pose: &Pose, seed: u64) -> (RenderOutput, Gradients) {
    let rm = RefMap::from_map(map);
    let (_, ig) = random_upstream(&rm, k, Upstream::ALL, seed);
    let (out, saved) = render(map, k, pose, &RenderRequest::ALL).unwrap();
    let g = render_backward(map, k, pose, &saved, &ig, BOTH).unwrap();
    (out, g)
}

#[test]
fn empty_map_renders_zeros() {
    let k = cam();
    let m = GaussianMap::new(ScaleKind::Isotropic, 4);
    let (out, g) = full(&m, &k, &Pose::IDENTITY, 1);
    assert!(planar(&out, 4).iter().all(|&v| v == 0.0));
    assert_eq!(out.semantics.as_ref().unwrap().channels, 4);
    assert_eq!(g.pose, Some([0.0; 6]));
    assert!(g.params.unwrap().means.is_empty());
}

#[test]
fn culled_gaussians_change_nothing_and_equal_removal() {
    let k = cam();
    let pose = Pose::exp(&[0.1, 0.0, -0.05, 0.02, 0.05, -0.03]);
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        let base = random_scene(30, 3, kind, &k, &pose, 3);
        let mut with = base.clone();
        let wc = pose.inverse();
        let d = kind.dim();
        // Behind the camera, in front of the near plane, far off to the side.
        for xc in [
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(0.01, 0.0, 0.005),
            DVec3::new(50.0, 0.0, 2.0),
            DVec3::new(0.0, -80.0, 3.0),
        ] {
            let w = wc.transform_point(xc).as_vec3().to_array();
            with.push(
                w,
                &[-2.0; 3][..d],
                [1.0, 0.0, 0.0, 0.0],
                3.0,
                [1.0; 3],
                &[9.0; 3],
                0,
            )
            .unwrap();
        }
        let (a, ga) = full(&base, &k, &pose, 4);
        let (b, gb) = full(&with, &k, &pose, 4);
        assert_eq!(planar(&a, 3), planar(&b, 3), "images must be bit-identical");
        assert_eq!(ga.pose, gb.pose);
        let (pa, pb) = (ga.params.unwrap(), gb.params.unwrap());
        assert_eq!(pa.means[..], pb.means[..pa.means.len()]);
        assert_eq!(pa.colors[..], pb.colors[..pa.colors.len()]);
        assert!(pb.means[pa.means.len()..].iter().all(|&v| v == 0.0));
        // Moving one visible Gaussian far off-screen equals removing it.
        let mut moved = base.clone();
        let far = wc.transform_point(DVec3::new(100.0, 0.0, 2.0)).as_vec3();
        moved.means[0..3].copy_from_slice(&far.to_array());
        let mut removed = base.clone();
        let mut keep = vec![true; base.len()];
        keep[0] = false;
        removed.retain(&keep);
        let (a, ga) = full(&moved, &k, &pose, 5);
        let (b, gb) = full(&removed, &k, &pose, 5);
        assert_eq!(planar(&a, 3), planar(&b, 3));
        assert_eq!(ga.pose, gb.pose);
        assert_eq!(ga.params.unwrap().means[3..], gb.params.unwrap().means[..]);
    }
}

#[test]
fn single_gaussian_closed_form() {
    // Isotropic Gaussian on the optical axis, centre exactly on pixel (31, 23):
    // Σ2 = (f s / z)² I + 0.3 I, value o·exp(-d²/(2 Σ2)) times each feature.
    let k = Intrinsics::new(50.0, 50.0, 31.0, 23.0, 64, 48).unwrap();
    let (z, s, logit) = (2.0f32, 0.08f32, 0.4f32);
    let mut m = GaussianMap::new(ScaleKind::Isotropic, 2);
    m.push(
        [0.0, 0.0, z],
        &[s.ln()],
        [1.0, 0.0, 0.0, 0.0],
        logit,
        [0.2, 0.4, 0.8],
        &[1.5, -0.5],
        0,
    )
    .unwrap();
    let (out, _) = render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap();
    let o = 1.0 / (1.0 + (-logit as f64).exp());
    let var = (50.0 * s as f64 / z as f64).powi(2) + 0.3;
    for (dx, dy) in [(0usize, 0usize), (1, 0), (0, 2), (3, 1)] {
        let alpha = o * (-((dx * dx + dy * dy) as f64) / (2.0 * var)).exp();
        let (x, y) = (31 + dx, 23 + dy);
        let close = |img: &Option<Image>, c: usize, want: f64| {
            let v = img.as_ref().unwrap().get(c, x, y) as f64;
            assert!((v - want).abs() < 1e-6, "({dx},{dy}) ch {c}: {v} vs {want}");
        };
        close(&out.silhouette, 0, alpha);
        close(&out.color, 2, alpha * 0.8);
        close(&out.depth, 0, alpha * z as f64);
        close(&out.depth2, 0, alpha * (z * z) as f64);
        close(&out.semantics, 0, alpha * 1.5);
        close(&out.semantics, 1, alpha * -0.5);
    }
}

#[test]
fn moved_camera_equals_inverse_transformed_scene() {
    let k = cam();
    let p = Pose::exp(&[0.3, -0.2, 0.4, 0.3, -0.5, 0.2]);
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        let m = random_scene(40, 2, kind, &k, &p, 8);
        // Scene transformed into the camera frame: x ← P x, q ← q_P ⊗ q.
        let mut t = m.clone();
        for i in 0..m.len() {
            let x = p.transform_point(DVec3::from_array(m.mean(i).map(|v| v as f64)));
            t.means[3 * i..3 * i + 3].copy_from_slice(&x.as_vec3().to_array());
            let q = &m.quats[4 * i..4 * i + 4];
            let q = DQuat::from_xyzw(q[1] as f64, q[2] as f64, q[3] as f64, q[0] as f64);
            let r = p.rotation * q;
            t.quats[4 * i..4 * i + 4]
                .copy_from_slice(&[r.w as f32, r.x as f32, r.y as f32, r.z as f32]);
        }
        let (a, _) = render(&m, &k, &p, &RenderRequest::ALL).unwrap();
        let (b, _) = render(&t, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap();
        compare_images(&planar(&a, 2), &planar(&b, 2), 64 * 48, 1e-4, 3).unwrap();
    }
}

#[test]
fn bit_identical_for_1_2_4_threads_and_repeated_runs() {
    let k = Intrinsics::new(120.0, 120.0, 79.5, 59.5, 160, 120).unwrap();
    let pose = Pose::exp(&[0.02, 0.01, 0.0, 0.01, -0.02, 0.0]);
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        let m = random_scene(3000, 5, kind, &k, &pose, 21);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| full(&m, &k, &pose, 77))
        };
        let (a, ga) = run(1);
        for threads in [2, 4, 4, 1] {
            let (b, gb) = run(threads);
            let n = k.num_pixels();
            assert_eq!(
                fast_planar(&a, 5, n),
                fast_planar(&b, 5, n),
                "{threads} threads: image bits"
            );
            assert_eq!(ga.pose, gb.pose, "{threads} threads: pose gradient bits");
            assert_eq!(
                ga.params, gb.params,
                "{threads} threads: parameter gradient bits"
            );
        }
    }
}

#[test]
fn tracking_request_and_pose_only() {
    let k = cam();
    let m = random_scene(20, 100, ScaleKind::Isotropic, &k, &Pose::IDENTITY, 2);
    let (out, saved) = render(&m, &k, &Pose::IDENTITY, &RenderRequest::TRACKING).unwrap();
    assert!(out.semantics.is_none() && out.depth2.is_none());
    let rm = RefMap::from_map(&m);
    let (_, mut ig) = random_upstream(&rm, &k, Upstream::ALL, 3);
    ig.semantics = None;
    ig.depth2 = None;
    let want = GradRequest {
        params: false,
        pose: true,
    };
    let g = render_backward(&m, &k, &Pose::IDENTITY, &saved, &ig, want).unwrap();
    assert!(g.params.is_none() && g.pose.is_some());
    // Same pose gradient as with every channel rendered.
    let (_, s2) = render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap();
    let g2 = render_backward(&m, &k, &Pose::IDENTITY, &s2, &ig, want).unwrap();
    for j in 0..6 {
        let (a, b) = (g.pose.unwrap()[j], g2.pose.unwrap()[j]);
        assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} vs {b}");
    }
}

#[test]
fn invalid_inputs_are_errors() {
    let k = cam();
    let m = random_scene(5, 2, ScaleKind::Isotropic, &k, &Pose::IDENTITY, 2);
    let req = RenderRequest::ALL;
    let mut bad = m.clone();
    bad.colors[4] = f32::NAN;
    assert!(render(&bad, &k, &Pose::IDENTITY, &req).is_err());
    let mut bad = m.clone();
    bad.log_scales.push(0.0);
    assert!(render(&bad, &k, &Pose::IDENTITY, &req).is_err());
    let mut bk = k;
    bk.fx = -1.0;
    assert!(render(&m, &bk, &Pose::IDENTITY, &req).is_err());
    let mut bp = Pose::IDENTITY;
    bp.translation.x = f64::INFINITY;
    assert!(render(&m, &k, &bp, &req).is_err());
    let (_, saved) = render(&m, &k, &Pose::IDENTITY, &RenderRequest::TRACKING).unwrap();
    let want = BOTH;
    let wrong = ImageGrads {
        color: Some(Image::zeros(10, 10, 3)),
        ..Default::default()
    };
    assert!(render_backward(&m, &k, &Pose::IDENTITY, &saved, &wrong, want).is_err());
    let not_rendered = ImageGrads {
        semantics: Some(Image::zeros(64, 48, 2)),
        ..Default::default()
    };
    let e = render_backward(&m, &k, &Pose::IDENTITY, &saved, &not_rendered, want).unwrap_err();
    assert!(e.to_string().contains("not rendered"), "{e}");
    let mut nan = Image::zeros(64, 48, 1);
    nan.data[7] = f32::NAN;
    let nan = ImageGrads {
        depth: Some(nan),
        ..Default::default()
    };
    assert!(render_backward(&m, &k, &Pose::IDENTITY, &saved, &nan, want).is_err());
    let other = Pose::exp(&[0.1, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(render_backward(&m, &k, &other, &saved, &ImageGrads::default(), want).is_err());
}

/// `render` finds a non-finite colour or semantic logit wherever it is (a
/// visible or a culled Gaussian, a rendered group or one the request leaves
/// out) and reports it as `GaussianMap::validate` does; `render_backward`,
/// which reads only the map's geometry, rejects bad geometry and gives the
/// same gradients whatever the colours and logits now hold.
#[test]
fn non_finite_values_are_found_where_they_are_read() {
    let k = cam();
    let mut m = random_scene(30, 3, ScaleKind::Isotropic, &k, &Pose::IDENTITY, 7);
    // Gaussian 0 behind the camera (culled), the others as drawn.
    m.means[2] = -1.0;
    let (_, saved) = render(&m, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap();
    let visible = saved.visible();
    assert!(visible > 5 && visible < 30, "{visible} visible");
    let reqs = [RenderRequest::ALL, RenderRequest::TRACKING];
    for (group, idx) in [
        ("colors", 0),
        ("colors", 3 * 5 + 1),
        ("semantics", 0),
        ("semantics", 3 * 9 + 2),
    ] {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut b = m.clone();
            match group {
                "colors" => b.colors[idx] = bad,
                _ => b.semantics[idx] = bad,
            }
            let want = b.validate().unwrap_err().to_string();
            assert!(want.contains(group), "{want}");
            for req in &reqs {
                let got = render(&b, &k, &Pose::IDENTITY, req)
                    .unwrap_err()
                    .to_string();
                assert_eq!(got, want, "{group}[{idx}] = {bad}");
            }
        }
    }
    // Backward: the colours and logits come from `saved`.
    let rm = RefMap::from_map(&m);
    let (_, ig) = random_upstream(&rm, &k, Upstream::ALL, 3);
    let g0 = render_backward(&m, &k, &Pose::IDENTITY, &saved, &ig, BOTH).unwrap();
    let mut b = m.clone();
    b.colors[3 * 5] = f32::NAN;
    b.semantics[3 * 9] = f32::INFINITY;
    let g1 = render_backward(&b, &k, &Pose::IDENTITY, &saved, &ig, BOTH).unwrap();
    assert_eq!(g0.pose, g1.pose);
    assert_eq!(g0.params, g1.params);
    // Geometry: found by `render` (before projecting) and by the backward
    // (as the reduction reads it), for a culled and a visible Gaussian, with
    // parameter and with pose-only gradients.
    type Set = fn(&mut GaussianMap, usize);
    let sets: [(&str, Set); 5] = [
        ("means", |b, i| b.means[3 * i + 1] = f32::NAN),
        ("log_scales", |b, i| b.log_scales[i] = f32::INFINITY),
        ("quats", |b, i| b.quats[4 * i] = f32::NAN),
        ("opacity_logits", |b, i| {
            b.opacity_logits[i] = f32::NEG_INFINITY
        }),
        ("zero quaternion", |b, i| {
            b.quats[4 * i..4 * i + 4].fill(0.0)
        }),
    ];
    let pose_only = GradRequest {
        params: false,
        pose: true,
    };
    for (group, set) in sets {
        for i in [0, 5, 29] {
            let mut b = m.clone();
            set(&mut b, i);
            let want = b.validate().unwrap_err().to_string();
            assert!(want.contains(group), "{want}");
            let e = render(&b, &k, &Pose::IDENTITY, &RenderRequest::ALL).unwrap_err();
            assert_eq!(e.to_string(), want);
            for req in [BOTH, pose_only, GradRequest::default()] {
                let e = render_backward(&b, &k, &Pose::IDENTITY, &saved, &ig, req).unwrap_err();
                assert_eq!(e.to_string(), want, "{group} at {i}");
            }
        }
    }
}
