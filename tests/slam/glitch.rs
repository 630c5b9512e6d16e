//! `tracking.perturb_*`: a tracking glitch on every k-th frame moves that
//! frame's pose by the stated amount and nothing before it; off, the run is
//! the default run bit for bit.

use crate::slam_common;

use slam_common::*;
use vcs_slam::geom::Pose;
use vcs_slam::slam::system::glitch;
use vcs_slam::slam::{SlamConfig, System};

fn poses(extra: &[&str]) -> (Vec<Pose>, SlamConfig) {
    let intr = intrinsics(48, 36);
    let mut sets: Vec<String> = vec![
        "tracking.iterations=6".into(),
        "mapping.iterations=4".into(),
        "mapping.first_iterations=4".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    let cfg = SlamConfig::resolve(None, None, &sets).unwrap();
    let mut sys = System::new(cfg.clone(), intr, CLASSES).unwrap();
    for i in 0..6 {
        sys.process(&frame(i, &intr, &trajectory(i))).unwrap();
    }
    (sys.trajectory_cw().to_vec(), cfg)
}

#[test]
fn a_glitch_moves_only_its_frame_by_the_stated_amount() {
    let (clean, _) = poses(&[]);
    // Off (every = 0) whatever the amounts: the default run.
    let (off, _) = poses(&["tracking.perturb_m=0.5", "tracking.perturb_rad=0.3"]);
    assert_eq!(off, clean);
    let (bad, cfg) = poses(&["tracking.perturb_every=4", "tracking.perturb_m=0.03"]);
    assert_eq!(bad[..4], clean[..4], "frames before the glitch changed");
    // Frame 4 was tracked on the same map as in the clean run, then moved.
    let expect = glitch(cfg.seed, 4, &cfg.tracking).compose(&clean[4]);
    assert_eq!(bad[4], expect);
    let centre = |p: &Pose| p.inverse().translation;
    let shift = (centre(&bad[4]) - centre(&clean[4])).length();
    assert!((shift - 0.03).abs() < 3e-4, "camera moved {shift} m");
    assert_ne!(bad[5], clean[5], "frame 5 starts from the glitched pose");
}
