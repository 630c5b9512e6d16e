//! Every shipped config parses, and the default one equals the built-in defaults.

use std::path::Path;
use vcs_slam::slam::SlamConfig;

#[test]
fn shipped_configs_parse() {
    for f in ["room0", "replica", "scannet", "tum", "splatam"] {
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
}
