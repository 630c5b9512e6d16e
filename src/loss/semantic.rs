//! The VCS semantic objective (paper §III-B–D, SPEC §4).

use crate::Result;
use crate::img::{Image, LabelMap};
use serde::{Deserialize, Serialize};

/// Settings of the semantic objective. `Default` is the paper's full method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SemanticConfig {
    /// VCSU on: `M_vis = exp(-(D - D_obs)² / (2σ_vis²))`; off: `M_vis = 1`.
    pub vcsu: bool,
    /// SCEA edge term on.
    pub scea: bool,
    /// CAUW on: `C = 1 / (1 + γV)`; off: `C = 1`.
    pub cauw: bool,
    pub sigma_vis: f32,
    pub beta: f32,
    pub gamma: f32,
    pub lambda_edge: f32,
    pub tau_d: f32,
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
        }
    }
}

/// Rendered and observed images the objective reads. All are `W×H`;
/// `logits` has C channels.
pub struct SemanticInputs<'a> {
    pub logits: &'a Image,
    pub depth: &'a Image,
    pub depth2: &'a Image,
    pub sensor_depth: &'a Image,
    pub labels: &'a LabelMap,
}

/// Per-pixel diagnostic maps (1 channel each).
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
#[derive(Clone, Debug)]
pub struct SemanticLoss {
    pub value: f64,
    pub fidelity: f64,
    pub edge: f64,
    pub grad_logits: Image,
    pub grad_depth: Option<Image>,
    pub grad_depth2: Option<Image>,
    pub maps: Option<SemanticMaps>,
}

/// `L_sem = L_fid + λ_edge L_edge` and its image gradients.
pub fn semantic_loss(
    inputs: &SemanticInputs,
    cfg: &SemanticConfig,
    want_maps: bool,
) -> Result<SemanticLoss> {
    let _ = (inputs, cfg, want_maps);
    Err(crate::Error::invalid("loss", "not built yet"))
}
