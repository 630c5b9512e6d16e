//! The segmenter label models and the geometric sensor faults: every knob
//! off leaves the generator's output as it was before they existed (bit for
//! bit), each model acts only where it should, and the output is identical
//! for the same seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vcs_slam::data::synth::config::{CorruptionConfig, SensorConfig};
use vcs_slam::data::synth::segmenter::{
    self, boundary_bands, boundary_pixels, confusable_with, low_resolution, segments, warp,
};
use vcs_slam::data::synth::sensor::faults;
use vcs_slam::data::synth::{Generator, SynthConfig, WriteOptions, write_sequence};
use vcs_slam::img::{Image, LabelMap};

use crate::synth_corrupt::{H, W};

/// Wall (1) with a chair (9, x 10..30, y 20..40, at 1 m) and a poster
/// (7, x 50..70, y 10..50, co-planar with the wall at 3 m).
fn scene() -> (LabelMap, Image) {
    crate::synth_corrupt::scene_with_box(9)
}

/// Chebyshev distance from pixel `i` to the nearest `true` of `mask`.
fn dist(mask: &[bool], i: usize) -> usize {
    let (x, y) = (i % W, i / W);
    (0..W * H)
        .filter(|&j| mask[j])
        .map(|j| x.abs_diff(j % W).max(y.abs_diff(j / W)))
        .min()
        .unwrap_or(usize::MAX)
}

#[test]
fn bands_change_only_pixels_within_their_width_of_a_boundary() {
    let (clean, _) = scene();
    let edge = boundary_pixels(&clean);
    for (seed, max) in [(1u64, 1usize), (2, 3), (3, 6)] {
        let mut l = clean.clone();
        boundary_bands(&mut l, 1, max, 27, &mut ChaCha8Rng::seed_from_u64(seed));
        let changed: Vec<usize> = (0..W * H).filter(|&i| l.data[i] != clean.data[i]).collect();
        assert!(!changed.is_empty(), "band {max}: nothing changed");
        let far = changed.iter().map(|&i| dist(&edge, i)).max().unwrap();
        assert!(
            far <= max,
            "band {max}: a pixel {far} px from a boundary changed"
        );
        // Bands move labels, they never unlabel.
        for &i in &changed {
            assert_ne!(l.data[i], 0);
        }
        if max == 6 {
            // The width varies: bands reach beyond half the largest width somewhere
            // and some boundary stretches are not widened that far.
            assert!(far > 3, "widest band only {far} px");
        }
    }
}

#[test]
fn band_sides_vary_along_the_boundary() {
    // Over a few seeds, both the chair and the wall gain pixels at their shared boundary.
    let (clean, _) = scene();
    let (mut chair_grew, mut wall_grew) = (false, false);
    for seed in 0..6 {
        let mut l = clean.clone();
        boundary_bands(&mut l, 1, 4, 27, &mut ChaCha8Rng::seed_from_u64(seed));
        for i in 0..W * H {
            chair_grew |= clean.data[i] == 1 && l.data[i] == 9;
            wall_grew |= clean.data[i] == 9 && l.data[i] == 1;
        }
    }
    assert!(chair_grew && wall_grew);
}

#[test]
fn low_resolution_labels_are_constant_on_blocks() {
    let (clean, _) = scene();
    for f in [4usize, 8] {
        let mut l = clean.clone();
        low_resolution(&mut l, f);
        for y in 0..H {
            for x in 0..W {
                let (bx, by) = (x / f * f, y / f * f);
                assert_eq!(l.get(x, y), l.get(bx, by), "factor {f} at ({x}, {y})");
            }
        }
        // Each block takes a label that occurs in it.
        for y in 0..H {
            for x in 0..W {
                let v = l.get(x, y);
                let (bx, by) = (x / f * f, y / f * f);
                let found = (by..(by + f).min(H))
                    .any(|yy| (bx..(bx + f).min(W)).any(|xx| clean.get(xx, yy) == v));
                assert!(found);
            }
        }
    }
    // A block straddling the chair's edge at x = 10 (8-px blocks: 8..16) is all one label.
    let mut l = clean.clone();
    low_resolution(&mut l, 8);
    assert_ne!(l, clean);
}

