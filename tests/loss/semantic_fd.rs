//! Finite-difference checks of every gradient of `L_sem` (logits, depth,
//! depth²) against an independent f64 reference written from the paper's
//! formulas (direct 3×3 Sobel with replicate padding, paper-form
//! `β·mean(ρCE) + (1−β)·mean(CE)`), with every switch, both stop-gradient
//! settings, both edge sources and both missing-depth rules, at and away
//! from the variance clamp and the τ_d hinge.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vcs_slam::Image;
use vcs_slam::img::LabelMap;
use vcs_slam::loss::semantic::{
    EdgeSource, MissingDepth, SemanticConfig, SemanticInputs, semantic_loss,
};

struct Case {
    w: usize,
    h: usize,
    c: usize,
    logits: Vec<f64>,
    depth: Vec<f64>,
    depth2: Vec<f64>,
    sensor: Vec<f64>,
    labels: Vec<u16>,
}

/// Quantities the stop-gradient settings hold fixed at the base point.
#[derive(Default)]
struct Frozen {
    rho: Option<Vec<f64>>,
    ehat: Option<Vec<f64>>,
}

fn sobel_mag(img: &[f64], w: usize, h: usize, eps: f64) -> Vec<f64> {
    let kx = [[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]];
    let mut out = vec![0.0; w * h];
    for y in 0..h as isize {
        for x in 0..w as isize {
            let (mut gx, mut gy) = (0.0, 0.0);
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let qx = (x + dx).clamp(0, w as isize - 1) as usize;
                    let qy = (y + dy).clamp(0, h as isize - 1) as usize;
                    let v = img[qy * w + qx];
                    gx += kx[(dy + 1) as usize][(dx + 1) as usize] * v;
                    gy += kx[(dx + 1) as usize][(dy + 1) as usize] * v;
                }
            }
            out[y as usize * w + x as usize] = (gx * gx + gy * gy + eps).sqrt();
        }
    }
    out
}

/// Returns (value, ρ, Ê_D).
fn reference(k: &Case, cfg: &SemanticConfig, fz: &Frozen) -> (f64, Vec<f64>, Vec<f64>) {
    let (w, h, c, n) = (k.w, k.h, k.c, k.w * k.h);
    let mut probs = vec![0.0; c * n];
    let (mut ce, mut wce, mut n_lab) = (0.0, 0.0, 0usize);
    let mut rho = vec![0.0; n];
    for p in 0..n {
        let mx = (0..c).map(|j| k.logits[j * n + p]).fold(f64::MIN, f64::max);
        let z: f64 = (0..c).map(|j| (k.logits[j * n + p] - mx).exp()).sum();
        for j in 0..c {
            probs[j * n + p] = (k.logits[j * n + p] - mx).exp() / z;
        }
        let (d, d2, dobs) = (k.depth[p], k.depth2[p], k.sensor[p]);
        let m = if !cfg.vcsu {
            1.0
        } else if dobs > 0.0 {
            let s = cfg.sigma_vis as f64;
            (-(d - dobs).powi(2) / (2.0 * s * s)).exp()
        } else if cfg.missing_depth == MissingDepth::Visible {
            1.0
        } else {
            0.0
        };
        let conf = if cfg.cauw {
            1.0 / (1.0 + cfg.gamma as f64 * (d2 - d * d).max(1e-8))
        } else {
            1.0
        };
        rho[p] = m * conf;
        let r = fz.rho.as_ref().map_or(rho[p], |f| f[p]);
        let l = k.labels[p] as usize;
        if l != 0 {
            let v = mx + z.ln() - k.logits[l * n + p];
            ce += v;
            wce += r * v;
            n_lab += 1;
        }
    }
    let beta = cfg.beta as f64;
    let fid = if n_lab == 0 {
        0.0
    } else {
        beta * wce / n_lab as f64 + (1.0 - beta) * ce / n_lab as f64
    };
    let eps = cfg.edge_eps as f64;
    let ed = sobel_mag(&k.depth, w, h, eps);
    let emax = ed.iter().cloned().fold(0.0, f64::max);
    let ehat: Vec<f64> = ed.iter().map(|e| e / (emax + 1e-8)).collect();
    let mut es = vec![f64::MIN; n];
    for j in 0..c {
        let src = match cfg.edge_source {
            EdgeSource::Probabilities => &probs[j * n..(j + 1) * n],
            EdgeSource::Logits => &k.logits[j * n..(j + 1) * n],
        };
        for (e, v) in es.iter_mut().zip(sobel_mag(src, w, h, eps)) {
            *e = e.max(v);
        }
    }
    let eh = fz.ehat.as_ref().unwrap_or(&ehat);
    let edge: f64 = (0..n)
        .map(|p| es[p] * (cfg.tau_d as f64 - eh[p]).max(0.0))
        .sum::<f64>()
        / n as f64;
    let value = if cfg.scea {
        fid + cfg.lambda_edge as f64 * edge
    } else {
        fid
    };
    (value, rho, ehat)
}

