//! Same config and seed → bit-identical trajectory and map for 1, 2 and 4
//! rayon threads (the whole online loop: seeding, tracking, densification,
//! mapping with semantics, pruning).

mod slam_common;

use slam_common::*;
use vcs_slam::geom::Pose;
use vcs_slam::map::GaussianMap;
use vcs_slam::slam::{SlamConfig, System};

fn run_with(threads: usize) -> (Vec<Pose>, GaussianMap) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let intr = intrinsics(48, 36);
        let cfg = SlamConfig::resolve(
            None,
            None,
            &[
                "tracking.iterations=8".into(),
                "mapping.iterations=6".into(),
                "mapping.every=3".into(),
                "mapping.keyframe_every=2".into(),
                "seed=7".into(),
            ],
        )
        .unwrap();
        let mut sys = System::new(cfg, intr, CLASSES).unwrap();
        for i in 0..7 {
            sys.process(&frame(i, &intr, &trajectory(i))).unwrap();
        }
        // The stage split lies inside the phase spans it splits.
        let t = sys.timing();
        let (tr, mp) = (t.track.total(), t.map.total());
        assert!(
            tr > 0.0 && tr <= t.tracking_seconds,
            "{tr} vs {}",
            t.tracking_seconds
        );
        assert!(t.map.render > 0.0 && t.map.backward > 0.0, "{:?}", t.map);
        assert!(
            mp > 0.0 && mp <= t.mapping_seconds,
            "{mp} vs {}",
            t.mapping_seconds
        );
        (sys.trajectory_cw().to_vec(), sys.map().clone())
    })
}

#[test]
fn identical_bits_for_1_2_and_4_threads() {
    let (t1, m1) = run_with(1);
    for n in [2, 4] {
        same_bits(&t1, &m1, run_with(n));
    }
}

fn same_bits(t1: &[Pose], m1: &GaussianMap, (t4, m4): (Vec<Pose>, GaussianMap)) {
    assert_eq!(t1.len(), 7);
    for (a, b) in t1.iter().zip(&t4) {
        // Pose is f64; compare bit patterns, not values within a tolerance.
        let bits = |p: &Pose| {
            [
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
                p.translation.x,
                p.translation.y,
                p.translation.z,
            ]
            .map(f64::to_bits)
        };
        assert_eq!(bits(a), bits(b));
    }
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(m1.len(), m4.len());
    assert!(!m1.is_empty());
    for (a, b) in [
        (&m1.means, &m4.means),
        (&m1.log_scales, &m4.log_scales),
        (&m1.quats, &m4.quats),
        (&m1.opacity_logits, &m4.opacity_logits),
        (&m1.colors, &m4.colors),
        (&m1.semantics, &m4.semantics),
    ] {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(m1.added_at, m4.added_at);
    // The run did real work: the map changed from its seed and grew.
    assert!(
        m1.added_at.iter().any(|&t| t > 0),
        "densification never added"
    );
}
