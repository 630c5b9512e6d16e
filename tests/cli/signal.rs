//! Real signals to the built binary: SIGINT (Ctrl-C) or SIGTERM stops
//! `vcs-slam run` after the current frame with partial outputs, a checkpoint
//! and exit status 128 + signal; `--resume` then finishes with the same bits
//! as an uninterrupted run; a second Ctrl-C ends the process at once.
#![cfg(unix)]

use crate::run_support;

use run_support::*;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_vcs-slam");

/// A longer sequence than the default helper's, so a signal sent after
/// frame 3 arrives while frames are still being processed.
const SCENE: &str = r#"
seed = 5
frames = 60
[camera]
width = 48
height = 36
fx = 33.0
fy = 33.0
[scene]
layout = "living_room"
size = [5.0, 4.0, 2.7]
[path]
speed = 0.01
[render]
supersample = 1
"#;

fn spawn(args: &[&str]) -> Child {
    Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits (polling, bounded) until `log.txt` of `run` contains `needle`.
fn wait_for_log(child: &mut Child, run: &Path, needle: &str) {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        if std::fs::read_to_string(run.join("log.txt")).is_ok_and(|l| l.contains(needle)) {
            return;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("vcs-slam exited ({st}) before its log showed `{needle}`");
        }
        assert!(Instant::now() < deadline, "no `{needle}` in the log");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn kill(child: &Child, sig: &str) {
    let st = Command::new("kill")
        .args([&format!("-{sig}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

fn metrics(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn sigint_keeps_partial_outputs_and_resume_matches_an_uninterrupted_run() {
    let dir = tmp("sigint");
    let data = dataset_from(&dir, SCENE);
    let cfg = config_file(&dir, &data, "sig", &[]);
    let cfg = cfg.to_str().unwrap();
    let runs = dir.join("b");
    let mut child = spawn(&[
        "run",
        "--config",
        cfg,
        "--quiet",
        "--runs",
        runs.to_str().unwrap(),
    ]);
    let run = runs.join("sig");
    wait_for_log(&mut child, &run, "frame     3 ");
    kill(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("SIGINT") && err.contains("--resume"), "{err}");
    let m = metrics(&run);
    let done = m["run"]["frames_processed"].as_u64().unwrap() as usize;
    assert!((4..60).contains(&done), "{m}");
    assert_eq!(m["run"]["complete"], false);
    assert!(m["run"]["stop_reason"].as_str().unwrap().contains("SIGINT"));
    assert_eq!(poses_in(&run.join("traj_est.txt")), done);
    assert!(run.join("map.ply").is_file());
    let log = std::fs::read_to_string(run.join("log.txt")).unwrap();
    assert!(log.lines().last().unwrap().contains("SIGINT"), "{log}");
    assert!(run.join(vcs_slam::slam::checkpoint::FILE).is_file());

    let st = Command::new(BIN)
        .args(["run", "--quiet", "--resume", run.to_str().unwrap()])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let st = Command::new(BIN)
        .args([
            "run",
            "--config",
            cfg,
            "--quiet",
            "--runs",
            dir.join("a").to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    assert_same_outputs(&dir.join("a/sig"), &run);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_stops_too_and_a_second_ctrl_c_exits_at_once() {
    let dir = tmp("sigterm");
    let data = dataset_from(&dir, SCENE);
    // The report makes writing the outputs take long enough to send the
    // second signal while it runs.
    let cfg = config_file(&dir, &data, "term", &["eval.report=true"]);
    let cfg = cfg.to_str().unwrap();
    let runs = dir.join("runs");
    let args = [
        "run",
        "--config",
        cfg,
        "--quiet",
        "--runs",
        runs.to_str().unwrap(),
    ];
    let run = runs.join("term");

    let mut child = spawn(&args);
    wait_for_log(&mut child, &run, "frame     2 ");
    kill(&child, "TERM");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(143));
    assert!(
        metrics(&run)["run"]["stop_reason"]
            .as_str()
            .unwrap()
            .contains("SIGTERM")
    );

    // First Ctrl-C: the run starts writing its outputs ("STOPPING" in the
    // log); the second ends the process by the signal, before they are done.
    // That window is short, so a few tries are allowed.
    let mut killed = false;
    for _ in 0..4 {
        let _ = std::fs::remove_dir_all(&run);
        let mut child = spawn(&args);
        wait_for_log(&mut child, &run, "frame     2 ");
        kill(&child, "INT");
        wait_for_log(&mut child, &run, "STOPPING");
        kill(&child, "INT");
        let st = child.wait().unwrap();
        if st.signal() == Some(2) {
            killed = true;
            break;
        }
        assert_eq!(st.code(), Some(130), "{st}");
    }
    assert!(
        killed,
        "a second SIGINT never ended the process by the signal"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
