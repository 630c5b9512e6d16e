//! ATE / RPE / association against hand-computed values.

use glam::{DQuat, DVec3};
use std::path::Path;
use vcs_slam::Pose;
use vcs_slam::eval::trajectory::{associate_pairs, ate, rpe};
use vcs_slam::geom::tum::{Stamped, read_tum};

fn pose(axis: DVec3, angle: f64, t: DVec3) -> Pose {
    Pose::new(DQuat::from_axis_angle(axis.normalize(), angle), t).unwrap()
}

/// A GT trajectory with varied rotations and positions (camera-to-world).
fn gt_traj() -> Vec<Pose> {
    (0..12)
        .map(|i| {
            let f = i as f64;
            pose(
                DVec3::new(0.3 + f, 1.0, -0.2 * f),
                0.1 * f,
                DVec3::new(0.5 * f.sin(), 0.2 * f, 1.0 - 0.05 * f * f),
            )
        })
        .collect()
}

/// Applies a world change `G` to a camera-to-world trajectory: `T' = G T`.
fn moved(traj: &[Pose], g: &Pose) -> Vec<Pose> {
    traj.iter().map(|p| g.compose(p)).collect()
}

fn g_world() -> Pose {
    pose(DVec3::new(-1.0, 2.0, 0.5), 2.2, DVec3::new(3.0, -1.0, 7.0))
}

#[test]
fn rotated_translated_copy_has_zero_error() {
    let gt = gt_traj();
    let est = moved(&gt, &g_world());
    let a = ate(&gt, &est).unwrap();
    assert!(a.cm.rmse < 1e-9 && a.cm.max < 1e-9, "{a:?}");
    assert!(a.splatam_compat_cm < 1e-9, "{a:?}");
    let r = rpe(&gt, &est).unwrap();
    assert!(
        r.translation_cm.max < 1e-9 && r.rotation_deg.max < 1e-6,
        "{r:?}"
    );
}

/// Cube corners at distance 1 m from their centroid; scaling the estimate
/// about the centroid moves every centre radially, which no rigid motion undoes:
/// the optimal alignment is the identity (symmetric PD cross-covariance) and
/// every error is the radial offset.
fn cube(scale: [f64; 4]) -> (Vec<Pose>, Vec<Pose>) {
    let a = 1.0 / 3f64.sqrt();
    let dirs = [
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(1.0, 1.0, -1.0),
        DVec3::new(1.0, -1.0, 1.0),
        DVec3::new(-1.0, 1.0, 1.0),
    ];
    let centre = DVec3::new(0.2, -0.4, 2.0);
    let (mut gt, mut est) = (Vec::new(), Vec::new());
    for (d, s) in dirs.iter().zip(scale) {
        for sign in [1.0, -1.0] {
            let p = *d * a * sign;
            gt.push(Pose::new(DQuat::IDENTITY, centre + p).unwrap());
            est.push(Pose::new(DQuat::IDENTITY, centre + p * (1.0 + s)).unwrap());
        }
    }
    (gt, est)
}

#[test]
fn known_offset_is_recovered() {
    // Every centre 5 cm off radially -> ATE = 5 cm (all statistics).
    let (gt, est) = cube([0.05; 4]);
    let est = moved(&est, &g_world());
    let a = ate(&gt, &est).unwrap();
    for v in [a.cm.rmse, a.cm.mean, a.cm.median, a.cm.max] {
        assert!((v - 5.0).abs() < 1e-9, "{a:?}");
    }
    assert_eq!(a.cm.count, 8);
}

#[test]
fn splatam_compat_is_mean_of_w2c_translation_errors() {
    // With identity rotations the w2c translations are −(c − c0): the same
    // radial picture, so the compat value is the mean error, 5 cm.
    let (gt, est) = cube([0.05; 4]);
    let a = ate(&gt, &est).unwrap();
    assert!((a.splatam_compat_cm - 5.0).abs() < 1e-9, "{a:?}");
}

#[test]
fn rmse_and_mean_differ_on_hand_case() {
    // Errors 3, 3, 4, 4, 0, 0, 0, 0 cm: RMSE = sqrt(50/8) = 2.5, mean 1.75,
    // median (0 + 3)/2 = 1.5, max 4.
    let (gt, est) = cube([0.03, 0.04, 0.0, 0.0]);
    let est = moved(&est, &g_world());
    let a = ate(&gt, &est).unwrap();
    assert!((a.cm.rmse - 2.5).abs() < 1e-9, "{a:?}");
    assert!((a.cm.mean - 1.75).abs() < 1e-9, "{a:?}");
    assert!((a.cm.median - 1.5).abs() < 1e-9, "{a:?}");
    assert!((a.cm.max - 4.0).abs() < 1e-9, "{a:?}");
    // The compat value is a mean, not an RMSE.
    assert!((a.splatam_compat_cm - 1.75).abs() < 1e-9, "{a:?}");
}