#[test]
fn misregistration_shifts_and_rotates() {
    let (clean, _) = scene();
    let s = warp(&clean, (2, -1), 0.0);
    for y in 1..H - 2 {
        for x in 2..W {
            assert_eq!(s.get(x, y), clean.get(x - 2, y + 1));
        }
    }
    assert_eq!(warp(&clean, (0, 0), 0.0), clean);
    let r = warp(&clean, (0, 0), 2f32.to_radians());
    assert_ne!(r, clean);
    // The centre stays where it is under a rotation about it.
    assert_eq!(r.get(40, 30), clean.get(40, 30));
}

#[test]
fn confusion_relabels_whole_segments_with_similar_classes() {
    let (clean, _) = scene();
    let (seg, n) = segments(&clean);
    assert_eq!(n, 3);
    let mut any = false;
    for seed in 0..8 {
        let mut l = clean.clone();
        segmenter::confuse(&mut l, 0.5, &mut ChaCha8Rng::seed_from_u64(seed));
        for s in 0..n as u32 {
            let px: Vec<usize> = (0..W * H).filter(|&i| seg[i] == s).collect();
            let (c, o) = (clean.data[px[0]], l.data[px[0]]);
            assert!(px.iter().all(|&i| l.data[i] == o), "segment {s} split");
            if o != c {
                any = true;
                assert!(confusable_with(c).contains(&o), "{c} became {o}");
            }
        }
    }
    assert!(any);
    assert!(confusable_with(9).contains(&10), "chair ↔ sofa");
    assert!(confusable_with(1).contains(&4), "wall ↔ door");
}

#[test]
fn holes_only_remove_labels() {
    let (clean, _) = scene();
    let mut l = clean.clone();
    segmenter::holes(&mut l, 3.0, 6.0, &mut ChaCha8Rng::seed_from_u64(4));
    let mut removed = 0;
    for (a, b) in clean.data.iter().zip(&l.data) {
        assert!(a == b || *b == 0);
        removed += (a != b) as usize;
    }
    assert!(removed > 0);
}

#[test]
fn flying_pixels_stay_near_depth_edges_and_the_shift_moves_depth() {
    let (_, d) = scene();
    let cfg = SensorConfig {
        flying_px: 2,
        ..SensorConfig::default()
    };
    let mut out = d.clone();
    faults(&mut out, &d, &cfg, &mut ChaCha8Rng::seed_from_u64(1));
    let edge: Vec<bool> = (0..W * H)
        .map(|i| {
            let (x, y) = (i % W, i / W);
            let z = d.data[i];
            let jump = |j: usize| (d.data[j] - z).abs() > 0.05;
            (x > 0 && jump(i - 1))
                || (x + 1 < W && jump(i + 1))
                || (y > 0 && jump(i - W))
                || (y + 1 < H && jump(i + W))
        })
        .collect();
    let mut changed = 0;
    for i in 0..W * H {
        if out.data[i] != d.data[i] {
            changed += 1;
            assert!(dist(&edge, i) <= 2);
            assert!((1.0..=3.0).contains(&out.data[i]));
        }
    }
    assert!(changed > 0);
    let cfg = SensorConfig {
        depth_shift_px: [1, 2],
        ..SensorConfig::default()
    };
    let mut out = d.clone();
    faults(&mut out, &d, &cfg, &mut ChaCha8Rng::seed_from_u64(1));
    assert_eq!(out.get(0, 0, 0), 0.0);
    assert_eq!(out.get(0, 11, 22), d.get(0, 10, 20));
}

fn tiny() -> SynthConfig {
    let text = r#"
seed = 3
frames = 3
[camera]
width = 64
height = 48
fx = 44.0
fy = 44.0
[sensor]
depth_noise_k = 0.002
edge_missing_threshold = 0.1
edge_missing_dilate = 1
color_noise = 0.01
[corruption]
occlusion_bleed_px = 3
surface_bleed_px = 3
blobs_per_frame = 2.0
blob_radius = 5.0
"#;
    SynthConfig::from_toml(text).unwrap()
}

fn fnv(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

/// FNV-1a over the image files of a written sequence, frame by frame.
fn files_hash(dir: &std::path::Path, frames: usize) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325;
    for i in 0..frames {
        for p in [
            format!("results/frame{i:06}.png"),
            format!("results/depth{i:06}.png"),
            format!("semantic_class/semantic_class_{i}.png"),
            format!("semantic_class_clean/semantic_class_{i}.png"),
        ] {
            h = fnv(&std::fs::read(dir.join(p)).unwrap(), h);
        }
    }
    h
}

