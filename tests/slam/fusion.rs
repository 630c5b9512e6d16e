//! Semantic fusion with the default settings: consistent evidence from later
//! keyframes overturns a wrong first label; evidence split between the
//! right and the wrong label does not.
//!
//! The box room's cube (class 7) is labelled 3 in frame 0 and, depending on
//! the case, correctly or alternately in later frames. With the default
//! mapping rounds (45 iterations with a quarter on the current frame, 150 on
//! frame 0; keyframes every 5) on the paper's fixed interval of 8 frames
//! (pinned here: the test is about fusion over rounds, not about when they
//! happen) 41 frames give 6 mapping rounds (frames 0, 8, …, 40). Measured with the defaults
//! (lr_semantics 0.025, label_logit 1): the cube's interior is right on 40 /
//! 79 / 98 / 99 % after rounds 3–6 when later labels are consistent (with 60
//! uniform iterations a round: 44 / 98 / 100 / 99 %), on ≤ 10 % when they
//! are split.

use crate::slam_common;

use slam_common::*;
use vcs_slam::img::{ArgmaxRule, argmax_labels};
use vcs_slam::slam::{SlamConfig, System};

const CUBE: u16 = 7;
const WRONG: u16 = 3;
const FRAMES: usize = 41;

/// Share of the cube's interior pixels (clean labels of frame 0, at least
/// 2 px from another class) that the map renders as the cube, seen from frame
/// 0's estimated pose after each mapping round from the third on (after frames
/// 16, 24, 32, 40: rounds 3 to 6). Frame `i`'s cube is labelled right where
/// `right(i)`, else [`WRONG`].
/// `config`: a config file (default settings without).
fn cube_share(right: fn(usize) -> bool, config: Option<&str>) -> Vec<f64> {
    let intr = intrinsics(48, 36);
    let fixed = [
        "mapping.every=8".to_string(),
        "mapping.new_content_trigger=0".to_string(),
        "mapping.residual_trigger=0".to_string(),
    ];
    let cfg = SlamConfig::resolve(config.map(std::path::Path::new), None, &fixed).unwrap();
    let mut sys = System::new(cfg, intr, CLASSES).unwrap();
    let clean = frame(0, &intr, &trajectory(0)).eval_labels.unwrap();
    let (w, h) = (clean.width, clean.height);
    let cube: Vec<usize> = (0..w * h)
        .filter(|&p| {
            let (x, y) = ((p % w) as i64, (p / w) as i64);
            (-2..=2).all(|dy| {
                (-2..=2).all(|dx| {
                    let (u, v) = (x + dx, y + dy);
                    u >= 0
                        && v >= 0
                        && u < w as i64
                        && v < h as i64
                        && clean.get(u as usize, v as usize) == CUBE
                })
            })
        })
        .collect();
    assert!(
        cube.len() > 100,
        "the cube's interior is only {} pixels",
        cube.len()
    );
    let mut shares = Vec::new();
    for i in 0..FRAMES {
        let mut f = frame(i, &intr, &trajectory(i));
        if !right(i) {
            let labels = f.labels.as_mut().unwrap();
            for v in labels.data.iter_mut().filter(|v| **v == CUBE) {
                *v = WRONG;
            }
        }
        sys.process(&f).unwrap();
        if i >= 16 && i % 8 == 0 {
            let pose0 = sys.trajectory_cw()[0];
            let out = sys.render(&pose0).unwrap();
            let pred =
                argmax_labels(out.semantics.as_ref().unwrap(), ArgmaxRule::Labelled).unwrap();
            let ok = cube.iter().filter(|&&p| pred.data[p] == CUBE).count();
            shares.push(ok as f64 / cube.len() as f64);
        }
    }
    eprintln!("cube shares after rounds 3..=6: {shares:.3?}");
    shares
}

#[test]
fn consistent_later_evidence_overturns_a_wrong_first_label() {
    // Wrong in frame 0 only: from round 5 (frame 32) on, the cube is right.
    let s = cube_share(|i| i > 0, None);
    assert!(
        s[2..].iter().all(|&v| v > 0.95),
        "cube right on {s:?} after rounds 3..=6"
    );
}

#[test]
fn split_later_evidence_does_not() {
    // Right on odd frames only: keyframes 5 and 15 right, 10 and frame 16
    // wrong, so after frame 0 the evidence is split 2 : 2.
    let s = cube_share(|i| i % 2 == 1, None);
    assert!(s.iter().all(|&v| v < 0.5), "cube right on {s:?}");
}

#[test]
fn sgs_slam_semantic_rates_keep_the_seeded_label() {
    // The same consistent evidence at SGS-SLAM's semantic learning rate and
    // the former seed logit (configs/sgs_semantics.toml): the map keeps the
    // label of the frame that added its Gaussians.
    let s = cube_share(
        |i| i > 0,
        Some(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/configs/sgs_semantics.toml"
        )),
    );
    assert!(s.iter().all(|&v| v < 0.1), "cube right on {s:?}");
}