#[test]
fn rpe_hand_case() {
    let z = DVec3::Z;
    let gt: Vec<Pose> = (0..3)
        .map(|i| Pose::new(DQuat::IDENTITY, DVec3::new(i as f64, 0.0, 0.0)).unwrap())
        .collect();
    let est = vec![
        Pose::IDENTITY,
        pose(z, 2f64.to_radians(), DVec3::new(1.1, 0.0, 0.0)),
        Pose::new(DQuat::IDENTITY, DVec3::new(2.1, 0.0, 0.0)).unwrap(),
    ];
    // Step 0→1: 10 cm, 2°. Step 1→2: |Rz(−2°) e_x − e_x| = 2 sin 1° m, 2°.
    let r = rpe(&gt, &est).unwrap();
    let t2 = 200.0 * 1f64.to_radians().sin();
    assert!(
        (r.translation_cm.mean - (10.0 + t2) / 2.0).abs() < 1e-9,
        "{r:?}"
    );
    assert!(
        (r.translation_cm.rmse - ((100.0 + t2 * t2) / 2.0).sqrt()).abs() < 1e-9,
        "{r:?}"
    );
    assert!((r.rotation_deg.mean - 2.0).abs() < 1e-9 && (r.rotation_deg.rmse - 2.0).abs() < 1e-9);
    assert!(rpe(&gt[..1], &est[..1]).is_err());
}

#[test]
fn bad_inputs_are_errors() {
    let gt = gt_traj();
    assert!(
        ate(&gt, &gt[..5])
            .unwrap_err()
            .to_string()
            .contains("12 GT vs 5")
    );
    assert!(ate(&[], &[]).is_err());
}

#[test]
fn association_pairs_and_errors() {
    let st = |t: f64| Stamped {
        timestamp: t,
        pose: Pose::IDENTITY,
    };
    let gt = [st(0.0), st(0.1), st(0.2)];
    let est = [st(0.205), st(0.001), st(0.099)];
    assert_eq!(
        associate_pairs(&gt, &est, 0.02, "est.txt").unwrap(),
        vec![(0, 1), (1, 2), (2, 0)]
    );
    let e = associate_pairs(&gt, &[st(0.0), st(0.1)], 0.02, "est.txt")
        .unwrap_err()
        .to_string();
    assert!(e.contains("est.txt") && e.contains("GT frame 2"), "{e}");
    let e = associate_pairs(&gt[..2], &[st(0.05)], 0.06, "est.txt")
        .unwrap_err()
        .to_string();
    assert!(e.contains("nearest for GT frames 0 and 1"), "{e}");
    assert!(associate_pairs(&[], &est, 0.02, "est.txt").is_err());
    assert!(associate_pairs(&gt, &est, f64::NAN, "est.txt").is_err());
}

/// Reference values from evo 1.38.1 (Python API, equivalent to
/// `evo_ape tum eval_gt.txt eval_est.txt -a` and `evo_rpe tum ... --delta 1`)
/// on the fixture pair in tests/eval (60 poses; the estimate is a rigidly
/// moved copy of GT with 1 cm / ~0.6° noise). Metres / degrees from evo.
#[test]
fn matches_evo_on_fixture() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/eval");
    let gt = read_tum(&dir.join("eval_gt.txt")).unwrap();
    let est = read_tum(&dir.join("eval_est.txt")).unwrap();
    let pairs = associate_pairs(&gt, &est, 0.02, "eval_est.txt").unwrap();
    assert_eq!(pairs.len(), 60);
    let g: Vec<Pose> = pairs.iter().map(|&(i, _)| gt[i].pose).collect();
    let e: Vec<Pose> = pairs.iter().map(|&(_, j)| est[j].pose).collect();
    let a = ate(&g, &e).unwrap();
    let cm = |m: f64| m * 100.0;
    let tol = 1e-7;
    assert!((a.cm.rmse - cm(0.016298872618502266)).abs() < tol, "{a:?}");
    assert!((a.cm.mean - cm(0.015156380177965738)).abs() < tol, "{a:?}");
    assert!(
        (a.cm.median - cm(0.015005895536249245)).abs() < tol,
        "{a:?}"
    );
    assert!((a.cm.max - cm(0.027733500861278956)).abs() < tol, "{a:?}");
    let r = rpe(&g, &e).unwrap();
    assert!(
        (r.translation_cm.rmse - cm(0.021847603620083256)).abs() < tol,
        "{r:?}"
    );
    assert!(
        (r.translation_cm.mean - cm(0.020385738410505602)).abs() < tol,
        "{r:?}"
    );
    assert!(
        (r.rotation_deg.rmse - 0.8406612084377085).abs() < 1e-6,
        "{r:?}"
    );
    assert!(
        (r.rotation_deg.mean - 0.7337503292032921).abs() < 1e-6,
        "{r:?}"
    );
}
