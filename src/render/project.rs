//! EWA projection of 3D Gaussians to screen-space splats (docs/CONVENTIONS.md §3) and its
//! analytic backward.
//!
//! Conventions: camera axes x right, y down, z forward; pixel centres at
//! integer coordinates; `T_cw` maps world to camera. The 2D covariance is
//! `Σ2 = J W Σ Wᵀ Jᵀ + 0.3 I` where `J` is the perspective Jacobian evaluated
//! at the view-space point with x/z, y/z clamped to ±1.3·tan(fov/2) (guard
//! band), `W` the world-to-camera rotation.

use crate::geom::{Intrinsics, Pose};
use crate::map::{GaussianMap, ScaleKind};
use glam::{Mat3, Vec3};

/// Near plane (metres): Gaussians with camera depth below it are culled.
pub const NEAR: f32 = 0.01;
/// Added to the diagonal of the 2D covariance (pixels²).
pub const DILATION: f32 = 0.3;
/// Guard band factor on tan(fov/2).
pub const GUARD: f32 = 1.3;

/// Camera data in the f32 form the rasterizer uses.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cam {
    pub r: Mat3,
    pub t: Vec3,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: usize,
    pub height: usize,
    /// Guard-band limits on x/z and y/z.
    pub lim_x: f32,
    pub lim_y: f32,
}

impl Cam {
    pub fn new(intr: &Intrinsics, pose_cw: &Pose) -> Self {
        Self {
            r: pose_cw.rotation_f32(),
            t: pose_cw.translation_f32(),
            fx: intr.fx,
            fy: intr.fy,
            cx: intr.cx,
            cy: intr.cy,
            width: intr.width,
            height: intr.height,
            lim_x: GUARD * 0.5 * intr.width as f32 / intr.fx,
            lim_y: GUARD * 0.5 * intr.height as f32 / intr.fy,
        }
    }
}

/// Everything the forward computes for one Gaussian that the backward needs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geom {
    /// Camera-space centre.
    pub xc: Vec3,
    /// Guard-band-clamped x/z and y/z, and whether each was clamped.
    pub ux: f32,
    pub uy: f32,
    pub clamp_x: bool,
    pub clamp_y: bool,
    /// Camera-space covariance.
    pub cov_c: Mat3,
    /// Dilated 2D covariance (a, b, c) = ((0,0), (0,1), (1,1)).
    pub cov2: [f32; 3],
    pub det: f32,
}

/// Unit rotation matrix of an unnormalised quaternion (w, x, y, z), and the
/// normalised quaternion.
#[inline]
pub(crate) fn quat_to_mat(q: [f32; 4]) -> (Mat3, [f32; 4]) {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    let m = Mat3::from_cols(
        Vec3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ),
        Vec3::new(
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ),
        Vec3::new(
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ),
    );
    (m, [w, x, y, z])
}

/// Camera-space centre of Gaussian `i`.
#[inline]
pub(crate) fn camera_point(map: &GaussianMap, i: usize, cam: &Cam) -> Vec3 {
    cam.r * Vec3::from_array(map.mean(i)) + cam.t
}

/// World covariance `R S² Rᵀ` pieces: (R, scales) for anisotropic maps.
#[inline]
fn aniso_parts(map: &GaussianMap, i: usize) -> (Mat3, Vec3, [f32; 4]) {
    let q = [
        map.quats[4 * i],
        map.quats[4 * i + 1],
        map.quats[4 * i + 2],
        map.quats[4 * i + 3],
    ];
    let (r, qn) = quat_to_mat(q);
    let s = Vec3::new(
        map.log_scales[3 * i].exp(),
        map.log_scales[3 * i + 1].exp(),
        map.log_scales[3 * i + 2].exp(),
    );
    (r, s, qn)
}

