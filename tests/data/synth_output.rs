//! End-to-end: written files match the in-memory frames, output is
//! byte-identical for the same config and seed (any thread count), different
//! for another seed, and bad configs give errors naming the key.

use std::path::{Path, PathBuf};
use vcs_slam::data::synth::{Generator, SynthConfig, WriteOptions, write_sequence};
use vcs_slam::{Error, io};

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("vcs_synth_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn tiny(seed: u64) -> SynthConfig {
    let text = format!(
        r#"
seed = {seed}
frames = 5
[camera]
width = 64
height = 48
fx = 44.0
fy = 44.0
[scene]
layout = "office"
size = [6.0, 4.5, 2.8]
[sensor]
depth_noise_k = 0.002
edge_missing_threshold = 0.1
edge_missing_dilate = 1
max_range = 4.0
color_noise = 0.01
[corruption]
occlusion_bleed_px = 2
surface_bleed_px = 2
blobs_per_frame = 1.0
blob_radius = 4.0
"#
    );
    SynthConfig::from_toml(&text).unwrap()
}

fn write(cfg: &SynthConfig, dir: &Path, preview: bool) -> Generator {
    let g = Generator::new(cfg).unwrap();
    let opts = WriteOptions {
        preview,
        preview_every: 2,
    };
    write_sequence(&g, dir, &opts, &|| {}).unwrap();
    g
}

/// Every file under `dir`, relative path -> bytes, sorted.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn files_read_back_equal_the_frames() {
    let dir = tmp("e2e");
    let g = write(&tiny(5), &dir, true);
    let traj = std::fs::read_to_string(dir.join("traj.txt")).unwrap();
    let rows: Vec<&str> = traj.lines().collect();
    assert_eq!(rows.len(), 5);
    for (i, row) in rows.iter().enumerate() {
        let f = g.frame(i).unwrap();
        let c = io::read_color(&dir.join(format!("results/frame{i:06}.png"))).unwrap();
        assert!(c.same_shape(&f.color));
        for (a, b) in c.data.iter().zip(&f.color.data) {
            assert!((a - b).abs() <= 0.5 / 255.0 + 1e-6);
        }
        let d = io::read_depth_png(&dir.join(format!("results/depth{i:06}.png")), 6553.5).unwrap();
        let mut missing = 0;
        for (a, b) in d.data.iter().zip(&f.depth.data) {
            assert!((a - b).abs() <= 0.5 / 6553.5 + 1e-6, "{a} vs {b}");
            missing += (*b == 0.0) as usize;
        }
        assert!(missing > 0, "the sensor model should drop some depth");
        let li = io::read_labels_png(&dir.join(format!("semantic_class/semantic_class_{i}.png")))
            .unwrap();
        let lc =
            io::read_labels_png(&dir.join(format!("semantic_class_clean/semantic_class_{i}.png")))
                .unwrap();
        assert_eq!(li, f.labels_input);
        assert_eq!(lc, f.labels_clean);
        let vals: Vec<f64> = row.split_whitespace().map(|v| v.parse().unwrap()).collect();
        let pose = vcs_slam::Pose::from_row_major(&vals.try_into().unwrap()).unwrap();
        let err = pose.inverse().compose(&f.pose_wc);
        assert!(err.translation.length() < 1e-12 && err.rotation_angle() < 1e-7);
    }
    assert!(dir.join("preview/frame000000.png").exists());
    assert!(dir.join("preview/frame000004.png").exists());
    assert!(!dir.join("preview/frame000001.png").exists());
    let grid = io::read_color(&dir.join("preview/frame000000.png")).unwrap();
    assert_eq!((grid.width, grid.height), (4 * 64, 48));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scene.json")).unwrap()).unwrap();
    assert_eq!(meta["depth_scale"], 6553.5);
    assert_eq!(meta["num_classes"], 27);
    assert_eq!(meta["intrinsics"]["cx"], 31.5);
    assert_eq!(meta["intrinsics"]["width"], 64);
    assert_eq!(meta["classes"][1]["name"], "wall");
    assert_eq!(meta["generator"]["seed"], 5);
    assert_eq!(meta["generator"]["scene"]["layout"], "office");
    // The recorded config regenerates the same sequence.
    let again: SynthConfig = serde_json::from_value(meta["generator"].clone()).unwrap();
    assert_eq!(again, g.config().clone());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn same_seed_same_bytes_any_thread_count_other_seed_differs() {
    let (a, b, c) = (tmp("det_a"), tmp("det_b"), tmp("det_c"));
    write(&tiny(7), &a, true);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| write(&tiny(7), &b, true));
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa.len(), 5 * 4 + 2 + 3);
    assert!(fa == fb, "same config and seed must give identical bytes");
    write(&tiny(8), &c, false);
    let fc = files(&c);
    let differ = |name: &str| {
        let get = |v: &Vec<(PathBuf, Vec<u8>)>| {
            v.iter()
                .find(|(p, _)| p == Path::new(name))
                .unwrap()
                .1
                .clone()
        };
        get(&fa) != get(&fc)
    };
    assert!(differ("traj.txt"));
    assert!(differ("results/frame000003.png"));
    assert!(differ("semantic_class/semantic_class_3.png"));
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

