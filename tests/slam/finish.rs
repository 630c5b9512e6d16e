//! `System::finish`: a sequence that ends between mapping frames gets one
//! more densify + mapping round on its last frame; one that ends on a
//! mapping frame does not, and `mapping.final_round = false` turns it off.

use crate::slam_common;

use slam_common::*;
use vcs_slam::slam::{SlamConfig, System};

fn system(frames: usize, extra: &[&str]) -> System {
    let intr = intrinsics(48, 36);
    let mut sets: Vec<String> = vec![
        "tracking.iterations=6".into(),
        "mapping.iterations=4".into(),
        "mapping.every=8".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    let cfg = SlamConfig::resolve(None, None, &sets).unwrap();
    let mut sys = System::new(cfg, intr, CLASSES).unwrap();
    for i in 0..frames {
        sys.process(&frame(i, &intr, &trajectory(i))).unwrap();
    }
    sys
}

#[test]
fn last_unmapped_frame_is_mapped_once() {
    let mut sys = system(5, &[]);
    let before = sys.map().clone();
    let mapping_before = sys.timing().mapping_seconds;
    let (_, stats, _) = sys.finish().unwrap().expect("frame 4 was not mapped");
    assert_eq!(stats.iterations, 4);
    assert_ne!(sys.map(), &before, "the final round changed nothing");
    assert!(sys.timing().mapping_seconds > mapping_before);
    assert!(sys.finish().unwrap().is_none(), "finish ran twice");
}

#[test]
fn no_round_when_the_last_frame_was_mapped_or_when_off() {
    // Frame 8 is a mapping frame (every = 8).
    let mut sys = system(9, &[]);
    let before = sys.map().clone();
    assert!(sys.finish().unwrap().is_none());
    assert_eq!(sys.map(), &before);

    let mut sys = system(5, &["mapping.final_round=false"]);
    let before = sys.map().clone();
    assert!(sys.finish().unwrap().is_none());
    assert_eq!(sys.map(), &before);
}
