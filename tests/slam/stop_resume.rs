//! Runs that stop early keep what they did, and continue bit for bit:
//! partial outputs after a bad frame, a stop request and an invalid value;
//! checkpoints and `resume` (also from an older checkpoint beside a
//! half-written one); `dataset.on_bad_frame = "skip"`; `map.max_gaussians`.

use crate::run_support;
use crate::slam_common;

use run_support::*;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use vcs_slam::Error;
use vcs_slam::slam::checkpoint;
use vcs_slam::slam::run::{RunOptions, resume, run, run_with};

fn metrics(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap()
}

fn last_log_line(run: &Path) -> String {
    let log = std::fs::read_to_string(run.join("log.txt")).unwrap();
    log.lines().last().unwrap().to_string()
}

/// Partial outputs of a run that stopped after `frames` processed frames.
fn assert_partial(run: &Path, frames: usize, reason: &str) {
    assert_eq!(poses_in(&run.join("traj_est.txt")), frames);
    assert_eq!(poses_in(&run.join("traj_gt.txt")), frames);
    assert!(run.join("map.ply").is_file());
    assert_eq!(
        std::fs::read_to_string(run.join("frames.csv"))
            .unwrap()
            .lines()
            .count(),
        frames + 1
    );
    let m = metrics(run);
    let r = &m["run"];
    assert_eq!(r["complete"], false, "{m}");
    assert_eq!(r["frames_processed"], frames);
    assert_eq!(r["last_frame"], frames - 1);
    assert!(r["stop_reason"].as_str().unwrap().contains(reason), "{r}");
    assert_eq!(m["frames"], frames);
    assert!(m["trajectory"]["poses_evaluated"] == frames, "{m}");
    let last = last_log_line(run);
    assert!(
        last.starts_with("error: ") && last.contains(reason),
        "{last}"
    );
}

