//! The VCS semantic objective (paper §III-B–D, docs/CONVENTIONS.md §4).
//!
//! `L_sem = L_fid + λ_edge·L_edge` with
//! `L_fid = (1/N_lab) Σ_p (1 − β(1 − ρ_p))·CE_p`, algebraically the paper's
//! `β·mean(ρ·CE) + (1 − β)·mean(CE)`; written this way a pixel with `ρ = 1`
//! (or `β = 0`) has weight exactly 1, so with every module off the value is
//! plain mean CE bit for bit. Means run over labelled pixels (label ≠ 0).
//! The per-pixel reliability `ρ = M_vis·C` lives in [`super::reliability`],
//! the edge term in [`super::edge`], the cross entropy in the private `ce` module.

use super::ce::{EdgeUpstream, FidelityOut, fidelity, finish_grad_row, rows_by_channel};
use super::edge::{EdgeScratch, edge_term};
use super::reliability::reliability;
use crate::img::{Image, LabelMap};
use crate::{Error, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use super::reliability::depth_confidence;

/// Which semantic image the SCEA Sobel operator reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeSource {
    /// `softmax(logits)`: bounded in [0, 1], invariant to a common logit
    /// offset, so `λ_edge` keeps one meaning while logits grow (default).
    Probabilities,
    /// The rendered logits, the paper's literal `S_p`.
    Logits,
}

/// What VCSU does at pixels without sensor depth (`D_obs = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingDepth {
    /// No visibility evidence: `M_vis = 0`, hence `ρ = 0` (default;
    /// conservative, the pixel keeps only the `(1 − β)` uniform CE share).
    ZeroRho,
    /// Treat the pixel as visible: `M_vis = 1` (ρ = C).
    Visible,
}

/// Settings of the semantic objective. `Default` is the paper's full method.
/// Every field has a serde default, so a TOML table may name any subset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SemanticConfig {
    /// VCSU on: `M_vis = exp(-(D - D_obs)² / (2σ_vis²))`; off: `M_vis = 1`.
    pub vcsu: bool,
    /// SCEA edge term on.
    pub scea: bool,
    /// CAUW on: `C = 1 / (1 + γV)`; off: `C = 1`.
    pub cauw: bool,
    /// VCSU bandwidth σ_vis, metres (> 0).
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub sigma_vis: f32,
    /// Blend β ∈ [0, 1] between reliability-weighted and uniform CE.
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub beta: f32,
    /// CAUW sensitivity γ, 1/m² (≥ 0).
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub gamma: f32,
    /// Weight λ_edge of the SCEA term (≥ 0).
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub lambda_edge: f32,
    /// SCEA tolerance τ_d on the normalised depth edge `Ê_D ∈ [0, 1]` (≥ 0).
    /// Not given by the paper; 0.1 = "under 10 % of the strongest depth edge
    /// of the view counts as no geometric support".
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub tau_d: f32,
    /// Treat `ρ` as a constant weight (no gradient into depth / depth²
    /// through `M_vis` and `C`). Default true: ρ says how much to trust the
    /// label, it is not something the map should optimise.
    pub stop_grad_rho: bool,
    /// Treat `Ê_D` as a constant reference in `L_edge` (no depth gradient
    /// from SCEA). Default true: otherwise SCEA pays the map to create depth
    /// edges under semantic edges.
    pub stop_grad_edge_depth: bool,
    /// Image whose Sobel magnitudes give `E_S`.
    pub edge_source: EdgeSource,
    /// VCSU at pixels with no sensor depth.
    pub missing_depth: MissingDepth,
    /// ε in `E = sqrt(Gx² + Gy² + ε)` (> 0): makes the magnitude smooth at
    /// `Gx = Gy = 0`, where its gradient is then exactly 0.
    #[serde(serialize_with = "crate::serde_util::f32_short")]
    pub edge_eps: f32,
}

impl Default for SemanticConfig {
    fn default() -> Self {
        Self {
            vcsu: true,
            scea: true,
            cauw: true,
            sigma_vis: 0.05,
            beta: 0.7,
            gamma: 100.0,
            lambda_edge: 0.02,
            tau_d: 0.1,
            stop_grad_rho: true,
            stop_grad_edge_depth: true,
            edge_source: EdgeSource::Probabilities,
            missing_depth: MissingDepth::ZeroRho,
            edge_eps: 1e-8,
        }
    }
}

