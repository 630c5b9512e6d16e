//! Test support: a slow, obvious f64 reference rasterizer (per pixel, every
//! Gaussian, same total order and rules as docs/CONVENTIONS.md §3), random scenes, finite
//! differences and comparisons. Shared by the `raster_*` integration tests.
#![allow(dead_code)]

use glam::{DMat3, DQuat, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vcs_slam::map::{GaussianMap, MapGrads, ScaleKind};
use vcs_slam::render::{GradRequest, ImageGrads, RenderRequest};
use vcs_slam::{Image, Intrinsics, Pose};

/// f64 copy of a map's parameters.
#[derive(Clone, Debug)]
pub struct RefMap {
    pub aniso: bool,
    pub c: usize,
    pub groups: [Vec<f64>; 6],
}

/// Parameter groups in `RefMap::groups` order.
pub const GROUPS: [&str; 6] = vcs_slam::map::gaussians::GROUP_NAMES;

impl RefMap {
    pub fn from_map(m: &GaussianMap) -> Self {
        let f = |v: &Vec<f32>| v.iter().map(|&x| x as f64).collect::<Vec<_>>();
        Self {
            aniso: m.scale_kind == ScaleKind::Anisotropic,
            c: m.num_classes,
            groups: [
                f(&m.means),
                f(&m.log_scales),
                f(&m.quats),
                f(&m.opacity_logits),
                f(&m.colors),
                f(&m.semantics),
            ],
        }
    }
    pub fn len(&self) -> usize {
        self.groups[3].len()
    }
}

/// Analytic gradients as f64 groups (same order as `GROUPS`).
pub fn grads_groups(g: &MapGrads) -> [Vec<f64>; 6] {
    let f = |v: &Vec<f32>| v.iter().map(|&x| x as f64).collect::<Vec<_>>();
    [
        f(&g.means),
        f(&g.log_scales),
        f(&g.quats),
        f(&g.opacity_logits),
        f(&g.colors),
        f(&g.semantics),
    ]
}

/// Per pixel, the blended Gaussians in order with whether α was clamped.
#[derive(Clone, Debug, Default)]
pub struct Decisions {
    pub pixels: Vec<Vec<(usize, bool)>>,
}

struct RefSplat {
    z: f64,
    px: f64,
    py: f64,
    q: [f64; 3],
    o: f64,
    bbox: [f64; 4],
}

fn ref_project(m: &RefMap, i: usize, k: &Intrinsics, pose: &Pose) -> Option<RefSplat> {
    let g = &m.groups;
    let mu = DVec3::new(g[0][3 * i], g[0][3 * i + 1], g[0][3 * i + 2]);
    let xc = pose.transform_point(mu);
    if xc.z < 0.01 {
        return None;
    }
    let w = pose.rotation_matrix();
    let cov = if m.aniso {
        let q = DQuat::from_xyzw(
            g[2][4 * i + 1],
            g[2][4 * i + 2],
            g[2][4 * i + 3],
            g[2][4 * i],
        )
        .normalize();
        let r = DMat3::from_quat(q);
        let s = DMat3::from_diagonal(DVec3::new(
            g[1][3 * i].exp(),
            g[1][3 * i + 1].exp(),
            g[1][3 * i + 2].exp(),
        ));
        let mm = w * r * s;
        mm * mm.transpose()
    } else {
        let s = g[1][i].exp();
        DMat3::from_diagonal(DVec3::splat(s * s))
    };
    let (fx, fy) = (k.fx as f64, k.fy as f64);
    let limx = 1.3 * 0.5 * k.width as f64 / fx;
    let limy = 1.3 * 0.5 * k.height as f64 / fy;
    let z = xc.z;
    let ux = (xc.x / z).clamp(-limx, limx);
    let uy = (xc.y / z).clamp(-limy, limy);
    let j0 = DVec3::new(fx / z, 0.0, -fx * ux / z);
    let j1 = DVec3::new(0.0, fy / z, -fy * uy / z);
    let a = j0.dot(cov * j0) + 0.3;
    let b = j0.dot(cov * j1);
    let c = j1.dot(cov * j1) + 0.3;
    let det = a * c - b * b;
    if det <= 0.0 {
        return None;
    }
    let px = fx * xc.x / z + k.cx as f64;
    let py = fy * xc.y / z + k.cy as f64;
    let mid = 0.5 * (a + c);
    let lam = mid + (mid * mid - det).max(0.0).sqrt();
    let r = (3.0 * lam.sqrt()).ceil();
    let o = 1.0 / (1.0 + (-g[3][i]).exp());
    Some(RefSplat {
        z,
        px,
        py,
        q: [c / det, -b / det, a / det],
        o,
        bbox: [
            (px - r).ceil(),
            (px + r).floor(),
            (py - r).ceil(),
            (py + r).floor(),
        ],
    })
}

/// Channels of the reference output: colour 3, depth, depth², silhouette, C.
pub fn ref_channels(m: &RefMap) -> usize {
    6 + m.c
}

/// Renders every channel (planar, `ref_channels` planes). With `frozen`, the
/// per-pixel blend lists and clamp flags are taken from it instead of being
/// decided (this is the function whose derivative the analytic backward is).
pub fn ref_render(
    m: &RefMap,
    k: &Intrinsics,
    pose: &Pose,
    frozen: Option<&Decisions>,
) -> (Vec<f64>, Decisions) {
    let (w, h) = (k.width, k.height);
    let n = w * h;
    let nch = ref_channels(m);
    let splats: Vec<Option<RefSplat>> = (0..m.len()).map(|i| ref_project(m, i, k, pose)).collect();
    let mut order: Vec<usize> = (0..m.len()).filter(|&i| splats[i].is_some()).collect();
    order.sort_by(|&a, &b| {
        let (za, zb) = (splats[a].as_ref().unwrap().z, splats[b].as_ref().unwrap().z);
        za.partial_cmp(&zb).unwrap().then(a.cmp(&b))
    });
    let mut img = vec![0.0; nch * n];
    let mut dec = Decisions {
        pixels: vec![Vec::new(); n],
    };
    let g = &m.groups;
    for p in 0..n {
        let (u, v) = ((p % w) as f64, (p / w) as f64);
        let mut t = 1.0;
        let blend = |i: usize, alpha: f64, t: f64, img: &mut Vec<f64>| {
            let s = splats[i].as_ref().unwrap();
            let wgt = alpha * t;
            for c in 0..3 {
                img[c * n + p] += wgt * g[4][3 * i + c];
            }
            img[3 * n + p] += wgt * s.z;
            img[4 * n + p] += wgt * s.z * s.z;
            img[5 * n + p] += wgt;
            for c in 0..m.c {
                img[(6 + c) * n + p] += wgt * g[5][m.c * i + c];
            }
        };
        let eval = |i: usize| {
            let s = splats[i].as_ref()?;
            let (dx, dy) = (u - s.px, v - s.py);
            let sig = 0.5 * (s.q[0] * dx * dx + s.q[2] * dy * dy) + s.q[1] * dx * dy;
            Some((sig, s.o * (-sig).exp(), s))
        };
        if let Some(fz) = frozen {
            for &(i, clamped) in &fz.pixels[p] {
                let Some((_, raw, _)) = eval(i) else { continue };
                let alpha = if clamped { 0.99 } else { raw };
                blend(i, alpha, t, &mut img);
                t *= 1.0 - alpha;
            }
            continue;
        }
        for &i in &order {
            let (sig, raw, s) = eval(i).unwrap();
            if u < s.bbox[0] || u > s.bbox[1] || v < s.bbox[2] || v > s.bbox[3] {
                continue;
            }
            if sig < 0.0 {
                continue;
            }
            let alpha = raw.min(0.99);
            if alpha < 1.0 / 255.0 {
                continue;
            }
            let tn = t * (1.0 - alpha);
            if tn < 1e-4 {
                break;
            }
            blend(i, alpha, t, &mut img);
            dec.pixels[p].push((i, raw >= 0.99));
            t = tn;
        }
    }
    (img, dec)
}

/// Σ G·image over the channels of `g` (planar, same layout as `ref_render`).
pub fn loss(img: &[f64], g: &[f64]) -> f64 {
    img.iter().zip(g).map(|(a, b)| a * b).sum()
}

/// Central finite differences of the frozen reference loss w.r.t. every
/// parameter of the listed Gaussians (`None` = all), per group.
pub fn fd_params(
    m: &RefMap,
    k: &Intrinsics,
    pose: &Pose,
    dec: &Decisions,
    g: &[f64],
    which: Option<&[usize]>,
    eps: f64,
) -> [Vec<Option<f64>>; 6] {
    let n = m.len();
    let all: Vec<usize> = (0..n).collect();
    let which = which.unwrap_or(&all);
    std::array::from_fn(|gi| {
        let per = m.groups[gi].len().checked_div(n).unwrap_or(0);
        let mut out = vec![None; m.groups[gi].len()];
        for &i in which {
            for j in 0..per {
                let idx = i * per + j;
                let mut mp = m.clone();
                mp.groups[gi][idx] += eps;
                let lp = loss(&ref_render(&mp, k, pose, Some(dec)).0, g);
                mp.groups[gi][idx] -= 2.0 * eps;
                let lm = loss(&ref_render(&mp, k, pose, Some(dec)).0, g);
                out[idx] = Some((lp - lm) / (2.0 * eps));
            }
        }
        out
    })
}

/// Central differences w.r.t. the left pose perturbation.
pub fn fd_pose(
    m: &RefMap,
    k: &Intrinsics,
    pose: &Pose,
    dec: &Decisions,
    g: &[f64],
    eps: f64,
) -> [f64; 6] {
    std::array::from_fn(|j| {
        let mut d = [0.0; 6];
        d[j] = eps;
        let lp = loss(&ref_render(m, k, &pose.retract_left(&d), Some(dec)).0, g);
        d[j] = -eps;
        let lm = loss(&ref_render(m, k, &pose.retract_left(&d), Some(dec)).0, g);
        (lp - lm) / (2.0 * eps)
    })
}

/// Upstream-gradient selection: which reference channels carry a random G.
#[derive(Clone, Copy, Debug)]
pub struct Upstream {
    pub color: bool,
    pub depth: bool,
    pub depth2: bool,
    pub silhouette: bool,
    pub semantics: bool,
}

impl Upstream {
    pub const ALL: Upstream = Upstream {
        color: true,
        depth: true,
        depth2: true,
        silhouette: true,
        semantics: true,
    };
    pub fn request(&self) -> RenderRequest {
        RenderRequest {
            color: self.color,
            depth: self.depth,
            depth2: self.depth2,
            silhouette: self.silhouette,
            semantics: self.semantics,
        }
    }
}

/// Random upstream gradients: the f64 planar vector for the reference and
/// the matching `ImageGrads` for the fast backward.
pub fn random_upstream(
    m: &RefMap,
    k: &Intrinsics,
    up: Upstream,
    seed: u64,
) -> (Vec<f64>, ImageGrads) {
    let (w, h) = (k.width, k.height);
    let n = w * h;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = vec![0.0; ref_channels(m) * n];
    let mut ig = ImageGrads::default();
    let mut fill = |from: usize, ch: usize, g: &mut Vec<f64>| {
        let mut im = Image::zeros(w, h, ch);
        for c in 0..ch {
            for p in 0..n {
                let v: f32 = rng.random_range(-1.0..1.0);
                im.data[c * n + p] = v;
                g[(from + c) * n + p] = v as f64;
            }
        }
        Some(im)
    };
    if up.color {
        ig.color = fill(0, 3, &mut g);
    }
    if up.depth {
        ig.depth = fill(3, 1, &mut g);
    }
    if up.depth2 {
        ig.depth2 = fill(4, 1, &mut g);
    }
    if up.silhouette {
        ig.silhouette = fill(5, 1, &mut g);
    }
    if up.semantics {
        ig.semantics = fill(6, m.c, &mut g);
    }
    (g, ig)
}

pub const BOTH: GradRequest = GradRequest {
    params: true,
    pose: true,
};

/// Random scene: `n` Gaussians placed in front of the camera `pose_cw`,
/// radii of 1–6 px, some opacities above the 0.99 clamp.
pub fn random_scene(
    n: usize,
    c: usize,
    kind: ScaleKind,
    k: &Intrinsics,
    pose_cw: &Pose,
    seed: u64,
) -> GaussianMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut m = GaussianMap::new(kind, c);
    let pose_wc = pose_cw.inverse();
    for _ in 0..n {
        let z: f64 = rng.random_range(1.0..4.0);
        let u: f64 = rng.random_range(-4.0..k.width as f64 + 4.0);
        let v: f64 = rng.random_range(-4.0..k.height as f64 + 4.0);
        let xc = DVec3::new(
            (u - k.cx as f64) * z / k.fx as f64,
            (v - k.cy as f64) * z / k.fy as f64,
            z,
        );
        let xw = pose_wc.transform_point(xc);
        let px: f64 = rng.random_range(0.7..5.0);
        let base = (px * z / k.fx as f64).ln();
        let ls: Vec<f32> = (0..kind.dim())
            .map(|_| (base + rng.random_range(-0.4..0.4)) as f32)
            .collect();
        let q = [
            rng.random_range(-1.0..1.0f32),
            rng.random_range(-1.0..1.0f32),
            rng.random_range(-1.0..1.0f32),
            rng.random_range(-1.0..1.0f32),
        ];
        let q = if q.iter().map(|v| v * v).sum::<f32>() < 0.05 {
            [1.0, 0.1, 0.0, 0.0]
        } else {
            q
        };
        let logit = if rng.random_bool(0.15) {
            6.0
        } else {
            rng.random_range(-2.0..3.0f32)
        };
        let col = [rng.random(), rng.random(), rng.random()];
        let sem: Vec<f32> = (0..c).map(|_| rng.random_range(-2.0..2.0)).collect();
        m.push(xw.as_vec3().to_array(), &ls, q, logit, col, &sem, 0)
            .unwrap();
    }
    m
}

