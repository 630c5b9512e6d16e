//! Analytic gradients of the fast f32 rasterizer against central finite
//! differences of the f64 reference (tests/raster_support), with the
//! reference's per-pixel skip/stop/clamp decisions frozen at the base point:
//! that is exactly the piecewise-smooth function the backward differentiates
//! (docs/CONVENTIONS.md §3), so no finite difference straddles a cutoff.

use crate::raster_support;

use proptest::prelude::*;
use raster_support::*;
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::{RenderRequest, render, render_backward};
use vcs_slam::{Intrinsics, Pose};

const EPS: f64 = 1e-6;
const RTOL: f64 = 1e-4;
const ATOL: f64 = 1e-5;

fn cam(w: usize, h: usize) -> Intrinsics {
    Intrinsics::new(
        0.9 * w as f32,
        0.9 * w as f32,
        (w as f32 - 1.0) / 2.0 + 0.3,
        (h as f32 - 1.0) / 2.0 - 0.2,
        w,
        h,
    )
    .unwrap()
}

fn test_pose() -> Pose {
    Pose::exp(&[0.05, -0.03, 0.1, 0.04, -0.06, 0.02])
}

/// Forward vs reference, then every gradient vs finite differences.
fn check_scene(
    map: &GaussianMap,
    k: &Intrinsics,
    pose: &Pose,
    up: Upstream,
    seed: u64,
    which: Option<&[usize]>,
) -> Result<(), String> {
    let rm = RefMap::from_map(map);
    let n = k.width * k.height;
    let (ref_img, dec) = ref_render(&rm, k, pose, None);
    if which.is_none() {
        // Hand-made scenes must exercise the clamp.
        assert!(dec.pixels.iter().flatten().any(|d| d.1), "no clamped pixel");
    }
    let (all, _) = render(map, k, pose, &RenderRequest::ALL).map_err(|e| e.to_string())?;
    compare_images(
        &fast_planar(&all, map.num_classes, n),
        &ref_img,
        n,
        1e-4,
        n / 500 + 1,
    )?;

    let (g, ig) = random_upstream(&rm, k, up, seed);
    let (_, saved) = render(map, k, pose, &up.request()).map_err(|e| e.to_string())?;
    let grads = render_backward(map, k, pose, &saved, &ig, BOTH).map_err(|e| e.to_string())?;
    let analytic = grads_groups(grads.params.as_ref().unwrap());
    let fd = fd_params(&rm, k, pose, &dec, &g, which, EPS);
    for gi in 0..6 {
        check_close(GROUPS[gi], &analytic[gi], &fd[gi], RTOL, ATOL)?;
    }
    let fdp = fd_pose(&rm, k, pose, &dec, &g, EPS);
    let fdp: Vec<Option<f64>> = fdp.iter().map(|&v| Some(v)).collect();
    check_close("pose", &grads.pose.unwrap(), &fdp, RTOL, ATOL)?;
    Ok(())
}

/// A small hand-made scene: overlapping Gaussians at different depths, one
/// above the 0.99 clamp, one partly off the left edge, one near the guard band.
fn hand_scene(kind: ScaleKind, c: usize) -> GaussianMap {
    let mut m = GaussianMap::new(kind, c);
    let d = kind.dim();
    let specs: [([f32; 3], f32, f32); 7] = [
        ([0.0, 0.0, 2.0], -3.6, 1.0),
        ([0.1, 0.05, 2.5], -3.3, 6.0),
        ([-0.15, -0.05, 1.5], -3.9, 0.0),
        ([0.2, -0.1, 3.0], -3.0, 2.0),
        ([-0.75, 0.0, 2.0], -3.2, 1.5),
        ([0.05, 0.12, 1.8], -4.2, -1.0),
        // Beyond the guard band (x/z = 0.86 > 0.72) but big enough to reach in.
        ([1.9, 0.2, 2.2], -1.2, 1.0),
    ];
    for (i, (mu, ls, op)) in specs.iter().enumerate() {
        let sc: Vec<f32> = (0..d)
            .map(|j| ls + 0.25 * j as f32 - 0.1 * (i % 3) as f32)
            .collect();
        let q = [1.0, 0.2 * i as f32, -0.3, 0.1 * (i as f32 - 3.0)];
        let col = [0.2 + 0.1 * i as f32, 0.8 - 0.1 * i as f32, 0.5];
        let sem: Vec<f32> = (0..c).map(|j| (i as f32 - j as f32) * 0.3).collect();
        m.push(*mu, &sc, q, *op, col, &sem, 0).unwrap();
    }
    // Large and nearly opaque behind the others: several pixels hit the 0.99 clamp.
    let sem: Vec<f32> = (0..c).map(|j| 0.5 - 0.2 * j as f32).collect();
    m.push(
        [0.05, 0.02, 2.8],
        &[-0.9, -0.8, -1.0][..d],
        [0.9, 0.1, 0.3, -0.2],
        8.0,
        [0.3, 0.6, 0.9],
        &sem,
        0,
    )
    .unwrap();
    m
}

