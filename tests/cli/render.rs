//! `vcs-slam render` end to end, and the camera JSON reader's errors.

use std::path::PathBuf;
use std::process::Command;
use vcs_slam::geom::read_camera_json;
use vcs_slam::map::ply::write_ply;
use vcs_slam::map::{GaussianMap, ScaleKind};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vcs_cli_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const CAMERA: &str = r#"{
  "intrinsics": {"fx": 40.0, "fy": 40.0, "cx": 15.5, "cy": 11.5, "width": 32, "height": 24},
  "camera_to_world": [1, 0, 0, 0.1,  0, 1, 0, 0,  0, 0, 1, -0.5,  0, 0, 0, 1]
}"#;

#[test]
fn camera_json_reads_row_major_camera_to_world() {
    let d = dir("cam");
    let p = d.join("camera.json");
    std::fs::write(&p, CAMERA).unwrap();
    let (k, pose_cw) = read_camera_json(&p).unwrap();
    assert_eq!((k.width, k.height, k.fx, k.cx), (32, 24, 40.0, 15.5));
    // Camera centre = translation column of T_wc.
    let c = pose_cw.camera_centre();
    assert!((c.x - 0.1).abs() < 1e-12 && (c.z + 0.5).abs() < 1e-12);
    for (bad, key) in [
        (
            CAMERA.replace("\"fx\": 40.0", "\"fx\": \"a\""),
            "intrinsics.fx",
        ),
        (
            CAMERA.replace("\"width\": 32", "\"width\": 0"),
            "intrinsics.width",
        ),
        (CAMERA.replace("0, 0, 0, 1]", "0, 0, 1]"), "camera_to_world"),
        (
            CAMERA.replace("[1, 0, 0, 0.1", "[2, 0, 0, 0.1"),
            "camera_to_world",
        ),
        (CAMERA.replace("camera_to_world", "pose"), "camera_to_world"),
        ("{ not json".to_string(), "invalid JSON"),
    ] {
        std::fs::write(&p, &bad).unwrap();
        let e = read_camera_json(&p).unwrap_err().to_string();
        assert!(
            e.contains(key) && e.contains("camera.json"),
            "`{e}` should name `{key}`"
        );
    }
}

#[test]
fn render_command_writes_all_images() {
    let d = dir("run");
    let mut m = GaussianMap::new(ScaleKind::Isotropic, 4);
    for i in 0..5 {
        let f = i as f32;
        let mut sem = [0.0; 4];
        sem[1 + i % 3] = 3.0;
        m.push(
            [0.1 * f - 0.2, 0.05 * f, 1.5],
            &[-3.0],
            [1.0, 0.0, 0.0, 0.0],
            2.0,
            [0.9, 0.2 * f, 0.1],
            &sem,
            0,
        )
        .unwrap();
    }
    write_ply(&d.join("map.ply"), &m).unwrap();
    std::fs::write(d.join("camera.json"), CAMERA).unwrap();
    let out = d.join("out");
    let st = Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .args(["--threads", "1", "render", "--map"])
        .arg(d.join("map.ply"))
        .arg("--camera")
        .arg(d.join("camera.json"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for f in ["color.png", "depth.exr", "silhouette.png", "semantic.png"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let depth = vcs_slam::io::read_exr(&out.join("depth.exr")).unwrap();
    assert_eq!((depth.width, depth.height), (32, 24));
    assert!(depth.data.iter().any(|&v| v > 0.5));
    let col = vcs_slam::io::read_color(&out.join("color.png")).unwrap();
    assert!(col.data.iter().any(|&v| v > 0.3));
    // A missing map file is reported with its name.
    let st = Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .args(["render", "--map", "nope.ply", "--camera", "c.json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("nope.ply"));
}
