//! Loaders read the committed fixtures back and return what was written:
//! depth scale, camera-to-world poses, association, label ids, intrinsics
//! and their scaling on resize, start/end/stride.

use crate::data_fixtures;

use data_fixtures as fx;
use glam::DVec3;
use std::path::{Path, PathBuf};
use vcs_slam::Pose;
use vcs_slam::data::{Dataset, DatasetConfig, DatasetKind, IntrinsicsOverride, open_quiet};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

fn open(cfg: &DatasetConfig) -> Box<dyn Dataset> {
    open_quiet(cfg).unwrap().0
}

fn close_pose(a: &Pose, b: &Pose, tol: f64) {
    let ma = a.to_matrix().to_cols_array();
    let mb = b.to_matrix().to_cols_array();
    for (x, y) in ma.iter().zip(&mb) {
        assert!((x - y).abs() < tol, "{a:?} vs {b:?}");
    }
}

fn tum_cfg() -> DatasetConfig {
    let mut c = DatasetConfig::new(DatasetKind::Tum, fixture("tum"));
    let [fx_, fy, cx, cy] = fx::TUM_K;
    c.intrinsics = Some(IntrinsicsOverride {
        fx: fx_,
        fy,
        cx,
        cy,
    });
    c
}

fn files_under(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn committed_fixtures_match_the_generator() {
    let tmp = std::env::temp_dir().join(format!("vcs_data_regen_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    fx::write_all(&tmp);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    for d in ["replica", "scannet", "tum"] {
        let (a, b) = (files_under(&tmp.join(d)), files_under(&root.join(d)));
        assert_eq!(a, b, "file lists differ in fixtures/{d}");
        for f in &a {
            let (x, y) = (
                std::fs::read(tmp.join(d).join(f)).unwrap(),
                std::fs::read(root.join(d).join(f)).unwrap(),
            );
            assert!(
                x == y,
                "fixtures/{d}/{} differs from the generator",
                f.display()
            );
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn replica_values_roundtrip() {
    let cfg = DatasetConfig::new(DatasetKind::Replica, fixture("replica"));
    let (ds, summary) = open_quiet(&cfg).unwrap();
    assert!(
        summary.contains("depth scale 6553.5 units/m (scene.json)"),
        "{summary}"
    );
    assert!(summary.contains("semantic_class_clean"), "{summary}");
    assert_eq!(ds.len(), fx::N);
    assert_eq!(ds.num_classes(), Some(fx::REPLICA_CLASSES));
    let k = ds.intrinsics();
    assert_eq!([k.fx, k.fy, k.cx, k.cy], fx::REPLICA_K);
    assert_eq!((k.width, k.height), (fx::W, fx::H));
    let first = ds.frame(0).unwrap().gt_pose_wc.unwrap();
    for i in 0..fx::N {
        let f = ds.frame(i).unwrap();
        assert_eq!((f.index, f.timestamp), (i, i as f64));
        for y in 0..fx::H {
            for x in 0..fx::W {
                // Depth: stored round(d * 6553.5), so within half a unit.
                let d = f.depth.get(0, x, y);
                let want = fx::depth_m(x, y, i);
                assert!((d - want).abs() <= 0.5 / 6553.5 + 1e-6, "depth {x} {y} {i}");
                assert_eq!(want == 0.0, d == 0.0);
                let c = fx::color_u8(x, y, i);
                for (ch, &cv) in c.iter().enumerate() {
                    assert!((f.color.get(ch, x, y) - cv as f32 / 255.0).abs() < 1e-6);
                }
                assert_eq!(
                    f.labels.as_ref().unwrap().get(x, y),
                    fx::corrupt_label_id(x, y, i)
                );
                assert_eq!(
                    f.eval_labels.as_ref().unwrap().get(x, y),
                    fx::label_id(x, y, i)
                );
            }
        }
        // Camera-to-world: the camera centre is the written translation and a
        // point on the optical axis maps through the written matrix.
        let p = f.gt_pose_wc.unwrap();
        let m = fx::row_major(&fx::pose_wc(i));
        let centre = DVec3::new(m[3], m[7], m[11]);
        assert!((p.translation - centre).length() < 1e-12);
        assert!((p.inverse().camera_centre() - centre).length() < 1e-12);
        let z1 = p.transform_point(DVec3::Z);
        let want = DVec3::new(m[2], m[6], m[10]) + centre;
        assert!((z1 - want).length() < 1e-12);
        // Composition: motion relative to frame 0 is what was written.
        let rel = first.inverse() * p;
        close_pose(&rel, &(fx::pose_wc(0).inverse() * fx::pose_wc(i)), 1e-12);
    }
}

#[test]
fn replica_depth_scale_override_and_range() {
    let mut cfg = DatasetConfig::new(DatasetKind::Replica, fixture("replica"));
    cfg.depth_scale = Some(1000.0);
    cfg.start = 1;
    cfg.end = Some(9);
    cfg.stride = 3;
    let (ds, summary) = open_quiet(&cfg).unwrap();
    assert!(summary.contains("1000 units/m (config)"), "{summary}");
    assert!(summary.contains("range 1..9 step 3"), "{summary}");
    assert_eq!(ds.len(), 3);
    for (j, i) in [1, 4, 7].into_iter().enumerate() {
        let f = ds.frame(j).unwrap();
        assert_eq!((f.index, f.timestamp), (j, i as f64));
        let stored = (fx::depth_m(5, 5, i) as f64 * 6553.5).round();
        assert!((f.depth.get(0, 5, 5) as f64 - stored / 1000.0).abs() < 1e-5);
        close_pose(&f.gt_pose_wc.unwrap(), &fx::pose_wc(i), 1e-12);
    }
    assert!(ds.frame(3).is_err());
    // `end` past the sequence is clamped, and printed.
    cfg.end = Some(1000);
    let (ds, summary) = open_quiet(&cfg).unwrap();
    assert_eq!(ds.len(), 3);
    assert!(summary.contains("range 1..10 step 3"), "{summary}");
}

#[test]
fn replica_resize_scales_intrinsics_and_keeps_depth_and_ids() {
    let mut cfg = DatasetConfig::new(DatasetKind::Replica, fixture("replica"));
    cfg.resize = Some([32, 24]);
    let ds = open(&cfg);
    let k = ds.intrinsics();
    assert_eq!((k.width, k.height), (32, 24));
    assert_eq!((k.fx, k.fy), (20.0, 20.0));
    assert!((k.cx - 15.5).abs() < 1e-6 && (k.cy - 11.5).abs() < 1e-6);
    let f = ds.frame(2).unwrap();
    assert_eq!(
        (
            f.depth.width,
            f.color.width,
            f.labels.as_ref().unwrap().width
        ),
        (32, 32, 32)
    );
    for y in 0..24 {
        for x in 0..32 {
            // Nearest: output pixel x samples source floor(2x + 1).
            let (sx, sy) = (2 * x + 1, 2 * y + 1);
            let want = (fx::depth_m(sx, sy, 2) as f64 * 6553.5).round() / 6553.5;
            assert!((f.depth.get(0, x, y) as f64 - want).abs() < 1e-6);
            assert_eq!(
                f.labels.as_ref().unwrap().get(x, y),
                fx::corrupt_label_id(sx, sy, 2)
            );
            assert_eq!(
                f.eval_labels.as_ref().unwrap().get(x, y),
                fx::label_id(sx, sy, 2)
            );
        }
    }
}

#[test]
fn scannet_resizes_colour_and_flags_lost_poses() {
    let mut cfg = DatasetConfig::new(DatasetKind::Scannet, fixture("scannet"));
    cfg.label_dir = Some("label-filt".into());
    let (ds, summary) = open_quiet(&cfg).unwrap();
    assert!(
        summary.contains("1000 units/m (ScanNet default)"),
        "{summary}"
    );
    assert!(
        summary.contains("1 of 10 frames have a non-finite pose"),
        "{summary}"
    );
    assert_eq!(ds.len(), fx::N);
    // intrinsic_color at 96x72 scaled to the 64x48 depth size.
    let k = ds.intrinsics();
    assert_eq!((k.width, k.height), (fx::W, fx::H));
    assert!((k.fx - 60.0).abs() < 1e-4 && (k.fy - 88.0 * 48.0 / 72.0).abs() < 1e-4);
    assert!((k.cx - 31.5).abs() < 1e-4 && (k.cy - 23.5).abs() < 1e-4);
    for i in 0..fx::N {
        let f = ds.frame(i).unwrap();
        assert_eq!(
            f.timestamp,
            fx::scannet_id(i) as f64,
            "numeric, not lexical, order"
        );
        assert_eq!((f.color.width, f.color.height), (fx::W, fx::H));
        let mut err = 0.0f64;
        for y in 0..fx::H {
            for x in 0..fx::W {
                let d = f.depth.get(0, x, y);
                let want = fx::depth_m(x, y, i);
                assert!((d - want).abs() <= 0.5 / 1000.0 + 1e-6);
                // Labels: 6x6 colour blocks are 4x4 depth blocks.
                let l = f.labels.as_ref().unwrap().get(x, y);
                assert_eq!(l, fx::scannet_label_c(6 * (x / 4), 6 * (y / 4)));
                // Colour ramp sampled at the mapped centre (x + 0.5) * 1.5 - 0.5.
                let sx = (x as f32 + 0.5) * 1.5 - 0.5;
                let sy = (y as f32 + 0.5) * 1.5 - 0.5;
                err += (f.color.get(0, x, y) - sx / 96.0).abs() as f64;
                err += (f.color.get(1, x, y) - sy / 72.0).abs() as f64;
            }
        }
        assert!(
            err / ((2 * fx::W * fx::H) as f64) < 0.01,
            "colour error {err}"
        );
        match f.gt_pose_wc {
            None => assert_eq!(i, fx::SCANNET_LOST),
            Some(p) => close_pose(&p, &fx::pose_wc(i), 1e-12),
        }
    }
}

#[test]
fn tum_association_nearest_within_max_dt() {
    let (ds, summary) = open_quiet(&tum_cfg()).unwrap();
    assert!(
        summary.contains("1 of 10 rgb images have no depth and are dropped"),
        "{summary}"
    );
    assert!(summary.contains("5000 units/m (TUM default)"), "{summary}");
    let kept: Vec<usize> = (0..fx::N).filter(|&i| i != fx::TUM_NO_DEPTH).collect();
    assert_eq!(ds.len(), kept.len());
    for (j, &i) in kept.iter().enumerate() {
        let f = ds.frame(j).unwrap();
        assert!((f.timestamp - fx::tum_rgb_t(i)).abs() < 1e-9);
        // The true depth (0.03 s away) beats the decoy (0.06 s, constant 3 m).
        assert!((f.depth.get(0, 3, 4) - fx::depth_m(3, 4, i)).abs() <= 0.5 / 5000.0 + 1e-6);
        assert!((f.color.get(1, 0, 7) - fx::color_u8(0, 7, i)[1] as f32 / 255.0).abs() < 1e-6);
        // Nearest GT sample is k = 4i + 1 (0.01 s away); none past the end.
        let k = 4 * i + 1;
        match f.gt_pose_wc {
            Some(p) => {
                assert!(k < fx::TUM_GT_SAMPLES);
                close_pose(&p, &fx::tum_pose_wc(fx::tum_gt_t(k)), 1e-9);
            }
            None => assert!(k >= fx::TUM_GT_SAMPLES, "frame {i} lost its pose"),
        }
    }
    // A tighter window drops every depth match (true ones are 0.03 s away).
    let mut cfg = tum_cfg();
    cfg.max_dt = 0.02;
    assert!(open_quiet(&cfg).is_err());
}

#[test]
fn tum_camera_presets_need_640x480() {
    let mut cfg = tum_cfg();
    cfg.intrinsics = None;
    let e = open_quiet(&cfg).err().unwrap().to_string();
    assert!(e.contains("dataset.tum_camera"), "{e}");
    cfg.tum_camera = Some(vcs_slam::data::TumCamera::Fr1);
    let e = open_quiet(&cfg).err().unwrap().to_string();
    assert!(
        e.contains("dataset.intrinsics") && e.contains("64x48"),
        "{e}"
    );
}

#[test]
fn config_toml_defaults_and_keys() {
    let cfg: DatasetConfig = toml::from_str(
        "kind = \"tum\"\npath = \"x\"\ntum_camera = \"fr3\"\nresize = [32, 24]\nresize_filter = \"bilinear\"",
    )
    .unwrap();
    assert_eq!(cfg.stride, 1);
    assert_eq!(cfg.max_dt, 0.08);
    assert!(toml::from_str::<DatasetConfig>("kind = \"tum\"\npath = \"x\"\nstrid = 2").is_err());
}