#[test]
fn hand_scene_all_gradients() {
    let k = cam(40, 30);
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        for c in [0, 5] {
            for pose in [Pose::IDENTITY, test_pose()] {
                let m = hand_scene(kind, c);
                // The guard-band Gaussian (index 6) must contribute.
                let (_, dec) = ref_render(&RefMap::from_map(&m), &k, &pose, None);
                assert!(dec.pixels.iter().flatten().any(|d| d.0 == 6));
                check_scene(&m, &k, &pose, Upstream::ALL, 7, None)
                    .unwrap_or_else(|e| panic!("{kind:?} C={c}: {e}"));
            }
        }
    }
}

#[test]
fn each_output_channel_as_upstream() {
    let k = cam(40, 30);
    let none = Upstream {
        color: false,
        depth: false,
        depth2: false,
        silhouette: false,
        semantics: false,
    };
    let ups = [
        Upstream {
            color: true,
            ..none
        },
        Upstream {
            depth: true,
            ..none
        },
        Upstream {
            depth2: true,
            ..none
        },
        Upstream {
            silhouette: true,
            ..none
        },
        Upstream {
            semantics: true,
            ..none
        },
        Upstream {
            color: true,
            depth: true,
            silhouette: true,
            ..none
        },
    ];
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        let m = hand_scene(kind, 5);
        for (j, up) in ups.iter().enumerate() {
            check_scene(&m, &k, &test_pose(), *up, 11 + j as u64, None)
                .unwrap_or_else(|e| panic!("{kind:?} upstream {up:?}: {e}"));
        }
    }
}

#[test]
fn random_scene_dense_overlap() {
    // Many overlapping Gaussians so that pixels saturate (T < 1e-4 stops).
    let k = cam(32, 24);
    let pose = test_pose();
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        let m = random_scene(50, 3, kind, &k, &pose, 99);
        let rm = RefMap::from_map(&m);
        let (_, dec) = ref_render(&rm, &k, &pose, None);
        assert!(dec.pixels.iter().any(|p| p.len() > 5));
        check_scene(&m, &k, &pose, Upstream::ALL, 5, None).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]
    #[test]
    fn random_scenes_match_finite_differences(
        n in 1usize..50,
        seed in 0u64..1_000_000,
        aniso in any::<bool>(),
        c in prop_oneof![Just(0usize), Just(5usize)],
        w in 8usize..64,
        h in 8usize..48,
        xi in prop::array::uniform6(-0.2f64..0.2),
    ) {
        let kind = if aniso { ScaleKind::Anisotropic } else { ScaleKind::Isotropic };
        let k = cam(w, h);
        let pose = Pose::exp(&xi);
        let m = random_scene(n, c, kind, &k, &pose, seed);
        // Finite differences on a subset of Gaussians keep the run short.
        let which: Vec<usize> = (0..n).step_by(n.div_ceil(8)).collect();
        check_scene(&m, &k, &pose, Upstream::ALL, seed ^ 0x5eed, Some(&which))
            .map_err(TestCaseError::fail)?;
    }
}