/// The fast renderer's output in the reference's planar channel layout
/// (channels not rendered are zero).
pub fn fast_planar(out: &vcs_slam::render::RenderOutput, c: usize, n: usize) -> Vec<f64> {
    let mut v = vec![0.0; (6 + c) * n];
    let mut put = |img: &Option<Image>, from: usize| {
        if let Some(im) = img {
            for (i, x) in im.data.iter().enumerate() {
                v[from * n + i] = *x as f64;
            }
        }
    };
    put(&out.color, 0);
    put(&out.depth, 3);
    put(&out.depth2, 4);
    put(&out.silhouette, 5);
    put(&out.semantics, 6);
    v
}

/// Compares fast (f32) and reference (f64) images. Values may differ by
/// `tol` (relative to the channel's largest value); a few pixels may differ
/// more, because an f32 and an f64 evaluation can fall on opposite sides of
/// a cutoff (α = 1/255, T = 1e-4, box edge) — at most `max_bad` of them.
pub fn compare_images(
    fast: &[f64],
    reference: &[f64],
    n: usize,
    tol: f64,
    max_bad: usize,
) -> Result<(), String> {
    let nch = fast.len() / n;
    let mut bad_pixels = std::collections::BTreeSet::new();
    for c in 0..nch {
        let r = &reference[c * n..(c + 1) * n];
        let f = &fast[c * n..(c + 1) * n];
        let scale = r.iter().fold(1e-3f64, |a, b| a.max(b.abs()));
        for p in 0..n {
            if (r[p] - f[p]).abs() > tol * scale {
                bad_pixels.insert(p);
            }
        }
    }
    if bad_pixels.len() > max_bad {
        return Err(format!(
            "{} pixels differ beyond tolerance (first {:?})",
            bad_pixels.len(),
            bad_pixels.iter().take(5).collect::<Vec<_>>()
        ));
    }
    Ok(())
}

/// Checks analytic against finite-difference values: each entry must satisfy
/// `|a − fd| ≤ rtol·|fd| + atol·max|fd|` over the group.
pub fn check_close(
    name: &str,
    analytic: &[f64],
    fd: &[Option<f64>],
    rtol: f64,
    atol: f64,
) -> Result<(), String> {
    let scale = fd.iter().flatten().fold(1e-6f64, |a, b| a.max(b.abs()));
    for (i, (a, f)) in analytic.iter().zip(fd).enumerate() {
        let Some(f) = f else { continue };
        if (a - f).abs() > rtol * f.abs() + atol * scale {
            return Err(format!(
                "{name}[{i}]: analytic {a:.6e} vs finite difference {f:.6e} (group scale {scale:.3e})"
            ));
        }
    }
    Ok(())
}
