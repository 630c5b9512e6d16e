//! Bad configs, datasets and frames give errors that name the problem.

use crate::slam_common;

use slam_common::*;
use std::path::Path;
use vcs_slam::geom::Pose;
use vcs_slam::slam::{SlamConfig, System};

fn err_of<T: std::fmt::Debug>(r: vcs_slam::Result<T>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn bad_configs() {
    let dir = std::env::temp_dir().join(format!("vcs_slam_errors_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(&f, "[tracking]\niterations = 40\nlr_rotaton = 1e-3\n").unwrap();
    let e = err_of(SlamConfig::resolve(Some(&f), None, &[]));
    assert!(e.contains("bad.toml:3") && e.contains("lr_rotaton"), "{e}");
    std::fs::write(&f, "[mapping]\nevery = 0\n").unwrap();
    let e = err_of(SlamConfig::resolve(Some(&f), None, &[]));
    assert!(e.contains("mapping.every"), "{e}");
    let e = err_of(SlamConfig::resolve(
        None,
        None,
        &["tracking.gn_rejections=0".into()],
    ));
    assert!(e.contains("tracking.gn_rejections"), "{e}");
    std::fs::write(&f, "[dataset]\nkind = \"kinect\"\npath = \"x\"\n").unwrap();
    let e = err_of(SlamConfig::resolve(Some(&f), None, &[]));
    assert!(e.contains("bad.toml:2") && e.contains("kinect"), "{e}");
    let e = err_of(SlamConfig::resolve(
        Some(Path::new("/nonexistent/c.toml")),
        None,
        &[],
    ));
    assert!(e.contains("/nonexistent/c.toml"), "{e}");
    let e = err_of(SlamConfig::resolve(None, None, &["semantic.beta=2".into()]));
    assert!(e.contains("semantic.beta"), "{e}");
    // Every semantic key is checked by `SemanticConfig::validate`, named
    // under its section; the dataset keys by `DatasetConfig::validate`.
    for (set, key) in [
        ("semantic.edge_eps=0", "semantic.edge_eps"),
        ("semantic.sigma_vis=-1", "semantic.sigma_vis"),
        ("dataset.stride=0", "dataset.stride"),
        ("mapping.residual_trigger=1.0", "mapping.residual_trigger"),
        ("mapping.residual_trigger=-2", "mapping.residual_trigger"),
        (
            "dataset.intrinsics={fx=0.0,fy=1.0,cx=0.0,cy=0.0}",
            "dataset.intrinsics.fx",
        ),
    ] {
        let e = err_of(SlamConfig::resolve(None, None, &[set.into()]));
        assert!(e.contains(&format!("config key `{key}`")), "{set}: {e}");
    }
    let e = err_of(SlamConfig::resolve(
        None,
        None,
        &["tracking.lr_translation=-1".into()],
    ));
    assert!(e.contains("tracking.lr_translation"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_datasets() {
    let dir = std::env::temp_dir().join(format!("vcs_slam_errors_ds_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let runs = dir.join("runs");
    // Missing folder without a generator config.
    let mut cfg = SlamConfig::resolve(
        None,
        None,
        &[format!("dataset.path={}", dir.join("none").display())],
    )
    .unwrap();
    cfg.generate = None;
    let e = err_of(vcs_slam::slam::run::ensure_dataset(&cfg));
    assert!(e.contains("dataset.path") && e.contains("none"), "{e}");
    let e = err_of(vcs_slam::slam::run::run(
        &cfg,
        &runs,
        None,
        &mut |_, _, _| {},
    ));
    assert!(e.contains("none"), "{e}");
    // A generator config that does not exist.
    cfg.generate = Some(dir.join("nope.toml"));
    let e = err_of(vcs_slam::slam::run::ensure_dataset(&cfg));
    assert!(e.contains("nope.toml"), "{e}");
    // A folder with a corrupt frame: the error names the file.
    let ds = dir.join("broken");
    std::fs::create_dir_all(ds.join("results")).unwrap();
    std::fs::write(ds.join("traj.txt"), "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n").unwrap();
    std::fs::write(ds.join("results/frame000000.jpg"), b"not an image").unwrap();
    std::fs::write(ds.join("results/depth000000.png"), b"not an image").unwrap();
    let cfg = SlamConfig::resolve(None, None, &[format!("dataset.path={}", ds.display())]).unwrap();
    let e = err_of(vcs_slam::slam::run::run(
        &cfg,
        &runs,
        None,
        &mut |_, _, _| {},
    ));
    assert!(
        e.contains("frame000000") || e.contains("depth000000"),
        "{e}"
    );
    let e = err_of(vcs_slam::slam::run::run(
        &cfg,
        &runs,
        Some(0),
        &mut |_, _, _| {},
    ));
    assert!(e.contains("frames"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_frames() {
    let intr = intrinsics(32, 24);
    let mut sys = System::new(SlamConfig::default(), intr, CLASSES).unwrap();
    // Wrong size.
    let small = frame(0, &intrinsics(16, 12), &Pose::IDENTITY);
    let e = err_of(sys.process(&small));
    assert!(e.contains("frame 0 colour") && e.contains("32x24x3"), "{e}");
    // NaN depth.
    let mut f = frame(0, &intr, &Pose::IDENTITY);
    f.depth.data[5] = f32::NAN;
    let e = err_of(sys.process(&f));
    assert!(
        e.contains("depth") && e.contains("non-finite") && e.contains("(5, 0)"),
        "{e}"
    );
    // Label id beyond the class count.
    let mut f = frame(0, &intr, &Pose::IDENTITY);
    f.labels.as_mut().unwrap().data[0] = CLASSES as u16;
    let e = err_of(sys.process(&f));
    assert!(e.contains("class id 8") && e.contains("C = 8"), "{e}");
    // A first frame without any depth cannot start the map.
    let mut f = frame(0, &intr, &Pose::IDENTITY);
    f.depth.data.iter_mut().for_each(|d| *d = 0.0);
    let e = err_of(sys.process(&f));
    assert!(e.contains("no valid depth"), "{e}");
    // Nothing was consumed by the failed calls: a good frame is frame 0.
    let r = sys.process(&frame(0, &intr, &Pose::IDENTITY)).unwrap();
    assert_eq!(r.t, 0);
    assert!(r.added > 0);
}

/// `render.backend` is a config key like any other: an unknown name is an
/// error naming the key once, and `wgpu` in a build without the feature is
/// an error naming the feature when the system is made (not a CPU run).
#[test]
fn render_backend_errors() {
    let e = err_of(SlamConfig::resolve(
        None,
        None,
        &["render.backend=cuda".into()],
    ));
    assert!(
        e.contains("render.backend") && e.contains("cpu, wgpu"),
        "{e}"
    );
    assert_eq!(e.matches("render.backend").count(), 1, "{e}");
    let cfg = SlamConfig::resolve(None, None, &["render.backend=wgpu".into()]).unwrap();
    assert_eq!(cfg.render.backend, vcs_slam::render::Backend::Wgpu);
    #[cfg(not(feature = "wgpu"))]
    {
        let e = err_of(System::new(cfg, intrinsics(16, 12), CLASSES).map(|_| ()));
        assert!(e.contains("render.backend") && e.contains("feature"), "{e}");
    }
}
