//! The evaluation pipeline on an in-memory dataset with a renders folder, and
//! `vcs-slam eval` error cases.

use glam::{DQuat, DVec3};
use std::path::{Path, PathBuf};
use std::process::Command;
use vcs_slam::data::{Dataset, Frame};
use vcs_slam::eval::{EvalOptions, RenderPaths, eval_frames, evaluate};
use vcs_slam::geom::tum::{Stamped, write_tum};
use vcs_slam::img::LabelMap;
use vcs_slam::{Image, Intrinsics, Pose, Result, io};

const W: usize = 24;
const H: usize = 16;
const N: usize = 10;

struct MemDataset;

fn gt_pose(i: usize) -> Pose {
    let f = i as f64;
    Pose::new(
        DQuat::from_axis_angle(DVec3::new(0.2, 1.0, 0.1).normalize(), 0.05 * f),
        DVec3::new(0.1 * f, 0.02 * f * f, -0.05 * f),
    )
    .unwrap()
}

fn labels(i: usize) -> LabelMap {
    // Left part class 1, right part class 2, edge moving with i; one unlabelled column.
    let edge = 8 + i % 4;
    let data = (0..W * H)
        .map(|p| match p % W {
            0 => 0,
            x if x < edge => 1,
            _ => 2,
        })
        .collect();
    LabelMap::from_vec(W, H, data).unwrap()
}

