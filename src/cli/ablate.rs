//! `vcs-slam ablate`: full, no-vcsu, no-scea, no-cauw and baseline on the
//! corrupted-label benchmark scenes (clean labels for evaluation); writes the
//! ablation, mechanism and speed tables as Markdown.

use super::run::{ConfigArgs, execute, progress_bar};
use std::fmt::Write;
use std::path::PathBuf;
use vcs_slam::data::synth::SynthConfig;
use vcs_slam::slam::Preset;
use vcs_slam::slam::ablation::{
    RunNumbers, ablation_table, mechanism_table, speed_table, write_charts,
};
use vcs_slam::slam::config::BENCHMARK_SCENES;
use vcs_slam::slam::generate::generate_config;

/// One scene at one label-noise seed: its name and, per method, the run's numbers.
type SceneRuns = (String, Vec<(Preset, Vec<RunNumbers>)>);

/// Arguments of `vcs-slam ablate`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Scenes (comma-separated): names of configs/synth/<scene>.toml
    /// (generated into data/<scene>/ on first use) or dataset folders.
    #[arg(long, value_delimiter = ',', default_values_t = BENCHMARK_SCENES.map(String::from))]
    pub scenes: Vec<String>,
    /// Methods (comma-separated presets).
    #[arg(long, value_delimiter = ',', default_values_t = Preset::ALL.map(|p| p.name().to_string()))]
    pub methods: Vec<String>,
    /// Label-noise seeds (comma-separated, `corruption.seed` of the scene's
    /// generator config): every scene runs once per seed. The scene's own
    /// seed uses data/<scene>/, any other seed data/<scene>-ls<seed>/
    /// (generated on first use). Without this option: the scene's own seed.
    #[arg(long, value_delimiter = ',', value_name = "S")]
    pub seeds: Vec<u64>,
    /// At most N frames per scene.
    #[arg(long, value_name = "N")]
    pub frames: Option<usize>,
    /// Folder for the runs and the tables.
    #[arg(long, default_value = "runs/ablation", value_name = "DIR")]
    pub runs: PathBuf,
    #[arg(long)]
    pub quiet: bool,
    /// Neither the per-run reports nor the bar charts of the tables.
    #[arg(long)]
    pub no_report: bool,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let methods: Vec<Preset> = args
        .methods
        .iter()
        .map(|m| Preset::parse(m))
        .collect::<Result<_, _>>()?;
    if args.scenes.is_empty() || methods.is_empty() {
        anyhow::bail!("nothing to run: give at least one scene and one method");
    }
    let mut base = args.cfg.resolve(None)?;
    if args.no_report {
        base.eval.report = false;
    }
    // One entry per (scene, label-noise seed): its name and, per method, the run's numbers.
    let mut per_scene: Vec<SceneRuns> = Vec::new();
    for scene in &args.scenes {
        let seeds: Vec<Option<u64>> = if args.seeds.is_empty() {
            vec![None]
        } else {
            args.seeds.iter().copied().map(Some).collect()
        };
        for seed in seeds {
            let (dataset, generate, name) = dataset_for(scene, seed)?;
            let mut rows = Vec::new();
            for &m in &methods {
                let mut cfg = base.clone();
                cfg.dataset.path = dataset.clone();
                cfg.generate = generate.clone();
                m.apply(&mut cfg.semantic);
                cfg.name = format!("{name}-{}", m.name());
                let pb = progress_bar(args.quiet, &cfg.name);
                let out = execute(&cfg, &args.runs, args.frames, &pb)?;
                pb.finish_and_clear();
                let r = RunNumbers::from_metrics(&out.metrics);
                println!(
                    "{}: depth L1 {:.3} cm · ATE {:.3} cm · PSNR {:.2} dB · mIoU {:.2}% (input {:.2}%) · SLAM {:.3} FPS",
                    cfg.name, r.depth_l1_cm, r.ate_cm, r.psnr_db, r.miou, r.input_miou, r.slam_fps
                );
                rows.push((m, vec![r]));
            }
            per_scene.push((name, rows));
        }
    }
    // Per method, its run on each scene and seed: the tables show mean ± sd.
    let samples: Vec<(Preset, Vec<RunNumbers>)> = methods
        .iter()
        .map(|&m| {
            let rs = per_scene
                .iter()
                .filter_map(|(_, rows)| rows.iter().find(|(p, _)| *p == m).map(|(_, r)| r[0]))
                .collect();
            (m, rs)
        })
        .collect();
    let frames = args.frames.map_or("all".to_string(), |n| n.to_string());
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Ablation on the corrupted-label benchmark\n\nScenes: {} · frames per scene: {frames} · \
         label-noise seeds: {} · rayon threads: {} · cells: mean ± sample sd over the {} runs \
         (scenes × seeds) of each method; Improvement: mean ± sd of the paired differences.\n\n\
         Commit `{}` · {} UTC.\n\nReproduce: `vcs-slam ablate --scenes {}{}{}{}{}{}`\n",
        args.scenes.join(", "),
        if args.seeds.is_empty() {
            "each scene's own".to_string()
        } else {
            args.seeds
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        },
        rayon::current_num_threads(),
        per_scene.len(),
        git_commit(),
        utc_now(),
        args.scenes.join(","),
        if args.seeds.is_empty() {
            String::new()
        } else {
            format!(
                " --seeds {}",
                args.seeds
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            )
        },
        // Only when not the default set, so the default command stays short.
        if methods == Preset::ALL {
            String::new()
        } else {
            format!(
                " --methods {}",
                methods
                    .iter()
                    .map(|m| m.name())
                    .collect::<Vec<_>>()
                    .join(",")
            )
        },
        args.frames
            .map_or(String::new(), |n| format!(" --frames {n}")),
        args.cfg
            .config
            .as_ref()
            .map_or(String::new(), |c| format!(" --config {}", c.display())),
        args.cfg
            .set
            .iter()
            .map(|s| format!(" --set '{s}'"))
            .collect::<String>()
    );
    // Charts of the tables, linked below each one (paths relative to the .md).
    let charts = if base.eval.report {
        write_charts(&args.runs.join("charts"), &samples)?
    } else {
        Vec::new()
    };
    let chart = |name: &str| {
        if charts
            .iter()
            .any(|p| p.file_name().is_some_and(|f| f == name))
        {
            format!("![{name}](charts/{name})\n\n")
        } else {
            String::new()
        }
    };
    let _ = writeln!(
        md,
        "## Ablation\n\n{}\n{}",
        ablation_table(&samples),
        chart("ablation.png")
    );
    let mech = mechanism_table(&samples);
    if !mech.is_empty() {
        let _ = writeln!(
            md,
            "## Mechanism analysis (input labels, baseline, full)\n\n{mech}\n\
             The input labels' depth-inconsistent mIoU is taken on the full runs' mask.\n\n{}",
            chart("mechanism.png")
        );
    }
    let _ = writeln!(
        md,
        "## Speed (this machine)\n\n{}\n{}",
        speed_table(&samples),
        chart("speed.png")
    );
    if per_scene.len() > 1 {
        for (scene, rows) in &per_scene {
            let _ = writeln!(
                md,
                "## Scene `{scene}`\n\n{}\n{}",
                ablation_table(rows),
                mechanism_table(rows)
            );
        }
    }
    std::fs::create_dir_all(&args.runs)?;
    let path = args.runs.join("ablation.md");
    std::fs::write(&path, &md)?;
    println!("{md}");
    println!("wrote {}", path.display());
    Ok(())
}

