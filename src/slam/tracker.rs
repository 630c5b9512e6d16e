//! Camera tracking against a fixed map (SplaTAM, docs/CONVENTIONS.md §4): Adam on the pose
//! tangent only, loss `w_D·Σ|D_obs − D| + w_C·Σ|I_obs − I|` over pixels with
//! sensor depth and rendered silhouette above a threshold, a fixed number of
//! iterations, and the pose with the lowest loss kept.

use super::config::{DensifyConfig, TrackOptimizer, TrackingConfig};
use super::densify::new_content_fraction;
use super::stages::TrackTimes;
use crate::eval::timing::Timer;
use crate::geom::{Intrinsics, Pose};
use crate::img::Image;
use crate::loss::photometric::{Reduction, l1};
use crate::map::GaussianMap;
use crate::optim::{AdamSettings, PoseAdam};
use crate::render::{GradRequest, ImageGrads, Rasterizer, RenderOutput, RenderRequest, Saved};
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
    /// When asked for (the `probe` of [`track`]): the fraction of the
    /// frame's pixels a densification at the kept pose would add
    /// ([`new_content_fraction`]), from the render that evaluated it.
    pub new_content: Option<f64>,
    /// Where the time went.
    pub times: TrackTimes,
}

/// Constant-velocity prediction of `T_cw(t)` from the two previous
/// estimates: the last camera-frame motion `T(t−1)·T(t−2)⁻¹` applied once more.
pub fn constant_velocity(prev2: &Pose, prev: &Pose) -> Pose {
    prev.compose(&prev2.inverse()).compose(prev)
}

/// The tracking loss at `pose_cw` and its image gradients (scaled by the
/// weights), with the number of pixels in the mask. Only the mask depends on
/// the silhouette; no gradient flows through it (SplaTAM detaches it too).
#[allow(clippy::too_many_arguments)]
fn loss_and_grads(
    rast: &mut Rasterizer,
    map: &GaussianMap,
    intr: &Intrinsics,
    pose_cw: &Pose,
    color: &Image,
    depth: &Image,
    cfg: &TrackingConfig,
    lap: &mut Timer,
    times: &mut TrackTimes,
) -> Result<(f64, usize, ImageGrads, Saved, RenderOutput)> {
    let (out, saved) = rast.render(map, intr, pose_cw, &RenderRequest::TRACKING)?;
    lap.lap(&mut times.render);
    let (rc, rd, rs) = match (&out.color, &out.depth, &out.silhouette) {
        (Some(c), Some(d), Some(s)) => (c, d, s),
        _ => return Err(Error::internal("tracking render lacks a requested output")),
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
    lap.lap(&mut times.loss);
    Ok((loss, pixels, grads, saved, out))
}

/// The render of the best pose so far, held only when the new-content share
/// is asked for (then measured once, at the end, on the kept pose's images).
struct KeptRender<'a> {
    probe: Option<&'a DensifyConfig>,
    out: Option<RenderOutput>,
}

impl<'a> KeptRender<'a> {
    fn new(probe: Option<&'a DensifyConfig>) -> Self {
        Self { probe, out: None }
    }

    /// Takes the render of an evaluated pose: kept when that pose became
    /// the best (`best`) and a probe is set, else handed back.
    fn offer(&mut self, rast: &mut Rasterizer, out: RenderOutput, best: bool) {
        if best && self.probe.is_some() {
            if let Some(old) = self.out.replace(out) {
                rast.recycle(old);
            }
        } else {
            rast.recycle(out);
        }
    }

    /// The new-content share of the kept render ([`new_content_fraction`]
    /// against the sensor `depth`); its buffers go back to `rast`.
    /// `None` without a probe; the tracking renders always hold depth and
    /// silhouette, so a missing one is an internal error, not a share of 0.
    fn share(self, rast: &mut Rasterizer, depth: &Image) -> Result<Option<f64>> {
        let (Some(dc), Some(out)) = (self.probe, self.out) else {
            return Ok(None);
        };
        let share = match (&out.depth, &out.silhouette) {
            (Some(d), Some(s)) => new_content_fraction(s, d, depth, dc),
            _ => return Err(Error::internal("tracking render lacks a requested output")),
        };
        rast.recycle(out);
        Ok(Some(share))
    }
}

