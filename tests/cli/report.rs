//! The visual run report: a fixture run's report has every file and an
//! index.html whose references all exist; the trajectory plot of a
//! constructed case puts GT, the aligned estimate and the markers at the
//! pixels they belong (colours checked); `vcs-slam report` rebuilds a
//! report from the run folder alone; bad run folders give named errors.

use glam::{DQuat, DVec3};
use std::path::{Path, PathBuf};
use std::process::Command;
use vcs_slam::Pose;
use vcs_slam::geom::tum::Stamped;
use vcs_slam::report::colour::{self, Rgb};
use vcs_slam::report::data::{RunData, trajectory_errors};
use vcs_slam::report::plot::{TrajectoryPlot, trajectory_plot};
use vcs_slam::slam::SlamConfig;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vcs_slam_report_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 5-frame run of the tiny Replica fixture with few iterations (seconds).
fn fixture_run(runs: &Path, extra: &[&str]) -> PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/replica");
    let mut sets = vec![
        format!("dataset.path={}", fixture.display()),
        "name=fx".to_string(),
        "mapping.iterations=5".to_string(),
        "mapping.first_iterations=20".to_string(),
        "tracking.iterations=5".to_string(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    let cfg = SlamConfig::resolve(None, None, &sets).unwrap();
    let out = vcs_slam::slam::run::run(&cfg, runs, Some(5), &mut |_, _, _| {}).unwrap();
    out.dir
}

fn check_references(report: &Path) -> Vec<String> {
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let refs = vcs_slam::report::html::references(&html);
    for r in &refs {
        assert!(!r.contains("://"), "external reference {r}");
        assert!(
            report.join(r).is_file(),
            "index.html references missing {r}"
        );
    }
    refs
}

#[test]
fn fixture_run_report_has_every_file_and_rebuilds_from_the_folder() {
    let dir = tmp("fixture");
    let run = fixture_run(&dir, &[]);
    let report = run.join("report");
    for f in [
        "trajectory.png",
        "errors.png",
        "loop.png",
        "sheet_1.png",
        "index.html",
    ] {
        assert!(report.join(f).is_file(), "{f} missing");
    }
    // Images decode at the documented sizes.
    let t = image::open(report.join("trajectory.png")).unwrap();
    let s = vcs_slam::report::plot::TRAJECTORY_SIZE;
    assert_eq!((t.width(), t.height()), s);
    // Sheet: header + 2 eval frames (0 and 4), 7 columns of 192 px tiles.
    let sheet = image::open(report.join("sheet_1.png")).unwrap();
    assert_eq!(sheet.width(), 7 * (192 + 6) + 6);
    let refs = check_references(&report);
    for r in [
        "trajectory.png",
        "errors.png",
        "loop.png",
        "sheet_1.png",
        "../metrics.json",
        "../frames.csv",
    ] {
        assert!(refs.iter().any(|x| x == r), "index.html does not show {r}");
    }
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert!(html.contains("ATE RMSE [cm]"), "metrics table missing");
    let log = std::fs::read_to_string(run.join("log.txt")).unwrap();
    assert!(log.contains("report: "), "{log}");

    // The per-frame errors the plots show are the ones metrics.json sums up.
    let data = RunData::load(&run).unwrap();
    assert_eq!(data.frames.len(), 5);
    let e = trajectory_errors(&data.gt, &data.est, data.max_dt_s()).unwrap();
    let n = e.series.ate_cm.len() as f64;
    let rmse = (e.series.ate_cm.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let want = data.metrics.trajectory.as_ref().unwrap().ate.cm.rmse;
    assert!(
        (rmse - want).abs() < 1e-9 * want.max(1.0),
        "{rmse} vs {want}"
    );
    assert!(e.series.rpe_cm[0].is_nan() && e.series.rpe_cm[1].is_finite());

    // Same bytes with one thread (the sheet rows are built in parallel).
    let bytes = |f: &str| std::fs::read(report.join(f)).unwrap();
    let before: Vec<Vec<u8>> = ["trajectory.png", "sheet_1.png", "index.html"]
        .iter()
        .map(|f| bytes(f))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| vcs_slam::report::write_report(&run))
        .unwrap();
    for (f, b) in ["trajectory.png", "sheet_1.png", "index.html"]
        .iter()
        .zip(&before)
    {
        assert!(bytes(f) == *b, "{f} differs with 1 thread");
    }

    // `vcs-slam report RUN_DIR` rebuilds it from the folder alone.
    std::fs::remove_dir_all(&report).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .arg("report")
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("index.html"));
    check_references(&report);
    assert!(report.join("sheet_1.png").is_file());

    // A folder that is not a run says which file is missing.
    std::fs::remove_file(run.join("frames.csv")).unwrap();
    let e = vcs_slam::report::write_report(&run)
        .unwrap_err()
        .to_string();
    assert!(e.contains("frames.csv"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_can_be_turned_off_and_copes_without_renders() {
    let dir = tmp("off");
    let run = fixture_run(&dir, &["eval.report=false"]);
    assert!(!run.join("report").exists());
    assert!(run.join("frames.csv").is_file());
    let run = fixture_run(&dir, &["eval.renders=false", "name=fx-norenders"]);
    let report = run.join("report");
    assert!(report.join("trajectory.png").is_file());
    assert!(!report.join("sheet_1.png").exists());
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert!(html.contains("no contact sheet"), "{html}");
    check_references(&report);
    let _ = std::fs::remove_dir_all(&dir);
}

fn px(img: &image::RgbImage, (x, y): (i32, i32)) -> Rgb {
    img.get_pixel(x as u32, y as u32).0
}

fn close(a: Rgb, b: Rgb, tol: i32) -> bool {
    (0..3).all(|k| (a[k] as i32 - b[k] as i32).abs() <= tol)
}

/// True when some pixel within `r` of `p` has colour `c` (± `tol`).
fn near(img: &image::RgbImage, p: (i32, i32), r: i32, c: Rgb, tol: i32) -> bool {
    (-r..=r).any(|dy| (-r..=r).any(|dx| close(px(img, (p.0 + dx, p.1 + dy)), c, tol)))
}

#[test]
fn trajectory_plot_puts_both_paths_where_they_belong() {
    // GT: an ellipse in the x-z plane (semi-axes 2 m along x, 1 m along z)
    // around C. The estimate is the same path scaled by 1.1 about C (an
    // error rigid alignment cannot remove: 10 % of the distance to C) and
    // then moved into another world frame by a rigid motion M (which the
    // ATE alignment must undo).
    let n = 60;
    let c = DVec3::new(0.0, 0.2, 3.0);
    let g: Vec<DVec3> = (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            c + DVec3::new(2.0 * a.cos(), 0.0, a.sin())
        })
        .collect();
    let m = Pose::exp(&[0.3, -0.5, 1.0, 0.2, 0.6, -0.1]);
    let stamped = |i: usize, p: DVec3| Stamped {
        timestamp: i as f64 / 30.0,
        pose: Pose::new(DQuat::IDENTITY, p).unwrap(),
    };
    let gt: Vec<Stamped> = g.iter().enumerate().map(|(i, &p)| stamped(i, p)).collect();
    let est: Vec<Stamped> = g
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let s = stamped(i, c + 1.1 * (p - c));
            Stamped {
                timestamp: s.timestamp,
                pose: m.compose(&s.pose),
            }
        })
        .collect();
    let e = trajectory_errors(&gt, &est, 0.01).unwrap();
    let want: Vec<DVec3> = g.iter().map(|&p| c + 1.1 * (p - c)).collect();
    for (a, b) in e.est_aligned.iter().zip(&want) {
        assert!((*a - *b).length() < 1e-9, "alignment: {a} vs {b}");
    }
    for (err, p) in e.est_error_cm.iter().zip(&g) {
        assert!((err - 10.0 * (*p - c).length()).abs() < 1e-6);
    }

    let dir = tmp("traj");
    let path = dir.join("trajectory.png");
    let keyframes = [15, 45];
    let layout = trajectory_plot(
        &path,
        &TrajectoryPlot {
            title: "constructed",
            gt: Some(&e.gt_centres),
            est: &e.est_aligned,
            error_cm: Some(&e.est_error_cm),
            keyframes: &keyframes,
        },
    )
    .unwrap();
    // Seen from above: the principal axes are x (largest spread) and z.
    assert!((layout.axes[0] - DVec3::X).length() < 1e-9);
    assert!((layout.axes[1] - DVec3::Z).length() < 1e-9);
    assert!((layout.max_error_cm - 20.0).abs() < 1e-6);
    let img = image::open(&path).unwrap().to_rgb8();
    let (w, h) = (img.width() as i32, img.height() as i32);
    // The whole scaled ellipse is inside the image, with room to spare.
    for p in &want {
        let (x, y) = layout.pixel(*p);
        assert!(x > 60 && x < w - 110 && y > 30 && y < h - 40, "({x}, {y})");
    }
    // 10 cm between the two paths at the ends of the minor axis: 14 px or more.
    let gap = layout.pixel(want[n / 4]).1 - layout.pixel(g[n / 4]).1;
    assert!(gap.abs() >= 12, "gap {gap} px");

    // GT: grey at every sample away from the markers.
    for &i in &[5, 10, 20, 25, 35, 40, 50, 55] {
        let p = layout.pixel(g[i]);
        assert!(
            near(&img, p, 1, colour::GT, 0),
            "GT {i} at {p:?}: {:?}",
            px(&img, p)
        );
    }
    // Estimate: on the midpoint of each segment, the ramp colour of the
    // segment's mean error over the largest error.
    for i in [3, 8, 12, 20, 27, 33, 38, 50, 56] {
        let mid = 0.5 * (want[i] + want[i + 1]);
        let f = 0.5 * (e.est_error_cm[i] + e.est_error_cm[i + 1]) / 20.0;
        let p = layout.pixel(mid);
        assert!(
            near(&img, p, 1, colour::ERROR.at(f), 3),
            "estimate {i} at {p:?}: {:?} vs {:?}",
            px(&img, p),
            colour::ERROR.at(f)
        );
        assert!(
            !near(&img, p, 1, colour::GT, 0),
            "GT drawn at the estimate {i}"
        );
    }
    // Between the paths and at the centre: background (white or light grid).
    let light = |p: (i32, i32)| px(&img, p).iter().all(|&v| v >= 200);
    let between = layout.pixel(c + 1.05 * (g[n / 4] - c));
    assert!(light(between), "between the paths: {:?}", px(&img, between));
    assert!(light(layout.pixel(c)), "centre");
    // Start (filled circle) and end (filled square) on the estimate.
    let start = layout.pixel(want[0]);
    assert!(
        close(px(&img, start), colour::START, 0),
        "{:?}",
        px(&img, start)
    );
    let end = layout.pixel(want[n - 1]);
    assert!(close(px(&img, end), colour::END, 0), "{:?}", px(&img, end));
    // Keyframe rings (radius 5) around their poses.
    for &k in &keyframes {
        let (x, y) = layout.pixel(want[k]);
        assert!(
            near(&img, (x, y - 5), 1, colour::KEYFRAME, 40)
                && near(&img, (x, y + 5), 1, colour::KEYFRAME, 40),
            "keyframe {k}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