/// The dataset folder, the generator config to make it (None for a given
/// folder) and the run-name stem of `scene` at label-noise seed `seed`.
fn dataset_for(
    scene: &str,
    seed: Option<u64>,
) -> anyhow::Result<(PathBuf, Option<PathBuf>, String)> {
    let p = PathBuf::from(scene);
    if p.is_dir() {
        if seed.is_some() {
            anyhow::bail!("--seeds needs generated scenes, but `{scene}` is a dataset folder");
        }
        let name = p
            .file_name()
            .map_or(scene.to_string(), |s| s.to_string_lossy().into_owned());
        return Ok((p, None, name));
    }
    let synth = PathBuf::from(format!("configs/synth/{scene}.toml"));
    let own = PathBuf::from("data").join(scene);
    let Some(s) = seed else {
        return Ok((own, Some(synth), scene.to_string()));
    };
    let mut g = SynthConfig::from_file(&synth)?;
    if g.corruption.seed.unwrap_or(g.seed) == s {
        return Ok((own, Some(synth), format!("{scene}-ls{s}")));
    }
    g.corruption.seed = Some(s);
    let dir = PathBuf::from("data").join(format!("{scene}-ls{s}"));
    if !dir.exists() {
        let msg = generate_config(&g, &synth, &dir)?;
        eprintln!("{msg} (corruption.seed = {s})");
    }
    Ok((dir, None, format!("{scene}-ls{s}")))
}

/// The working tree's commit (`git rev-parse --short HEAD`, with `+dirty`
/// when tracked files differ), or `unknown`.
fn git_commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "--short", "HEAD"]) {
        Some(c) => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}+dirty") } else { c }
        }
        None => "unknown".into(),
    }
}

/// Now as `YYYY-MM-DD HH:MM` (UTC).
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60
    )
}
