//! Diagnostic: how well do the VCS reliability weights separate WRONG input
//! labels from right ones on a corrupted synthetic scene, and how far does
//! the map's own label disagree with the clean labels as the run goes on?
//!
//! ```text
//! cargo run --release --example label_weights -- CONFIG FRAMES [key=value ...]
//! cargo run --release --example label_weights -- configs/room0.toml 17 \
//!     'dataset.path="data/room0_corrupt"' 'generate="configs/synth/room0_corrupt.toml"' \
//!     'dataset.resize=[160,120]'
//! ```
//!
//! Per corruption family (one generator config each, generated in memory at
//! full size and resized like `dataset.resize`, no files written):
//!
//! ```text
//! cargo run --release --example label_weights -- --synth A.toml,B.toml FRAMES [key=value ...]
//! ```
//!
//! prints, per family, the AUROC for a wrong input label of `1 − ρ` and of
//! each cue alone (`1 − M_vis`, `1 − C`, and SCEA's `max(0, E_S − Ê_D)` of the
//! rendered semantics), and where the CE weight `1 − β(1 − ρ)` goes: near
//! depth edges, on new content (silhouette < ½ rendered at the GT pose before
//! the frame is processed), on depth holes (no sensor depth), elsewhere.
//!
//! After each `process`, the map is rendered at the estimated pose and the
//! objective's per-pixel maps are computed against the frame's INPUT labels.
//! Statistics run over pixels with an input label, a clean label and sensor
//! depth; a label is "wrong" where input ≠ clean. The same statistics are
//! also given for ρ computed from the silhouette-normalised ray distribution
//! (`D/S`, `D2/S`), which the unnormalised convention (docs/CONVENTIONS.md §3) does not use.

use anyhow::{Context, bail};
use vcs_slam::data::resample::{ResizeFilter, resize_color, resize_labels, resize_nearest};
use vcs_slam::data::synth::{Generator, SynthConfig};
use vcs_slam::data::{Dataset, Frame};
use vcs_slam::eval::auroc::auroc;
use vcs_slam::geom::Intrinsics;
use vcs_slam::img::{ArgmaxRule, argmax_labels};
use vcs_slam::loss::semantic::{SemanticInputs, semantic_loss};
use vcs_slam::slam::run::ensure_dataset;
use vcs_slam::slam::{SlamConfig, System};

/// Pixels within this many pixels (Chebyshev) of a sensor-depth edge count
/// as "near a depth edge", where occlusion bleeding puts its wrong labels.
const NEAR_PX: usize = 3;
/// Sensor-depth jump between 4-neighbours that makes an edge, metres (the
/// generator's `corruption.edge_threshold`).
const EDGE_JUMP_M: f32 = 0.05;

/// Sensor pixels within [`NEAR_PX`] of a depth discontinuity.
/// The semantic objective's diagnostic maps for one frame's render.
fn loss_maps(
    logits: &vcs_slam::Image,
    depth: &vcs_slam::Image,
    depth2: &vcs_slam::Image,
    f: &Frame,
    labels: &vcs_slam::img::LabelMap,
    sc: &vcs_slam::loss::semantic::SemanticConfig,
) -> anyhow::Result<vcs_slam::loss::semantic::SemanticMaps> {
    let inputs = SemanticInputs {
        logits,
        depth,
        depth2,
        sensor_depth: &f.depth,
        labels,
    };
    semantic_loss(&inputs, sc, true)?
        .maps
        .context("semantic_loss returned no maps")
}

fn near_depth_edge(depth: &vcs_slam::Image) -> Vec<bool> {
    let (w, h) = (depth.width, depth.height);
    let d = &depth.data;
    let mut m = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            let jump = |q: usize| d[p] > 0.0 && d[q] > 0.0 && (d[p] - d[q]).abs() > EDGE_JUMP_M;
            if (x + 1 < w && jump(p + 1)) || (y + 1 < h && jump(p + w)) {
                m[p] = true;
                if x + 1 < w {
                    m[p + 1] = true;
                }
                if y + 1 < h {
                    m[p + w] = true;
                }
            }
        }
    }
    for _ in 0..NEAR_PX {
        let prev = m.clone();
        for y in 0..h {
            for x in 0..w {
                let any = (y.saturating_sub(1)..(y + 2).min(h))
                    .any(|yy| (x.saturating_sub(1)..(x + 2).min(w)).any(|xx| prev[yy * w + xx]));
                m[y * w + x] = any;
            }
        }
    }
    m
}

/// Sums over right (index 0) and wrong (index 1) input labels.
#[derive(Default)]
struct Split {
    n: [usize; 2],
    weight: [f64; 2],
    rho: [f64; 2],
    m_vis: [f64; 2],
    conf: [f64; 2],
    weight_norm: [f64; 2],
}