/// The frame's colour and depth have the camera's size.
fn check_frame(intr: &Intrinsics, color: &Image, depth: &Image) -> Result<()> {
    color.check_shape("frame colour", intr.width, intr.height, 3)?;
    depth.check_shape("frame depth", intr.width, intr.height, 1)
}

/// Tracks one frame with the optimiser `cfg.optimizer` selects: [`track_adam`]
/// (SplaTAM's schedule) or [`track_gauss_newton`]. With a `probe` (the
/// densification rule's thresholds) the result also says how much of the
/// frame is new content at the kept pose ([`TrackResult::new_content`]).
#[allow(clippy::too_many_arguments)]
pub fn track(
    rast: &mut Rasterizer,
    map: &GaussianMap,
    intr: &Intrinsics,
    color: &Image,
    depth: &Image,
    init_cw: &Pose,
    cfg: &TrackingConfig,
    probe: Option<&DensifyConfig>,
) -> Result<TrackResult> {
    match cfg.optimizer {
        TrackOptimizer::Adam => track_adam(rast, map, intr, color, depth, init_cw, cfg, probe),
        TrackOptimizer::GaussNewton => {
            track_gauss_newton(rast, map, intr, color, depth, init_cw, cfg, probe)
        }
    }
}

/// Tracks one frame: starting from `init_cw`, runs `cfg.iterations` loss
/// evaluations with an Adam step between consecutive ones and returns the
/// evaluated pose with the lowest loss. Poses whose mask is empty are never
/// chosen (an empty mask gives a loss of 0 without meaning anything); if no
/// evaluated pose has pixels in the mask, `init_cw` is returned with
/// `pixels = 0` and the caller decides. `probe`: as for [`track`].
#[allow(clippy::too_many_arguments)]
pub fn track_adam(
    rast: &mut Rasterizer,
    map: &GaussianMap,
    intr: &Intrinsics,
    color: &Image,
    depth: &Image,
    init_cw: &Pose,
    cfg: &TrackingConfig,
    probe: Option<&DensifyConfig>,
) -> Result<TrackResult> {
    check_frame(intr, color, depth)?;
    let mut opt =
        PoseAdam::from_splatam(cfg.lr_translation, cfg.lr_rotation, AdamSettings::default());
    let mut pose = *init_cw;
    let mut best = TrackResult {
        pose_cw: *init_cw,
        loss: f64::INFINITY,
        initial_loss: 0.0,
        pixels: 0,
        iterations: 0,
        new_content: None,
        times: TrackTimes::default(),
    };
    let mut lap = Timer::start();
    let mut times = TrackTimes::default();
    let mut kept = KeptRender::new(probe);
    for it in 0..cfg.iterations {
        let (loss, pixels, grads, saved, out) = loss_and_grads(
            rast, map, intr, &pose, color, depth, cfg, &mut lap, &mut times,
        )?;
        if it == 0 {
            best.initial_loss = loss;
        }
        best.iterations = it + 1;
        let better = pixels > 0 && loss < best.loss;
        if better {
            best.loss = loss;
            best.pixels = pixels;
            best.pose_cw = pose;
        }
        // The first render is that of `init_cw`, the pose kept until a
        // better one (so also when no pose has pixels).
        kept.offer(rast, out, better || it == 0);
        if it + 1 == cfg.iterations {
            break; // the last step would never be evaluated
        }
        let g = rast.render_backward(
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
        rast.recycle(saved);
        rast.recycle(grads);
        lap.lap(&mut times.backward);
        let gp = g
            .pose
            .ok_or_else(|| Error::internal("render_backward gave no requested pose gradient"))?;
        pose = opt.step(&pose, &gp)?;
        lap.lap(&mut times.optimiser);
    }
    best.new_content = kept.share(rast, depth)?;
    lap.lap(&mut times.loss);
    best.times = times;
    if best.pixels == 0 {
        best.loss = best.initial_loss;
    }
    Ok(best)
}

/// The tracking loss at one pose with the IRLS normal equations of its
/// Gauss–Newton step: `h` (upper triangle of the 6×6 `Σ w J Jᵀ`, row-major)
/// and `g = Σ w r J`, `J = ∂r/∂δ` for `T_cw ← exp(δ)·T_cw`.
#[derive(Clone, Copy, Debug, Default)]
struct Normal {
    loss: f64,
    pixels: usize,
    h: [f64; 21],
    g: [f64; 6],
}

#[allow(clippy::needless_range_loop)]
impl Normal {
    fn add(&mut self, o: &Normal) {
        self.loss += o.loss;
        self.pixels += o.pixels;
        self.h.iter_mut().zip(&o.h).for_each(|(a, b)| *a += b);
        self.g.iter_mut().zip(&o.g).for_each(|(a, b)| *a += b);
    }
    /// Adds one residual `r` with Jacobian `j` and IRLS weight `w`.
    #[inline]
    fn push(&mut self, j: &[f64; 6], r: f64, w: f64) {
        let mut k = 0;
        for a in 0..6 {
            let wa = w * j[a];
            for b in a..6 {
                self.h[k] += wa * j[b];
                k += 1;
            }
            self.g[a] += wa * r;
        }
    }
}

/// Rows per reduction chunk: a fixed size, so the f64 sums have the same
/// order (and bits) for any thread count.
const NE_ROWS: usize = 8;

/// The tracking loss (the same masked `w_D·Σ|ΔD| + w_C·Σ|ΔI|` as
/// [`track_adam`]) and its normal equations at the rendered images.
///
/// Per-pixel Jacobians treat the rendered surface as fixed in the world:
/// a pixel's camera point `X = D̂·K⁻¹(u, v, 1)` (`D̂ = D / S`) moves by
/// `dX = ρ + φ × X`, so the rendered depth changes by
/// `dX_z − ∇D·π'(X)·dX` and a colour channel by `−∇I·π'(X)·dX`, with image
/// gradients by central differences of the render. Pixels whose 4-neighbours
/// are outside the mask or across a depth step (> 10 % of D̂) give no
/// Jacobian (their residuals still count in the loss). L1 by IRLS: weight
/// `w / max(|r|, eps)`.
#[allow(clippy::too_many_arguments)]
fn normal_equations(
    intr: &Intrinsics,
    rc: &Image,
    rd: &Image,
    rs: &Image,
    color: &Image,
    depth: &Image,
    cfg: &TrackingConfig,
    pixel_loss: &mut Vec<f64>,
) -> Normal {
    use rayon::prelude::*;
    let (w, h) = (intr.width, intr.height);
    pixel_loss.clear();
    pixel_loss.resize(w * h, f64::NAN);
    let thr = cfg.silhouette_threshold;
    let (d, s, o) = (rd.plane(0), rs.plane(0), depth.plane(0));
    let (wd, wc) = (cfg.weight_depth, cfg.weight_color);
    let inside = |p: usize| o[p] > 0.0 && s[p] > thr;
    let chunks: Vec<Normal> = pixel_loss
        .par_chunks_mut(NE_ROWS * w)
        .enumerate()
        .map(|(c, lp)| {
            let mut ne = Normal::default();
            let p0 = c * NE_ROWS * w;
            for y in c * NE_ROWS..((c + 1) * NE_ROWS).min(h) {
                for x in 0..w {
                    let p = y * w + x;
                    if !inside(p) {
                        continue;
                    }
                    ne.pixels += 1;
                    let r_d = (d[p] - o[p]) as f64;
                    let mut l = wd * r_d.abs();
                    let r_c: [f64; 3] =
                        std::array::from_fn(|k| (rc.plane(k)[p] - color.plane(k)[p]) as f64);
                    l += wc * r_c.iter().map(|r| r.abs()).sum::<f64>();
                    ne.loss += l;
                    lp[p - p0] = l;
                    if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                        continue;
                    }
                    let nb = [p - 1, p + 1, p - w, p + w];
                    let z = (d[p] / s[p]) as f64;
                    let step = |q: usize| ((d[q] - d[p]) as f64).abs() > 0.1 * z;
                    if nb.iter().any(|&q| !inside(q) || step(q)) {
                        continue;
                    }
                    let grad = |img: &[f32]| {
                        (
                            0.5 * (img[p + 1] - img[p - 1]) as f64,
                            0.5 * (img[p + w] - img[p - w]) as f64,
                        )
                    };
                    let (xf, yf) = (x as f64, y as f64);
                    let jd = pixel_jacobian(intr, xf, yf, z, grad(d), 1.0);
                    ne.push(&jd, r_d, wd / r_d.abs().max(cfg.gn_eps_depth));
                    for (k, &r) in r_c.iter().enumerate() {
                        let jk = pixel_jacobian(intr, xf, yf, z, grad(rc.plane(k)), 0.0);
                        ne.push(&jk, r, wc / r.abs().max(cfg.gn_eps_color));
                    }
                }
            }
            ne
        })
        .collect();
    let mut total = Normal::default();
    chunks.iter().for_each(|c| total.add(c));
    total
}

