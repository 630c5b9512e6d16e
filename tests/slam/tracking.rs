//! Tracking recovers a known pose perturbation against a fixed map.

use crate::slam_common;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use slam_common::*;
use vcs_slam::geom::Pose;
use vcs_slam::map::gaussians::SeedOptions;
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::{Rasterizer, RenderRequest, render};
use vcs_slam::slam::config::{MappingConfig, TrackOptimizer, TrackingConfig};
use vcs_slam::slam::keyframes::Keyframe;
use vcs_slam::slam::mapper::map_round;
use vcs_slam::slam::tracker::{TrackResult, track};

fn err(a: &Pose, b: &Pose) -> (f64, f64) {
    let d = a.inverse().compose(b);
    (d.translation.length(), d.rotation_angle())
}

/// Tracks, from identity, the map's own rendering at the true pose
/// `gt_cw` (so the test measures the tracker alone; map quality is the
/// end-to-end test's business). Returns the result and its translation and
/// rotation errors.
fn track_from_identity(
    map: &GaussianMap,
    intr: &vcs_slam::geom::Intrinsics,
    gt_cw: &Pose,
    cfg: &TrackingConfig,
) -> (TrackResult, f64, f64) {
    let (obs, _) = render(map, intr, gt_cw, &RenderRequest::TRACKING).unwrap();
    let (color, depth) = (obs.color.unwrap(), obs.depth.unwrap());
    let mut rast = Rasterizer::default();
    let tr = track(
        &mut rast,
        map,
        intr,
        &color,
        &depth,
        &Pose::IDENTITY,
        cfg,
        None,
    )
    .unwrap();
    let (t, r) = err(&tr.pose_cw, gt_cw);
    (tr, t, r)
}

/// A map fitted to frame 0 of the box room (60 mapping iterations).
fn fitted_map(intr: &vcs_slam::geom::Intrinsics) -> GaussianMap {
    let intr = *intr;
    let f0 = frame(0, &intr, &Pose::IDENTITY);
    let mut map = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    map.seed_from_rgbd(
        &f0.color,
        &f0.depth,
        f0.labels.as_ref(),
        &intr,
        &Pose::IDENTITY,
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    // Fit the map to frame 0 first, as the system does.
    let kf = Keyframe {
        index: 0,
        pose_cw: Pose::IDENTITY,
        color: f0.color.clone(),
        depth: f0.depth.clone(),
        labels: f0.labels.clone(),
    };
    let mcfg = MappingConfig {
        iterations: 60,
        ..Default::default()
    };
    let st = map_round(
        &mut Rasterizer::default(),
        &mut map,
        &intr,
        &[&kf],
        &mcfg,
        &Default::default(),
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    assert!(st.last.total < st.first.total, "{st:?}");
    map
}

#[test]
fn tracking_recovers_a_perturbation() {
    let intr = intrinsics(80, 60);
    let map = fitted_map(&intr);
    // The camera truly moved by 2 cm and ~1°; tracking starts at identity.
    let gt_wc = Pose::exp(&[0.015, -0.01, 0.008, 0.01, -0.012, 0.004]);
    let gt_cw = gt_wc.inverse();
    let (t0, r0) = err(&Pose::IDENTITY, &gt_cw);
    let cfg = TrackingConfig {
        iterations: 100,
        optimizer: TrackOptimizer::Adam,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let (tr, t1, r1) = track_from_identity(&map, &intr, &gt_cw, &cfg);
    let dt = start.elapsed().as_secs_f64();
    eprintln!(
        "init err {:.4} m {:.4} rad -> {:.5} m {:.5} rad; loss {} -> {} ({} px) in {dt:.2}s",
        t0, r0, t1, r1, tr.initial_loss, tr.loss, tr.pixels
    );
    assert!(tr.loss < tr.initial_loss);
    assert!(t1 < 0.05 * t0 && t1 < 1e-3, "translation error {t1}");
    assert!(r1 < 0.05 * r0 && r1 < 1e-3, "rotation error {r1}");
}

/// The Gauss–Newton tracker recovers a larger motion (4 cm, ~2.5°) from
/// identity to sub-millimetre accuracy in far fewer renders than Adam's
/// budget, and stops by itself (converged), not at its cap.
#[test]
fn gauss_newton_tracking_recovers_a_large_motion() {
    let intr = intrinsics(80, 60);
    let map = fitted_map(&intr);
    let gt_wc = Pose::exp(&[0.03, -0.02, 0.015, 0.025, -0.03, 0.01]);
    let gt_cw = gt_wc.inverse();
    let (t0, r0) = err(&Pose::IDENTITY, &gt_cw);
    assert!(t0 > 0.035 && r0 > 0.04, "{t0} {r0}");
    let cfg = TrackingConfig {
        iterations: 40,
        optimizer: TrackOptimizer::GaussNewton,
        ..Default::default()
    };
    let (tr, t1, r1) = track_from_identity(&map, &intr, &gt_cw, &cfg);
    eprintln!(
        "GN: {t0:.4} m {r0:.4} rad -> {t1:.6} m {r1:.6} rad in {} renders; loss {} -> {}",
        tr.iterations, tr.initial_loss, tr.loss
    );
    assert!(tr.loss < tr.initial_loss);
    assert!(t1 < 1e-3 && r1 < 1e-3, "error {t1} m {r1} rad");
    assert!(tr.iterations < 25, "{} renders", tr.iterations);
    assert_eq!(tr.times.backward, 0.0, "no backward pass");
}

/// `gn_rejections` stops the Gauss–Newton tracker after that many rejected
/// steps in a row: each allowed rejection costs at most one more render at
/// the end, and stopping at the first one keeps the sub-millimetre result
/// (near the optimum a rejected step is rarely followed by a better one).
#[test]
fn gauss_newton_stops_after_the_allowed_rejections() {
    let intr = intrinsics(80, 60);
    let map = fitted_map(&intr);
    let gt_cw = Pose::exp(&[0.02, -0.015, 0.01, 0.015, -0.02, 0.01]).inverse();
    let runs: Vec<_> = (1..=3)
        .map(|gn_rejections| {
            let cfg = TrackingConfig {
                iterations: 40,
                optimizer: TrackOptimizer::GaussNewton,
                gn_rejections,
                // Never converged by step length: the search ends on
                // rejections (or the cap).
                gn_tolerance: 0.0,
                ..Default::default()
            };
            let (tr, t, r) = track_from_identity(&map, &intr, &gt_cw, &cfg);
            eprintln!(
                "GN, {gn_rejections} rejections: {} renders, {t:.6} m {r:.6} rad, loss {}",
                tr.iterations, tr.loss
            );
            assert!(t < 1e-3 && r < 1e-3, "error {t} m {r} rad");
            (tr.iterations, tr.loss)
        })
        .collect();
    // One more allowed rejection: the same search up to where the shorter
    // one stopped, then one render more (rejected too: the same result) or
    // a continued search (a lower loss).
    for w in runs.windows(2) {
        let ((n0, l0), (n1, l1)) = (w[0], w[1]);
        assert!(n0 <= n1 && l1 <= l0, "{runs:?}");
        assert!(n1 != n0 + 1 || l1 == l0, "{runs:?}");
    }
    // Stopping at the first rejection saves renders.
    assert!(runs[0].0 + 2 <= runs[2].0, "{runs:?}");
}