impl Split {
    fn mean(&self, v: &[f64; 2], k: usize) -> f64 {
        v[k] / self.n[k].max(1) as f64
    }
}

/// A generated sequence resized like `dataset.resize` (Area colour,
/// nearest depth and labels; intrinsics scaled about pixel centres).
struct Resized {
    g: Generator,
    size: Option<[usize; 2]>,
}

impl Dataset for Resized {
    fn name(&self) -> String {
        self.g.name()
    }
    fn len(&self) -> usize {
        self.g.num_frames()
    }
    fn intrinsics(&self) -> Intrinsics {
        let k = self.g.intrinsics();
        match self.size {
            Some([w, h]) => k.resized(w, h),
            None => k,
        }
    }
    fn num_classes(&self) -> Option<usize> {
        Dataset::num_classes(&self.g)
    }
    fn frame(&self, i: usize) -> vcs_slam::Result<Frame> {
        let mut f = Dataset::frame(&self.g, i)?;
        if let Some([w, h]) = self.size {
            f.color = resize_color(&f.color, w, h, ResizeFilter::Area);
            f.depth = resize_nearest(&f.depth, w, h);
            f.labels = f.labels.map(|l| resize_labels(&l, w, h));
            f.eval_labels = f.eval_labels.map(|l| resize_labels(&l, w, h));
        }
        Ok(f)
    }
}

/// Where a labelled pixel is, for "where the weight goes".
const REGIONS: [&str; 4] = [
    "near a depth edge",
    "new content",
    "depth hole",
    "elsewhere",
];

/// Per family: scores of each cue for every labelled pixel, whether its input
/// label is wrong, and per region the pixel counts and CE-weight sums split
/// into right [0] and wrong [1] labels.
#[derive(Default)]
struct Family {
    wrong: Vec<bool>,
    /// 1 − ρ, 1 − M_vis, 1 − C, SCEA's max(0, E_S − Ê_D).
    cues: [Vec<f32>; 4],
    n: [[usize; 2]; 4],
    weight: [[f64; 2]; 4],
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).is_some_and(|a| a == "--synth") {
        return families(&args);
    }
    single(&args)
}

/// `--synth A.toml,B.toml FRAMES [key=value ...]`: the family table.
fn families(args: &[String]) -> anyhow::Result<()> {
    if args.len() < 4 {
        bail!("usage: label_weights --synth A.toml,B.toml FRAMES [key=value ...]");
    }
    let frames: usize = args[3]
        .parse()
        .with_context(|| format!("FRAMES must be a count, got {:?}", args[3]))?;
    let cfg = SlamConfig::resolve(None, None, &args[4..])?;
    let mut rows = Vec::new();
    for path in args[2].split(',') {
        let synth = SynthConfig::from_file(std::path::Path::new(path))?;
        let ds = Resized {
            g: Generator::new(&synth)?,
            size: cfg.dataset.resize,
        };
        let fam = run_family(&cfg, &ds, frames)?;
        let name = std::path::Path::new(path)
            .file_stem()
            .map_or(path.to_string(), |s| s.to_string_lossy().into_owned());
        rows.push((name, fam));
    }
    let beta = cfg.semantic.beta;
    println!(
        "\nAUROC for a wrong input label ({frames} frames each; β = {beta}; SCEA cue = max(0, E_S − Ê_D) of the render)\n"
    );
    println!("| family | wrong % | 1 − ρ | 1 − M_vis (VCSU) | 1 − C (CAUW) | SCEA |");
    println!("|---|---:|---:|---:|---:|---:|");
    for (name, f) in &rows {
        let nw = f.wrong.iter().filter(|&&w| w).count();
        let a: Vec<String> = f
            .cues
            .iter()
            .map(|c| {
                auroc(c, &f.wrong).map_or("n/a".into(), |a| {
                    if a.auroc.is_finite() {
                        format!("{:.3}", a.auroc)
                    } else {
                        "n/a".into()
                    }
                })
            })
            .collect();
        println!(
            "| {name} | {:.2} | {} |",
            100.0 * nw as f64 / f.wrong.len().max(1) as f64,
            a.join(" | ")
        );
    }
    println!(
        "\nWhere the CE weight 1 − β(1 − ρ) goes: per region, share of labelled pixels, wrong-label share, mean weight on right / wrong labels, share of all weight on wrong labels that lands there\n"
    );
    println!(
        "| family | region | pixels % | wrong % | weight right | weight wrong | wrong-label weight % |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|");
    for (name, f) in &rows {
        let total: usize = f.n.iter().map(|n| n[0] + n[1]).sum();
        let wrong_w: f64 = f.weight.iter().map(|w| w[1]).sum();
        for (r, region) in REGIONS.iter().enumerate() {
            let n = f.n[r][0] + f.n[r][1];
            let mean = |k: usize| {
                if f.n[r][k] == 0 {
                    "n/a".to_string()
                } else {
                    format!("{:.3}", f.weight[r][k] / f.n[r][k] as f64)
                }
            };
            println!(
                "| {name} | {region} | {:.1} | {:.1} | {} | {} | {:.1} |",
                100.0 * n as f64 / total.max(1) as f64,
                100.0 * f.n[r][1] as f64 / n.max(1) as f64,
                mean(0),
                mean(1),
                100.0 * f.weight[r][1] / wrong_w.max(1e-12)
            );
        }
    }
    Ok(())
}

