// The projection of docs/CONVENTIONS.md §3 (src/render/project.rs) on the
// device: camera-space centre, EWA covariance with the guard band and the
// 0.3 px² dilation, the near plane, the ceil(3√λmax) pixel box, and the
// analytic backward to the Gaussian's parameters and to the pose. The same
// f32 expressions in the same order as the CPU; the device may still
// contract or round differently, so results agree to tolerance, not bits.
// Prepended to the preparation and reduction kernels, with their `P` and
// `map` bindings.

const NEAR: f32 = 0.01;
const DILATION: f32 = 0.3;
const NONE: u32 = 0xffffffffu;

// Render parameters shared by the preparation and reduction kernels
// (src/render/gpu/mod.rs, `Params`).
struct Params {
    // World-to-camera rotation columns and translation (w unused).
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
    t: vec4<f32>,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    lim_x: f32,
    lim_y: f32,
    width: u32,
    height: u32,
    // Gaussians, 1 when anisotropic, visible splats, tile instances.
    n: u32,
    aniso: u32,
    nvis: u32,
    ninst: u32,
    tiles_x: u32,
    tiles_y: u32,
    // Floats per feature row, semantic classes.
    nfp: u32,
    ncls: u32,
    // Word offsets of the groups in `map` (means at 0): log-scales,
    // quaternions, opacity logits, colours, semantic logits.
    off_s: u32,
    off_q: u32,
    off_o: u32,
    off_c: u32,
    off_sem: u32,
    // Feature offsets of the requested outputs (NONE when not rendered).
    f_color: u32,
    f_depth: u32,
    f_depth2: u32,
    f_sil: u32,
    f_sem: u32,
    nfeat: u32,
    // Active upstream channels; bit 0: parameter gradients wanted, bit 1:
    // the pose gradient.
    nact: u32,
    want: u32,
    // Bits of the tile index (the tile sort's key width).
    tile_bits: u32,
    pad0: u32,
    pad1: u32,
}

fn finite(x: f32) -> bool {
    // By bits: a compiler may assume floats are never NaN or ∞.
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn cam_r() -> mat3x3<f32> {
    return mat3x3<f32>(P.r0.xyz, P.r1.xyz, P.r2.xyz);
}

fn sigmoid(l: f32) -> f32 {
    return 1.0 / (1.0 + exp(-l));
}

// Everything the projection computes that its backward needs.
struct Geom {
    ok: bool,
    xc: vec3<f32>,
    ux: f32,
    uy: f32,
    clamp_x: bool,
    clamp_y: bool,
    cov_c: mat3x3<f32>,
    a: f32,
    b: f32,
    c: f32,
    det: f32,
}

fn mean_of(i: u32) -> vec3<f32> {
    return vec3<f32>(map[3u * i], map[3u * i + 1u], map[3u * i + 2u]);
}

fn quat_of(i: u32) -> vec4<f32> {
    let o = P.off_q + 4u * i;
    return vec4<f32>(map[o], map[o + 1u], map[o + 2u], map[o + 3u]);
}

fn scales_of(i: u32) -> vec3<f32> {
    let o = P.off_s + 3u * i;
    return vec3<f32>(exp(map[o]), exp(map[o + 1u]), exp(map[o + 2u]));
}

// Unit rotation matrix of the quaternion (w, x, y, z) = (q.x, q.y, q.z, q.w).
fn quat_mat(qn: vec4<f32>) -> mat3x3<f32> {
    let w = qn.x;
    let x = qn.y;
    let y = qn.z;
    let z = qn.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    );
}

fn quat_norm(q: vec4<f32>) -> f32 {
    return sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
}

fn camera_point(i: u32) -> vec3<f32> {
    let m = mean_of(i);
    return ((P.r0.xyz * m.x + P.r1.xyz * m.y) + P.r2.xyz * m.z) + P.t.xyz;
}

