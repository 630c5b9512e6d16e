//! Adam (Kingma & Ba), in the exact form of `torch.optim.Adam`:
//!
//! ```text
//! m ← β1 m + (1 − β1) g        v ← β2 v + (1 − β2) g²
//! m̂ = m / (1 − β1ᵗ)            v̂ = v / (1 − β2ᵗ)
//! p ← p − lr · m̂ / (√v̂ + ε)
//! ```
//!
//! Every update is element-wise, so the result does not depend on how the
//! work is split between threads. State is created fresh for each tracking
//! frame and each mapping round (SplaTAM), so there is no state to carry
//! across map edits (densification / pruning change the parameter count).

use crate::geom::Pose;
use crate::map::{GaussianMap, MapGrads};
use crate::{Error, Result};
use rayon::prelude::*;

/// Chunk length for the parallel element-wise update. Fixed, so the split
/// never depends on the pool size (it would not change the bits anyway:
/// each element is updated independently).
const CHUNK: usize = 4096;

/// Hyper-parameters shared by all groups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamSettings {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl AdamSettings {
    /// The f32 constants of step `t` (1-based) at learning rate `lr`, as the
    /// update uses them: lr/(1 − β1ᵗ), then β1, β2, ε and √(1 − β2ᵗ). One
    /// home for the host update and the device one (`DeviceAdam`).
    fn step_constants(&self, lr: f64, t: u32) -> (f32, [f32; 4]) {
        let bc1 = 1.0 - self.beta1.powi(t as i32);
        let bc2 = 1.0 - self.beta2.powi(t as i32);
        (
            (lr / bc1) as f32,
            [
                self.beta1 as f32,
                self.beta2 as f32,
                self.eps as f32,
                bc2.sqrt() as f32,
            ],
        )
    }
}

impl Default for AdamSettings {
    /// PyTorch's defaults except ε = 1e-15 (SplaTAM / docs/CONVENTIONS.md §4).
    fn default() -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-15,
        }
    }
}

/// Adam state for one flat parameter group.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub lr: f64,
    pub settings: AdamSettings,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u32,
}

impl Adam {
    /// Fresh state for `len` parameters with learning rate `lr`.
    pub fn new(len: usize, lr: f64, settings: AdamSettings) -> Self {
        Self {
            lr,
            settings,
            m: vec![0.0; len],
            v: vec![0.0; len],
            t: 0,
        }
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u32 {
        self.t
    }

    /// One Adam step: `params` and `grads` must both have the length given
    /// at construction. Non-finite gradients are an error (nothing is changed).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], what: &str) -> Result<()> {
        if params.len() != self.m.len() || grads.len() != self.m.len() {
            return Err(Error::invalid(
                "adam",
                format!(
                    "group `{what}`: {} parameters / {} gradients, state has {}",
                    params.len(),
                    grads.len(),
                    self.m.len()
                ),
            ));
        }
        // A parallel scan first (a serial one over a mapping step's ~10M
        // gradients cost about as much as the update); the index only when
        // something is bad.
        let bad = grads
            .par_chunks(CHUNK)
            .any(|c| c.iter().any(|g| !g.is_finite()));
        if let Some(i) = bad
            .then(|| grads.iter().position(|g| !g.is_finite()))
            .flatten()
        {
            return Err(Error::invalid(
                "gradient",
                format!("group `{what}`: non-finite value {} at index {i}", grads[i]),
            ));
        }
        self.t += 1;
        // p -= lr/bc1 · m / (√v / √bc2 + ε), written as torch does it.
        let (step, [b1, b2, eps, sqrt_bc2]) = self.settings.step_constants(self.lr, self.t);
        params
            .par_chunks_mut(CHUNK)
            .zip(grads.par_chunks(CHUNK))
            .zip(
                self.m
                    .par_chunks_mut(CHUNK)
                    .zip(self.v.par_chunks_mut(CHUNK)),
            )
            .for_each(|((p, g), (m, v))| {
                for i in 0..p.len() {
                    let gi = g[i];
                    m[i] = b1 * m[i] + (1.0 - b1) * gi;
                    v[i] = b2 * v[i] + (1.0 - b2) * gi * gi;
                    p[i] -= step * m[i] / (v[i].sqrt() / sqrt_bc2 + eps);
                }
            });
        Ok(())
    }
}

