//! The SLAM configuration: one TOML document, every docs/CONVENTIONS.md §4 constant a key
//! with the default of docs/CONVENTIONS.md §4 (SplaTAM's Replica settings, VCS-SLAM's N = 8).
//!
//! A config is resolved in three layers: a file (or the defaults), then an
//! optional method preset ([`Preset`]), then `--set key.sub=value`
//! overrides. The resolved document is what a run writes to `config.toml`.

use crate::data::{DatasetConfig, DatasetKind};
use crate::loss::semantic::SemanticConfig;
use crate::map::ScaleKind;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The whole configuration of a SLAM run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlamConfig {
    /// Run name: outputs go to `runs/<name>/`.
    pub name: String,
    /// Seed of the mapping-frame sampler (ChaCha8).
    pub seed: u64,
    /// Synthetic scene config (`configs/synth/*.toml`) to generate into
    /// `dataset.path` when that folder does not exist yet.
    pub generate: Option<PathBuf>,
    /// Write `checkpoint.safetensors` into the run folder after every N-th
    /// processed frame (0 = never; a run stopped between frames by the
    /// caller or by a bad frame writes one anyway). See `slam::checkpoint`.
    pub checkpoint_every: usize,
    pub dataset: DatasetConfig,
    pub map: MapConfig,
    pub tracking: TrackingConfig,
    pub mapping: MappingConfig,
    pub densify: DensifyConfig,
    pub prune: PruneConfig,
    pub semantic: SemanticConfig,
    pub eval: EvalConfig,
    pub render: RenderConfig,
}

/// The renderer every stage uses (docs/RENDERING.md).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderConfig {
    /// `cpu` (the reference tile rasterizer, default) or `wgpu` (WGSL
    /// kernels: needs a build with the `wgpu` feature and an adapter; a run
    /// that asks for it and cannot have it fails, it never falls back).
    pub backend: crate::render::Backend,
}

/// How Gaussians are created (docs/CONVENTIONS.md §2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// Isotropic (SplaTAM, one log-scale) or anisotropic (three).
    pub scale_kind: ScaleKind,
    /// Seed / densify one Gaussian every `stride` pixels in x and y.
    pub stride: usize,
    /// Logit given to the labelled class of a new Gaussian (others 0).
    /// Default 1, chosen with `mapping.lr_semantics` by measurement
    /// (docs/BENCHMARKS.md, "Semantic fusion defaults"); 5 with SGS-SLAM's
    /// rate keeps every seeded label (`configs/sgs_semantics.toml`).
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub label_logit: f32,
    /// Opacity logit of a new Gaussian (0 → opacity 0.5).
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub opacity_logit: f32,
    /// Largest number of Gaussians the map may hold (0 = no limit). Seeding
    /// and densification add at most the room left, a regular subsample of
    /// their candidate pixels, and say so in `log.txt`; pruning is unchanged.
    pub max_gaussians: usize,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self {
            scale_kind: ScaleKind::Isotropic,
            stride: 1,
            label_logit: 1.0,
            opacity_logit: 0.0,
            max_gaussians: 0,
        }
    }
}