impl SemanticConfig {
    /// The paper's baseline: uniform CE (β = 0, SCEA off). VCSU and CAUW
    /// stay on so the diagnostic maps (and `1 − C` for AUROC) are still
    /// computed; with β = 0 they carry no weight.
    pub fn baseline() -> Self {
        Self {
            beta: 0.0,
            scea: false,
            ..Self::default()
        }
    }

    /// Checks every numeric key; the error names the key.
    pub fn validate(&self) -> Result<()> {
        let check = |key: &str, v: f32, ok: bool, want: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(Error::config(key, format!("must be {want}, got {v}")))
            }
        };
        check("sigma_vis", self.sigma_vis, self.sigma_vis > 0.0, "> 0")?;
        check(
            "beta",
            self.beta,
            (0.0..=1.0).contains(&self.beta),
            "in [0, 1]",
        )?;
        check("gamma", self.gamma, self.gamma >= 0.0, ">= 0")?;
        check(
            "lambda_edge",
            self.lambda_edge,
            self.lambda_edge >= 0.0,
            ">= 0",
        )?;
        check("tau_d", self.tau_d, self.tau_d >= 0.0, ">= 0")?;
        check("edge_eps", self.edge_eps, self.edge_eps > 0.0, "> 0")
    }
}

/// Rendered and observed images the objective reads. All are `W×H`;
/// `logits` has C channels, the depth images 1 channel (metres; depth² in
/// m²; sensor depth 0 = no measurement).
pub struct SemanticInputs<'a> {
    pub logits: &'a Image,
    pub depth: &'a Image,
    pub depth2: &'a Image,
    pub sensor_depth: &'a Image,
    pub labels: &'a LabelMap,
}

/// Per-pixel diagnostic maps (1 channel each): the values the objective
/// used (a switched-off module shows 1). `edge_sem` and `edge_depth_norm`
/// are computed even when SCEA is off; `ce` is 0 at unlabelled pixels.
#[derive(Clone, Debug)]
pub struct SemanticMaps {
    pub m_vis: Image,
    pub confidence: Image,
    pub rho: Image,
    pub edge_sem: Image,
    pub edge_depth_norm: Image,
    pub ce: Image,
}

/// Value and gradients of `L_sem`.
///
/// `grad_depth` is `Some` when a depth path is enabled (`stop_grad_rho =
/// false` with β > 0 and VCSU or CAUW on, or `stop_grad_edge_depth = false`
/// with SCEA on), `grad_depth2` when the ρ path runs through CAUW.
#[derive(Clone, Debug)]
pub struct SemanticLoss {
    /// `L_sem`.
    pub value: f64,
    /// `L_fid` (0 when no pixel is labelled).
    pub fidelity: f64,
    /// `L_edge` before `λ_edge` (0 when SCEA is off).
    pub edge: f64,
    pub grad_logits: Image,
    pub grad_depth: Option<Image>,
    pub grad_depth2: Option<Image>,
    pub maps: Option<SemanticMaps>,
}

/// Checks shapes, finiteness and label range; returns the labelled count.
fn validate_inputs(inp: &SemanticInputs) -> Result<usize> {
    let (w, h, c) = (inp.logits.width, inp.logits.height, inp.logits.channels);
    inp.depth
        .check_shape("rendered depth (vs logits)", w, h, 1)?;
    inp.depth2
        .check_shape("rendered depth² (vs logits)", w, h, 1)?;
    inp.sensor_depth
        .check_shape("sensor depth (vs logits)", w, h, 1)?;
    if inp.labels.width != w || inp.labels.height != h || inp.labels.data.len() != w * h {
        return Err(Error::invalid(
            "label map (vs logits)",
            format!(
                "expected {w}x{h}, got {}x{} with {} values",
                inp.labels.width,
                inp.labels.height,
                inp.labels.data.len()
            ),
        ));
    }
    inp.logits.check_finite("semantic logits")?;
    inp.depth.check_finite("rendered depth")?;
    inp.depth2.check_finite("rendered depth²")?;
    inp.sensor_depth.check_finite("sensor depth")?;
    if let Some(p) = inp.sensor_depth.data.iter().position(|&d| d < 0.0) {
        return Err(Error::invalid(
            "sensor depth",
            format!(
                "negative depth {} at pixel ({}, {})",
                inp.sensor_depth.data[p],
                p % w,
                p / w
            ),
        ));
    }
    let mut n_lab = 0;
    for (p, &l) in inp.labels.data.iter().enumerate() {
        if l as usize >= c && l != 0 {
            return Err(Error::invalid(
                "label map",
                format!(
                    "class id {l} at pixel ({}, {}) but the logits have {c} channels (ids 1..{})",
                    p % w,
                    p / w,
                    c.saturating_sub(1)
                ),
            ));
        }
        n_lab += (l != 0) as usize;
    }
    Ok(n_lab)
}