/// Learning rate of each Gaussian parameter group (docs/CONVENTIONS.md §4 defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapLearningRates {
    pub means: f64,
    pub log_scales: f64,
    pub quats: f64,
    pub opacity_logits: f64,
    pub colors: f64,
    pub semantics: f64,
}

impl Default for MapLearningRates {
    fn default() -> Self {
        Self {
            means: 1e-4,
            log_scales: 1e-3,
            quats: 1e-3,
            opacity_logits: 0.05,
            colors: 2.5e-3,
            semantics: 2.5e-3,
        }
    }
}

/// Adam over every parameter group of a [`GaussianMap`], one state per group.
#[derive(Clone, Debug)]
pub struct MapAdam {
    groups: [Adam; 6],
}

impl MapAdam {
    /// Fresh state shaped like `map`.
    pub fn new(map: &GaussianMap, lrs: &MapLearningRates, settings: AdamSettings) -> Self {
        Self {
            groups: [
                Adam::new(map.means.len(), lrs.means, settings),
                Adam::new(map.log_scales.len(), lrs.log_scales, settings),
                Adam::new(map.quats.len(), lrs.quats, settings),
                Adam::new(map.opacity_logits.len(), lrs.opacity_logits, settings),
                Adam::new(map.colors.len(), lrs.colors, settings),
                Adam::new(map.semantics.len(), lrs.semantics, settings),
            ],
        }
    }

    /// One step on every group. A group with learning rate 0 is left as is.
    pub fn step(&mut self, map: &mut GaussianMap, g: &MapGrads) -> Result<()> {
        let [a0, a1, a2, a3, a4, a5] = &mut self.groups;
        let pairs: [(&mut Adam, &mut Vec<f32>, &Vec<f32>, &str); 6] = [
            (a0, &mut map.means, &g.means, "means"),
            (a1, &mut map.log_scales, &g.log_scales, "log_scales"),
            (a2, &mut map.quats, &g.quats, "quats"),
            (
                a3,
                &mut map.opacity_logits,
                &g.opacity_logits,
                "opacity_logits",
            ),
            (a4, &mut map.colors, &g.colors, "colors"),
            (a5, &mut map.semantics, &g.semantics, "semantics"),
        ];
        for (adam, p, grad, name) in pairs {
            if adam.lr == 0.0 {
                continue;
            }
            adam.step(p, grad, name)?;
        }
        Ok(())
    }
}

/// Adam on a camera pose through its SE(3) tangent.
///
/// Each step takes `g = ∂L/∂δ` for the left perturbation `T ← exp(δ)·T` at
/// the current pose (δ = 0), forms the Adam step `Δ` per component with the
/// translation rate on `ρ` and the rotation rate on `φ`, and applies
/// `T ← exp(−Δ)·T` (`Pose::retract_left`). The moments are carried between
/// steps in the tangent coordinates of consecutive iterates, which differ
/// by a rotation of order |Δ| (≈ 1e-3): the same first-order approximation
/// every manifold Adam makes.
///
/// Step-size mapping from SplaTAM (which runs Adam on an unnormalised
/// quaternion `q = (w, x, y, z)` and a translation): Adam moves each
/// coordinate by about `lr` per step. A change `dq` of the vector part of a
/// unit quaternion rotates by `2·|dq|` radians, so a quaternion rate `lr_q`
/// corresponds to a tangent rotation rate `2·lr_q` rad; SplaTAM's
/// translation is the world-to-camera translation, which a left
/// perturbation moves by `ρ` to first order, so its rate is used as is.
/// [`PoseAdam::from_splatam`] applies this mapping.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseAdam {
    /// Learning rate per tangent component `[ρx, ρy, ρz, φx, φy, φz]`
    /// (metres and radians per step).
    pub lr: [f64; 6],
    pub settings: AdamSettings,
    m: [f64; 6],
    v: [f64; 6],
    t: u32,
}