fn geometry(i: u32) -> Geom {
    var g: Geom;
    g.ok = false;
    let xc = camera_point(i);
    if !(finite(xc.x) && finite(xc.y) && finite(xc.z)) || xc.z < NEAR {
        return g;
    }
    var cov_c: mat3x3<f32>;
    if P.aniso == 0u {
        let s = exp(map[P.off_s + i]);
        let s2 = s * s;
        cov_c = mat3x3<f32>(vec3<f32>(s2, 0.0, 0.0), vec3<f32>(0.0, s2, 0.0), vec3<f32>(0.0, 0.0, s2));
    } else {
        let q = quat_of(i);
        let rq = quat_mat(q / quat_norm(q));
        let s = scales_of(i);
        let m = cam_r() * rq * mat3x3<f32>(vec3<f32>(s.x, 0.0, 0.0), vec3<f32>(0.0, s.y, 0.0), vec3<f32>(0.0, 0.0, s.z));
        cov_c = m * transpose(m);
    }
    let z = xc.z;
    let rx = xc.x / z;
    let ry = xc.y / z;
    let ux = clamp(rx, -P.lim_x, P.lim_x);
    let uy = clamp(ry, -P.lim_y, P.lim_y);
    let j0 = vec3<f32>(P.fx / z, 0.0, -P.fx * ux / z);
    let j1 = vec3<f32>(0.0, P.fy / z, -P.fy * uy / z);
    let cj0 = cov_c * j0;
    let cj1 = cov_c * j1;
    let a = dot(j0, cj0) + DILATION;
    let b = dot(j0, cj1);
    let c = dot(j1, cj1) + DILATION;
    let det = a * c - b * b;
    if !finite(det) || det <= 0.0 {
        return g;
    }
    g.ok = true;
    g.xc = xc;
    g.ux = ux;
    g.uy = uy;
    g.clamp_x = rx != ux;
    g.clamp_y = ry != uy;
    g.cov_c = cov_c;
    g.a = a;
    g.b = b;
    g.c = c;
    g.det = det;
    return g;
}