/// Tracking (every frame t ≥ 1), docs/CONVENTIONS.md §4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingConfig {
    /// Renders evaluated per frame. Adam: the step count (SplaTAM: 40; the
    /// Adam configs set it). Gauss–Newton: a cap, since it stops at
    /// convergence (3–10 renders on most frames); default 100, so a frame
    /// far from its start pose still converges — the first tracked frame,
    /// which has no velocity yet, took 88 renders on fast handheld motion in
    /// the office (`docs/BENCHMARKS.md`, "Fast handheld motion").
    pub iterations: usize,
    /// SplaTAM's learning rate on the (unnormalised) rotation quaternion;
    /// the tangent-space rate used is twice this, in radians (see
    /// [`crate::optim::PoseAdam`]).
    pub lr_rotation: f64,
    /// Learning rate on the world-to-camera translation, metres.
    pub lr_translation: f64,
    /// Weight of `Σ|D_obs − D|`.
    pub weight_depth: f64,
    /// Weight of `Σ|I_obs − I|`.
    pub weight_color: f64,
    /// Pixels enter the loss only where the rendered silhouette exceeds this.
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub silhouette_threshold: f32,
    /// Constant-velocity initialisation (else: copy the previous pose).
    pub constant_velocity: bool,
    /// How the pose is optimised: `"adam"` (SplaTAM: `iterations` Adam
    /// steps on the renderer's pose gradient, the best evaluated pose kept)
    /// or `"gauss_newton"` (damped Gauss–Newton / IRLS steps on the same
    /// loss from per-pixel pose Jacobians, each accepted only if the loss
    /// falls, stopping at convergence; `iterations` caps the renders).
    pub optimizer: TrackOptimizer,
    /// Gauss–Newton: IRLS weight `1 / max(|r|, eps)` of a depth residual, metres.
    pub gn_eps_depth: f64,
    /// Gauss–Newton: the same floor for a colour residual (colour in [0, 1]).
    pub gn_eps_color: f64,
    /// Gauss–Newton: initial Levenberg–Marquardt damping (relative to the
    /// diagonal of the normal matrix).
    pub gn_damping: f64,
    /// Gauss–Newton: converged when an accepted step moves the camera by
    /// less than this (metres of translation plus radians of rotation).
    /// Default 1e-4 (0.1 mm + 0.1 mrad, about a tenth of the default run's
    /// frame-to-frame error): chosen on five configs, where it saves about a
    /// fifth of the tracking renders against 2e-5 (8 % on fast motion) at
    /// the same ATE on average.
    pub gn_tolerance: f64,
    /// Gauss–Newton: stop after this many rejected steps in a row (≥ 1;
    /// each costs a render, except a step whose damped system has no
    /// solution). Default 1: near the optimum the rendered L1
    /// loss stops falling and a step retried with ten times the damping
    /// almost never finds a lower one (2 of 703 retries over 300 frames of
    /// `room0`), so further retries mostly cost renders.
    pub gn_rejections: usize,
    /// Fault injection (a tracking glitch): every `perturb_every`-th frame
    /// (t = k·perturb_every, k ≥ 1) the tracked pose is moved by
    /// `perturb_m` metres and `perturb_rad` radians in seeded random
    /// directions (ChaCha from `seed` and t) before the frame is mapped, so
    /// its depth and labels land misaligned: the depth-inconsistent regions
    /// VCSU is meant to catch. 0 = off (default).
    pub perturb_every: usize,
    /// Translation of a tracking glitch, metres.
    pub perturb_m: f64,
    /// Rotation of a tracking glitch, radians.
    pub perturb_rad: f64,
}

/// Pose optimiser of the tracker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackOptimizer {
    Adam,
    GaussNewton,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            iterations: 100,
            lr_rotation: 4e-4,
            lr_translation: 2e-3,
            weight_depth: 1.0,
            weight_color: 0.5,
            silhouette_threshold: 0.99,
            constant_velocity: true,
            optimizer: TrackOptimizer::GaussNewton,
            gn_eps_depth: 0.002,
            gn_eps_color: 0.01,
            gn_damping: 1e-3,
            gn_tolerance: 1e-4,
            gn_rejections: 1,
            perturb_every: 0,
            perturb_m: 0.02,
            perturb_rad: 0.01,
        }
    }
}