impl PoseAdam {
    /// Fresh state with tangent learning rates (metres, radians).
    pub fn new(lr_translation: f64, lr_rotation_rad: f64, settings: AdamSettings) -> Self {
        let (a, b) = (lr_translation, lr_rotation_rad);
        Self {
            lr: [a, a, a, b, b, b],
            settings,
            m: [0.0; 6],
            v: [0.0; 6],
            t: 0,
        }
    }

    /// Fresh state from SplaTAM's quaternion and translation learning rates
    /// (rotation rate doubled, see the type docs).
    pub fn from_splatam(lr_translation: f64, lr_quaternion: f64, settings: AdamSettings) -> Self {
        Self::new(lr_translation, 2.0 * lr_quaternion, settings)
    }

    /// One step: returns the updated pose `exp(−Δ)·pose`. Errors (pose
    /// unchanged) on a non-finite gradient.
    pub fn step(&mut self, pose: &Pose, grad: &[f64; 6]) -> Result<Pose> {
        if let Some(i) = grad.iter().position(|g| !g.is_finite()) {
            return Err(Error::invalid(
                "pose gradient",
                format!("non-finite component {i}: {}", grad[i]),
            ));
        }
        self.t += 1;
        let s = self.settings;
        let bc1 = 1.0 - s.beta1.powi(self.t as i32);
        let bc2 = 1.0 - s.beta2.powi(self.t as i32);
        let mut delta = [0.0f64; 6];
        for i in 0..6 {
            self.m[i] = s.beta1 * self.m[i] + (1.0 - s.beta1) * grad[i];
            self.v[i] = s.beta2 * self.v[i] + (1.0 - s.beta2) * grad[i] * grad[i];
            delta[i] = -(self.lr[i] / bc1) * self.m[i] / ((self.v[i] / bc2).sqrt() + s.eps);
        }
        Ok(pose.retract_left(&delta))
    }
}

/// The hyper-parameters and step count of an Adam optimiser over a whole
/// map whose moments live on a `wgpu` rasterizer's device
/// ([`crate::render::Rasterizer::backward_adam_step`]): the same update as
/// [`MapAdam`] (fresh moments at the first step, a group with learning rate
/// 0 left as is), run where the map is, so a mapping iteration moves no
/// map-sized data between host and device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceAdam {
    lrs: MapLearningRates,
    settings: AdamSettings,
    t: u32,
}