// A projected splat (src/render/project.rs `Splat`).
struct Splat {
    ok: bool,
    z: f32,
    px: f32,
    py: f32,
    qa: f32,
    qb: f32,
    qc: f32,
    o: f32,
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

fn project(i: u32) -> Splat {
    var s: Splat;
    s.ok = false;
    let g = geometry(i);
    if !g.ok {
        return s;
    }
    let px = P.fx * g.xc.x / g.xc.z + P.cx;
    let py = P.fy * g.xc.y / g.xc.z + P.cy;
    let mid = 0.5 * (g.a + g.c);
    let lam = mid + sqrt(max(mid * mid - g.det, 0.0));
    let radius = ceil(3.0 * sqrt(lam));
    if !finite(px) || !finite(py) || !finite(radius) {
        return s;
    }
    let x0 = max(ceil(px - radius), 0.0);
    let x1 = min(floor(px + radius), f32(P.width) - 1.0);
    let y0 = max(ceil(py - radius), 0.0);
    let y1 = min(floor(py + radius), f32(P.height) - 1.0);
    if x0 > x1 || y0 > y1 {
        return s;
    }
    s.ok = true;
    s.z = g.xc.z;
    s.px = px;
    s.py = py;
    s.qa = g.c / g.det;
    s.qb = -g.b / g.det;
    s.qc = g.a / g.det;
    s.o = sigmoid(map[P.off_o + i]);
    s.x0 = u32(x0);
    s.x1 = u32(x1);
    s.y0 = u32(y0);
    s.y1 = u32(y1);
    return s;
}

// Gradients of one Gaussian's parameters and its pose contribution.
struct PGrad {
    mean: vec3<f32>,
    ls: vec3<f32>,
    quat: vec4<f32>,
    ol: f32,
    // ∂L/∂ρ (translation part) and ∂L/∂φ (rotation part) of a left
    // perturbation of T_cw.
    rho: vec3<f32>,
    phi: vec3<f32>,
}

fn outer(u: vec3<f32>, v: vec3<f32>) -> mat3x3<f32> {
    // u vᵀ
    return mat3x3<f32>(u * v.x, u * v.y, u * v.z);
}

// Backward of `project` for a Gaussian whose geometry is `g` (ok), from the
// upstream gradients of px, py, the conic (Qa, Qb, Qc), the opacity and z.
fn project_backward(i: u32, g: Geom, gpx: f32, gpy: f32, gqa: f32, gqb: f32, gqc: f32, gop: f32, gz: f32) -> PGrad {
    let det = g.det;
    let qa = g.c / det;
    let qb = -g.b / det;
    let qc = g.a / det;
    // Symmetric matrix gradient of the conic: off-diagonal entries share dQb.
    let ga = gqa;
    let gb = 0.5 * gqb;
    let gc = gqc;
    // Σ̄2 = -Q Ḡ Q.
    let m00 = qa * ga + qb * gb;
    let m01 = qa * gb + qb * gc;
    let m10 = qb * ga + qc * gb;
    let m11 = qb * gb + qc * gc;
    let s00 = -(m00 * qa + m01 * qb);
    let s01 = -(m00 * qb + m01 * qc);
    let s11 = -(m10 * qb + m11 * qc);
    let z = g.xc.z;
    let j0 = vec3<f32>(P.fx / z, 0.0, -P.fx * g.ux / z);
    let j1 = vec3<f32>(0.0, P.fy / z, -P.fy * g.uy / z);
    // Σ̄c = Jᵀ Σ̄2 J.
    let cbar = outer(j0, j0) * s00 + (outer(j0, j1) + outer(j1, j0)) * s01 + outer(j1, j1) * s11;
    // J̄ = 2 Σ̄2 J Σc (rows 0 and 1).
    let cj0 = g.cov_c * j0;
    let cj1 = g.cov_c * j1;
    let jb0 = (cj0 * s00 + cj1 * s01) * 2.0;
    let jb1 = (cj0 * s01 + cj1 * s11) * 2.0;
    var xb = vec3<f32>(0.0, 0.0, 0.0);
    let zz = z * z;
    xb.z += -P.fx / zz * jb0.x - P.fy / zz * jb1.y;
    xb.z += P.fx * g.ux / zz * jb0.z;
    xb.z += P.fy * g.uy / zz * jb1.z;
    if !g.clamp_x {
        let dux = -P.fx / z * jb0.z;
        xb.x += dux / z;
        xb.z += dux * (-g.xc.x / zz);
    }
    if !g.clamp_y {
        let duy = -P.fy / z * jb1.z;
        xb.y += duy / z;
        xb.z += duy * (-g.xc.y / zz);
    }
    xb.x += gpx * P.fx / z;
    xb.y += gpy * P.fy / z;
    xb.z += -gpx * P.fx * g.xc.x / zz - gpy * P.fy * g.xc.y / zz + gz;

    var out: PGrad;
    let w = cam_r();
    out.mean = transpose(w) * xb;
    let o = sigmoid(map[P.off_o + i]);
    out.ol = gop * o * (1.0 - o);
    out.rho = xb;
    out.phi = cross(g.xc, xb);
    out.ls = vec3<f32>(0.0, 0.0, 0.0);
    out.quat = vec4<f32>(0.0, 0.0, 0.0, 0.0);
    if P.aniso == 0u {
        let s2 = exp(2.0 * map[P.off_s + i]);
        out.ls.x = 2.0 * s2 * (cbar[0][0] + cbar[1][1] + cbar[2][2]);
    } else {
        // A = Σ̄c Σc; ∂L/∂φ += 2 (A21 - A12, A02 - A20, A10 - A01); A[c][r].
        let am = cbar * g.cov_c;
        out.phi += 2.0 * vec3<f32>(am[1][2] - am[2][1], am[2][0] - am[0][2], am[0][1] - am[1][0]);
        let q = quat_of(i);
        let n = quat_norm(q);
        let qn = q / n;
        let rq = quat_mat(qn);
        let s = scales_of(i);
        let cwbar = transpose(w) * cbar * w;
        // Σw = M Mᵀ, M = R diag(s): M̄ = 2 Σ̄w M.
        let sd = mat3x3<f32>(vec3<f32>(s.x, 0.0, 0.0), vec3<f32>(0.0, s.y, 0.0), vec3<f32>(0.0, 0.0, s.z));
        let mb = cwbar * (rq * sd) * 2.0;
        out.ls = vec3<f32>(dot(mb[0], rq[0]) * s.x, dot(mb[1], rq[1]) * s.y, dot(mb[2], rq[2]) * s.z);
        let rb = mb * sd;
        let qw = qn.x;
        let qx = qn.y;
        let qy = qn.z;
        let qz = qn.w;
        // ⟨R̄, ∂R/∂q_k⟩ for the normalised quaternion; rb[c][r] = R̄(r, c).
        let dw = 2.0 * (-qz * rb[1][0] + qy * rb[2][0] + qz * rb[0][1] - qx * rb[2][1] - qy * rb[0][2] + qx * rb[1][2]);
        let dx = 2.0 * (qy * rb[1][0] + qz * rb[2][0] + qy * rb[0][1] - 2.0 * qx * rb[1][1] - qw * rb[2][1] + qz * rb[0][2] + qw * rb[1][2] - 2.0 * qx * rb[2][2]);
        let dy = 2.0 * (-2.0 * qy * rb[0][0] + qx * rb[1][0] + qw * rb[2][0] + qx * rb[0][1] + qz * rb[2][1] - qw * rb[0][2] + qz * rb[1][2] - 2.0 * qy * rb[2][2]);
        let dz = 2.0 * (-2.0 * qz * rb[0][0] - qw * rb[1][0] + qx * rb[2][0] + qw * rb[0][1] - 2.0 * qz * rb[1][1] + qy * rb[2][1] + qx * rb[0][2] + qy * rb[1][2]);
        let gq = vec4<f32>(dw, dx, dy, dz);
        let d = gq.x * qw + gq.y * qx + gq.z * qy + gq.w * qz;
        out.quat = (gq - qn * d) / n;
    }
    return out;
}