/// Mapping (every `every` frames), docs/CONVENTIONS.md §4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingConfig {
    /// Densify and map every N frames (the paper's VCS-SLAM schedule: 8;
    /// SplaTAM 1). Frame 0 always maps. With a `new_content_trigger`, the
    /// longest gap between two mapped frames instead: default 12 (the fast
    /// schedule), chosen by measurement (docs/BENCHMARKS.md, "Two schedules").
    pub every: usize,
    /// Fraction in [0, 1] of a tracked frame's pixels that, once a
    /// densification at its pose would add them (silhouette or depth rule,
    /// [`crate::slam::densify::new_content_fraction`]), makes that frame a
    /// mapping frame before `every` frames have passed since the last one.
    /// 0 = off: a fixed interval, every `every`-th frame (the paper's
    /// schedule). The map then grows when the camera sees new surfaces
    /// rather than by the clock: a slow pan over mapped content maps every
    /// `every` frames, fast motion as often as the trigger asks. Default
    /// 0.35: the four static scenes never see a third of a frame new within
    /// 12 frames (at most ~25 %), fast handheld motion does within ~8. Ignored
    /// while `map.max_gaussians` leaves no room.
    pub new_content_trigger: f64,
    /// Ratio `r` > 1 (0 = off): a tracked frame whose mean tracking loss per
    /// masked pixel reaches `r` times that of the first frame tracked after
    /// the latest mapped frame is a mapping frame (before `every` frames have
    /// passed): the map no longer explains the view it is tracked against,
    /// the keyframe rule of direct odometry (DSO: a new keyframe once the
    /// residual doubles). Default 0 (off). Measured at that rule's ratio of 2
    /// on four fast handheld scenes × two mapping seeds (`docs/BENCHMARKS.md`,
    /// "Fast handheld motion"): the largest frame error falls on all four, the
    /// ATE on two (`room0_fast`, `kitchen_fast`) but rises on `bedroom_fast`,
    /// and on the static `kitchen` it fires at frame 10 (ATE 0.645 → 0.682
    /// cm over 150 frames); `room0` never reaches it in 300 frames. With both
    /// triggers 0 the schedule is fixed: every `every`-th frame.
    pub residual_trigger: f64,
    /// Optimisation iterations per mapping round. Default 45 with
    /// `current_share` 0.25 (the fast schedule; SplaTAM / the faithful
    /// config: 60, uniform), chosen by measurement on four scenes
    /// (docs/BENCHMARKS.md, "Two schedules").
    pub iterations: usize,
    /// Iterations of frame 0's round, which builds the map every later frame
    /// is tracked against: an under-fitted first map biases the tracking
    /// loss's minimum (measured: frame 1 off by 0.7 cm after 60 iterations,
    /// 0.03 cm after 150).
    pub first_iterations: usize,
    /// Keyframe window size (overlap-ranked keyframes + latest keyframe + current frame).
    pub window: usize,
    /// Frame 0 and every `keyframe_every`-th frame become keyframes.
    pub keyframe_every: usize,
    /// Current-frame points sampled for the overlap ranking.
    pub overlap_samples: usize,
    pub lambda_depth: f64,
    pub lambda_color: f64,
    pub lambda_semantic: f64,
    /// Weight of `1 − SSIM` inside the colour term (L1 gets `1 − ssim_weight`).
    pub ssim_weight: f64,
    pub lr_means: f64,
    pub lr_colors: f64,
    pub lr_quats: f64,
    pub lr_opacity: f64,
    pub lr_log_scales: f64,
    /// Adam rate of the semantic logits (logit units per step). Default
    /// 0.025, chosen by measurement (docs/BENCHMARKS.md, "Semantic fusion
    /// defaults"); SGS-SLAM's 2.5e-3 moves a logit ≤ 0.15 per 60-step round.
    pub lr_semantics: f64,
    pub adam_eps: f64,
    /// Run one more densify + mapping round on the last frame when the
    /// sequence ends between mapping frames ([`crate::slam::System::finish`]),
    /// so content first seen in the last `every − 1` frames is in the final map.
    pub final_round: bool,
    /// Optimise only the Gaussians some window camera may see (a
    /// conservative frustum test). The result is bit-identical either way
    /// (the others would take zero Adam steps); off only to compare.
    pub window_culling: bool,
    /// Probability in [0, 1] that a mapping iteration renders the current
    /// frame rather than a uniformly drawn window member (0 = SplaTAM's
    /// uniform draw). The current frame holds the content densified this
    /// round, the least fitted part of the map: with a uniform draw it gets
    /// ~2 of 45 iterations, and the next frame's tracking jumps where that
    /// content is still off (measured on `room0`, frames 8k + 1).
    pub current_share: f64,
    /// With a current-frame share (`current_share` = s > 0): a round whose
    /// densification covered a fraction f > s of the frame's pixels draws
    /// the current frame with probability f and runs `⌈iterations·(1 −
    /// s)/(1 − f)⌉` iterations (at most twice `iterations`), so the current
    /// frame, the only one holding the new content, fits it for f of the
    /// round while the window members keep their iterations
    /// ([`crate::slam::mapper::new_content_round`]). Fast handheld motion
    /// densifies up to ~40 % of a frame per round; the four static scenes at
    /// most 18 %, where nothing changes. No effect with s = 0 (SplaTAM's
    /// uniform draw).
    pub share_new_content: bool,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self {
            every: 12,
            new_content_trigger: 0.35,
            residual_trigger: 0.0,
            iterations: 45,
            first_iterations: 150,
            window: 24,
            keyframe_every: 5,
            overlap_samples: 1600,
            lambda_depth: 1.0,
            lambda_color: 0.5,
            lambda_semantic: 0.01,
            ssim_weight: 0.2,
            lr_means: 1e-4,
            lr_colors: 2.5e-3,
            lr_quats: 1e-3,
            lr_opacity: 0.05,
            lr_log_scales: 1e-3,
            lr_semantics: 0.025,
            adam_eps: 1e-15,
            final_round: true,
            window_culling: true,
            current_share: 0.25,
            share_new_content: true,
        }
    }
}

