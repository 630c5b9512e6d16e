//! Label corruption: only the input labels change, every knob at 0 is a
//! no-op, and each corruption type acts only where it should.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vcs_slam::data::synth::config::CorruptionConfig;
use vcs_slam::data::synth::corrupt::corrupt;
use vcs_slam::data::synth::{Generator, SynthConfig};
use vcs_slam::img::{Image, LabelMap};

pub(crate) const W: usize = 80;
pub(crate) const H: usize = 60;

/// Background wall (label 1, depth 3 m) with a co-planar poster (label 7,
/// x in 50..70, same depth) and a near box (label 8, depth 1 m, x in 10..30,
/// y in 20..40).
fn scene() -> (LabelMap, Image) {
    scene_with_box(8)
}

/// [`scene`] with the near box labelled `box_label` (shared with the
/// segmenter tests).
pub(crate) fn scene_with_box(box_label: u16) -> (LabelMap, Image) {
    let mut l = LabelMap::zeros(W, H);
    let mut d = Image::filled(W, H, 1, 3.0);
    for y in 0..H {
        for x in 0..W {
            let i = y * W + x;
            l.data[i] = 1;
            if (50..70).contains(&x) && (10..50).contains(&y) {
                l.data[i] = 7;
            }
            if (10..30).contains(&x) && (20..40).contains(&y) {
                l.data[i] = box_label;
                d.data[i] = 1.0;
            }
        }
    }
    (l, d)
}

fn run(cfg: &CorruptionConfig, seed: u64) -> (LabelMap, LabelMap, Image) {
    let (l, d) = scene();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let out = corrupt(&l, &d, cfg, &[1, 7, 8, 9], 27, &mut rng);
    (l, out, d)
}

/// Chebyshev distance from (x, y) to the nearest pixel satisfying `pred`.
fn dist_to(x: usize, y: usize, pred: impl Fn(usize, usize) -> bool) -> usize {
    let mut best = usize::MAX;
    for yy in 0..H {
        for xx in 0..W {
            if pred(xx, yy) {
                best = best.min(x.abs_diff(xx).max(y.abs_diff(yy)));
            }
        }
    }
    best
}

#[test]
fn zero_knobs_are_no_ops() {
    let base = CorruptionConfig::default();
    let (l, out, _) = run(&base, 1);
    assert_eq!(out, l);
    for cfg in [
        CorruptionConfig {
            occlusion_bleed_px: 5,
            occlusion_bleed_rate: 0.0,
            surface_bleed_px: 5,
            surface_bleed_rate: 0.0,
            ..base.clone()
        },
        CorruptionConfig {
            occlusion_bleed_rate: 1.0,
            surface_bleed_rate: 1.0,
            blob_radius: 30.0,
            ..base.clone()
        },
    ] {
        let (l, out, _) = run(&cfg, 2);
        assert_eq!(out, l, "{cfg:?}");
    }
}

#[test]
fn occlusion_bleeding_spreads_the_nearer_label_behind_edges_only() {
    let k = 4;
    let cfg = CorruptionConfig {
        occlusion_bleed_px: k,
        ..CorruptionConfig::default()
    };
    let (l, out, d) = run(&cfg, 3);
    let mut changed = 0;
    for y in 0..H {
        for x in 0..W {
            let i = y * W + x;
            if out.data[i] != l.data[i] {
                changed += 1;
                // Only the surface behind changes, to the occluder's label,
                // within k px of a pixel more than the threshold nearer.
                assert_eq!(out.data[i], 8);
                assert!(d.data[i] > 2.0);
                let near = dist_to(x, y, |xx, yy| {
                    d.data[yy * W + xx] < d.data[i] - 0.05 * d.data[i]
                });
                assert!(near <= k, "({x}, {y}) is {near} px from the edge");
            }
        }
    }
    // The whole k-px ring around the 20x20 box (rate = 1).
    assert_eq!(changed, (20 + 2 * k) * (20 + 2 * k) - 400);
    // The poster boundary (no depth edge) is untouched.
    assert_eq!(out.data[25 * W + 49], 1);
}

#[test]
fn surface_bleeding_acts_at_label_boundaries_without_depth_edges() {
    let k = 5;
    let cfg = CorruptionConfig {
        surface_bleed_px: k,
        ..CorruptionConfig::default()
    };
    let mut any = false;
    for seed in 0..6 {
        let (l, out, d) = run(&cfg, seed);
        for y in 0..H {
            for x in 0..W {
                let i = y * W + x;
                if out.data[i] != l.data[i] {
                    any = true;
                    // Never onto or off the near box (that boundary is a depth edge).
                    assert!(d.data[i] > 2.0 && out.data[i] != 8, "({x}, {y})");
                    let b = dist_to(x, y, |xx, yy| {
                        l.data[yy * W + xx] != l.data[i] && l.data[yy * W + xx] != 8
                    });
                    assert!(b <= k, "({x}, {y}) is {b} px from the poster boundary");
                }
            }
        }
    }
    assert!(any, "surface bleeding never changed a label");
}

#[test]
fn blobs_paint_wrong_classes() {
    let cfg = CorruptionConfig {
        blobs_per_frame: 3.0,
        blob_radius: 6.0,
        ..CorruptionConfig::default()
    };
    let (l, a, _) = run(&cfg, 10);
    let (_, b, _) = run(&cfg, 11);
    assert_ne!(a, l);
    assert_ne!(a, b, "blobs must differ between frames (seeds)");
    let changed = a.data.iter().zip(&l.data).filter(|(x, y)| x != y).count();
    // 3 blobs on average with radius <= 6 (x 1.4 for the wobble).
    assert!(changed < 12 * (std::f32::consts::PI * 8.4 * 8.4) as usize);
    for (o, c) in a.data.iter().zip(&l.data) {
        assert!(
            [1, 7, 8, 9].contains(o),
            "class {o} (clean {c}) not from the scene's list"
        );
    }
}

fn small(corrupt: bool) -> SynthConfig {
    let mut cfg = SynthConfig {
        frames: 4,
        ..SynthConfig::default()
    };
    cfg.camera.width = 64;
    cfg.camera.height = 48;
    cfg.camera.fx = 44.0;
    cfg.camera.fy = 44.0;
    if corrupt {
        cfg.corruption.occlusion_bleed_px = 3;
        cfg.corruption.surface_bleed_px = 3;
        cfg.corruption.blobs_per_frame = 2.0;
        cfg.corruption.blob_radius = 5.0;
    }
    cfg
}

#[test]
fn corruption_changes_only_the_input_labels() {
    let clean = Generator::new(&small(false)).unwrap();
    let bad = Generator::new(&small(true)).unwrap();
    let mut differs = false;
    for i in 0..4 {
        let a = clean.frame(i).unwrap();
        let b = bad.frame(i).unwrap();
        assert_eq!(a.color, b.color);
        assert_eq!(a.depth, b.depth);
        assert_eq!(a.labels_clean, b.labels_clean);
        assert_eq!(
            a.labels_input, a.labels_clean,
            "clean config must not corrupt"
        );
        differs |= b.labels_input != b.labels_clean;
    }
    assert!(differs);
}