/// Projection geometry of Gaussian `i`; `None` when culled by the near plane,
/// a non-positive determinant or non-finite values.
#[inline(always)]
pub(crate) fn geometry(map: &GaussianMap, i: usize, cam: &Cam) -> Option<Geom> {
    let xc = camera_point(map, i, cam);
    if !xc.is_finite() || xc.z < NEAR {
        return None;
    }
    let cov_c = match map.scale_kind {
        // Isotropic: R s² I Rᵀ = s² I in every frame.
        ScaleKind::Isotropic => {
            let s = map.log_scales[i].exp();
            Mat3::from_diagonal(Vec3::splat(s * s))
        }
        ScaleKind::Anisotropic => {
            let (r, s, _) = aniso_parts(map, i);
            let m = cam.r * r * Mat3::from_diagonal(s);
            m * m.transpose()
        }
    };
    let z = xc.z;
    let rx = xc.x / z;
    let ry = xc.y / z;
    let ux = rx.clamp(-cam.lim_x, cam.lim_x);
    let uy = ry.clamp(-cam.lim_y, cam.lim_y);
    // J rows: (fx/z, 0, -fx ux/z), (0, fy/z, -fy uy/z).
    let j0 = Vec3::new(cam.fx / z, 0.0, -cam.fx * ux / z);
    let j1 = Vec3::new(0.0, cam.fy / z, -cam.fy * uy / z);
    let cj0 = cov_c * j0;
    let cj1 = cov_c * j1;
    let a = j0.dot(cj0) + DILATION;
    let b = j0.dot(cj1);
    let c = j1.dot(cj1) + DILATION;
    let det = a * c - b * b;
    if !det.is_finite() || det <= 0.0 {
        return None;
    }
    Some(Geom {
        xc,
        ux,
        uy,
        clamp_x: rx != ux,
        clamp_y: ry != uy,
        cov_c,
        cov2: [a, b, c],
        det,
    })
}

/// A projected splat as the rasterizer sees it.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Splat {
    /// Camera depth of the centre (metres).
    pub z: f32,
    pub px: f32,
    pub py: f32,
    /// Conic (inverse dilated covariance) entries Qa, Qb, Qc.
    pub conic: [f32; 3],
    pub opacity: f32,
    /// Inclusive pixel box `[x0, x1] × [y0, y1]` inside the image: the pixels
    /// whose centres lie within `radius` of the projected centre.
    pub bbox: [u32; 4],
    /// [`super::window::span_consts`] of the conic and opacity.
    pub span: [f32; 3],
}