/// Densification at the tracked pose, docs/CONVENTIONS.md §4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DensifyConfig {
    /// Add where the rendered silhouette is below this.
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub silhouette_threshold: f32,
    /// ... or where `D > D_obs` and `|D_obs − D| > factor · median(|D_obs − D|)`.
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub depth_error_factor: f32,
}

impl Default for DensifyConfig {
    fn default() -> Self {
        Self {
            silhouette_threshold: 0.5,
            depth_error_factor: 50.0,
        }
    }
}

/// Pruning after each mapping round, docs/CONVENTIONS.md §4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PruneConfig {
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub min_opacity: f32,
    /// Remove Gaussians whose largest scale exceeds this × scene radius.
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub max_scale_fraction: f32,
    /// Scene radius = max depth of frame 0 / this (Replica 3, TUM 2).
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub scene_radius_divisor: f32,
}

impl Default for PruneConfig {
    fn default() -> Self {
        Self {
            min_opacity: 0.005,
            max_scale_fraction: 0.1,
            scene_radius_divisor: 3.0,
        }
    }
}

/// Evaluation after the run. The eval frames are fixed by docs/CONVENTIONS.md §5 (frame 0
/// and every `t` with `(t + 1) % 5 == 0`, [`crate::eval::is_eval_frame`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Render the eval frames and compute the image and semantic metrics
    /// (off: trajectory metrics only).
    pub renders: bool,
    /// Depth-inconsistent threshold on `|rendered − sensor|`, metres.
    pub depth_threshold: f64,
    /// Boundary F1 tolerance, pixels.
    pub boundary_tolerance: f64,
    /// Compute LPIPS of the rendered colour images (the slowest image
    /// metric; off for speed, costs in docs/BENCHMARKS.md).
    pub lpips: bool,
    /// Write the visual run report `report/` at the end of the run
    /// ([`crate::report`]; `--no-report` turns it off).
    pub report: bool,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            renders: true,
            depth_threshold: 0.05,
            boundary_tolerance: 3.0,
            lpips: true,
            report: true,
        }
    }
}

/// The default synthetic scene `vcs-slam run` generates and runs on.
pub const DEFAULT_SCENE: &str = "room0";

/// The corrupted-label benchmark scenes `vcs-slam ablate` runs by default
/// (`configs/synth/<scene>.toml`, generated into `data/<scene>/`).
pub const BENCHMARK_SCENES: [&str; 4] = [
    "room0_corrupt",
    "office_corrupt",
    "bedroom_corrupt",
    "kitchen_corrupt",
];

impl Default for SlamConfig {
    fn default() -> Self {
        Self {
            name: String::new(),
            seed: 0,
            checkpoint_every: 0,
            generate: Some(PathBuf::from(format!("configs/synth/{DEFAULT_SCENE}.toml"))),
            dataset: DatasetConfig::new(DatasetKind::Replica, format!("data/{DEFAULT_SCENE}")),
            map: MapConfig::default(),
            tracking: TrackingConfig::default(),
            mapping: MappingConfig::default(),
            densify: DensifyConfig::default(),
            prune: PruneConfig::default(),
            semantic: SemanticConfig::default(),
            eval: EvalConfig::default(),
            render: RenderConfig::default(),
        }
    }
}

/// The method variants of the paper's ablation (docs/CONVENTIONS.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// VCSU + SCEA + CAUW, β = 0.7.
    Full,
    NoVcsu,
    NoScea,
    NoCauw,
    /// Uniform cross entropy: β = 0, no SCEA (VCSU / CAUW then have no effect
    /// and are switched off too).
    Baseline,
}

impl Preset {
    /// Every preset, in table order.
    pub const ALL: [Preset; 5] = [
        Preset::Full,
        Preset::NoVcsu,
        Preset::NoScea,
        Preset::NoCauw,
        Preset::Baseline,
    ];