fn make_case(seed: u64, w: usize, h: usize, c: usize, clamp: bool) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = w * h;
    // Store every value as f32 first: the implementation sees the same point.
    let f = |v: f64| v as f32 as f64;
    let logits = (0..c * n).map(|_| f(rng.random_range(-3.0..3.0))).collect();
    // Smooth ramp + noise + a step, so Ê_D spans weak and strong edges.
    let step = rng.random_range(1..w.max(2));
    let depth: Vec<f64> = (0..n)
        .map(|p| {
            let x = p % w;
            let base = 1.5 + 0.02 * x as f64 + rng.random_range(-0.05..0.05);
            f(if x >= step { base + 0.6 } else { base })
        })
        .collect();
    let depth2 = depth
        .iter()
        .map(|&d| {
            // Variance either clearly above the floor or clamped (negative).
            let v: f64 = if clamp && rng.random_bool(0.5) {
                rng.random_range(-0.01..-1e-3)
            } else {
                rng.random_range(1e-3..0.02)
            };
            f(d * d + v)
        })
        .collect();
    let sensor = depth
        .iter()
        .map(|&d| {
            if rng.random_bool(0.15) {
                0.0
            } else {
                f(d + rng.random_range(-0.12..0.12))
            }
        })
        .collect();
    let labels = (0..n)
        .map(|_| {
            if rng.random_bool(0.2) {
                0
            } else {
                rng.random_range(1..c as u16)
            }
        })
        .collect();
    Case {
        w,
        h,
        c,
        logits,
        depth,
        depth2,
        sensor,
        labels,
    }
}

fn img(w: usize, h: usize, c: usize, v: &[f64]) -> Image {
    Image::from_vec(w, h, c, v.iter().map(|&x| x as f32).collect()).unwrap()
}