/// Projects Gaussian `i`; `None` when culled or entirely off-screen.
///
/// On x86-64 CPUs with AVX2 the same code runs compiled with AVX2 enabled,
/// where `ceil`/`floor` are single instructions instead of libm calls
/// (exact either way, so the same bits; no FMA).
pub(crate) fn project(map: &GaussianMap, i: usize, cam: &Cam) -> Option<Splat> {
    #[cfg(target_arch = "x86_64")]
    if super::simd::level() == super::simd::Level::Avx2 {
        // SAFETY: `level` only reports what the CPU supports.
        return unsafe { project_avx2(map, i, cam) };
    }
    project_impl(map, i, cam)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn project_avx2(map: &GaussianMap, i: usize, cam: &Cam) -> Option<Splat> {
    project_impl(map, i, cam)
}

#[inline(always)]
fn project_impl(map: &GaussianMap, i: usize, cam: &Cam) -> Option<Splat> {
    let g = geometry(map, i, cam)?;
    let [a, b, c] = g.cov2;
    let px = cam.fx * g.xc.x / g.xc.z + cam.cx;
    let py = cam.fy * g.xc.y / g.xc.z + cam.cy;
    let mid = 0.5 * (a + c);
    let lam = mid + (mid * mid - g.det).max(0.0).sqrt();
    let radius = (3.0 * lam.sqrt()).ceil();
    if !px.is_finite() || !py.is_finite() || !radius.is_finite() {
        return None;
    }
    let (w, h) = (cam.width as f32, cam.height as f32);
    let x0 = (px - radius).ceil().max(0.0);
    let x1 = (px + radius).floor().min(w - 1.0);
    let y0 = (py - radius).ceil().max(0.0);
    let y1 = (py + radius).floor().min(h - 1.0);
    if x0 > x1 || y0 > y1 {
        return None;
    }
    let conic = [c / g.det, -b / g.det, a / g.det];
    let opacity = map.opacity(i);
    Some(Splat {
        z: g.xc.z,
        px,
        py,
        conic,
        opacity,
        bbox: [x0 as u32, x1 as u32, y0 as u32, y1 as u32],
        span: super::window::span_consts(conic[0], conic[1], conic[2], opacity),
    })
}

/// Projects Gaussians `i0..i0 + out.len()` into `out`: for isotropic maps
/// eight at a time on SIMD lanes, with exactly the f32 operations of
/// [`project`] in its order (so the same bits; the exponentials and the
/// logarithm stay per-lane library calls), otherwise one by one.
pub(crate) fn project_chunk(map: &GaussianMap, i0: usize, cam: &Cam, out: &mut [Option<Splat>]) {
    if map.scale_kind != ScaleKind::Isotropic {
        for (k, o) in out.iter_mut().enumerate() {
            *o = project(map, i0 + k, cam);
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if super::simd::level() == super::simd::Level::Avx2 {
        // SAFETY: `level` only reports what the CPU supports.
        return unsafe { project_chunk_avx2(map, i0, cam, out) };
    }
    project_chunk_impl::<super::simd::Portable>(map, i0, cam, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn project_chunk_avx2(map: &GaussianMap, i0: usize, cam: &Cam, out: &mut [Option<Splat>]) {
    project_chunk_impl::<super::simd::Avx>(map, i0, cam, out)
}

#[inline(always)]
fn project_chunk_impl<S: super::simd::Simd>(
    map: &GaussianMap,
    i0: usize,
    cam: &Cam,
    out: &mut [Option<Splat>],
) {
    use super::simd::W;
    let n8 = out.len() / W * W;
    let (head, tail) = out.split_at_mut(n8);
    for (c, o8) in head.chunks_exact_mut(W).enumerate() {
        project8::<S>(map, i0 + c * W, cam, o8);
    }
    for (k, o) in tail.iter_mut().enumerate() {
        *o = project_impl(map, i0 + n8 + k, cam);
    }
}

/// A vector with lane `k` = `f(k)`.
#[inline(always)]
fn lanes<S: super::simd::Simd>(f: impl Fn(usize) -> f32) -> S::V {
    S::load(&std::array::from_fn(f))
}

/// [`project_impl`] of the isotropic Gaussians `i0..i0 + 8`, one per lane.
#[inline(always)]
fn project8<S: super::simd::Simd>(
    map: &GaussianMap,
    i0: usize,
    cam: &Cam,
    out: &mut [Option<Splat>],
) {
    use super::simd::W;
    let c = S::splat;
    let z0 = S::zero();
    let m = &map.means[3 * i0..3 * (i0 + W)];
    let (mx, my, mz) = (
        lanes::<S>(|k| m[3 * k]),
        lanes::<S>(|k| m[3 * k + 1]),
        lanes::<S>(|k| m[3 * k + 2]),
    );
    // True where finite (x·0 is NaN for ±∞ and NaN).
    let finite = |v: S::V| S::ge(S::mul(v, z0), z0);
    // xc = R m + t, as glam forms it: ((c0 mx + c1 my) + c2 mz) + t.
    let r = cam.r;
    let row = |a: f32, b: f32, d: f32, t: f32| {
        S::add(
            S::add(S::add(S::mul(c(a), mx), S::mul(c(b), my)), S::mul(c(d), mz)),
            c(t),
        )
    };
    let xx = row(r.x_axis.x, r.y_axis.x, r.z_axis.x, cam.t.x);
    let xy = row(r.x_axis.y, r.y_axis.y, r.z_axis.y, cam.t.y);
    let z = row(r.x_axis.z, r.y_axis.z, r.z_axis.z, cam.t.z);
    let mut keep = S::and(
        S::and(finite(xx), finite(xy)),
        S::and(finite(z), S::ge(z, c(NEAR))),
    );
    let sc = lanes::<S>(|k| map.log_scales[i0 + k].exp());
    let s2 = S::mul(sc, sc);
    let rx = S::div(xx, z);
    let ry = S::div(xy, z);
    // f32::clamp: below the minimum, then above the maximum.
    let clamp = |v: S::V, lim: f32| {
        let v = S::select(S::lt(v, c(-lim)), c(-lim), v);
        S::select(S::gt(v, c(lim)), c(lim), v)
    };
    let ux = clamp(rx, cam.lim_x);
    let uy = clamp(ry, cam.lim_y);
    let j0 = [S::div(c(cam.fx), z), z0, S::div(S::mul(c(-cam.fx), ux), z)];
    let j1 = [z0, S::div(c(cam.fy), z), S::div(S::mul(c(-cam.fy), uy), z)];
    // diag(s²) · j, column by column as glam's Mat3 · Vec3.
    let cov = [[s2, z0, z0], [z0, s2, z0], [z0, z0, s2]];
    // (No array::from_fn: its closure would not be compiled for AVX2.)
    let row_e = |e: usize, j: &[S::V; 3]| {
        S::add(
            S::add(S::mul(cov[0][e], j[0]), S::mul(cov[1][e], j[1])),
            S::mul(cov[2][e], j[2]),
        )
    };
    let mat_vec = |j: &[S::V; 3]| -> [S::V; 3] { [row_e(0, j), row_e(1, j), row_e(2, j)] };
    let dot = |u: &[S::V; 3], v: &[S::V; 3]| {
        S::add(
            S::add(S::mul(u[0], v[0]), S::mul(u[1], v[1])),
            S::mul(u[2], v[2]),
        )
    };
    let (cj0, cj1) = (mat_vec(&j0), mat_vec(&j1));
    let a = S::add(dot(&j0, &cj0), c(DILATION));
    let b = dot(&j0, &cj1);
    let cc = S::add(dot(&j1, &cj1), c(DILATION));
    let det = S::sub(S::mul(a, cc), S::mul(b, b));
    keep = S::and(keep, S::and(finite(det), S::gt(det, z0)));
    let px = S::add(S::div(S::mul(c(cam.fx), xx), z), c(cam.cx));
    let py = S::add(S::div(S::mul(c(cam.fy), xy), z), c(cam.cy));
    let mid = S::mul(c(0.5), S::add(a, cc));
    // max(·, 0) is 0 for NaN, like f32::max.
    let lam = S::add(mid, S::sqrt(S::max(S::sub(S::mul(mid, mid), det), z0)));
    let radius = S::ceil(S::mul(c(3.0), S::sqrt(lam)));
    keep = S::and(keep, S::and(S::and(finite(px), finite(py)), finite(radius)));
    let (w, h) = (cam.width as f32, cam.height as f32);
    let x0 = S::max(S::ceil(S::sub(px, radius)), z0);
    let x1 = S::min(S::floor(S::add(px, radius)), c(w - 1.0));
    let y0 = S::max(S::ceil(S::sub(py, radius)), z0);
    let y1 = S::min(S::floor(S::add(py, radius)), c(h - 1.0));
    keep = S::and(keep, S::and(S::le(x0, x1), S::le(y0, y1)));
    let qa = S::div(cc, det);
    let qb = S::div(S::neg(b), det);
    let qc = S::div(a, det);
    let keep = S::movemask(keep);
    let st = S::store;
    let (z, px, py, qa, qb, qc) = (st(z), st(px), st(py), st(qa), st(qb), st(qc));
    let (x0, x1, y0, y1) = (st(x0), st(x1), st(y0), st(y1));
    for (k, o) in out.iter_mut().enumerate() {
        *o = (keep >> k & 1 != 0).then(|| {
            let opacity = map.opacity(i0 + k);
            let conic = [qa[k], qb[k], qc[k]];
            Splat {
                z: z[k],
                px: px[k],
                py: py[k],
                conic,
                opacity,
                bbox: [x0[k] as u32, x1[k] as u32, y0[k] as u32, y1[k] as u32],
                span: super::window::span_consts(conic[0], conic[1], conic[2], opacity),
            }
        });
    }
}

/// Upstream gradients of one Gaussian's screen-space quantities, summed over
/// every pixel it touched.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SplatGrad {
    pub px: f32,
    pub py: f32,
    /// ∂L/∂(Qa, Qb, Qc) with σ = ½(Qa dx² + Qc dy²) + Qb dx dy.
    pub conic: [f32; 3],
    pub opacity: f32,
    /// ∂L/∂z through the depth channels (z and z² features).
    pub z: f32,
}

/// Gradients of one Gaussian's 3D parameters and its pose contribution.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct ParamGrad {
    pub mean: [f32; 3],
    pub log_scale: [f32; 3],
    pub quat: [f32; 4],
    pub opacity_logit: f32,
    /// ∂L/∂[ρ, φ] for a left perturbation of `T_cw`.
    pub pose: [f64; 6],
}

#[inline]
fn outer_sym(u: Vec3, v: Vec3) -> Mat3 {
    // u vᵀ + v uᵀ
    Mat3::from_cols(u * v.x + v * u.x, u * v.y + v * u.y, u * v.z + v * u.z)
}

/// Backward of [`project`] for Gaussian `i` (which must not be culled).
pub(crate) fn project_backward(
    map: &GaussianMap,
    i: usize,
    cam: &Cam,
    gs: &SplatGrad,
) -> ParamGrad {
    let Some(g) = geometry(map, i, cam) else {
        return ParamGrad::default();
    };
    let [a, b, c] = g.cov2;
    let det = g.det;
    let (qa, qb, qc) = (c / det, -b / det, a / det);
    // Symmetric matrix gradient of the conic: off-diagonal entries share dQb.
    let (ga, gb, gc) = (gs.conic[0], 0.5 * gs.conic[1], gs.conic[2]);
    // Σ̄2 = -Q Ḡ Q.
    let m00 = qa * ga + qb * gb;
    let m01 = qa * gb + qb * gc;
    let m10 = qb * ga + qc * gb;
    let m11 = qb * gb + qc * gc;
    let s00 = -(m00 * qa + m01 * qb);
    let s01 = -(m00 * qb + m01 * qc);
    let s11 = -(m10 * qb + m11 * qc);
    let z = g.xc.z;
    let j0 = Vec3::new(cam.fx / z, 0.0, -cam.fx * g.ux / z);
    let j1 = Vec3::new(0.0, cam.fy / z, -cam.fy * g.uy / z);
    // Σ̄c = Jᵀ Σ̄2 J.
    let cov_c_bar = Mat3::from_cols(j0 * j0.x, j0 * j0.y, j0 * j0.z) * s00
        + outer_sym(j0, j1) * s01
        + Mat3::from_cols(j1 * j1.x, j1 * j1.y, j1 * j1.z) * s11;
    // J̄ = 2 Σ̄2 J Σc (rows 0 and 1).
    let cj0 = g.cov_c * j0;
    let cj1 = g.cov_c * j1;
    let jb0 = (cj0 * s00 + cj1 * s01) * 2.0;
    let jb1 = (cj0 * s01 + cj1 * s11) * 2.0;
    // Through J to the camera-space point.
    let mut xb = Vec3::ZERO;
    xb.z += -cam.fx / (z * z) * jb0.x - cam.fy / (z * z) * jb1.y;
    // J02 = -fx ux / z.
    xb.z += cam.fx * g.ux / (z * z) * jb0.z;
    xb.z += cam.fy * g.uy / (z * z) * jb1.z;
    if !g.clamp_x {
        // ux = x / z.
        let dux = -cam.fx / z * jb0.z;
        xb.x += dux / z;
        xb.z += dux * (-g.xc.x / (z * z));
    }
    if !g.clamp_y {
        let duy = -cam.fy / z * jb1.z;
        xb.y += duy / z;
        xb.z += duy * (-g.xc.y / (z * z));
    }
    // Projected centre and depth features.
    xb.x += gs.px * cam.fx / z;
    xb.y += gs.py * cam.fy / z;
    xb.z += -gs.px * cam.fx * g.xc.x / (z * z) - gs.py * cam.fy * g.xc.y / (z * z) + gs.z;

    let mut out = ParamGrad::default();
    let mean = cam.r.transpose() * xb;
    out.mean = mean.to_array();
    let o = map.opacity(i);
    out.opacity_logit = gs.opacity * o * (1.0 - o);

    // Pose: point part, then the rotated covariance (anisotropic only).
    let xc = g.xc.as_dvec3();
    let xbd = xb.as_dvec3();
    let rot = xc.cross(xbd);
    let mut pose = [xbd.x, xbd.y, xbd.z, rot.x, rot.y, rot.z];
    match map.scale_kind {
        ScaleKind::Isotropic => {
            let s2 = (2.0 * map.log_scales[i]).exp();
            let tr = cov_c_bar.x_axis.x + cov_c_bar.y_axis.y + cov_c_bar.z_axis.z;
            out.log_scale[0] = 2.0 * s2 * tr;
        }
        ScaleKind::Anisotropic => {
            // A = Σ̄c Σc; ∂L/∂φ = 2 (A21 - A12, A02 - A20, A10 - A01).
            let am = (cov_c_bar * g.cov_c).as_dmat3();
            let e = |r: usize, c: usize| am.col(c)[r];
            pose[3] += 2.0 * (e(2, 1) - e(1, 2));
            pose[4] += 2.0 * (e(0, 2) - e(2, 0));
            pose[5] += 2.0 * (e(1, 0) - e(0, 1));
            let (rq, s, qn) = aniso_parts(map, i);
            let w = cam.r;
            let cov_w_bar = w.transpose() * cov_c_bar * w;
            // Σw = M Mᵀ, M = R diag(s): M̄ = 2 Σ̄w M.
            let m = rq * Mat3::from_diagonal(s);
            let mb = cov_w_bar * m * 2.0;
            for k in 0..3 {
                out.log_scale[k] = mb.col(k).dot(rq.col(k)) * s[k];
            }
            let rb = mb * Mat3::from_diagonal(s);
            let rbe = |r: usize, c: usize| rb.col(c)[r];
            let [qw, qx, qy, qz] = qn;
            // ⟨R̄, ∂R/∂q_k⟩ for the normalised quaternion.
            let dw = 2.0
                * (-qz * rbe(0, 1) + qy * rbe(0, 2) + qz * rbe(1, 0)
                    - qx * rbe(1, 2)
                    - qy * rbe(2, 0)
                    + qx * rbe(2, 1));
            let dx = 2.0
                * (qy * rbe(0, 1) + qz * rbe(0, 2) + qy * rbe(1, 0)
                    - 2.0 * qx * rbe(1, 1)
                    - qw * rbe(1, 2)
                    + qz * rbe(2, 0)
                    + qw * rbe(2, 1)
                    - 2.0 * qx * rbe(2, 2));
            let dy = 2.0
                * (-2.0 * qy * rbe(0, 0)
                    + qx * rbe(0, 1)
                    + qw * rbe(0, 2)
                    + qx * rbe(1, 0)
                    + qz * rbe(1, 2)
                    - qw * rbe(2, 0)
                    + qz * rbe(2, 1)
                    - 2.0 * qy * rbe(2, 2));
            let dz = 2.0
                * (-2.0 * qz * rbe(0, 0) - qw * rbe(0, 1) + qx * rbe(0, 2) + qw * rbe(1, 0)
                    - 2.0 * qz * rbe(1, 1)
                    + qy * rbe(1, 2)
                    + qx * rbe(2, 0)
                    + qy * rbe(2, 1));
            let q = &map.quats[4 * i..4 * i + 4];
            let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
            let gq = [dw, dx, dy, dz];
            let dot = gq[0] * qw + gq[1] * qx + gq[2] * qy + gq[3] * qz;
            for k in 0..4 {
                out.quat[k] = (gq[k] - qn[k] * dot) / n;
            }
        }
    }
    out.pose = pose;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn bits(s: &Option<Splat>) -> Option<Vec<u32>> {
        s.map(|s| {
            let mut v = vec![s.z, s.px, s.py, s.opacity];
            v.extend(s.conic);
            v.extend(s.span);
            let mut b: Vec<u32> = v.iter().map(|x| x.to_bits()).collect();
            b.extend(s.bbox);
            b
        })
    }

    /// The eight-lane projection gives, Gaussian by Gaussian, the bits of
    /// the scalar one (and the same culling), in its portable and AVX2
    /// builds, over random maps and cameras that put Gaussians behind the
    /// camera, at the near plane, beyond the guard band and off-screen,
    /// with tiny and huge scales (a tail that is not a multiple of eight too).
    #[test]
    fn eight_lanes_match_scalar_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
        let mut kept = 0;
        let mut culled = 0;
        for round in 0..40 {
            let mut m = GaussianMap::new(ScaleKind::Isotropic, 0);
            let n = 8 * 37 + round % 8;
            for _ in 0..n {
                let z = match rng.random_range(0..6) {
                    0 => rng.random_range(-2.0..0.02f32),
                    1 => NEAR * rng.random_range(0.5..1.5f32),
                    _ => rng.random_range(0.2..8.0f32),
                };
                let spread = if rng.random_bool(0.2) { 4.0 } else { 0.8 };
                let (x, y) = (
                    rng.random_range(-spread..spread) * z.abs().max(0.1),
                    rng.random_range(-spread..spread) * z.abs().max(0.1),
                );
                let ls = match rng.random_range(0..5) {
                    0 => rng.random_range(-12.0..-6.0f32),
                    1 => rng.random_range(0.0..4.0f32),
                    _ => rng.random_range(-5.0..-2.0f32),
                };
                m.push(
                    [x, y, z],
                    &[ls],
                    [1.0, 0.0, 0.0, 0.0],
                    rng.random_range(-6.0..6.0),
                    [0.5; 3],
                    &[],
                    0,
                )
                .unwrap();
            }
            let (w, h) = (rng.random_range(8..200usize), rng.random_range(8..150usize));
            let f = rng.random_range(0.3..2.0f32) * w as f32;
            let k = Intrinsics::new(
                f,
                f * rng.random_range(0.8..1.2f32),
                w as f32 / 2.0,
                h as f32 / 2.0,
                w,
                h,
            )
            .unwrap();
            let pose = Pose::exp(&[
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
            ]);
            let cam = Cam::new(&k, &pose);
            let want: Vec<_> = (0..n).map(|i| bits(&project(&m, i, &cam))).collect();
            let mut got = vec![None; n];
            project_chunk_impl::<crate::render::simd::Portable>(&m, 0, &cam, &mut got);
            assert_eq!(
                got.iter().map(bits).collect::<Vec<_>>(),
                want,
                "portable, round {round}"
            );
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") {
                let mut got = vec![None; n];
                // SAFETY: AVX2 checked above.
                unsafe { project_chunk_avx2(&m, 0, &cam, &mut got) };
                assert_eq!(
                    got.iter().map(bits).collect::<Vec<_>>(),
                    want,
                    "AVX2, round {round}"
                );
            }
            kept += want.iter().filter(|s| s.is_some()).count();
            culled += want.iter().filter(|s| s.is_none()).count();
        }
        assert!(kept > 2000 && culled > 2000, "kept {kept}, culled {culled}");
    }
}
