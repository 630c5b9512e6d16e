//! A tiny generated Replica-layout sequence (64×48 × 12 frames) and a fast
//! config for the run-driver tests (stop, resume, bad frames, signals).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use vcs_slam::slam::SlamConfig;

pub const FRAMES: usize = 12;

const SCENE: &str = r#"
seed = 5
frames = 12
[camera]
width = 64
height = 48
fx = 44.0
fy = 44.0
[scene]
layout = "living_room"
size = [5.0, 4.0, 2.7]
[path]
speed = 0.01
[render]
supersample = 1
"#;

/// A fresh temporary folder for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vcs_slam_run_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Generates the sequence into `dir/data` and returns its path.
pub fn dataset(dir: &Path) -> PathBuf {
    dataset_from(dir, SCENE)
}

/// Generates the sequence of the generator config `scene` (TOML text) into
/// `dir/data` and returns its path.
pub fn dataset_from(dir: &Path, scene: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let cfg = dir.join("scene.toml");
    std::fs::write(&cfg, scene).unwrap();
    let data = dir.join("data");
    vcs_slam::slam::generate::generate(&cfg, &data).unwrap();
    data
}

/// The `--set` overrides of a fast run named `name` on `data`.
pub fn sets(data: &Path, name: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "tracking.iterations=6",
        "mapping.iterations=5",
        "mapping.first_iterations=15",
        "mapping.every=3",
        "mapping.keyframe_every=2",
        "seed=11",
        "eval.lpips=false",
        "eval.report=false",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push(format!("dataset.path={}", data.display()));
    v.push(format!("name={name}"));
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

pub fn config(data: &Path, name: &str, extra: &[&str]) -> SlamConfig {
    let mut c = SlamConfig::resolve(None, None, &sets(data, name, extra)).unwrap();
    c.generate = None;
    c
}

/// A config file for the binary, written into `dir`.
pub fn config_file(dir: &Path, data: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, config(data, name, extra).to_toml().unwrap()).unwrap();
    p
}

/// `metrics.json` as JSON, with the wall-clock parts (timing, peak RSS) removed.
pub fn metrics_without_clock(run: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(run.join("metrics.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    if let Some(r) = v.get_mut("run").and_then(|r| r.as_object_mut()) {
        r.remove("peak_rss_bytes");
    }
    v
}

/// `frames.csv` without its two wall-time columns.
pub fn frames_without_clock(run: &Path) -> String {
    std::fs::read_to_string(run.join("frames.csv"))
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[..f.len() - 2].join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every output that must be bit-identical between two runs of the same
/// config: asserts they are.
pub fn assert_same_outputs(a: &Path, b: &Path) {
    for f in ["map.ply", "traj_est.txt", "traj_gt.txt"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
    assert_eq!(frames_without_clock(a), frames_without_clock(b));
    assert_eq!(metrics_without_clock(a), metrics_without_clock(b));
    let mut names: Vec<_> = std::fs::read_dir(a.join("renders"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert!(!names.is_empty());
    for n in names {
        let (x, y) = (
            std::fs::read(a.join("renders").join(&n)).unwrap(),
            std::fs::read(b.join("renders").join(&n)).unwrap(),
        );
        assert!(x == y, "renders/{} differs", n.to_string_lossy());
    }
}

/// Lines of a TUM trajectory file (comments aside).
pub fn poses_in(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .count()
}