/// Whether the per-pixel tracking losses `cand` (of a candidate pose) sum
/// to less than `kept` (of the kept pose) over the pixels both masks hold
/// (NaN marks a pixel outside a mask; `false` when none is shared). Summing
/// over each pose's own mask instead would reward a step for the pixels it
/// pushes out of the mask: near the edge of the map, where the mask shrinks
/// as the camera leaves the mapped region, that term can be of the order of
/// a step's real gain. Summed in pixel order (the same bits for any
/// thread count).
fn lower_on_common(kept: &[f64], cand: &[f64]) -> bool {
    let (mut a, mut b, mut n) = (0.0f64, 0.0f64, 0usize);
    for (&k, &c) in kept.iter().zip(cand) {
        if !k.is_nan() && !c.is_nan() {
            a += k;
            b += c;
            n += 1;
        }
    }
    n > 0 && b < a
}

/// `∂v/∂δ` (δ = `[ρ, φ]`, `T_cw ← exp(δ)·T_cw`) of an image value `v` at
/// pixel `(x, y)` that shows a world-fixed surface point at camera depth
/// `z`, from the image gradient `(gx, gy)` (per pixel) of `v`: the point
/// moves by `dX = ρ + φ × X`, so `dv = dz·dX_z − ∇v·π'(X)·dX` with `dz = 1`
/// for a depth image (the value is `X_z`) and 0 for colour.
fn pixel_jacobian(
    intr: &Intrinsics,
    x: f64,
    y: f64,
    z: f64,
    grad: (f64, f64),
    dz: f64,
) -> [f64; 6] {
    let (fx, fy) = (intr.fx as f64, intr.fy as f64);
    let (xc, yc) = ((x - intr.cx as f64) * z / fx, (y - intr.cy as f64) * z / fy);
    let (gx, gy) = grad;
    // a = dz·e_z − π'(X)ᵀ∇v; then dv = a·dX = a·ρ + (X × a)·φ.
    let a = [
        -fx * gx / z,
        -fy * gy / z,
        dz + (fx * xc * gx + fy * yc * gy) / (z * z),
    ];
    [
        a[0],
        a[1],
        a[2],
        yc * a[2] - z * a[1],
        z * a[0] - xc * a[2],
        xc * a[1] - yc * a[0],
    ]
}