/// Runs the SLAM on the first `frames` frames of `ds` and gathers [`Family`].
fn run_family(cfg: &SlamConfig, ds: &dyn Dataset, frames: usize) -> anyhow::Result<Family> {
    let mut sys = System::new(cfg.clone(), ds.intrinsics(), ds.num_classes().unwrap_or(0))?;
    let sc = &cfg.semantic;
    let beta = sc.beta as f64;
    let mut fam = Family::default();
    for t in 0..frames.min(ds.len()) {
        let f = ds.frame(t)?;
        // New content: not yet covered by the map at the frame's true pose.
        let new = match (t, f.gt_pose_wc) {
            (0, _) | (_, None) => None,
            (_, Some(wc)) => sys.render(&wc.inverse())?.silhouette,
        };
        sys.process(&f)?;
        let pose = sys.trajectory_cw()[t];
        let out = sys.render(&pose)?;
        let (Some(labels), Some(clean)) = (f.labels.as_ref(), f.eval_labels.as_ref()) else {
            bail!("frame {t} has no input or no clean labels");
        };
        let (Some(logits), Some(depth), Some(depth2)) = (
            out.semantics.as_ref(),
            out.depth.as_ref(),
            out.depth2.as_ref(),
        ) else {
            bail!("the render lacks a channel (the map has C = 0?)");
        };
        let maps = loss_maps(logits, depth, depth2, &f, labels, sc)?;
        let near = near_depth_edge(&f.depth);
        for (p, &is_near) in near.iter().enumerate() {
            let (li, lc) = (labels.data[p], clean.data[p]);
            if li == 0 || lc == 0 {
                continue;
            }
            let k = (li != lc) as usize;
            let rho = maps.rho.data[p];
            let region = if f.depth.data[p] <= 0.0 {
                2
            } else if new.as_ref().is_some_and(|s| s.data[p] < 0.5) {
                1
            } else if is_near {
                0
            } else {
                3
            };
            fam.n[region][k] += 1;
            fam.weight[region][k] += 1.0 - beta * (1.0 - rho as f64);
            fam.wrong.push(k == 1);
            fam.cues[0].push(1.0 - rho);
            fam.cues[1].push(1.0 - maps.m_vis.data[p]);
            fam.cues[2].push(1.0 - maps.confidence.data[p]);
            fam.cues[3].push((maps.edge_sem.data[p] - maps.edge_depth_norm.data[p]).max(0.0));
        }
    }
    Ok(fam)
}

