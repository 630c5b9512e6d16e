//! Mapping: Adam on every Gaussian parameter group over a keyframe window
//! (docs/CONVENTIONS.md §4). Each iteration renders one window frame drawn by a seeded
//! ChaCha8 RNG and minimises
//! `λ_D·mean|D_obs − D| + λ_C·((1 − w)·mean|I − I_obs| + w·(1 − SSIM)) + λ_S·L_sem`
//! (w = 0.2), the depth term over valid sensor depth, the colour term over
//! all pixels (SplaTAM's mapping loss), `L_sem` the VCS objective.

use super::config::MappingConfig;
use super::keyframes::Keyframe;
use super::stages::MapTimes;
use crate::eval::timing::Timer;
use crate::geom::Intrinsics;
use crate::img::Image;
use crate::loss::photometric::{Reduction, SsimScratch, l1_into, ssim_with};
use crate::loss::semantic::{SemanticConfig, SemanticInputs, SemanticScratch, semantic_loss_with};
use crate::map::GaussianMap;
use crate::optim::{AdamSettings, DeviceAdam, MapAdam, MapLearningRates};
use crate::render::{GradRequest, ImageGrads, Rasterizer, RenderRequest, visible_in_any};
use crate::{Error, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Values of the mapping loss terms on one frame (unweighted, except `total`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MappingTerms {
    pub depth: f64,
    pub l1_color: f64,
    pub ssim: f64,
    pub semantic: f64,
    pub total: f64,
}

/// Statistics of one mapping round.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MappingStats {
    pub iterations: usize,
    /// Terms of the first and last iteration.
    pub first: MappingTerms,
    pub last: MappingTerms,
    /// Mean total loss over the iterations.
    pub mean_total: f64,
    /// Gaussians the round optimised: those some window camera may see
    /// (`mapping.window_culling`), else the whole map.
    pub active: usize,
    /// Where the time went (render, loss, backward, optimiser; the system
    /// adds densification, window selection and pruning).
    pub times: MapTimes,
}

/// Learning rates of the config as the optimiser's struct.
pub fn learning_rates(cfg: &MappingConfig) -> MapLearningRates {
    MapLearningRates {
        means: cfg.lr_means,
        log_scales: cfg.lr_log_scales,
        quats: cfg.lr_quats,
        opacity_logits: cfg.lr_opacity,
        colors: cfg.lr_colors,
        semantics: cfg.lr_semantics,
    }
}

fn axpy(dst: &mut Image, a: f32, src: &Image) {
    dst.data
        .iter_mut()
        .zip(&src.data)
        .for_each(|(d, s)| *d += a * s);
}

fn scaled(img: Image, a: f32) -> Image {
    let mut img = img;
    img.data.iter_mut().for_each(|v| *v *= a);
    img
}

/// Work planes and gradient images of [`mapping_loss`], reused across the
/// iterations of a round so that each loss evaluation allocates (and
/// page-faults) no full-size images.
#[derive(Default)]
pub struct MappingScratch {
    semantic: SemanticScratch,
    ssim: SsimScratch,
    ssim_grad: Image,
    valid: Vec<bool>,
    color: Option<Image>,
    depth: Option<Image>,
}

impl MappingScratch {
    /// Takes back the colour, depth and semantic gradient images of `grads`
    /// (once the backward has read them) for the next [`mapping_loss`].
    pub fn reclaim(&mut self, grads: &mut ImageGrads) {
        self.color = grads.color.take();
        self.depth = grads.depth.take();
        if let Some(s) = grads.semantics.take() {
            self.semantic.reclaim(s);
        }
    }
}

/// The mapping loss of `map` on keyframe `kf` and its image gradients.
/// Returns the saved forward state for the backward. Hand the gradients
/// back to `scratch` ([`MappingScratch::reclaim`]) after the backward.
pub fn mapping_loss(
    rast: &mut Rasterizer,
    map: &GaussianMap,
    intr: &Intrinsics,
    kf: &Keyframe,
    mcfg: &MappingConfig,
    scfg: &SemanticConfig,
    scratch: &mut MappingScratch,
) -> Result<(MappingTerms, ImageGrads, crate::render::Saved)> {
    let labels = kf
        .labels
        .as_ref()
        .filter(|_| map.num_classes > 0 && mcfg.lambda_semantic > 0.0);
    let req = RenderRequest {
        color: true,
        depth: true,
        depth2: labels.is_some(),
        silhouette: false,
        semantics: labels.is_some(),
    };
    let (out, saved) = rast.render(map, intr, &kf.pose_cw, &req)?;
    let missing = || Error::internal("mapping render lacks a requested output");
    let rc = out.color.as_ref().ok_or_else(missing)?;
    let rd = out.depth.as_ref().ok_or_else(missing)?;
    let sc = scratch;
    sc.valid.clear();
    sc.valid.extend(kf.depth.data.iter().map(|&d| d > 0.0));
    let mut gd = sc.depth.take().unwrap_or_default();
    let ld = l1_into(rd, &kf.depth, Some(&sc.valid), Reduction::Mean, &mut gd)?;
    let mut g_color = sc.color.take().unwrap_or_default();
    let lc = l1_into(rc, &kf.color, None, Reduction::Mean, &mut g_color)?;
    let ss = ssim_with(rc, &kf.color, &mut sc.ssim, &mut sc.ssim_grad)?;
    let w = mcfg.ssim_weight;
    let (ldw, lcw) = (mcfg.lambda_depth as f32, mcfg.lambda_color as f32);
    // (1 − w)·∂L1 − w·∂SSIM, in one pass (same products and sum as scaling
    // and then adding).
    let (a, b) = (lcw * (1.0 - w as f32), -lcw * w as f32);
    for (g, &s) in g_color.data.iter_mut().zip(&sc.ssim_grad.data) {
        *g *= a;
        *g += b * s;
    }
    let mut g_depth = scaled(gd, ldw);
    let mut terms = MappingTerms {
        depth: ld,
        l1_color: lc,
        ssim: ss,
        ..Default::default()
    };
    let mut grads = ImageGrads::default();
    if let Some(labels) = labels {
        let ls = mcfg.lambda_semantic as f32;
        let (logits, d2) = (
            out.semantics.as_ref().ok_or_else(missing)?,
            out.depth2.as_ref().ok_or_else(missing)?,
        );
        let inputs = SemanticInputs {
            logits,
            depth: rd,
            depth2: d2,
            sensor_depth: &kf.depth,
            labels,
        };
        let sl = semantic_loss_with(&inputs, scfg, false, ls, &mut sc.semantic)?;
        terms.semantic = sl.value;
        grads.semantics = Some(sl.grad_logits);
        if let Some(g) = &sl.grad_depth {
            axpy(&mut g_depth, ls, g);
        }
        grads.depth2 = sl.grad_depth2.map(|g| scaled(g, ls));
    }
    terms.total = mcfg.lambda_depth * ld
        + mcfg.lambda_color * ((1.0 - w) * lc + w * (1.0 - ss))
        + mcfg.lambda_semantic * terms.semantic;
    grads.color = Some(g_color);
    grads.depth = Some(g_depth);
    rast.recycle(out);
    Ok((terms, grads, saved))
}

/// The current-frame share and the iteration count of a round whose
/// densification covered `covered` of the frame's `pixels` pixels
/// (Gaussians added × `map.stride`²). With `mapping.share_new_content` and a
/// share `s` > 0, a covered fraction `f > s` raises the share to `f` and the
/// iterations to `⌈n·(1 − s)/(1 − f)⌉` (at most `2n`), so the window members
/// keep their expected `n·(1 − s)` iterations while the current frame, the
/// only one holding the new content, gets `f` of them. Otherwise (and with
/// `s = 0`, SplaTAM's uniform draw) `(s, n)` unchanged.
pub fn new_content_round(cfg: &MappingConfig, covered: usize, pixels: usize) -> (f64, usize) {
    let (s, n) = (cfg.current_share, cfg.iterations);
    if !cfg.share_new_content || s <= 0.0 || pixels == 0 {
        return (s, n);
    }
    let f = (covered as f64 / pixels as f64).min(1.0);
    if f <= s {
        return (s, n);
    }
    // f > s makes the ratio > 1 (so never fewer than n); f = 1 gives +∞,
    // which the cap turns into 2n.
    let grown = (n as f64 * (1.0 - s) / (1.0 - f))
        .ceil()
        .min(2.0 * n as f64);
    (f, grown as usize)
}

/// One mapping round of `cfg.iterations` Adam steps (fresh optimiser state)
/// over `window`; each iteration renders `window[k]`, `k` drawn uniformly by
/// `rng`. An empty window or map does nothing.
///
/// With `cfg.window_culling` the round runs on the Gaussians that some
/// window camera may see ([`visible_in_any`]) and writes them back: the
/// others would get zero gradients throughout, hence zero Adam steps, so
/// the result is the same bits with less projection and optimiser work.
pub fn map_round(
    rast: &mut Rasterizer,
    map: &mut GaussianMap,
    intr: &Intrinsics,
    window: &[&Keyframe],
    mcfg: &MappingConfig,
    scfg: &SemanticConfig,
    rng: &mut ChaCha8Rng,
) -> Result<MappingStats> {
    if window.is_empty() || map.is_empty() || !mcfg.window_culling {
        return map_round_on(rast, map, intr, window, mcfg, scfg, rng);
    }
    let mut lap = Timer::start();
    let mut cull = 0.0;
    let poses: Vec<_> = window.iter().map(|k| k.pose_cw).collect();
    let keep = visible_in_any(map, intr, &poses);
    let idx: Vec<u32> = (0..map.len() as u32)
        .filter(|&i| keep[i as usize])
        .collect();
    let mut sub = (idx.len() < map.len()).then(|| map.gather(&idx));
    lap.lap(&mut cull);
    let mut st = match sub.as_mut() {
        Some(sub) => map_round_on(rast, sub, intr, window, mcfg, scfg, rng)?,
        None => map_round_on(rast, map, intr, window, mcfg, scfg, rng)?,
    };
    let mut lap = Timer::start();
    if let Some(sub) = &sub {
        map.scatter(&idx, sub);
    }
    lap.lap(&mut cull);
    st.times.cull = cull;
    Ok(st)
}

/// [`map_round`] on every Gaussian of `map`.
fn map_round_on(
    rast: &mut Rasterizer,
    map: &mut GaussianMap,
    intr: &Intrinsics,
    window: &[&Keyframe],
    mcfg: &MappingConfig,
    scfg: &SemanticConfig,
    rng: &mut ChaCha8Rng,
) -> Result<MappingStats> {
    let mut st = MappingStats {
        active: map.len(),
        ..Default::default()
    };
    if window.is_empty() || map.is_empty() {
        return Ok(st);
    }
    let settings = AdamSettings {
        eps: mcfg.adam_eps,
        ..Default::default()
    };
    // With the `wgpu` backend the optimiser runs on the device, where the
    // map is (no map-sized transfers per iteration); the host map gets the
    // result at the end of the round, also when the round fails.
    let mut device_opt = rast
        .optimises_on_device()
        .then(|| DeviceAdam::new(&learning_rates(mcfg), settings));
    let mut opt = device_opt
        .is_none()
        .then(|| MapAdam::new(map, &learning_rates(mcfg), settings));
    let mut sum = 0.0;
    let mut lap = Timer::start();
    let mut times = MapTimes::default();
    let mut scratch = MappingScratch::default();
    let mut rounds = || -> Result<()> {
        for it in 0..mcfg.iterations {
            // u32 ranges: the same draws on every platform. With a
            // current-frame share, one extra draw per iteration picks the
            // current frame (the window's last member) with that
            // probability; without, the draws are SplaTAM's uniform ones.
            let current = mcfg.current_share > 0.0
                && rng.random_range(0..1u32 << 24)
                    < (mcfg.current_share * (1u32 << 24) as f64) as u32;
            let k = if current {
                window.len() - 1
            } else {
                rng.random_range(0..window.len() as u32) as usize
            };
            let kf = window[k];
            let (terms, mut grads, saved) =
                mapping_loss(rast, map, intr, kf, mcfg, scfg, &mut scratch)?;
            // The render's own timers split the call into render and loss.
            let mut call = 0.0;
            lap.lap(&mut call);
            let ft = saved.timings();
            let render_s = ft.project + ft.bin + ft.raster;
            times.render += render_s;
            times.loss += call - render_s;
            if it == 0 {
                st.first = terms;
            }
            st.last = terms;
            sum += terms.total;
            if let Some(dev) = device_opt.as_mut() {
                // Backward and optimiser step in one device submission.
                rast.backward_adam_step(map, intr, &kf.pose_cw, &saved, &grads, dev)?;
                lap.lap(&mut times.backward);
            } else if let Some(opt) = opt.as_mut() {
                let g = rast.render_backward(
                    map,
                    intr,
                    &kf.pose_cw,
                    &saved,
                    &grads,
                    GradRequest {
                        params: true,
                        pose: false,
                    },
                )?;
                lap.lap(&mut times.backward);
                let gp = g.params.ok_or_else(|| {
                    Error::internal("render_backward gave no requested parameter gradients")
                })?;
                opt.step(map, &gp)?;
                rast.recycle(gp);
            }
            rast.recycle(saved);
            scratch.reclaim(&mut grads);
            rast.recycle(grads);
            lap.lap(&mut times.optimiser);
            st.iterations = it + 1;
        }
        Ok(())
    };
    let done = rounds();
    rast.pull_map(map)?;
    done?;
    st.times = times;
    st.mean_total = sum / st.iterations.max(1) as f64;
    Ok(st)
}
