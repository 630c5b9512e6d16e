//! `vcs-slam ablate` end to end on the tiny Replica fixture: the tables are
//! written, hold one row per requested method, and the "Reproduce" line
//! names every non-default option so it really reproduces the run; the
//! tables' bar charts are written and linked.

use std::path::Path;
use std::process::Command;

#[test]
fn ablate_writes_tables_with_a_reproducing_command() {
    let runs = std::env::temp_dir().join(format!("vcs_slam_ablate_cli_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&runs);
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/replica");
    let out = Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .args([
            "ablate",
            "--quiet",
            "--frames",
            "3",
            "--methods",
            "baseline,full",
        ])
        .arg("--scenes")
        .arg(&fixture)
        .arg("--runs")
        .arg(&runs)
        .args(["--set", "mapping.iterations=5"])
        .output()
        .expect("run vcs-slam");
    assert!(
        out.status.success(),
        "ablate failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(runs.join("ablation.md")).expect("ablation.md");
    let reproduce = md
        .lines()
        .find(|l| l.starts_with("Reproduce:"))
        .expect("a Reproduce line");
    assert!(reproduce.contains("--methods baseline,full"), "{reproduce}");
    assert!(reproduce.contains("--frames 3"), "{reproduce}");
    assert!(
        reproduce.contains("--set 'mapping.iterations=5'"),
        "{reproduce}"
    );
    assert_eq!(
        md.matches("| baseline (uniform CE, no SCEA) |").count(),
        1,
        "{md}"
    );
    assert_eq!(md.matches("| With all modules (full) |").count(), 1, "{md}");
    assert!(!md.contains("without VCSU"), "{md}");
    assert!(md.contains("| SCEA | Boundary F1"), "{md}");
    // The input labels' row in both tables, and the commit the tables came from.
    assert!(md.contains("| input labels (2D, as given) |"), "{md}");
    assert!(
        md.contains("| Input labels | Baseline | Full (ours) |"),
        "{md}"
    );
    assert!(md.contains("Commit `"), "{md}");
    // One bar chart per table, linked from the Markdown; each run has its report.
    for chart in ["ablation.png", "mechanism.png", "speed.png"] {
        assert!(runs.join("charts").join(chart).is_file(), "{chart} missing");
        assert!(
            md.contains(&format!("](charts/{chart})")),
            "{chart} not linked: {md}"
        );
    }
    assert!(runs.join("replica-full/report/index.html").is_file());
    let _ = std::fs::remove_dir_all(&runs);
}

#[test]
fn seeds_need_generated_scenes() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/replica");
    let out = Command::new(env!("CARGO_BIN_EXE_vcs-slam"))
        .args(["ablate", "--quiet", "--seeds", "1,2", "--scenes"])
        .arg(&fixture)
        .output()
        .expect("run vcs-slam");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--seeds needs generated scenes"), "{err}");
}