impl Dataset for MemDataset {
    fn name(&self) -> String {
        "mem".into()
    }
    fn len(&self) -> usize {
        N
    }
    fn intrinsics(&self) -> Intrinsics {
        Intrinsics::new(20.0, 20.0, 11.5, 7.5, W, H).unwrap()
    }
    fn num_classes(&self) -> Option<usize> {
        Some(3)
    }
    fn frame(&self, i: usize) -> Result<Frame> {
        // Colours on the 8-bit grid so a PNG round trip is exact.
        let mut color = Image::zeros(W, H, 3);
        for (k, v) in color.data.iter_mut().enumerate() {
            *v = ((k * 7 + i * 13) % 256) as f32 / 255.0;
        }
        let mut depth = Image::filled(W, H, 1, 2.0);
        depth.data[0] = 0.0;
        Ok(Frame {
            index: i,
            timestamp: 0.1 * i as f64,
            color,
            depth,
            labels: Some(labels(i)),
            eval_labels: None,
            gt_pose_wc: if i == 3 { None } else { Some(gt_pose(i)) },
        })
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vcs_eval_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn est() -> Vec<Stamped> {
    (0..N)
        .map(|i| Stamped {
            timestamp: 0.1 * i as f64 + 0.001,
            pose: gt_pose(i),
        })
        .collect()
}

/// Writes renders equal to GT except: depth off by 0.1 m on row 0 and the
/// prediction wrong on row 1 (where the uncertainty is high).
fn write_renders(dir: &Path) {
    let ds = MemDataset;
    for t in eval_frames(N) {
        let f = ds.frame(t).unwrap();
        let p = RenderPaths::new(dir, t);
        io::write_color_png(&p.color, &f.color).unwrap();
        let mut d = f.depth.clone();
        d.data[..W].iter_mut().for_each(|v| *v += 0.1);
        io::write_exr(&p.depth, &d, 0).unwrap();
        let mut l = f.labels.clone().unwrap();
        l.data[W..2 * W]
            .iter_mut()
            .for_each(|v| *v = if *v == 1 { 2 } else { 1 });
        io::write_labels_png(&p.sem, &l).unwrap();
        let mut u = Image::zeros(W, H, 1);
        u.data[W..2 * W].fill(1.0);
        io::write_exr(&p.uncert, &u, 0).unwrap();
    }
}

#[test]
fn pipeline_on_known_renders() {
    let dir = tmp("pipe");
    write_renders(&dir);
    let m = evaluate(
        &MemDataset,
        &est(),
        "est.txt",
        Some(&dir),
        &EvalOptions::default(),
    )
    .unwrap();
    let t = m.trajectory.as_ref().unwrap();
    assert!(t.ate.cm.rmse < 1e-9, "{t:?}");
    assert_eq!((t.poses_evaluated, t.frames_without_gt), (9, 1));
    let r = m.rendering.as_ref().unwrap();
    assert_eq!(r.eval_frames, 3); // frames 0, 4, 9 of 10
    assert_eq!(r.psnr, f64::INFINITY);
    assert_eq!(r.ms_ssim, None); // 24×16 is below the MS-SSIM minimum
    // Depth: row 0 (23 valid px of 383) off by 0.1 m -> 10·23/383 cm.
    assert!(
        (r.depth_l1_cm - 10.0 * 23.0 / 383.0).abs() < 1e-4,
        "{}",
        r.depth_l1_cm
    );
    let s = m.semantic.as_ref().unwrap();
    assert_eq!(s.miou.frames, 3);
    assert!(s.miou.dataset < 1.0 && s.miou.dataset > 0.5);
    // Row 0 is the only depth-inconsistent row and its labels are right.
    assert_eq!(s.depth_inconsistent_miou.dataset, 1.0);
    let a = s.error_auroc.as_ref().unwrap();
    assert_eq!((a.mean_auroc, a.frames), (1.0, 3));
    let json = dir.join("out/metrics.json");
    m.write_json(&json).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v["rendering"]["psnr"].is_null()); // +∞ is written as null
    assert!(m.table().contains("ATE RMSE [cm]"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pipeline_errors_are_clear() {
    let dir = tmp("perr");
    let opts = EvalOptions::default();
    let e = evaluate(&MemDataset, &est()[..9], "est.txt", None, &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("est.txt") && e.contains("9 poses") && e.contains("10 frames"),
        "{e}"
    );
    let mut shifted = est();
    shifted.iter_mut().for_each(|s| s.timestamp += 5.0);
    let e = evaluate(&MemDataset, &shifted, "est.txt", None, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no pose within"), "{e}");
    // Missing render file.
    let e = evaluate(&MemDataset, &est(), "est.txt", Some(&dir), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("color_0000") && e.contains("not found"), "{e}");
    // Wrong-size render.
    write_renders(&dir);
    io::write_exr(&RenderPaths::new(&dir, 4).depth, &Image::zeros(5, 5, 1), 0).unwrap();
    let e = evaluate(&MemDataset, &est(), "est.txt", Some(&dir), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("depth_000004.exr") && e.contains("5x5x1"), "{e}");
    let bad = EvalOptions {
        max_dt_s: -1.0,
        ..opts
    };
    assert!(evaluate(&MemDataset, &est(), "est.txt", None, &bad).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

fn cli(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .arg("eval")
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn cli_error_cases() {
    let dir = tmp("cli");
    let traj = dir.join("est.txt");
    write_tum(&traj, &est()).unwrap();
    let t = traj.to_str().unwrap();
    let missing = dir.join("nope.toml");
    let (ok, err) = cli(&["--dataset", missing.to_str().unwrap(), "--traj", t]);
    assert!(!ok && err.contains("nope.toml"), "{err}");
    let no_section = dir.join("a.toml");
    std::fs::write(&no_section, "[slam]\nx = 1\n").unwrap();
    let (ok, err) = cli(&["--dataset", no_section.to_str().unwrap(), "--traj", t]);
    assert!(!ok && err.contains("missing [dataset]"), "{err}");
    let bad_key = dir.join("b.toml");
    std::fs::write(
        &bad_key,
        "[dataset]\nkind = \"replica\"\npath = \"x\"\nstrde = 2\n",
    )
    .unwrap();
    let (ok, err) = cli(&["--dataset", bad_key.to_str().unwrap(), "--traj", t]);
    assert!(!ok && err.contains("strde"), "{err}");
    let good = dir.join("c.toml");
    std::fs::write(
        &good,
        "[dataset]\nkind = \"replica\"\npath = \"/nonexistent/dataset_dir\"\n",
    )
    .unwrap();
    let cfg = vcs_slam::eval::pipeline::read_dataset_section(&good).unwrap();
    assert_eq!(
        (cfg.path.to_str(), cfg.stride),
        (Some("/nonexistent/dataset_dir"), 1)
    );
    let (ok, err) = cli(&["--dataset", good.to_str().unwrap(), "--traj", t]);
    assert!(!ok && err.contains("dataset"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_keeps_the_runs_timing_record() {
    use vcs_slam::eval::{Metrics, PhaseTimes};
    let dir = tmp("timing");
    let path = dir.join("metrics.json");
    let times = PhaseTimes {
        frames: 10,
        tracking_s: 2.0,
        mapping_s: 4.0,
        total_s: 5.0,
    };
    let run = Metrics {
        timing: Some(times.summary()),
        ..Default::default()
    };
    run.write_json(&path).unwrap();
    let eval = Metrics {
        dataset: "mem".into(),
        ..Default::default()
    };
    eval.write_json_keeping_timing(&path).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["dataset"], "mem");
    assert_eq!(v["timing"]["slam_fps"], 2.0);
    assert_eq!(v["timing"]["tracking_fps"], 5.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pipeline_same_bits_for_any_thread_count() {
    let dir = tmp("threads");
    write_renders(&dir);
    let run = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| {
                let m = evaluate(
                    &MemDataset,
                    &est(),
                    "est.txt",
                    Some(&dir),
                    &EvalOptions::default(),
                )
                .unwrap();
                serde_json::to_string(&m).unwrap()
            })
    };
    assert_eq!(run(1), run(4));
    let _ = std::fs::remove_dir_all(&dir);
}

/// MemDataset with clean eval labels and, as input labels, the labels the
/// renders of [`write_renders`] predict (row 1 flipped).
struct NoisyInput;

impl Dataset for NoisyInput {
    fn name(&self) -> String {
        "mem-noisy".into()
    }
    fn len(&self) -> usize {
        N
    }
    fn intrinsics(&self) -> Intrinsics {
        MemDataset.intrinsics()
    }
    fn num_classes(&self) -> Option<usize> {
        Some(3)
    }
    fn frame(&self, i: usize) -> Result<Frame> {
        let mut f = MemDataset.frame(i)?;
        let clean = f.labels.clone().unwrap();
        let mut input = clean.clone();
        input.data[W..2 * W]
            .iter_mut()
            .for_each(|v| *v = if *v == 1 { 2 } else { 1 });
        f.labels = Some(input);
        f.eval_labels = Some(clean);
        Ok(f)
    }
}

#[test]
fn input_labels_are_scored_like_the_render() {
    let dir = tmp("input");
    write_renders(&dir);
    let opts = EvalOptions::default();
    // Without separate clean labels there is no input-labels record.
    let m = evaluate(&MemDataset, &est(), "est.txt", Some(&dir), &opts).unwrap();
    assert!(m.semantic.as_ref().unwrap().input_labels.is_none());
    // The renders predict exactly the input labels: both rows must agree.
    let m = evaluate(&NoisyInput, &est(), "est.txt", Some(&dir), &opts).unwrap();
    let s = m.semantic.as_ref().unwrap();
    let i = s.input_labels.as_ref().expect("input labels scored");
    assert_eq!(i.miou, s.miou);
    assert_eq!(i.depth_inconsistent_miou, s.depth_inconsistent_miou);
    assert_eq!(i.boundary_f1, s.boundary_f1);
    assert!(s.miou.dataset < 1.0, "row 1 is wrong: {:?}", s.miou);
    assert!(
        m.table()
            .contains("input labels: mIoU / DI-mIoU / boundary F1")
    );
    // metrics.json round trip, and an old record without the field still reads.
    let json = dir.join("m.json");
    m.write_json(&json).unwrap();
    let text = std::fs::read_to_string(&json).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["semantic"]["input_labels"]["miou"].is_object());
    v["semantic"]
        .as_object_mut()
        .unwrap()
        .remove("input_labels");
    std::fs::write(&json, v.to_string()).unwrap();
    let old = vcs_slam::eval::Metrics::read_json(&json).unwrap();
    assert!(old.semantic.unwrap().input_labels.is_none());
    let _ = std::fs::remove_dir_all(&dir);
}
