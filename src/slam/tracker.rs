//! Camera tracking against a fixed map (SplaTAM, SPEC §4): Adam on the pose
//! tangent only, loss `w_D·Σ|D_obs − D| + w_C·Σ|I_obs − I|` over pixels with
//! sensor depth and rendered silhouette above a threshold, a fixed number of
//! iterations, and the pose with the lowest loss kept.

use super::config::TrackingConfig;
use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::loss::photometric::{Reduction, l1};
use crate::map::GaussianMap;
use crate::optim::{AdamSettings, PoseAdam};
use crate::render::{GradRequest, ImageGrads, RenderRequest, render, render_backward};
use crate::{Error, Result};

/// Outcome of tracking one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackResult {
    /// Best world-to-camera pose found.
    pub pose_cw: Pose,
    /// Loss at the best pose.
    pub loss: f64,
    /// Loss at the initial pose.
    pub initial_loss: f64,
    /// Pixels in the loss at the best pose.
    pub pixels: usize,
    /// Renders evaluated.
    pub iterations: usize,
}

/// Constant-velocity prediction of `T_cw(t)` from the two previous
/// estimates: the last camera-frame motion `T(t−1)·T(t−2)⁻¹` applied once more.
pub fn constant_velocity(prev2: &Pose, prev: &Pose) -> Pose {
    prev.compose(&prev2.inverse()).compose(prev)
}

/// The tracking loss at `pose_cw` and its image gradients (scaled by the
/// weights), with the number of pixels in the mask. Only the mask depends on
/// the silhouette; no gradient flows through it (SplaTAM detaches it too).
fn loss_and_grads(
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    color: &Image,
    depth: &Image,
    cfg: &TrackingConfig,
) -> Result<(f64, usize, ImageGrads, crate::render::Saved)> {
    let (out, saved) = render(map, intr, pose_cw, &RenderRequest::TRACKING)?;
    let (rc, rd, rs) = match (&out.color, &out.depth, &out.silhouette) {
        (Some(c), Some(d), Some(s)) => (c, d, s),
        _ => return Err(Error::invalid("render", "tracking outputs missing")),
    };
    let mask: Vec<bool> = depth
        .data
        .iter()
        .zip(&rs.data)
        .map(|(&o, &s)| o > 0.0 && s > cfg.silhouette_threshold)
        .collect();
    let pixels = mask.iter().filter(|&&m| m).count();
    let (ld, mut gd) = l1(rd, depth, Some(&mask), Reduction::Sum)?;
    let (lc, mut gc) = l1(rc, color, Some(&mask), Reduction::Sum)?;
    let (wd, wc) = (cfg.weight_depth as f32, cfg.weight_color as f32);
    gd.data.iter_mut().for_each(|g| *g *= wd);
    gc.data.iter_mut().for_each(|g| *g *= wc);
    let loss = cfg.weight_depth * ld + cfg.weight_color * lc;
    let grads = ImageGrads {
        color: Some(gc),
        depth: Some(gd),
        ..Default::default()
    };
    Ok((loss, pixels, grads, saved))
}

/// Tracks one frame: starting from `init_cw`, runs `cfg.iterations` loss
/// evaluations with an Adam step between consecutive ones and returns the
/// evaluated pose with the lowest loss. Poses whose mask is empty are never
/// chosen (an empty mask gives a loss of 0 without meaning anything); if no
/// evaluated pose has pixels in the mask, `init_cw` is returned with
/// `pixels = 0` and the caller decides.
pub fn track(
    map: &GaussianMap,
    intr: &Intrinsics,
    color: &Image,
    depth: &Image,
    init_cw: &Pose,
    cfg: &TrackingConfig,
) -> Result<TrackResult> {
    color.check_shape("frame colour", intr.width, intr.height, 3)?;
    depth.check_shape("frame depth", intr.width, intr.height, 1)?;
    let mut opt =
        PoseAdam::from_splatam(cfg.lr_translation, cfg.lr_rotation, AdamSettings::default());
    let mut pose = *init_cw;
    let mut best = TrackResult {
        pose_cw: *init_cw,
        loss: f64::INFINITY,
        initial_loss: 0.0,
        pixels: 0,
        iterations: 0,
    };
    for it in 0..cfg.iterations {
        let (loss, pixels, grads, saved) = loss_and_grads(map, intr, &pose, color, depth, cfg)?;
        if it == 0 {
            best.initial_loss = loss;
        }
        best.iterations = it + 1;
        if pixels > 0 && loss < best.loss {
            best.loss = loss;
            best.pixels = pixels;
            best.pose_cw = pose;
        }
        if it + 1 == cfg.iterations {
            break; // the last step would never be evaluated
        }
        let g = render_backward(
            map,
            intr,
            &pose,
            &saved,
            &grads,
            GradRequest {
                params: false,
                pose: true,
            },
        )?;
        let gp = g
            .pose
            .ok_or_else(|| Error::invalid("render_backward", "pose gradient missing"))?;
        pose = opt.step(&pose, &gp)?;
    }
    if best.pixels == 0 {
        best.loss = best.initial_loss;
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_extrapolates() {
        let a = Pose::exp(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let step = Pose::exp(&[0.01, -0.02, 0.005, 0.01, 0.0, -0.02]);
        let b = step.compose(&a);
        let c = constant_velocity(&a, &b);
        let want = step.compose(&step);
        assert!(
            c.inverse()
                .compose(&want)
                .log()
                .iter()
                .all(|v| v.abs() < 1e-12)
        );
    }
}