impl DeviceAdam {
    /// A fresh optimiser (no steps yet).
    pub fn new(lrs: &MapLearningRates, settings: AdamSettings) -> Self {
        Self {
            lrs: *lrs,
            settings,
            t: 0,
        }
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u32 {
        self.t
    }

    /// Counts one more step and returns its f32 constants (those of
    /// [`Adam::step`]): per group (in `GROUP_NAMES` order)
    /// lr/(1 − β1ᵗ) and whether it is optimised, then β1, β2, ε and
    /// √(1 − β2ᵗ).
    #[cfg_attr(not(feature = "wgpu"), allow(dead_code))]
    pub(crate) fn next_step(&mut self) -> ([(f32, bool); 6], [f32; 4]) {
        self.t += 1;
        let (s, t) = (self.settings, self.t);
        let l = &self.lrs;
        let lrs = [
            l.means,
            l.log_scales,
            l.quats,
            l.opacity_logits,
            l.colors,
            l.semantics,
        ];
        (
            lrs.map(|lr| (s.step_constants(lr, t).0, lr != 0.0)),
            s.step_constants(0.0, t).1,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::ScaleKind;

    /// Reference Adam in f64, written out independently of the f32 kernel.
    fn reference(p0: f64, grads: &[f64], lr: f64, s: AdamSettings) -> f64 {
        let (mut p, mut m, mut v) = (p0, 0.0, 0.0);
        for (k, g) in grads.iter().enumerate() {
            let t = (k + 1) as i32;
            m = s.beta1 * m + (1.0 - s.beta1) * g;
            v = s.beta2 * v + (1.0 - s.beta2) * g * g;
            let mh = m / (1.0 - s.beta1.powi(t));
            let vh = v / (1.0 - s.beta2.powi(t));
            p -= lr * mh / (vh.sqrt() + s.eps);
        }
        p
    }

    #[test]
    fn matches_reference_and_first_step_is_lr() {
        let s = AdamSettings {
            eps: 1e-8,
            ..Default::default()
        };
        let grads = [0.5, -0.2, 0.3, 1.0, -2.0];
        let mut a = Adam::new(1, 0.01, s);
        let mut p = [1.0f32];
        a.step(&mut p, &[grads[0] as f32], "x").unwrap();
        // First Adam step moves by lr · sign(g) (|m̂| = √v̂).
        assert!((p[0] as f64 - (1.0 - 0.01)).abs() < 1e-6);
        for g in &grads[1..] {
            a.step(&mut p, &[*g as f32], "x").unwrap();
        }
        let r = reference(1.0, &grads, 0.01, s);
        assert!((p[0] as f64 - r).abs() < 1e-6, "{} vs {r}", p[0]);
        assert_eq!(a.steps(), 5);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut a = Adam::new(3, 0.05, AdamSettings::default());
        let target = [1.0f32, -2.0, 0.5];
        let mut p = [0.0f32; 3];
        for _ in 0..500 {
            let g: Vec<f32> = p.iter().zip(&target).map(|(x, t)| 2.0 * (x - t)).collect();
            a.step(&mut p, &g, "q").unwrap();
        }
        for (x, t) in p.iter().zip(&target) {
            assert!((x - t).abs() < 1e-2, "{p:?}");
        }
    }

    #[test]
    fn rejects_bad_gradients() {
        let mut a = Adam::new(2, 0.1, AdamSettings::default());
        let mut p = [0.0f32; 2];
        assert!(a.step(&mut p, &[1.0], "x").is_err());
        let e = a.step(&mut p, &[0.0, f32::NAN], "colors").unwrap_err();
        assert!(e.to_string().contains("colors"), "{e}");
        assert_eq!(p, [0.0, 0.0]);
        assert_eq!(a.steps(), 0);
    }

    #[test]
    fn map_adam_uses_group_rates() {
        let mut map = GaussianMap::new(ScaleKind::Isotropic, 2);
        map.push(
            [0.0; 3],
            &[0.0],
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            [0.5; 3],
            &[0.0, 0.0],
            0,
        )
        .unwrap();
        let lrs = MapLearningRates::default();
        let mut opt = MapAdam::new(&map, &lrs, AdamSettings::default());
        let mut g = MapGrads::zeros_like(&map);
        g.means = vec![1.0; 3];
        g.opacity_logits = vec![-1.0];
        g.semantics = vec![1.0, 0.0];
        let before = map.clone();
        opt.step(&mut map, &g).unwrap();
        assert!((map.means[0] + 1e-4).abs() < 1e-8);
        assert!((map.opacity_logits[0] - 0.05).abs() < 1e-6);
        assert!((map.semantics[0] + 2.5e-3).abs() < 1e-7);
        // Zero gradient: zero step (m = 0).
        assert_eq!(map.colors, before.colors);
        assert_eq!(map.semantics[1], 0.0);
    }

    #[test]
    fn pose_adam_descends_on_se3() {
        // L = |log(T · T*⁻¹)|²/2; its left-perturbation gradient at T is ≈ log(T T*⁻¹).
        let target = Pose::exp(&[0.05, -0.02, 0.03, 0.02, -0.01, 0.015]);
        let mut pose = Pose::IDENTITY;
        let mut opt = PoseAdam::from_splatam(2e-3, 1e-3, AdamSettings::default());
        assert_eq!(opt.lr, [2e-3, 2e-3, 2e-3, 2e-3, 2e-3, 2e-3]);
        let err0 = pose.compose(&target.inverse()).log();
        for _ in 0..300 {
            let g = pose.compose(&target.inverse()).log();
            pose = opt.step(&pose, &g).unwrap();
        }
        let err = pose.compose(&target.inverse()).log();
        let n = |v: [f64; 6]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(n(err) < 0.05 * n(err0), "{err:?}");
        assert!(
            opt.step(&pose, &[0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0])
                .is_err()
        );
    }
}
