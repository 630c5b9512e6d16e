//! End to end: generate a tiny synthetic sequence with the synth API into a
//! temporary folder, run the full method through `slam::run::run`, and check
//! the run folder and real accuracy bounds from its metrics.

use std::path::PathBuf;
use vcs_slam::slam::SlamConfig;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vcs_slam_e2e_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SCENE: &str = r#"
seed = 3
frames = 15
[camera]
width = 96
height = 72
fx = 66.0
fy = 66.0
[scene]
layout = "living_room"
size = [5.0, 4.0, 2.7]
[path]
speed = 0.01
[render]
supersample = 1
"#;

#[test]
fn tiny_sequence_end_to_end() {
    let dir = tmp("run");
    let scene_cfg = dir.join("scene.toml");
    std::fs::write(&scene_cfg, SCENE).unwrap();
    let data = dir.join("tiny");
    let cfg = SlamConfig::resolve(
        None,
        None,
        &[
            format!("dataset.path={}", data.display()),
            format!("generate={}", scene_cfg.display()),
            "name=tiny".into(),
        ],
    )
    .unwrap();
    let msg = vcs_slam::slam::run::ensure_dataset(&cfg).unwrap();
    assert!(msg.unwrap().contains("15 frames"));
    let mut seen = 0;
    let out = vcs_slam::slam::run::run(&cfg, &dir.join("runs"), None, &mut |r, _, n| {
        assert_eq!(n, 15);
        assert_eq!(r.t, seen);
        seen += 1;
    })
    .unwrap();
    assert_eq!(seen, 15);
    let run = dir.join("runs/tiny");
    for f in [
        "config.toml",
        "traj_est.txt",
        "traj_gt.txt",
        "map.ply",
        "metrics.json",
        "log.txt",
    ] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    for t in [0, 4, 9, 14] {
        for f in [
            "color_{t}.png",
            "depth_{t}.exr",
            "sem_{t}.png",
            "sem_palette_{t}.png",
            "uncert_{t}.exr",
        ] {
            let p = run
                .join("renders")
                .join(f.replace("{t}", &format!("{t:06}")));
            assert!(p.is_file(), "{} missing", p.display());
        }
    }
    // The written config reproduces the run.
    let back = SlamConfig::from_file(&run.join("config.toml")).unwrap();
    assert_eq!(back, cfg);
    let m = &out.metrics;
    let ate = m.trajectory.as_ref().unwrap().ate.cm.rmse;
    let r = m.rendering.as_ref().unwrap();
    let s = m.semantic.as_ref().unwrap();
    let miou = s.miou.get(vcs_slam::eval::MiouProtocol::VisibleSubset);
    eprintln!(
        "tiny: ATE {ate:.3} cm, PSNR {:.2} dB, depth L1 {:.3} cm, mIoU {:.2}%, {} Gaussians",
        r.psnr,
        r.depth_l1_cm,
        100.0 * miou,
        out.num_gaussians
    );
    assert!(ate < 1.5, "ATE {ate} cm");
    assert!(r.psnr > 27.0, "PSNR {}", r.psnr);
    assert!(r.depth_l1_cm < 3.5, "depth L1 {} cm", r.depth_l1_cm);
    assert!(miou > 0.8, "mIoU {miou}");
    let _ = std::fs::remove_dir_all(&dir);
}
