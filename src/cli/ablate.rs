//! `vcs-slam ablate`: full, no-vcsu, no-scea, no-cauw and baseline on the
//! corrupted-label benchmark scenes (clean labels for evaluation); writes the
//! ablation, mechanism and speed tables as Markdown.

use super::run::{ConfigArgs, execute, progress_bar};
use std::fmt::Write;
use std::path::PathBuf;
use vcs_slam::slam::Preset;
use vcs_slam::slam::ablation::{
    RunNumbers, ablation_table, mechanism_table, speed_table, write_charts,
};
use vcs_slam::slam::config::BENCHMARK_SCENES;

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
    let mut per_scene: Vec<(String, Vec<(Preset, RunNumbers)>)> = Vec::new();
    for scene in &args.scenes {
        let mut rows = Vec::new();
        for &m in &methods {
            let mut cfg = base.clone();
            let p = PathBuf::from(scene);
            let name = if p.is_dir() {
                cfg.dataset.path = p.clone();
                cfg.generate = None;
                p.file_name()
                    .map_or(scene.clone(), |s| s.to_string_lossy().into_owned())
            } else {
                cfg.dataset.path = PathBuf::from("data").join(scene);
                cfg.generate = Some(PathBuf::from(format!("configs/synth/{scene}.toml")));
                scene.clone()
            };
            m.apply(&mut cfg.semantic);
            cfg.name = format!("{name}-{}", m.name());
            let pb = progress_bar(args.quiet, &cfg.name);
            let out = execute(&cfg, &args.runs, args.frames, &pb)?;
            pb.finish_and_clear();
            let r = RunNumbers::from_metrics(&out.metrics);
            println!(
                "{}: depth L1 {:.3} cm · ATE {:.3} cm · PSNR {:.2} dB · mIoU {:.2}% · SLAM {:.3} FPS",
                cfg.name, r.depth_l1_cm, r.ate_cm, r.psnr_db, r.miou, r.slam_fps
            );
            rows.push((m, r));
        }
        per_scene.push((scene.clone(), rows));
    }
    // Per method, its run on each scene: the tables show the mean, the charts the spread too.
    let samples: Vec<(Preset, Vec<RunNumbers>)> = methods
        .iter()
        .map(|&m| {
            let rs = per_scene
                .iter()
                .filter_map(|(_, rows)| rows.iter().find(|(p, _)| *p == m).map(|(_, r)| *r))
                .collect();
            (m, rs)
        })
        .collect();
    let mean: Vec<(Preset, RunNumbers)> = samples
        .iter()
        .map(|(m, rs)| (*m, RunNumbers::mean(rs)))
        .collect();
    let frames = args.frames.map_or("all".to_string(), |n| n.to_string());
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Ablation on the corrupted-label benchmark\n\nScenes: {} · frames per scene: {frames} · \
         rayon threads: {} · mean over scenes.\n\nReproduce: `vcs-slam ablate --scenes {}{}{}{}{}`\n",
        args.scenes.join(", "),
        rayon::current_num_threads(),
        args.scenes.join(","),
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
        ablation_table(&mean),
        chart("ablation.png")
    );
    let mech = mechanism_table(&mean);
    if !mech.is_empty() {
        let _ = writeln!(
            md,
            "## Mechanism analysis (baseline vs full)\n\n{mech}\n{}",
            chart("mechanism.png")
        );
    }
    let _ = writeln!(
        md,
        "## Speed (this machine)\n\n{}\n{}",
        speed_table(&mean),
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