#[test]
fn stop_checkpoint_resume_is_bit_identical() {
    let dir = tmp("resume");
    let data = dataset(&dir);
    // The reference: one uninterrupted run (it checkpoints, then removes
    // the checkpoint when it completes).
    let cfg = config(&data, "r", &["checkpoint_every=4"]);
    let full = run(&cfg, &dir.join("a"), None, &mut |_, _, _| {}).unwrap();
    assert!(full.metrics.run.as_ref().unwrap().complete);
    let a = dir.join("a/r");
    assert!(!a.join(checkpoint::FILE).exists());
    let log = std::fs::read_to_string(a.join("log.txt")).unwrap();
    assert_eq!(log.matches("checkpoint after frame").count(), 2, "{log}");

    // Stopped by a request after 7 frames: partial outputs and a checkpoint.
    let done = AtomicUsize::new(0);
    let stop = || (done.load(Ordering::SeqCst) >= 7).then(|| "test stop".to_string());
    let opts = RunOptions {
        stop: Some(&stop),
        ..Default::default()
    };
    let e = run_with(&cfg, &dir.join("b"), &opts, &mut |_, _, _| {
        done.fetch_add(1, Ordering::SeqCst);
    })
    .unwrap_err();
    assert!(matches!(e.root(), Error::Interrupted { .. }), "{e}");
    assert!(matches!(e, Error::Stopped { frames: 7, .. }), "{e}");
    let b = dir.join("b/r");
    assert_partial(&b, 7, "test stop");
    assert!(b.join(checkpoint::FILE).is_file());
    let ck = checkpoint::read(&b.join(checkpoint::FILE)).unwrap();
    assert_eq!(ck.progress.next_frame, 7);
    assert_eq!(ck.system.poses_cw.len(), 7);

    // Resumed: the same bits as the uninterrupted run.
    let out = resume(&b, &RunOptions::default(), &mut |_, _, _| {}).unwrap();
    assert_eq!(out.num_gaussians, full.num_gaussians);
    assert_same_outputs(&a, &b);
    assert!(!b.join(checkpoint::FILE).exists());
    let log = std::fs::read_to_string(b.join("log.txt")).unwrap();
    assert!(
        log.contains("resumed from") && log.contains("at frame 7 of 12"),
        "{log}"
    );
    // Nothing left to resume.
    let e = resume(&b, &RunOptions::default(), &mut |_, _, _| {}).unwrap_err();
    assert!(e.to_string().contains(checkpoint::FILE), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_from_an_older_checkpoint_beside_a_half_written_one() {
    let dir = tmp("torn");
    let data = dataset(&dir);
    let cfg = config(&data, "t", &["checkpoint_every=3"]);
    run(&cfg, &dir.join("a"), None, &mut |_, _, _| {}).unwrap();
    let a = dir.join("a/t");

    // Keep the checkpoint taken after frame 2, as if the later writes had
    // never completed; the progress callback runs before each checkpoint.
    let c = dir.join("c/t");
    let saved = dir.join("after3.safetensors");
    let done = AtomicUsize::new(0);
    let stop = || (done.load(Ordering::SeqCst) >= 8).then(|| "test stop".to_string());
    let opts = RunOptions {
        stop: Some(&stop),
        ..Default::default()
    };
    let e = run_with(&cfg, &dir.join("c"), &opts, &mut |r, _, _| {
        done.fetch_add(1, Ordering::SeqCst);
        if r.t == 4 {
            std::fs::copy(c.join(checkpoint::FILE), &saved).unwrap();
        }
    })
    .unwrap_err();
    assert!(matches!(e, Error::Stopped { frames: 8, .. }), "{e}");
    assert_eq!(checkpoint::read(&saved).unwrap().progress.next_frame, 3);
    // A kill in the middle of the next write: the newest checkpoint's first
    // half under the temporary name, the older complete one in place.
    let newest = std::fs::read(c.join(checkpoint::FILE)).unwrap();
    std::fs::write(c.join(checkpoint::TEMP_FILE), &newest[..newest.len() / 2]).unwrap();
    std::fs::copy(&saved, c.join(checkpoint::FILE)).unwrap();
    resume(&c, &RunOptions::default(), &mut |_, _, _| {}).unwrap();
    assert!(!c.join(checkpoint::TEMP_FILE).exists());
    assert_same_outputs(&a, &c);
    let log = std::fs::read_to_string(c.join("log.txt")).unwrap();
    assert!(
        log.contains("removed an unfinished checkpoint.safetensors.tmp"),
        "{log}"
    );

    // A damaged checkpoint itself is an error naming it, never a panic.
    std::fs::write(c.join(checkpoint::FILE), &newest[..newest.len() / 2]).unwrap();
    let e = resume(&c, &RunOptions::default(), &mut |_, _, _| {}).unwrap_err();
    assert!(e.to_string().contains("checkpoint.safetensors"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_frame_fail_keeps_partial_outputs_and_resumes_once_fixed() {
    let dir = tmp("badframe");
    let data = dataset(&dir);
    let cfg = config(&data, "f", &[]);
    run(&cfg, &dir.join("a"), None, &mut |_, _, _| {}).unwrap();
    // Truncate frame 5's depth, as in the issue.
    let depth = data.join("results/depth000005.png");
    let good = std::fs::read(&depth).unwrap();
    std::fs::write(&depth, &good[..good.len() / 2]).unwrap();
    let e = run(&cfg, &dir.join("b"), None, &mut |_, _, _| {}).unwrap_err();
    assert!(e.to_string().contains("depth000005.png"), "{e}");
    assert!(matches!(e, Error::Stopped { frames: 5, .. }), "{e}");
    let b = dir.join("b/f");
    assert_partial(&b, 5, "depth000005.png");
    // Stopped between frames: a checkpoint; with the file repaired the run
    // continues to the same bits as if nothing had happened.
    assert!(b.join(checkpoint::FILE).is_file());
    std::fs::write(&depth, &good).unwrap();
    resume(&b, &RunOptions::default(), &mut |_, _, _| {}).unwrap();
    assert_same_outputs(&dir.join("a/f"), &b);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn skip_policy_logs_counts_and_continues() {
    let dir = tmp("skip");
    let data = dataset(&dir);
    // Frame 0 (so frame 1 seeds the map) and frame 6 are bad.
    for f in ["results/depth000000.png", "results/frame000006.png"] {
        let p = data.join(f);
        let b = std::fs::read(&p).unwrap();
        std::fs::write(&p, &b[..b.len() / 3]).unwrap();
    }
    let cfg = config(
        &data,
        "s",
        &["dataset.on_bad_frame=skip", "eval.report=true"],
    );
    let out = run(&cfg, &dir.join("runs"), None, &mut |_, _, _| {}).unwrap();
    let rdir = dir.join("runs/s");
    let r = out.metrics.run.as_ref().unwrap();
    assert!(r.complete);
    assert_eq!(r.frames_skipped, 2);
    assert_eq!(r.frames_processed, FRAMES - 2);
    assert_eq!(r.skipped[0].frame, 0);
    assert!(r.skipped[0].reason.contains("depth000000.png"), "{r:?}");
    assert_eq!(r.skipped[1].frame, 6);
    assert!(r.skipped[1].reason.contains("frame000006.png"), "{r:?}");
    assert_eq!(metrics(&rdir)["run"]["frames_skipped"], 2);
    assert_eq!(poses_in(&rdir.join("traj_est.txt")), FRAMES - 2);
    let log = std::fs::read_to_string(rdir.join("log.txt")).unwrap();
    assert_eq!(log.matches("SKIPPED").count(), 2, "{log}");
    assert!(
        log.contains("frame     6  SKIPPED") && log.contains("frame000006.png"),
        "{log}"
    );
    // Tracking went on from the prediction: the trajectory stays about as
    // accurate as with every frame (the frames themselves are intact here).
    let ate = out.metrics.trajectory.as_ref().unwrap().ate.cm.rmse;
    let clean = dataset(&dir.join("clean"));
    let full = run(
        &config(&clean, "s", &[]),
        &dir.join("full"),
        None,
        &mut |_, _, _| {},
    )
    .unwrap();
    let ate_full = full.metrics.trajectory.as_ref().unwrap().ate.cm.rmse;
    eprintln!("ATE skipping frames 0 and 6: {ate:.3} cm; every frame: {ate_full:.3} cm");
    assert!(ate < 2.0 * ate_full + 0.5, "ATE {ate} cm vs {ate_full} cm");
    // The default policy stops at frame 0 instead.
    let cfg = config(&data, "s", &[]);
    let e = run(&cfg, &dir.join("fail"), None, &mut |_, _, _| {}).unwrap_err();
    assert!(matches!(e, Error::Stopped { frames: 0, .. }), "{e}");
    assert!(e.to_string().contains("depth000000.png"), "{e}");
    let m = metrics(&dir.join("fail/s"));
    assert_eq!(m["run"]["complete"], false);
    assert_eq!(m["run"]["last_frame"], serde_json::Value::Null);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn invalid_map_value_stops_with_partial_outputs() {
    let dir = tmp("invalid");
    let data = dataset(&dir);
    // A mean learning rate that overflows f32 on the first mapping step
    // after frame 0's: the map check after the round stops the run.
    let cfg = config(
        &data,
        "i",
        &["mapping.lr_means=1e39", "mapping.first_iterations=1"],
    );
    let e = run(&cfg, &dir.join("runs"), None, &mut |_, _, _| {}).unwrap_err();
    let rdir = dir.join("runs/i");
    assert!(matches!(e, Error::Stopped { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("gaussian map") || msg.contains("non-finite"),
        "{msg}"
    );
    let m = metrics(&rdir);
    assert_eq!(m["run"]["complete"], false);
    assert!(last_log_line(&rdir).contains(&e.root().to_string()));
    // The state broke midway through a frame: no checkpoint of it.
    assert!(!rdir.join(checkpoint::FILE).exists());
    let log = std::fs::read_to_string(rdir.join("log.txt")).unwrap();
    assert!(log.contains("no checkpoint of this state"), "{log}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn max_gaussians_bounds_the_map_and_says_so() {
    let dir = tmp("cap");
    let data = dataset(&dir);
    let cfg = config(&data, "m", &["map.max_gaussians=1200"]);
    let out = run(&cfg, &dir.join("runs"), None, &mut |r, _, _| {
        assert!(r.num_gaussians <= 1200, "{}", r.num_gaussians);
        if r.t == 0 {
            // 64 × 48 valid pixels would seed 3072.
            assert_eq!(r.added, 1200);
            assert!(r.limited_from.unwrap() > 1200);
        }
    })
    .unwrap();
    assert!(out.num_gaussians <= 1200);
    let log = std::fs::read_to_string(dir.join("runs/m/log.txt")).unwrap();
    assert!(
        log.contains("frame 0: map.max_gaussians = 1200 limited densification: added 1200 of"),
        "{log}"
    );
    let rss = out.metrics.run.as_ref().unwrap().peak_rss_bytes;
    if cfg!(target_os = "linux") {
        assert!(rss.unwrap() > 1_000_000, "{rss:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The checkpoint codec at the `System` level: written after 4 frames,
/// read back, continued for 3 more; the same bits as 7 frames in one go.
#[test]
fn system_from_checkpoint_continues_with_the_same_bits() {
    // A fixed interval, then the new-content trigger (which reads the
    // latest mapped frame from the state) firing between fixed frames.
    let fixed = continue_from_checkpoint(
        1,
        &[
            "mapping.every=3",
            "mapping.new_content_trigger=0",
            "mapping.residual_trigger=0",
        ],
    );
    assert_eq!(fixed, [0, 3, 6]);
    // The residual trigger alone (its reference is part of the state), at a
    // ratio low enough to fire on slow motion.
    let residual = continue_from_checkpoint(
        1,
        &[
            "mapping.every=6",
            "mapping.new_content_trigger=0",
            "mapping.residual_trigger=1.001",
        ],
    );
    assert!(
        residual.iter().any(|&t| t % 6 != 0),
        "the residual trigger never fired: mapped {residual:?}"
    );
    // Fast motion (~17 cm and 6° a frame).
    let adaptive =
        continue_from_checkpoint(15, &["mapping.every=5", "mapping.new_content_trigger=0.1"]);
    assert!(
        adaptive.iter().any(|&t| t % 5 != 0),
        "the trigger never fired: mapped {adaptive:?}"
    );
}

/// Runs [`system_from_checkpoint_continues_with_the_same_bits`] with the
/// config overrides `sets` on the box room's trajectory sampled every
/// `step` poses; returns the frames the full run mapped.
fn continue_from_checkpoint(step: usize, sets: &[&str]) -> Vec<usize> {
    use vcs_slam::slam::System;
    use vcs_slam::slam::checkpoint::RunProgress;
    let intr = slam_common::intrinsics(40, 30);
    let base = [
        "tracking.iterations=6",
        "mapping.iterations=5",
        "mapping.first_iterations=10",
        "mapping.keyframe_every=2",
        "seed=3",
    ];
    let cfg = slam_common::overridden(&base, sets);
    let frame = |i| slam_common::frame(i, &intr, &slam_common::trajectory(step * i));
    let mut a = System::new(cfg.clone(), intr, slam_common::CLASSES).unwrap();
    let mut mapped = Vec::new();
    for i in 0..7 {
        if a.process(&frame(i)).unwrap().mapping.is_some() {
            mapped.push(i);
        }
    }
    a.finish().unwrap();

    let mut b = System::new(cfg.clone(), intr, slam_common::CLASSES).unwrap();
    for i in 0..4 {
        b.process(&frame(i)).unwrap();
    }
    let dir = tmp(&format!(
        "sysckpt{}",
        sets.join("_").replace(['.', '='], "")
    ));
    let prog = RunProgress {
        frames_total: 7,
        next_frame: 4,
        processed: (0..4).collect(),
        timestamps: vec![0.0; 4],
        gt_wc: vec![None; 4],
        records: Vec::new(),
        ..Default::default()
    };
    // Records are optional for the codec but must match the frame count.
    let e = checkpoint::write(&dir, &b, &prog)
        .and_then(|_| checkpoint::read(&dir.join(checkpoint::FILE)))
        .unwrap_err();
    assert!(e.to_string().contains("run.records"), "{e}");
    let records = (0..4)
        .map(|t| vcs_slam::slam::frame_log::FrameRecord {
            t,
            keyframe: false,
            mapped: false,
            lost: false,
            track_loss_before: f64::NAN,
            track_loss_after: 1.0,
            track_pixels: 3,
            track_iterations: 2,
            map_iterations: 0,
            map_loss_before: f64::NAN,
            map_loss_after: f64::NAN,
            added: 1,
            pruned: 0,
            gaussians: 9,
            tracking_s: 0.5,
            mapping_s: 0.25,
        })
        .collect::<Vec<_>>();
    let prog = RunProgress { records, ..prog };
    checkpoint::write(&dir, &b, &prog).unwrap();
    let ck = checkpoint::read(&dir.join(checkpoint::FILE)).unwrap();
    assert_eq!(ck.config, cfg);
    let bits = |r: Option<f64>| r.map(f64::to_bits);
    assert_eq!(
        bits(ck.system.residual_reference),
        bits(b.residual_reference())
    );
    assert_eq!(ck.progress.records.len(), 4);
    assert!(ck.progress.records[0].track_loss_before.is_nan());
    // Debug text: NaN fields compare equal there.
    assert_eq!(
        format!("{:?}", ck.progress.records),
        format!("{:?}", prog.records)
    );
    assert_eq!(ck.system.map, *b.map());
    assert_eq!(ck.system.rng, b.rng_state());
    assert_eq!(ck.system.last_mapped, b.last_mapped());
    let mut c = System::from_state(ck.config, ck.intrinsics, ck.system).unwrap();
    drop(b);
    for i in 4..7 {
        c.process(&frame(i)).unwrap();
    }
    c.finish().unwrap();
    assert!(a.map() == c.map(), "maps differ");
    let bits = |s: &System| {
        s.trajectory_cw()
            .iter()
            .flat_map(|p| {
                [p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w]
                    .into_iter()
                    .chain(p.translation.to_array())
                    .map(f64::to_bits)
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&c));
    assert_eq!(a.last_mapped(), c.last_mapped());
    let _ = std::fs::remove_dir_all(&dir);
    mapped
}

#[test]
fn io_error_mid_run_stops_with_partial_outputs() {
    let dir = tmp("ioerr");
    let data = dataset(&dir);
    let cfg = config(&data, "io", &["checkpoint_every=4"]);
    let rdir = dir.join("runs/io");
    // After frame 1 the checkpoint's temporary path becomes a folder, so
    // writing the checkpoint after frame 3 fails like a full disk would.
    let e = run(&cfg, &dir.join("runs"), None, &mut |r, _, _| {
        if r.t == 1 {
            std::fs::create_dir_all(rdir.join(checkpoint::TEMP_FILE)).unwrap();
        }
    })
    .unwrap_err();
    assert!(matches!(e, Error::Stopped { frames: 4, .. }), "{e}");
    assert!(matches!(e.root(), Error::Io { .. }), "{e}");
    assert!(e.to_string().contains(checkpoint::TEMP_FILE), "{e}");
    assert_partial(&rdir, 4, checkpoint::TEMP_FILE);
    let _ = std::fs::remove_dir_all(&dir);
}