/// Plain mean cross entropy over labelled pixels (0 if none): the objective
/// with every module off, computed by the same kernel.
pub fn mean_cross_entropy(logits: &Image, labels: &LabelMap) -> Result<f64> {
    let zeros = Image::zeros(logits.width, logits.height, 1);
    let n_lab = validate_inputs(&SemanticInputs {
        logits,
        depth: &zeros,
        depth2: &zeros,
        sensor_depth: &zeros,
        labels,
    })?;
    let mut ce = vec![0.0f32; logits.plane_len()];
    let out = FidelityOut {
        ce: &mut ce,
        grad: None,
        probs: None,
        defer: None,
        grad_scale: 1.0,
    };
    let sum_wce = fidelity(logits, labels, None, n_lab, out);
    Ok(if n_lab == 0 {
        0.0
    } else {
        sum_wce / n_lab as f64
    })
}

fn plane(w: usize, h: usize, data: Vec<f32>) -> Image {
    Image {
        width: w,
        height: h,
        channels: 1,
        data,
    }
}

/// Work planes of [`semantic_loss_with`], owned by the caller and reused
/// across calls, so a call neither allocates nor page-faults fresh
/// `C`-plane images. Hand the returned `grad_logits` back with
/// [`SemanticScratch::reclaim`] once done with it.
#[derive(Default)]
pub struct SemanticScratch {
    grad: Vec<f32>,
    probs: Vec<f32>,
    ce: Vec<f32>,
    weight: Vec<f32>,
    scale: Vec<f32>,
    coef: Vec<f32>,
    edge: EdgeScratch,
}

impl SemanticScratch {
    /// Takes back a `grad_logits` image for the next call to write into.
    pub fn reclaim(&mut self, grad_logits: Image) {
        if grad_logits.data.capacity() >= self.grad.capacity() {
            self.grad = grad_logits.data;
        }
    }
}

/// `v` with length `len`; old contents are stale (callers overwrite all).
fn sized(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    v.resize(len, 0.0);
    v
}

/// `L_sem = L_fid + λ_edge L_edge` and its image gradients.
pub fn semantic_loss(
    inputs: &SemanticInputs,
    cfg: &SemanticConfig,
    want_maps: bool,
) -> Result<SemanticLoss> {
    semantic_loss_with(inputs, cfg, want_maps, 1.0, &mut SemanticScratch::default())
}

