//! Bad input: every broken dataset gives an error naming the file (and line,
//! or config key) and the problem, or the documented flag; never a panic.
//! Each test breaks a private copy of a committed fixture.

use std::path::{Path, PathBuf};
use vcs_slam::data::{Dataset, DatasetConfig, DatasetKind, IntrinsicsOverride, open_quiet};
use vcs_slam::img::{Image, LabelMap};
use vcs_slam::io;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let q = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &q);
        } else {
            std::fs::copy(&p, &q).unwrap();
        }
    }
}

/// A fresh copy of `fixtures/<name>` in a temp dir unique to `tag`.
fn copy_fixture(name: &str, tag: &str) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name);
    let dst = std::env::temp_dir().join(format!("vcs_bad_{}_{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    copy_dir(&src, &dst);
    dst
}

fn open_err(cfg: &DatasetConfig) -> String {
    match open_quiet(cfg) {
        Ok(_) => panic!("opening {} should fail", cfg.path.display()),
        Err(e) => e.to_string(),
    }
}

fn frame_err(ds: &dyn Dataset, i: usize) -> String {
    match ds.frame(i) {
        Ok(_) => panic!("frame {i} should fail"),
        Err(e) => e.to_string(),
    }
}

fn replica(dir: &Path) -> DatasetConfig {
    DatasetConfig::new(DatasetKind::Replica, dir)
}

fn scannet(dir: &Path) -> DatasetConfig {
    DatasetConfig::new(DatasetKind::Scannet, dir)
}

fn tum(dir: &Path) -> DatasetConfig {
    let mut c = DatasetConfig::new(DatasetKind::Tum, dir);
    c.intrinsics = Some(IntrinsicsOverride {
        fx: 50.0,
        fy: 50.0,
        cx: 31.5,
        cy: 23.5,
    });
    c
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let s = std::fs::read_to_string(path).unwrap();
    std::fs::write(path, f(s)).unwrap();
}

/// Replaces line `n` (1-based) of a text file.
fn set_line(path: &Path, n: usize, line: &str) {
    edit(path, |s| {
        let mut l: Vec<String> = s.lines().map(String::from).collect();
        l[n - 1] = line.to_string();
        l.join("\n") + "\n"
    });
}

#[test]
fn missing_folder() {
    for kind in [DatasetKind::Replica, DatasetKind::Scannet, DatasetKind::Tum] {
        let e = open_err(&DatasetConfig::new(kind, "/nonexistent/vcs_seq"));
        assert!(
            e.contains("/nonexistent/vcs_seq") && e.contains("does not exist"),
            "{e}"
        );
    }
    let d = copy_fixture("replica", "nofolder");
    std::fs::remove_dir_all(d.join("results")).unwrap();
    let e = open_err(&replica(&d));
    assert!(
        e.contains("results") && e.contains("folder not found"),
        "{e}"
    );
    let d = copy_fixture("scannet", "nofolder");
    std::fs::remove_dir_all(d.join("pose")).unwrap();
    let e = open_err(&scannet(&d));
    assert!(e.contains("pose") && e.contains("folder not found"), "{e}");
    let d = copy_fixture("scannet", "nolabels");
    let mut c = scannet(&d);
    c.label_dir = Some("label".into());
    let e = open_err(&c);
    assert!(
        e.contains("dataset.label_dir") && e.contains("label"),
        "{e}"
    );
}

#[test]
fn missing_file() {
    let d = copy_fixture("replica", "nofile");
    std::fs::remove_file(d.join("results/depth000003.png")).unwrap();
    let e = open_err(&replica(&d));
    assert!(
        e.contains("depth000003.png") && e.contains("not found"),
        "{e}"
    );
    // A gap in the colour numbering is a missing file, not a shorter sequence.
    let d = copy_fixture("replica", "gap");
    std::fs::remove_file(d.join("results/frame000004.png")).unwrap();
    let e = open_err(&replica(&d));
    assert!(e.contains("frame000004") && e.contains("not found"), "{e}");
    let d = copy_fixture("replica", "notraj");
    std::fs::remove_file(d.join("traj.txt")).unwrap();
    let e = open_err(&replica(&d));
    assert!(e.contains("traj.txt") && e.contains("not found"), "{e}");
    let d = copy_fixture("replica", "nolabel");
    std::fs::remove_file(d.join("semantic_class/semantic_class_7.png")).unwrap();
    let e = open_err(&replica(&d));
    assert!(e.contains("semantic_class_7.png"), "{e}");

    let d = copy_fixture("scannet", "nofile");
    std::fs::remove_file(d.join("pose/15.txt")).unwrap();
    let e = open_err(&scannet(&d));
    assert!(e.contains("15.txt") && e.contains("not found"), "{e}");
    let d = copy_fixture("scannet", "nodepth");
    std::fs::remove_file(d.join("depth/20.png")).unwrap();
    let e = open_err(&scannet(&d));
    assert!(e.contains("20.png") && e.contains("not found"), "{e}");

    let d = copy_fixture("tum", "nofile");
    std::fs::remove_file(d.join("depth.txt")).unwrap();
    let e = open_err(&tum(&d));
    assert!(e.contains("depth.txt") && e.contains("not found"), "{e}");
    let d = copy_fixture("tum", "norgb");
    std::fs::remove_file(d.join("rgb/1000.400000.png")).unwrap();
    let e = open_err(&tum(&d));
    assert!(
        e.contains("1000.400000.png") && e.contains("not found"),
        "{e}"
    );
}

#[test]
fn corrupt_image() {
    let d = copy_fixture("replica", "corrupt");
    std::fs::write(d.join("results/depth000002.png"), b"\x89PNG garbage").unwrap();
    std::fs::write(d.join("results/frame000005.png"), b"").unwrap();
    // Opening is lazy: only the first frame's headers are read.
    let ds = open_quiet(&replica(&d)).unwrap().0;
    assert!(ds.frame(1).is_ok());
    let e = frame_err(ds.as_ref(), 2);
    assert!(e.contains("depth000002.png") && e.contains("decode"), "{e}");
    let e = frame_err(ds.as_ref(), 5);
    assert!(e.contains("frame000005.png"), "{e}");
    // An 8-bit depth PNG is the wrong file, not depth in other units.
    io::write_color_png(&d.join("results/depth000006.png"), &Image::zeros(64, 48, 3)).unwrap();
    let e = frame_err(ds.as_ref(), 6);
    assert!(e.contains("depth000006.png") && e.contains("16-bit"), "{e}");
    // A broken first frame fails at open, naming it.
    std::fs::write(d.join("results/frame000000.png"), b"nope").unwrap();
    let e = open_err(&replica(&d));
    assert!(e.contains("frame000000.png"), "{e}");

    let d = copy_fixture("scannet", "corrupt");
    std::fs::write(d.join("color/10.jpg"), b"\xff\xd8\xff truncated").unwrap();
    let ds = open_quiet(&scannet(&d)).unwrap().0;
    let e = frame_err(ds.as_ref(), 2);
    assert!(e.contains("10.jpg"), "{e}");
}

#[test]
fn colour_depth_size_mismatch() {
    let d = copy_fixture("replica", "size");
    io::write_color_png(&d.join("results/frame000001.png"), &Image::zeros(32, 24, 3)).unwrap();
    let ds = open_quiet(&replica(&d)).unwrap().0;
    let e = frame_err(ds.as_ref(), 1);
    assert!(
        e.contains("frame000001.png") && e.contains("depth000001.png") && e.contains("mismatch"),
        "{e}"
    );
    // Depth of another size than the first frame's.
    io::write_depth_png(
        &d.join("results/depth000003.png"),
        &Image::zeros(32, 24, 1),
        6553.5,
    )
    .unwrap();
    let e = frame_err(ds.as_ref(), 3);
    assert!(e.contains("depth000003.png") && e.contains("32x24"), "{e}");
    // Label map of the wrong size.
    io::write_labels_png(
        &d.join("semantic_class_clean/semantic_class_4.png"),
        &LabelMap::zeros(10, 10),
    )
    .unwrap();
    let e = frame_err(ds.as_ref(), 4);
    assert!(
        e.contains("semantic_class_4.png") && e.contains("10x10"),
        "{e}"
    );
    // On the first frame it is caught at open.
    io::write_color_png(&d.join("results/frame000000.png"), &Image::zeros(32, 24, 3)).unwrap();
    let e = open_err(&replica(&d));
    assert!(
        e.contains("frame000000.png") && e.contains("mismatch"),
        "{e}"
    );

    // ScanNet: colour is resized from its stored size only; another size is an error.
    let d = copy_fixture("scannet", "size");
    io::write_color_jpeg(&d.join("color/25.jpg"), &Image::zeros(50, 50, 3), 90).unwrap();
    let ds = open_quiet(&scannet(&d)).unwrap().0;
    let e = frame_err(ds.as_ref(), 5);
    assert!(e.contains("25.jpg") && e.contains("50x50"), "{e}");

    let d = copy_fixture("tum", "size");
    io::write_color_png(&d.join("rgb/1000.000000.png"), &Image::zeros(32, 24, 3)).unwrap();
    let e = open_err(&tum(&d));
    assert!(
        e.contains("1000.000000.png") && e.contains("mismatch"),
        "{e}"
    );
}

#[test]
fn wrong_number_of_trajectory_rows() {
    let d = copy_fixture("replica", "rows");
    edit(&d.join("traj.txt"), |s| {
        s.lines().take(9).collect::<Vec<_>>().join("\n") + "\n"
    });
    let e = open_err(&replica(&d));
    assert!(
        e.contains("traj.txt") && e.contains("9 poses for 10 frames"),
        "{e}"
    );
    edit(&d.join("traj.txt"), |s| format!("{s}{s}"));
    let e = open_err(&replica(&d));
    assert!(e.contains("18 poses for 10 frames"), "{e}");
    // A row with 15 numbers names its line.
    let d = copy_fixture("replica", "row15");
    set_line(&d.join("traj.txt"), 4, "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0");
    let e = open_err(&replica(&d));
    assert!(e.contains("traj.txt:4") && e.contains("found 15"), "{e}");
    // ScanNet pose with three rows.
    let d = copy_fixture("scannet", "rows");
    std::fs::write(d.join("pose/5.txt"), "1 0 0 0\n0 1 0 0\n0 0 1 0\n").unwrap();
    let e = open_err(&scannet(&d));
    assert!(e.contains("5.txt") && e.contains("found 3"), "{e}");
}

#[test]
fn malformed_numbers() {
    let d = copy_fixture("replica", "num");
    set_line(&d.join("traj.txt"), 3, "1 0 0 0 0 1 0 0 0 0 1 0.2x 0 0 0 1");
    let e = open_err(&replica(&d));
    assert!(e.contains("traj.txt:3") && e.contains("`0.2x`"), "{e}");
    let d = copy_fixture("replica", "json");
    std::fs::write(d.join("scene.json"), "{\"depth_scale\": \"six\"}").unwrap();
    let e = open_err(&replica(&d));
    assert!(e.contains("scene.json"), "{e}");

    let d = copy_fixture("scannet", "num");
    std::fs::write(
        d.join("pose/30.txt"),
        "1 0 0 0\n0 1 0 0\n0 0 1 abc\n0 0 0 1\n",
    )
    .unwrap();
    let e = open_err(&scannet(&d));
    assert!(e.contains("30.txt:3") && e.contains("`abc`"), "{e}");
    let d = copy_fixture("scannet", "knum");
    std::fs::write(
        d.join("intrinsic/intrinsic_color.txt"),
        "90 0 47.5 0\n0 eighty 35 0\n",
    )
    .unwrap();
    let e = open_err(&scannet(&d));
    assert!(
        e.contains("intrinsic_color.txt:2") && e.contains("eighty"),
        "{e}"
    );

    let d = copy_fixture("tum", "num");
    set_line(&d.join("rgb.txt"), 4, "1000.2.1 rgb/1000.200000.png");
    let e = open_err(&tum(&d));
    assert!(e.contains("rgb.txt:4") && e.contains("1000.2.1"), "{e}");
    let d = copy_fixture("tum", "gtnum");
    set_line(&d.join("groundtruth.txt"), 5, "1000.16 0 0 zero 0 0 0 1");
    let e = open_err(&tum(&d));
    assert!(e.contains("groundtruth.txt:5") && e.contains("zero"), "{e}");
}

#[test]
fn non_finite_poses() {
    // Replica: an error naming file and line.
    let d = copy_fixture("replica", "inf");
    set_line(&d.join("traj.txt"), 6, "1 0 0 inf 0 1 0 0 0 0 1 0 0 0 0 1");
    let e = open_err(&replica(&d));
    assert!(e.contains("traj.txt:6") && e.contains("non-finite"), "{e}");
    // A finite matrix that is not a rigid motion is also rejected.
    set_line(&d.join("traj.txt"), 6, "2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1");
    let e = open_err(&replica(&d));
    assert!(
        e.contains("traj.txt:6") && e.contains("not a rotation"),
        "{e}"
    );
    // TUM: an error naming file and line.
    let d = copy_fixture("tum", "nan");
    set_line(&d.join("groundtruth.txt"), 3, "1000.01 nan 0 0 0 0 0 1");
    let e = open_err(&tum(&d));
    assert!(
        e.contains("groundtruth.txt:3") && e.contains("non-finite"),
        "{e}"
    );
    // ScanNet: the documented flag, not an error (NaN like -inf).
    let d = copy_fixture("scannet", "nan");
    std::fs::write(
        d.join("pose/0.txt"),
        "nan 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    let (ds, summary) = open_quiet(&scannet(&d)).unwrap();
    assert!(
        summary.contains("2 of 10 frames have a non-finite pose"),
        "{summary}"
    );
    let f = ds.frame(0).unwrap();
    assert!(f.gt_pose_wc.is_none());
    assert!(ds.frame(1).unwrap().gt_pose_wc.is_some());
}

#[test]
fn intrinsics_required_when_not_replica_sized() {
    let d = copy_fixture("replica", "nok");
    std::fs::remove_file(d.join("scene.json")).unwrap();
    let e = open_err(&replica(&d));
    assert!(
        e.contains("dataset.intrinsics") && e.contains("64x48"),
        "{e}"
    );
    let mut c = replica(&d);
    c.intrinsics = Some(IntrinsicsOverride {
        fx: 30.0,
        fy: 31.0,
        cx: 31.0,
        cy: 23.0,
    });
    let (ds, summary) = open_quiet(&c).unwrap();
    assert_eq!(ds.intrinsics().fy, 31.0);
    assert!(
        summary.contains("Replica default") && summary.contains("(config)"),
        "{summary}"
    );
    assert_eq!(ds.num_classes(), None);
    // Sidecar intrinsics for another image size.
    let d = copy_fixture("replica", "badk");
    edit(&d.join("scene.json"), |s| {
        s.replace("\"width\":64", "\"width\":128")
    });
    let e = open_err(&replica(&d));
    assert!(e.contains("scene.json") && e.contains("128x48"), "{e}");
}

#[test]
fn labels_beyond_num_classes() {
    let d = copy_fixture("replica", "classes");
    let mut c = replica(&d);
    c.num_classes = Some(13); // the input labels use id 13
    let ds = open_quiet(&c).unwrap().0;
    let e = frame_err(ds.as_ref(), 0);
    assert!(
        e.contains("semantic_class/semantic_class_0.png") && e.contains("13"),
        "{e}"
    );
}

#[test]
fn bad_config_keys_and_indices() {
    let d = copy_fixture("replica", "cfg");
    type Edit = Box<dyn Fn(&mut DatasetConfig)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|c| c.stride = 0), "dataset.stride"),
        (
            Box::new(|c| c.depth_scale = Some(-1.0)),
            "dataset.depth_scale",
        ),
        (
            Box::new(|c| c.depth_scale = Some(f64::NAN)),
            "dataset.depth_scale",
        ),
        (Box::new(|c| c.end = Some(0)), "dataset.end"),
        (Box::new(|c| c.start = 10), "dataset.start"),
        (Box::new(|c| c.resize = Some([0, 4])), "dataset.resize"),
        (
            Box::new(|c| c.label_dir = Some("x".into())),
            "dataset.label_dir",
        ),
        (Box::new(|c| c.max_dt = -1.0), "dataset.max_dt"),
        (
            Box::new(|c| {
                c.intrinsics = Some(IntrinsicsOverride {
                    fx: 0.0,
                    fy: 1.0,
                    cx: 0.0,
                    cy: 0.0,
                })
            }),
            "dataset.intrinsics.fx",
        ),
    ];
    for (f, key) in cases {
        let mut c = replica(&d);
        f(&mut c);
        let e = open_err(&c);
        assert!(e.contains(key), "{key}: {e}");
    }
    let ds = open_quiet(&replica(&d)).unwrap().0;
    let e = frame_err(ds.as_ref(), 10);
    assert!(e.contains("out of range"), "{e}");
}