#[test]
fn every_new_knob_off_writes_the_files_written_before_they_existed() {
    // The hash of the files `vcs-slam synth` wrote for this config at commit
    // 51c828c, before the segmenter models and sensor faults were added.
    let dir = std::env::temp_dir().join(format!("vcs_synth_knobs_off_{}", std::process::id()));
    let g = Generator::new(&tiny()).unwrap();
    write_sequence(&g, &dir, &WriteOptions::default(), &|| {}).unwrap();
    let h = files_hash(&dir, 3);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(h, 0x0af9_b102_1b16_41c7);
}

fn all_on() -> SynthConfig {
    let mut cfg = tiny();
    let k = &mut cfg.corruption;
    k.confusion_rate = 0.3;
    k.band_px = 3;
    k.lowres_factor = 4;
    k.misreg_shift_px = 2;
    k.misreg_rotation_deg = 1.0;
    k.misreg_previous_rate = 0.5;
    k.holes_per_frame = 1.0;
    k.hole_radius = 4.0;
    cfg.sensor.flying_px = 1;
    cfg.sensor.depth_shift_px = [1, 0];
    cfg
}

#[test]
fn same_seed_same_frames_and_the_label_seed_changes_only_labels() {
    let a = Generator::new(&all_on()).unwrap();
    let b = Generator::new(&all_on()).unwrap();
    let mut other = all_on();
    other.corruption.seed = Some(11);
    let c = Generator::new(&other).unwrap();
    let mut labels_differ = false;
    for i in 0..3 {
        let (fa, fb, fc) = (
            a.frame(i).unwrap(),
            b.frame(i).unwrap(),
            c.frame(i).unwrap(),
        );
        assert_eq!(fa.labels_input, fb.labels_input);
        assert_eq!(fa.depth, fb.depth);
        assert_eq!(fa.color, fb.color);
        assert_eq!(fa.depth, fc.depth);
        assert_eq!(fa.labels_clean, fc.labels_clean);
        labels_differ |= fa.labels_input != fc.labels_input;
    }
    assert!(labels_differ);
    // The config's own seed given as the label seed is the default.
    let mut same = tiny();
    same.corruption.seed = Some(same.seed);
    let (d, e) = (
        Generator::new(&same).unwrap(),
        Generator::new(&tiny()).unwrap(),
    );
    assert_eq!(
        d.frame(1).unwrap().labels_input,
        e.frame(1).unwrap().labels_input
    );
}

#[test]
fn bad_knobs_are_errors_naming_the_key() {
    for (key, f) in [
        (
            "corruption.confusion_rate",
            (|c: &mut CorruptionConfig| c.confusion_rate = 1.5) as fn(&mut CorruptionConfig),
        ),
        ("corruption.band_min_px", |c| {
            c.band_px = 2;
            c.band_min_px = 3
        }),
        ("corruption.misreg_rotation_deg", |c| {
            c.misreg_rotation_deg = f32::NAN
        }),
    ] {
        let mut cfg = tiny();
        f(&mut cfg.corruption);
        let e = Generator::new(&cfg).err().expect("must fail").to_string();
        assert!(e.contains(key), "{e}");
    }
}

/// The four real-segmenter benchmark scenes are their clean scenes (same
/// seed, camera, layout and path) with one and the same `[sensor]` and
/// `[corruption]` mix, so the ablation over them varies only the scene.
#[test]
fn the_segmenter_scenes_are_their_clean_scenes_with_one_mix() {
    let load = |name: &str| {
        let path = format!("{}/configs/synth/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        SynthConfig::from_file(std::path::Path::new(&path)).unwrap()
    };
    let mix = load("room0_segmenter");
    assert!(mix.corruption.band_px > 0 && mix.corruption.confusion_rate > 0.0);
    assert!(mix.sensor.depth_noise_k > 0.0);
    for scene in ["room0", "office", "bedroom", "kitchen"] {
        let clean = load(scene);
        let mut noisy = load(&format!("{scene}_segmenter"));
        assert_eq!(noisy.sensor, mix.sensor, "{scene}");
        assert_eq!(noisy.corruption, mix.corruption, "{scene}");
        noisy.sensor = clean.sensor.clone();
        noisy.corruption = clean.corruption.clone();
        assert_eq!(noisy, clean, "{scene}");
    }
}
