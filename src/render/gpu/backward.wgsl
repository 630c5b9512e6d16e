// Compositing backward: one workgroup per tile, one invocation per pixel,
// back to front from each pixel's final T and last contributor (the
// forward's decisions recomputed with the same expressions). Per splat
// instance, the per-pixel terms ∂L/∂(px, py, Qa, Qb, Qc, o) and ∂L/∂f are
// summed over the tile's 256 pixels in a fixed order in workgroup memory
// (per row, then over the rows) and written to the instance's own record:
// no float atomics, so the bits never depend on scheduling.

struct Params {
    width: u32,
    height: u32,
    tiles_x: u32,
    nfp: u32,
    // Active upstream channels, start of the upstream planes in `gin` and
    // of the final T plane in `fwd_f`.
    nact: u32,
    pad0: u32,
    gin_base: u32,
    t_base: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
// The feature index of each active upstream channel, then the upstream
// planes (nact × W·H, float bits).
@group(0) @binding(4) var<storage, read> gin: array<u32>;
// Per-instance records, (6 + nact) floats each, in instance-slot order.
@group(0) @binding(5) var<storage, read_write> inst_grads: array<f32>;
// The forward's outputs: final T (at t_base) and last contributor (at 0).
@group(0) @binding(6) var<storage, read> fwd_f: array<f32>;
@group(0) @binding(7) var<storage, read> fwd_u: array<u32>;

fn g_at(c: u32, pix: u32) -> f32 {
    return bitcast<f32>(gin[P.gin_base + c * P.width * P.height + pix]);
}

// Eight sums at a time over the 256 pixels.
var<workgroup> red: array<f32, 2048>;
var<workgroup> rows: array<f32, 128>;
var<workgroup> kmax_atomic: atomic<u32>;
var<workgroup> kmax_plain: u32;

@compute @workgroup_size(256, 1, 1)
fn backward(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let x = wg.x * TILE + li % TILE;
    let y = wg.y * TILE + li / TILE;
    let inside = x < P.width && y < P.height;
    let pix = select(0u, y * P.width + x, inside);
    let tile = wg.y * P.tiles_x + wg.x;
    let a = tiles[tile];
    let n = tiles[tile + 1u] - a;
    let gstride = 6u + P.nact;
    var t = 1.0;
    var last = 0u;
    if inside {
        t = fwd_f[P.t_base + pix];
        last = fwd_u[pix];
    }
    if li == 0u {
        atomicStore(&kmax_atomic, 0u);
    }
    workgroupBarrier();
    atomicMax(&kmax_atomic, last);
    workgroupBarrier();
    if li == 0u {
        kmax_plain = atomicLoad(&kmax_atomic);
    }
    let kmax = workgroupUniformLoad(&kmax_plain);
    // Instances after every pixel's last contributor get zeros.
    for (var j = kmax * gstride + li; j < n * gstride; j += 256u) {
        inst_grads[a * gstride + j] = 0.0;
    }
    // Σ over later splats of w·(G·f), per pixel.
    var gs = 0.0;
    for (var kk = kmax; kk > 0u; kk--) {
        let k = kk - 1u;
        let r = inst[a + k] * R_STRIDE;
        let row = records[r + 10u] * P.nfp;
        var d = array<f32, 6>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        var w = 0.0;
        var on = false;
        if inside && k + 1u <= last {
            let h = splat_at(r, x, y);
            on = h.alpha > 0.0;
            if on {
                let alpha = h.alpha;
                let inv = 1.0 / (1.0 - alpha);
                let tk = t * inv;
                t = tk;
                w = alpha * tk;
                var gf = 0.0;
                for (var c = 0u; c < P.nact; c++) {
                    gf = gf + g_at(c, pix) * feats[row + gin[c]];
                }
                let da = tk * gf - gs * inv;
                gs = gs + w * gf;
                // No gradient through the 0.99 clamp.
                if rf(r, 5u) * h.e < ALPHA_MAX {
                    let ds = -alpha * da;
                    let half_ds = ds * 0.5;
                    let qa = rf(r, 2u);
                    let qb = rf(r, 3u);
                    let qc = rf(r, 4u);
                    d[0] = -ds * (qa * h.dx + qb * h.dy);
                    d[1] = -ds * (qc * h.dy + qb * h.dx);
                    d[2] = (half_ds * h.dx) * h.dx;
                    d[3] = (ds * h.dx) * h.dy;
                    d[4] = (half_ds * h.dy) * h.dy;
                    d[5] = h.e * da;
                }
            }
        }
        let base = (a + k) * gstride;
        for (var g0 = 0u; g0 < gstride; g0 += 8u) {
            for (var j = 0u; j < 8u; j++) {
                let q = g0 + j;
                var v = 0.0;
                if q < 6u {
                    v = d[q];
                } else if q < gstride && on {
                    v = w * g_at(q - 6u, pix);
                }
                red[j * 256u + li] = v;
            }
            workgroupBarrier();
            // Sum j of tile row r (16 pixels, left to right) by invocation
            // 16 j + r, then the 16 row sums (top to bottom): a fixed order,
            // three barriers per eight sums.
            if li < 128u {
                let j = li / 16u;
                let r = li % 16u;
                var acc = 0.0;
                for (var c = 0u; c < 16u; c++) {
                    acc = acc + red[j * 256u + r * 16u + c];
                }
                rows[li] = acc;
            }
            workgroupBarrier();
            if li < 8u && g0 + li < gstride {
                var acc = 0.0;
                for (var r = 0u; r < 16u; r++) {
                    acc = acc + rows[li * 16u + r];
                }
                inst_grads[base + g0 + li] = acc;
            }
            workgroupBarrier();
        }
    }
}
