//! Every shipped config parses, and the default one equals the built-in defaults.

use std::path::Path;
use vcs_slam::slam::{SlamConfig, TrackOptimizer};

#[test]
fn shipped_configs_parse() {
    for f in [
        "room0",
        "room0_faithful",
        "room0_fast",
        "replica",
        "scannet",
        "tum",
        "splatam",
    ] {
        let p = format!("configs/{f}.toml");
        SlamConfig::resolve(Some(Path::new(&p)), None, &[]).unwrap_or_else(|e| panic!("{p}: {e}"));
    }
    let d = SlamConfig {
        name: "room0-full".into(),
        ..Default::default()
    };
    assert_eq!(
        SlamConfig::from_file(Path::new("configs/room0.toml")).unwrap(),
        d
    );
    let t = SlamConfig::from_file(Path::new("configs/tum.toml")).unwrap();
    assert_eq!(
        (t.tracking.iterations, t.prune.scene_radius_divisor),
        (200, 2.0)
    );
    // The faithful schedule is SplaTAM's: Adam tracking, 60 mapping
    // iterations drawn uniformly from the window.
    let f = SlamConfig::from_file(Path::new("configs/room0_faithful.toml")).unwrap();
    assert_eq!(f.tracking.optimizer, TrackOptimizer::Adam);
    assert_eq!(
        (
            f.tracking.iterations,
            f.mapping.iterations,
            f.mapping.first_iterations,
            f.mapping.current_share
        ),
        (40, 60, 60, 0.0)
    );
    assert_eq!(f.dataset, d.dataset);
    assert_eq!(
        SlamConfig::default().tracking.optimizer,
        TrackOptimizer::GaussNewton
    );
}