/// Checks `analytic` against the central FD of `f` at coordinate i of `x`;
/// at a kink (hinge, clamp, max) a one-sided difference is accepted.
fn check_grad(
    name: &str,
    x: &[f64],
    analytic: &[f32],
    f: &dyn Fn(&[f64]) -> f64,
) -> Result<(), TestCaseError> {
    let step = 1e-5;
    let f0 = f(x);
    let mut fds = Vec::with_capacity(x.len());
    for i in 0..x.len() {
        let mut xp = x.to_vec();
        xp[i] += step;
        let mut xm = x.to_vec();
        xm[i] -= step;
        let (fp, fm) = (f(&xp), f(&xm));
        fds.push(((fp - fm) / (2.0 * step), (fp - f0) / step, (f0 - fm) / step));
    }
    let scale = fds.iter().fold(0.0f64, |m, d| m.max(d.0.abs()));
    let tol = 2e-3 * scale + 1e-6;
    for (i, &(c, fwd, bwd)) in fds.iter().enumerate() {
        let a = analytic[i] as f64;
        let ok = (a - c).abs() <= tol || (a - fwd).abs() <= tol || (a - bwd).abs() <= tol;
        prop_assert!(
            ok,
            "{name}[{i}]: analytic {a} vs fd {c} (one-sided {fwd}, {bwd}; tol {tol})"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn every_gradient_matches_finite_differences(
        seed in any::<u64>(), w in 2usize..9, h in 2usize..8, c in 2usize..6,
        vcsu in any::<bool>(), cauw in any::<bool>(), scea in any::<bool>(),
        sg_rho in any::<bool>(), sg_edge in any::<bool>(), logit_src in any::<bool>(),
        visible in any::<bool>(), clamp in any::<bool>(),
        beta in 0.0f32..1.0, tau in 0.05f32..0.8, lambda in 0.01f32..2.0,
    ) {
        let k = make_case(seed, w, h, c, clamp);
        let cfg = SemanticConfig {
            vcsu, cauw, scea, beta, tau_d: tau, lambda_edge: lambda,
            stop_grad_rho: sg_rho, stop_grad_edge_depth: sg_edge,
            edge_source: if logit_src { EdgeSource::Logits } else { EdgeSource::Probabilities },
            missing_depth: if visible { MissingDepth::Visible } else { MissingDepth::ZeroRho },
            // Keeps E away from its ε-scale kink at Gx = Gy = 0 in FD steps.
            edge_eps: 1e-6,
            ..SemanticConfig::default()
        };
        let (lg, d, d2, so) = (img(w, h, c, &k.logits), img(w, h, 1, &k.depth),
            img(w, h, 1, &k.depth2), img(w, h, 1, &k.sensor));
        let labels = LabelMap::from_vec(w, h, k.labels.clone()).unwrap();
        let inp = SemanticInputs { logits: &lg, depth: &d, depth2: &d2, sensor_depth: &so, labels: &labels };
        let out = semantic_loss(&inp, &cfg, true).unwrap();
        let (rv, rho, ehat) = reference(&k, &cfg, &Frozen::default());
        prop_assert!((out.value - rv).abs() <= 1e-5 * rv.abs().max(1.0), "value {} vs {rv}", out.value);
        let maps = out.maps.as_ref().unwrap();
        for p in 0..w * h {
            prop_assert!((maps.rho.data[p] as f64 - rho[p]).abs() < 1e-5);
            prop_assert!((maps.edge_depth_norm.data[p] as f64 - ehat[p]).abs() < 1e-5);
        }
        let fz = Frozen {
            rho: sg_rho.then(|| rho.clone()),
            ehat: sg_edge.then(|| ehat.clone()),
        };
        let with = |edit: &dyn Fn(&mut Case, &[f64]), x: &[f64]| {
            let mut kk = Case { logits: k.logits.clone(), depth: k.depth.clone(),
                depth2: k.depth2.clone(), sensor: k.sensor.clone(), labels: k.labels.clone(), ..k };
            edit(&mut kk, x);
            reference(&kk, &cfg, &fz).0
        };
        check_grad("logits", &k.logits, &out.grad_logits.data,
            &|x| with(&|kk, x| kk.logits = x.to_vec(), x))?;
        let depth_path = (!sg_rho && beta != 0.0 && (vcsu || cauw)) || (scea && !sg_edge);
        prop_assert_eq!(out.grad_depth.is_some(), depth_path);
        let zeros = vec![0.0f32; w * h];
        check_grad("depth", &k.depth, out.grad_depth.as_ref().map_or(&zeros, |g| &g.data),
            &|x| with(&|kk, x| kk.depth = x.to_vec(), x))?;
        check_grad("depth2", &k.depth2, out.grad_depth2.as_ref().map_or(&zeros, |g| &g.data),
            &|x| with(&|kk, x| kk.depth2 = x.to_vec(), x))?;
    }
}