#[test]
fn depth_without_colour() {
    let d = copy_fixture("replica", "extradepth");
    std::fs::remove_file(d.join("results/frame000009.png")).unwrap();
    let e = open_err(&replica(&d));
    assert!(
        e.contains("depth000009.png") && e.contains("without a colour"),
        "{e}"
    );
    let d = copy_fixture("scannet", "extradepth");
    std::fs::remove_file(d.join("color/35.jpg")).unwrap();
    let e = open_err(&scannet(&d));
    assert!(
        e.contains("35.png") && e.contains("without a colour"),
        "{e}"
    );
}

#[test]
fn camera_defaults_need_their_image_size() {
    // TUM: the preset is inferred from `freiburgN` in the path, and needs 640x480.
    let d = copy_fixture("tum", "rgbd_dataset_freiburg2_desk");
    let mut c = tum(&d);
    c.intrinsics = None;
    let e = open_err(&c);
    assert!(
        e.contains("dataset.intrinsics") && e.contains("640x480"),
        "{e}"
    );
    // TUM without groundtruth.txt: frames kept, none with a GT pose.
    std::fs::remove_file(d.join("groundtruth.txt")).unwrap();
    let (ds, summary) = open_quiet(&tum(&d)).unwrap();
    assert!(summary.contains("no groundtruth.txt"), "{summary}");
    assert!((0..ds.len()).all(|i| ds.frame(i).unwrap().gt_pose_wc.is_none()));
    // ScanNet without intrinsic_color.txt falls back to the published values (docs/CONVENTIONS.md §6) at 1296x968 only.
    let d = copy_fixture("scannet", "nointrinsic");
    std::fs::remove_file(d.join("intrinsic/intrinsic_color.txt")).unwrap();
    let e = open_err(&scannet(&d));
    assert!(
        e.contains("dataset.intrinsics") && e.contains("96x72"),
        "{e}"
    );
}