/// Solves `(H + λ·diag(H)) δ = −g` by Cholesky (H from its upper triangle).
/// `None` when the damped matrix is not positive definite.
// Index loops read as the textbook 6×6 algorithm.
#[allow(clippy::needless_range_loop)]
fn damped_step(ne: &Normal, lambda: f64) -> Option<[f64; 6]> {
    let mut a = [[0.0f64; 6]; 6];
    let mut k = 0;
    for i in 0..6 {
        for j in i..6 {
            a[i][j] = ne.h[k];
            a[j][i] = ne.h[k];
            k += 1;
        }
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[i] *= 1.0 + lambda;
    }
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let s = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        y[i] = (-ne.g[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0f64; 6];
    for i in (0..6).rev() {
        x[i] = (y[i] - (i + 1..6).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Tracks one frame by damped Gauss–Newton (Levenberg–Marquardt) on the
/// tracking loss of [`track_adam`], L1 by IRLS: each render gives the loss
/// and the normal equations ([`normal_equations`]); a step is kept only
/// when the loss at the new pose is lower over the pixels that both poses'
/// masks hold ([`lower_on_common`]; the damping then falls tenfold, else it
/// rises tenfold and the step is retried from the kept pose). Stops when an
/// accepted step is shorter than `cfg.gn_tolerance`, after
/// `cfg.gn_rejections` rejections in a row, or after `cfg.iterations`
/// renders. Forward renders only: no backward pass. Returns the kept pose
/// (the last accepted one), with the same conventions as [`track_adam`];
/// its `loss` is the sum over its own mask.
/// `probe`: as for [`track`].
#[allow(clippy::too_many_arguments)]
pub fn track_gauss_newton(
    rast: &mut Rasterizer,
    map: &GaussianMap,
    intr: &Intrinsics,
    color: &Image,
    depth: &Image,
    init_cw: &Pose,
    cfg: &TrackingConfig,
    probe: Option<&DensifyConfig>,
) -> Result<TrackResult> {
    check_frame(intr, color, depth)?;
    let mut lap = Timer::start();
    let mut times = TrackTimes::default();
    let eval = |rast: &mut Rasterizer,
                pose: &Pose,
                pixel_loss: &mut Vec<f64>,
                lap: &mut Timer,
                times: &mut TrackTimes| {
        let out = rast.render_images(map, intr, pose, &RenderRequest::TRACKING)?;
        lap.lap(&mut times.render);
        let (rc, rd, rs) = match (&out.color, &out.depth, &out.silhouette) {
            (Some(c), Some(d), Some(s)) => (c, d, s),
            _ => return Err(Error::internal("tracking render lacks a requested output")),
        };
        let ne = normal_equations(intr, rc, rd, rs, color, depth, cfg, pixel_loss);
        lap.lap(&mut times.loss);
        Ok::<_, crate::Error>((ne, out))
    };
    let mut kept = KeptRender::new(probe);
    // Per-pixel losses of the kept pose and of the candidate.
    let (mut kept_loss, mut cand_loss) = (Vec::new(), Vec::new());
    let (mut ne, out) = eval(rast, init_cw, &mut kept_loss, &mut lap, &mut times)?;
    kept.offer(rast, out, true);
    let mut best = TrackResult {
        pose_cw: *init_cw,
        loss: ne.loss,
        initial_loss: ne.loss,
        pixels: ne.pixels,
        iterations: 1,
        new_content: None,
        times: TrackTimes::default(),
    };
    let mut lambda = cfg.gn_damping;
    let mut rejected = 0;
    while best.iterations < cfg.iterations && best.pixels > 0 && rejected < cfg.gn_rejections {
        let Some(delta) = damped_step(&ne, lambda) else {
            lambda *= 10.0;
            rejected += 1;
            continue;
        };
        let pose = Pose::exp(&delta).compose(&best.pose_cw);
        lap.lap(&mut times.optimiser);
        let (cand, out) = eval(rast, &pose, &mut cand_loss, &mut lap, &mut times)?;
        best.iterations += 1;
        let better = cand.pixels > 0 && lower_on_common(&kept_loss, &cand_loss);
        kept.offer(rast, out, better);
        if better {
            best.pose_cw = pose;
            best.loss = cand.loss;
            best.pixels = cand.pixels;
            ne = cand;
            std::mem::swap(&mut kept_loss, &mut cand_loss);
            lambda = (lambda * 0.1).max(1e-9);
            rejected = 0;
            let len = delta[..3].iter().map(|v| v * v).sum::<f64>().sqrt()
                + delta[3..].iter().map(|v| v * v).sum::<f64>().sqrt();
            if len < cfg.gn_tolerance {
                break;
            }
        } else {
            lambda *= 10.0;
            rejected += 1;
        }
    }
    lap.lap(&mut times.optimiser);
    best.new_content = kept.share(rast, depth)?;
    lap.lap(&mut times.loss);
    best.times = times;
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

#[cfg(test)]
mod gauss_newton_tests {
    use super::*;
    use glam::DVec3;

    /// Depth and a linear colour of the plane `n·P = c` (world) seen through
    /// continuous pixel `(x, y)` from `pose_cw`.
    fn plane_at(intr: &Intrinsics, pose_cw: &Pose, x: f64, y: f64) -> (f64, f64) {
        let (n, c) = (DVec3::new(0.2, -0.3, 1.0).normalize(), 2.5);
        let wc = pose_cw.inverse();
        let dc = DVec3::new(
            (x - intr.cx as f64) / intr.fx as f64,
            (y - intr.cy as f64) / intr.fy as f64,
            1.0,
        );
        let (o, d) = (wc.translation, wc.rotation * dc);
        let t = (c - n.dot(o)) / n.dot(d);
        let p = o + d * t;
        (t, 0.4 + 0.3 * p.x - 0.2 * p.y + 0.1 * p.z)
    }

    /// A candidate that drops a high-loss pixel from its mask has the lower
    /// own-mask sum but is worse where both poses see the map; it is judged
    /// on the shared pixels only, and an empty intersection is never better.
    #[test]
    fn steps_are_judged_on_the_pixels_both_masks_hold() {
        let nan = f64::NAN;
        let kept = [1.0, 1.0, 5.0, nan];
        let cand = [1.5, 1.0, nan, 0.1];
        let own = |v: &[f64]| v.iter().filter(|x| !x.is_nan()).sum::<f64>();
        assert!(own(&cand) < own(&kept));
        assert!(!lower_on_common(&kept, &cand));
        let cand = [0.5, 1.0, nan, 9.0];
        assert!(lower_on_common(&kept, &cand));
        // Equal on the shared pixels: not lower.
        assert!(!lower_on_common(&[1.0, nan], &[1.0, 0.0]));
        assert!(!lower_on_common(&[1.0, nan], &[nan, 0.0]));
    }

    /// The fixed-surface pose Jacobian against central finite differences of
    /// the exact depth and colour of a tilted, textured plane, per tangent
    /// direction, at pixels across the image.
    #[test]
    fn pixel_jacobian_matches_finite_differences() {
        let intr = Intrinsics::new(220.0, 210.0, 159.5, 119.5, 320, 240).unwrap();
        let pose = Pose::exp(&[0.1, -0.05, 0.2, 0.05, -0.1, 0.03]);
        for &(x, y) in &[(10.0, 12.0), (160.0, 120.0), (300.0, 50.0), (40.0, 230.0)] {
            let (z, _) = plane_at(&intr, &pose, x, y);
            let g = |sel: fn((f64, f64)) -> f64| {
                let e = 1e-3;
                let f = |dx: f64, dy: f64| sel(plane_at(&intr, &pose, x + dx, y + dy));
                (
                    (f(e, 0.0) - f(-e, 0.0)) / (2.0 * e),
                    (f(0.0, e) - f(0.0, -e)) / (2.0 * e),
                )
            };
            let jd = pixel_jacobian(&intr, x, y, z, g(|v| v.0), 1.0);
            let jc = pixel_jacobian(&intr, x, y, z, g(|v| v.1), 0.0);
            for k in 0..6 {
                let h = 1e-6;
                let mut d = [0.0; 6];
                d[k] = h;
                let plus = plane_at(&intr, &Pose::exp(&d).compose(&pose), x, y);
                d[k] = -h;
                let minus = plane_at(&intr, &Pose::exp(&d).compose(&pose), x, y);
                let fd_d = (plus.0 - minus.0) / (2.0 * h);
                let fd_c = (plus.1 - minus.1) / (2.0 * h);
                let tol = |v: f64| 1e-4 * (1.0 + v.abs());
                assert!(
                    (fd_d - jd[k]).abs() < tol(fd_d),
                    "depth k={k} at ({x},{y}): fd {fd_d} vs {}",
                    jd[k]
                );
                assert!(
                    (fd_c - jc[k]).abs() < tol(fd_c),
                    "colour k={k} at ({x},{y}): fd {fd_c} vs {}",
                    jc[k]
                );
            }
        }
    }

    /// The damped solve returns the exact solution of a known system and
    /// refuses an indefinite one.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn damped_step_solves_the_normal_equations() {
        let a = [
            [4.0, 1.0, 0.5, 0.0, 0.2, 0.1],
            [1.0, 3.0, 0.2, 0.1, 0.0, 0.3],
            [0.5, 0.2, 5.0, 0.4, 0.1, 0.0],
            [0.0, 0.1, 0.4, 2.0, 0.3, 0.2],
            [0.2, 0.0, 0.1, 0.3, 6.0, 0.5],
            [0.1, 0.3, 0.0, 0.2, 0.5, 3.5],
        ];
        let mut ne = Normal::default();
        let mut k = 0;
        for i in 0..6 {
            for j in i..6 {
                ne.h[k] = a[i][j];
                k += 1;
            }
        }
        let want = [0.1, -0.2, 0.3, 0.05, -0.4, 0.25];
        for i in 0..6 {
            ne.g[i] = -(0..6).map(|j| a[i][j] * want[j]).sum::<f64>();
        }
        let x = damped_step(&ne, 0.0).unwrap();
        for i in 0..6 {
            assert!((x[i] - want[i]).abs() < 1e-12, "{x:?}");
        }
        ne.h[0] = -1.0;
        assert!(damped_step(&ne, 0.0).is_none());
    }
}