/// [`semantic_loss`] with caller-owned work planes; `grad_logits` holds
/// `grad_scale·∂L_sem/∂logits` (the caller's weight on `L_sem`, applied in
/// the pass that forms the gradient; bit-identical to scaling afterwards).
/// The depth gradients are not scaled.
pub fn semantic_loss_with(
    inputs: &SemanticInputs,
    cfg: &SemanticConfig,
    want_maps: bool,
    grad_scale: f32,
    scratch: &mut SemanticScratch,
) -> Result<SemanticLoss> {
    cfg.validate()?;
    let n_lab = validate_inputs(inputs)?;
    let logits = inputs.logits;
    let (w, h, c, n) = (
        logits.width,
        logits.height,
        logits.channels,
        logits.plane_len(),
    );
    let rho_path = !cfg.stop_grad_rho && cfg.beta != 0.0 && (cfg.vcsu || cfg.cauw);
    let edge_depth_path = cfg.scea && !cfg.stop_grad_edge_depth;
    let rel = reliability(
        inputs.depth,
        inputs.depth2,
        inputs.sensor_depth,
        cfg,
        rho_path,
    );
    let sc = scratch;
    // 1 − β(1 − ρ): exactly 1 where ρ = 1 or β = 0.
    sc.weight.clear();
    sc.weight
        .extend(rel.rho.iter().map(|&r| 1.0 - cfg.beta * (1.0 - r)));
    let edges_needed = cfg.scea || want_maps;
    let need_probs = edges_needed && cfg.edge_source == EdgeSource::Probabilities;
    // With SCEA on, the logit gradient is finished in one row pass together
    // with the edge term's backward (below).
    let defer = cfg.scea && c > 0 && n > 0;
    let out = FidelityOut {
        ce: sized(&mut sc.ce, n),
        grad: Some(sized(&mut sc.grad, c * n)),
        probs: need_probs.then(|| sized(&mut sc.probs, c * n)),
        defer: defer.then(|| (sized(&mut sc.scale, n), sized(&mut sc.coef, n))),
        grad_scale,
    };
    let sum_wce = fidelity(logits, inputs.labels, Some(&sc.weight), n_lab, out);
    let fidelity_value = if n_lab == 0 {
        0.0
    } else {
        sum_wce / n_lab as f64
    };

    let mut grad_depth = (rho_path || edge_depth_path).then(|| vec![0.0f32; n]);
    let mut grad_depth2 = (rho_path && cfg.cauw).then(|| vec![0.0f32; n]);
    if rho_path && n_lab > 0 {
        // ∂L_fid/∂ρ_p = β·CE_p/N_lab (CE_p = 0 at unlabelled pixels).
        let k = (cfg.beta as f64 / n_lab as f64) as f32;
        if let Some(gd) = grad_depth.as_mut() {
            for ((g, &ce), &dr) in gd.iter_mut().zip(&sc.ce).zip(&rel.drho_dd) {
                *g += k * ce * dr;
            }
        }
        if let Some(gd2) = grad_depth2.as_mut() {
            for ((g, &ce), &dr) in gd2.iter_mut().zip(&sc.ce).zip(&rel.drho_dd2) {
                *g += k * ce * dr;
            }
        }
    }

    let mut edge_value = 0.0;
    if edges_needed {
        let probs_img = need_probs.then(|| Image {
            width: w,
            height: h,
            channels: c,
            data: std::mem::take(&mut sc.probs),
        });
        let source = probs_img.as_ref().unwrap_or(logits);
        let et = edge_term(
            source,
            inputs.depth,
            cfg.tau_d,
            cfg.edge_eps,
            cfg.lambda_edge,
            edge_depth_path,
            &mut sc.edge,
        );
        if cfg.scea {
            edge_value = et.value;
            if defer {
                let (edge, labels) = (&sc.edge, inputs.labels);
                let (scale, coef) = (&sc.scale, &sc.coef);
                rows_by_channel(&mut sc.grad, w, h)
                    .into_par_iter()
                    .enumerate()
                    .for_each_init(
                        || vec![vec![0.0f32; w]; c],
                        |q, (y, mut g)| {
                            q.iter_mut().for_each(|r| r.fill(0.0));
                            edge.source_grad_row(et.coef, w, h, y, q);
                            let row = y * w..(y + 1) * w;
                            let p_rows: Vec<&[f32]>;
                            let upstream = if need_probs {
                                p_rows = (0..c)
                                    .map(|k| &source.data[k * n + row.start..k * n + row.end])
                                    .collect();
                                EdgeUpstream::Probs(&p_rows, q)
                            } else {
                                EdgeUpstream::Logits(q)
                            };
                            finish_grad_row(
                                &mut g,
                                &labels.data[row.clone()],
                                &scale[row.clone()],
                                &coef[row],
                                Some(upstream),
                                grad_scale,
                            );
                        },
                    );
            }
            if let (Some(gd), Some(ge)) = (grad_depth.as_mut(), &et.grad_depth) {
                gd.iter_mut().zip(ge).for_each(|(a, b)| *a += b);
            }
        }
        if let Some(p) = probs_img {
            sc.probs = p.data;
        }
    }
    let value = if cfg.scea {
        fidelity_value + cfg.lambda_edge as f64 * edge_value
    } else {
        fidelity_value
    };
    let maps = want_maps.then(|| SemanticMaps {
        m_vis: plane(w, h, rel.m_vis),
        confidence: plane(w, h, rel.conf),
        rho: plane(w, h, rel.rho),
        edge_sem: plane(w, h, sc.edge.sem.magnitude.clone()),
        edge_depth_norm: plane(w, h, sc.edge.ehat.clone()),
        ce: plane(w, h, sc.ce.clone()),
    });
    Ok(SemanticLoss {
        value,
        fidelity: fidelity_value,
        edge: edge_value,
        grad_logits: Image {
            width: w,
            height: h,
            channels: c,
            data: std::mem::take(&mut sc.grad),
        },
        grad_depth: grad_depth.map(|d| plane(w, h, d)),
        grad_depth2: grad_depth2.map(|d| plane(w, h, d)),
        maps,
    })
}