/// `CONFIG FRAMES [key=value ...]`: the per-frame table and the split by
/// right / wrong input label on one configured dataset.
fn single(args: &[String]) -> anyhow::Result<()> {
    if args.len() < 3 {
        bail!("usage: label_weights CONFIG FRAMES [key=value ...]");
    }
    let cfg_path = std::path::PathBuf::from(&args[1]);
    let frames: usize = args[2]
        .parse()
        .with_context(|| format!("FRAMES must be a count, got {:?}", args[2]))?;
    let cfg = SlamConfig::resolve(Some(&cfg_path), None, &args[3..])?;
    ensure_dataset(&cfg)?;
    let ds = vcs_slam::data::open(&cfg.dataset)?;
    let mut sys = System::new(cfg.clone(), ds.intrinsics(), ds.num_classes().unwrap_or(0))?;
    let sc = &cfg.semantic;
    let beta = sc.beta as f64;
    let mut all = Split::default();
    // The same split for pixels near a depth edge [0] and away from one [1].
    let mut by_edge = [Split::default(), Split::default()];
    let (mut scores, mut scores_norm, mut wrong) = (Vec::new(), Vec::new(), Vec::new());
    println!("frame  wrong%  rho(right) rho(wrong)  map≠clean%  map=wrong-input%");
    for t in 0..frames.min(ds.len()) {
        let f = ds.frame(t)?;
        sys.process(&f)?;
        let pose = sys.trajectory_cw()[t];
        let out = sys.render(&pose)?;
        let (Some(labels), Some(clean)) = (f.labels.as_ref(), f.eval_labels.as_ref()) else {
            bail!("frame {t} has no input or no clean labels");
        };
        let (Some(logits), Some(depth), Some(depth2), Some(sil)) = (
            out.semantics.as_ref(),
            out.depth.as_ref(),
            out.depth2.as_ref(),
            out.silhouette.as_ref(),
        ) else {
            bail!("the render lacks a channel (the map has C = 0?)");
        };
        // ρ as the objective computes it, and again from the silhouette-
        // normalised ray distribution (`D/S`, `D2/S`; 0 where S ≈ 0).
        let normalised = |img: &vcs_slam::Image| {
            let mut n = img.clone();
            for (v, &s) in n.data.iter_mut().zip(&sil.data) {
                *v = if s > 1e-6 { *v / s } else { 0.0 };
            }
            n
        };
        let (depth_n, depth2_n) = (normalised(depth), normalised(depth2));
        let maps = loss_maps(logits, depth, depth2, &f, labels, sc)?;
        let rho_norm = loss_maps(logits, &depth_n, &depth2_n, &f, labels, sc)?.rho;
        let pred = argmax_labels(logits, ArgmaxRule::Labelled)?;
        let near = near_depth_edge(&f.depth);
        let mut fr = Split::default();
        let (mut map_bad, mut map_copy) = (0usize, 0usize);
        for (p, &is_near) in near.iter().enumerate() {
            let (li, lc, d_obs) = (labels.data[p], clean.data[p], f.depth.data[p] as f64);
            if li == 0 || lc == 0 || d_obs <= 0.0 {
                continue;
            }
            let k = (li != lc) as usize;
            let rho = maps.rho.data[p] as f64;
            let rho_n = rho_norm.data[p] as f64;
            let e = (!is_near) as usize;
            for acc in [&mut fr, &mut all, &mut by_edge[e]] {
                acc.n[k] += 1;
                acc.rho[k] += rho;
                acc.weight[k] += 1.0 - beta * (1.0 - rho);
                acc.m_vis[k] += maps.m_vis.data[p] as f64;
                acc.conf[k] += maps.confidence.data[p] as f64;
                acc.weight_norm[k] += 1.0 - beta * (1.0 - rho_n);
            }
            if pred.data[p] != lc {
                map_bad += 1;
                map_copy += (pred.data[p] == li) as usize;
            }
            scores.push(1.0 - rho as f32);
            scores_norm.push(1.0 - rho_n as f32);
            wrong.push(k == 1);
        }
        let nl = (fr.n[0] + fr.n[1]).max(1) as f64;
        println!(
            "{t:5}  {:6.2}  {:10.3} {:10.3}  {:10.2}  {:16.2}",
            100.0 * fr.n[1] as f64 / nl,
            fr.mean(&fr.rho, 0),
            fr.mean(&fr.rho, 1),
            100.0 * map_bad as f64 / nl,
            100.0 * map_copy as f64 / nl,
        );
    }
    let a = auroc(&scores, &wrong)?;
    let an = auroc(&scores_norm, &wrong)?;
    println!(
        "wrong input labels: {:.2}% of {} pixels",
        100.0 * all.n[1] as f64 / (all.n[0] + all.n[1]).max(1) as f64,
        all.n[0] + all.n[1]
    );
    println!("                         right   wrong");
    for (name, v) in [
        ("M_vis", &all.m_vis),
        ("C (CAUW)", &all.conf),
        ("rho", &all.rho),
        ("CE weight 1-β(1-ρ)", &all.weight),
        ("CE weight, normalised", &all.weight_norm),
    ] {
        println!("{name:22} {:7.4} {:7.4}", all.mean(v, 0), all.mean(v, 1));
    }
    for (name, sp) in [
        ("near a depth edge", &by_edge[0]),
        ("away from depth edges", &by_edge[1]),
    ] {
        println!(
            "{name:22} wrong {:5.2}% of {:7} px · ρ right {:.4} wrong {:.4}",
            100.0 * sp.n[1] as f64 / (sp.n[0] + sp.n[1]).max(1) as f64,
            sp.n[0] + sp.n[1],
            sp.mean(&sp.rho, 0),
            sp.mean(&sp.rho, 1)
        );
    }
    println!(
        "AUROC of 1-ρ for detecting a wrong label: {:.4} (normalised ray: {:.4})",
        a.auroc, an.auroc
    );
    Ok(())
}