fn key_of(text: &str) -> String {
    match SynthConfig::from_toml(text) {
        Err(Error::Config { key, .. }) => key,
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn bad_configs_name_the_key() {
    let base = "[scene]\nlayout = \"office\"\nsize = [6.0, 4.5, 2.8]\n";
    assert_eq!(
        key_of(&format!(
            "{base}[camera]\nwidth = 64\nheight = 48\nfx = 1.0\nfy = 1.0\nfocal = 3.0\n"
        )),
        "camera.focal"
    );
    assert_eq!(
        key_of(&format!(
            "{base}[camera]\nwidth = \"x\"\nheight = 48\nfx = 1.0\nfy = 1.0\n"
        )),
        "camera.width"
    );
    assert_eq!(
        key_of(&format!("{base}[sensor]\ndepth_noise_k = -1.0\n")),
        "sensor.depth_noise_k"
    );
    assert_eq!(
        key_of(&format!("{base}[corruption]\nsurface_bleed_rate = 1.5\n")),
        "corruption.surface_bleed_rate"
    );
    assert_eq!(
        key_of(&format!("{base}[output]\ncolor_format = \"bmp\"\n")),
        "output.color_format"
    );
    assert_eq!(key_of(&format!("frmaes = 3\n{base}")), "frmaes");
    assert_eq!(key_of("frames = 0\n"), "frames");
    assert_eq!(key_of("[scene]\nsize = [6.0, 4.5, 2.8]\n"), "scene.layout");
    assert_eq!(
        key_of("[scene]\nlayout = \"castle\"\nsize = [6.0, 4.5, 2.8]\n"),
        "scene.layout"
    );
    assert_eq!(
        key_of(&format!("{base}[path]\nheight = 9.0\n")),
        "path.height"
    );
    // A path that cannot keep its margin is refused, naming the frame.
    let err =
        Generator::new(&SynthConfig::from_toml(&format!("{base}[path]\nmargin = 0.99\n")).unwrap())
            .err()
            .unwrap()
            .to_string();
    assert!(err.contains("path") && err.contains("frame"), "{err}");
    // A missing file names the file.
    let e = SynthConfig::from_file(Path::new("/nonexistent/x.toml")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/x.toml"));
}

#[test]
fn cli_writes_a_sequence_with_previews() {
    let dir = tmp("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("tiny.toml");
    std::fs::write(
        &cfg,
        "frames = 40\n[camera]\nwidth = 32\nheight = 24\nfx = 22.0\nfy = 22.0\n\
         [scene]\nlayout = \"bedroom\"\nsize = [4.5, 4.2, 2.6]\n",
    )
    .unwrap();
    let out = dir.join("seq");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .args(["synth", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .args(["--frames", "31", "--preview"])
        .status()
        .unwrap();
    assert!(status.success());
    assert!(out.join("results/frame000030.png").exists());
    assert!(!out.join("results/frame000031.png").exists());
    assert!(out.join("preview/frame000000.png").exists());
    assert!(out.join("preview/frame000030.png").exists());
    // A bad key fails with a message naming it.
    std::fs::write(&cfg, "[camera]\nwidht = 3\n").unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .args(["synth", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("camera.widht"));
    let _ = std::fs::remove_dir_all(&dir);
}