    /// The name used on the command line and in run names.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Full => "full",
            Preset::NoVcsu => "no-vcsu",
            Preset::NoScea => "no-scea",
            Preset::NoCauw => "no-cauw",
            Preset::Baseline => "baseline",
        }
    }

    /// Parses a preset name; the error lists the valid ones.
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|p| p.name()).collect();
                Error::config(
                    "preset",
                    format!("unknown preset `{s}` (one of {})", names.join(", ")),
                )
            })
    }

    /// Sets the module switches (and β for the baseline); numeric constants
    /// other than β are left as configured.
    pub fn apply(self, s: &mut SemanticConfig) {
        let beta = if s.beta == 0.0 {
            SemanticConfig::default().beta
        } else {
            s.beta
        };
        let (vcsu, scea, cauw, beta) = match self {
            Preset::Full => (true, true, true, beta),
            Preset::NoVcsu => (false, true, true, beta),
            Preset::NoScea => (true, false, true, beta),
            Preset::NoCauw => (true, true, false, beta),
            Preset::Baseline => (false, false, false, 0.0),
        };
        s.vcsu = vcsu;
        s.scea = scea;
        s.cauw = cauw;
        s.beta = beta;
    }
}

/// Line (1-based) of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Parses one `--set` value as a TOML value; anything that is not valid
/// TOML (a bare path, a word) is taken as a string.
fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Sets `key.sub=value` in `table`. Errors on a malformed override or a
/// path through a non-table value.
fn set_override(table: &mut toml::Table, spec: &str) -> Result<String> {
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| Error::config(spec, "override must look like `key.sub=value`"))?;
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').collect();
    if key.is_empty() || parts.iter().any(|p| p.is_empty()) {
        return Err(Error::config(key, "empty key in override"));
    }
    let mut cur = table;
    for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or_else(|| {
            Error::config(
                parts[..=i].join("."),
                format!("is a value, not a section, so `{key}` does not exist"),
            )
        })?;
    }
    cur.insert(parts[parts.len() - 1].to_string(), parse_value(raw.trim()));
    Ok(key.to_string())
}

impl SlamConfig {
    /// Resolves a configuration: `file` (TOML; `None` = defaults), then
    /// `preset`, then `overrides` (`key.sub=value`, values parsed as TOML).
    /// Errors name the file and line, or the key.
    pub fn resolve(
        file: Option<&Path>,
        preset: Option<Preset>,
        overrides: &[String],
    ) -> Result<Self> {
        let mut cfg = match file {
            Some(p) => Self::from_file(p)?,
            None => Self::default(),
        };
        if let Some(p) = preset {
            p.apply(&mut cfg.semantic);
        }
        if !overrides.is_empty() {
            cfg = cfg.with_overrides(overrides)?;
        }
        cfg.validate().map_err(|e| match (file, e) {
            // Name the file too: the bad value may have come from it.
            (Some(p), Error::Config { key, msg }) => Error::Config {
                key,
                msg: format!("{msg} (config resolved from {})", p.display()),
            },
            (_, e) => e,
        })?;
        Ok(cfg)
    }

    /// Parses a TOML file (missing keys take their defaults; unknown keys are errors).
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses TOML text; `path` is only used in error messages.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        toml::from_str::<SlamConfig>(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            Error::parse(path, line, e.message().to_string())
        })
    }

    /// Applies `key.sub=value` overrides. An unknown key is an error naming it.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self> {
        let mut table = toml::Table::try_from(self)
            .map_err(|e| Error::invalid("config", format!("cannot serialise: {e}")))?;
        let mut cfg = self.clone();
        for spec in overrides {
            let key = set_override(&mut table, spec)?;
            // Deserialise after each override so an error names its key.
            cfg = SlamConfig::deserialize(toml::Value::Table(table.clone()))
                .map_err(|e| Error::config(&key, e.message().to_string()))?;
        }
        Ok(cfg)
    }

    /// The resolved configuration as TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self)
            .map_err(|e| Error::invalid("config", format!("cannot serialise: {e}")))
    }

    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<()> {
        fn pos(key: &str, v: f64) -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::config(key, format!("{v} must be finite and > 0")))
            }
        }
        fn nonneg(key: &str, v: f64) -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::config(key, format!("{v} must be finite and >= 0")))
            }
        }
        fn unit(key: &str, v: f64) -> Result<()> {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(Error::config(key, format!("{v} must lie in [0, 1]")))
            }
        }
        fn atleast1(key: &str, v: usize) -> Result<()> {
            if v >= 1 {
                Ok(())
            } else {
                Err(Error::config(key, "must be at least 1"))
            }
        }
        let (t, m, d, p) = (&self.tracking, &self.mapping, &self.densify, &self.prune);
        // The dataset and semantic keys are checked where those configs
        // are defined (one home per key).
        self.dataset.validate()?;
        self.semantic
            .validate()
            .map_err(|e| e.in_section("semantic"))?;
        atleast1("map.stride", self.map.stride)?;
        for (k, v) in [
            ("map.label_logit", self.map.label_logit),
            ("map.opacity_logit", self.map.opacity_logit),
        ] {
            if !v.is_finite() {
                return Err(Error::config(k, format!("{v} must be finite")));
            }
        }
        atleast1("tracking.iterations", t.iterations)?;
        nonneg("tracking.lr_rotation", t.lr_rotation)?;
        nonneg("tracking.lr_translation", t.lr_translation)?;
        nonneg("tracking.weight_depth", t.weight_depth)?;
        nonneg("tracking.weight_color", t.weight_color)?;
        pos("tracking.gn_eps_depth", t.gn_eps_depth)?;
        pos("tracking.gn_eps_color", t.gn_eps_color)?;
        pos("tracking.gn_damping", t.gn_damping)?;
        nonneg("tracking.gn_tolerance", t.gn_tolerance)?;
        atleast1("tracking.gn_rejections", t.gn_rejections)?;
        nonneg("tracking.perturb_m", t.perturb_m)?;
        nonneg("tracking.perturb_rad", t.perturb_rad)?;
        unit(
            "tracking.silhouette_threshold",
            t.silhouette_threshold as f64,
        )?;
        atleast1("mapping.every", m.every)?;
        atleast1("mapping.iterations", m.iterations)?;
        atleast1("mapping.first_iterations", m.first_iterations)?;
        atleast1("mapping.window", m.window)?;
        atleast1("mapping.keyframe_every", m.keyframe_every)?;
        atleast1("mapping.overlap_samples", m.overlap_samples)?;
        for (k, v) in [
            ("mapping.lambda_depth", m.lambda_depth),
            ("mapping.lambda_color", m.lambda_color),
            ("mapping.lambda_semantic", m.lambda_semantic),
            ("mapping.lr_means", m.lr_means),
            ("mapping.lr_colors", m.lr_colors),
            ("mapping.lr_quats", m.lr_quats),
            ("mapping.lr_opacity", m.lr_opacity),
            ("mapping.lr_log_scales", m.lr_log_scales),
            ("mapping.lr_semantics", m.lr_semantics),
        ] {
            nonneg(k, v)?;
        }
        unit("mapping.ssim_weight", m.ssim_weight)?;
        unit("mapping.current_share", m.current_share)?;
        unit("mapping.new_content_trigger", m.new_content_trigger)?;
        let r = m.residual_trigger;
        if !(r == 0.0 || r > 1.0) || !r.is_finite() {
            return Err(Error::config(
                "mapping.residual_trigger",
                format!("{r} must be 0 (off) or a finite ratio > 1"),
            ));
        }
        pos("mapping.adam_eps", m.adam_eps)?;
        unit(
            "densify.silhouette_threshold",
            d.silhouette_threshold as f64,
        )?;
        pos("densify.depth_error_factor", d.depth_error_factor as f64)?;
        unit("prune.min_opacity", p.min_opacity as f64)?;
        pos("prune.max_scale_fraction", p.max_scale_fraction as f64)?;
        pos("prune.scene_radius_divisor", p.scene_radius_divisor as f64)?;
        nonneg("eval.depth_threshold", self.eval.depth_threshold)?;
        nonneg("eval.boundary_tolerance", self.eval.boundary_tolerance)?;
        Ok(())
    }

    /// The run name, or `<dataset folder>-<method>` when `name` is empty.
    pub fn run_name(&self) -> String {
        if !self.name.is_empty() {
            return self.name.clone();
        }
        let scene = self
            .dataset
            .path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into());
        format!("{scene}-{}", self.method_name())
    }

    /// Which preset the semantic switches match (or `custom`).
    pub fn method_name(&self) -> &'static str {
        for p in Preset::ALL {
            let mut s = self.semantic.clone();
            p.apply(&mut s);
            if s == self.semantic {
                return p.name();
            }
        }
        "custom"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolved_toml_shows_short_floats_and_round_trips() {
        let c = SlamConfig::default();
        let text = c.to_toml().unwrap();
        assert!(text.contains("silhouette_threshold = 0.99\n"), "{text}");
        assert!(text.contains("sigma_vis = 0.05\n"), "{text}");
        let back: SlamConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn defaults_are_the_spec_constants() {
        let c = SlamConfig::default();
        c.validate().unwrap();
        assert_eq!(c.tracking.iterations, 100);
        assert_eq!(c.mapping.every, 12);
        assert_eq!(c.mapping.new_content_trigger, 0.35);
        assert_eq!(c.mapping.iterations, 45);
        assert_eq!(c.mapping.current_share, 0.25);
        assert_eq!(c.mapping.residual_trigger, 0.0);
        assert_eq!(c.mapping.first_iterations, 150);
        assert_eq!(c.tracking.optimizer, TrackOptimizer::GaussNewton);
        assert_eq!(c.mapping.window, 24);
        assert_eq!(c.mapping.lambda_semantic, 0.01);
        assert_eq!(c.mapping.adam_eps, 1e-15);
        assert_eq!(c.prune.min_opacity, 0.005);
        assert_eq!(c.densify.depth_error_factor, 50.0);
        assert_eq!(c.semantic, SemanticConfig::default());
        assert_eq!(c.method_name(), "full");
    }

    #[test]
    fn toml_roundtrip_and_partial_files() {
        let c = SlamConfig::default();
        let text = c.to_toml().unwrap();
        assert_eq!(SlamConfig::from_toml_str(&text, Path::new("x")).unwrap(), c);
        let p = SlamConfig::from_toml_str("[mapping]\nevery = 1\n", Path::new("x")).unwrap();
        assert_eq!(p.mapping.every, 1);
        assert_eq!(p.mapping.iterations, 45);
    }

    #[test]
    fn file_errors_name_line_and_key() {
        let e = SlamConfig::from_toml_str("seed = 1\n[mapping]\neverry = 2\n", Path::new("c.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.toml:3") && e.contains("everry"), "{e}");
        let e = SlamConfig::from_toml_str("[tracking]\niterations = \"x\"\n", Path::new("c.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.toml:2"), "{e}");
    }

    #[test]
    fn overrides() {
        let sets = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let c = SlamConfig::resolve(
            None,
            Some(Preset::Baseline),
            &sets(&[
                "mapping.every=1",
                "dataset.path=data/x y",
                "dataset.end=10",
                "semantic.tau_d=0.2",
            ]),
        )
        .unwrap();
        assert_eq!(c.mapping.every, 1);
        assert_eq!(c.dataset.path, PathBuf::from("data/x y"));
        assert_eq!(c.dataset.end, Some(10));
        assert_eq!(c.semantic.beta, 0.0);
        assert_eq!(c.semantic.tau_d, 0.2);
        assert_eq!(c.method_name(), "baseline");
        assert_eq!(c.run_name(), "x y-baseline");
        for (bad, needle) in [
            ("mapping.evry=1", "mapping.evry"),
            ("nosuch=1", "nosuch"),
            ("seed.x=1", "seed"),
            ("mapping.every", "key.sub=value"),
            ("tracking.iterations=\"many\"", "tracking.iterations"),
            ("mapping.every=0", "mapping.every"),
        ] {
            let e = SlamConfig::resolve(None, None, &sets(&[bad]))
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{bad}: {e}");
        }
    }

    #[test]
    fn presets() {
        assert_eq!(Preset::parse("no-scea").unwrap(), Preset::NoScea);
        assert!(
            Preset::parse("nope")
                .unwrap_err()
                .to_string()
                .contains("baseline")
        );
        for p in Preset::ALL {
            let c = SlamConfig::resolve(None, Some(p), &[]).unwrap();
            assert_eq!(c.method_name(), p.name());
        }
        // Baseline then full restores β.
        let mut s = SemanticConfig::default();
        Preset::Baseline.apply(&mut s);
        Preset::Full.apply(&mut s);
        assert_eq!(s, SemanticConfig::default());
    }
}
