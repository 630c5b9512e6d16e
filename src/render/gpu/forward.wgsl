// Forward compositing: one workgroup per 16×16 tile, one invocation per
// pixel, front to back over the tile's instances (depth order from the
// binning), with the CPU kernel's skip / 0.99 clamp / stop rules. Each
// invocation owns its pixel's outputs: no shared memory, no atomics.

struct Params {
    width: u32,
    height: u32,
    tiles_x: u32,
    // Floats per feature row, output planes.
    nfp: u32,
    nout: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
// Output planes (nout × W·H), then the final transmittance plane.
@group(0) @binding(4) var<storage, read_write> out_f: array<f32>;
// Per pixel the last contributor count, then the pixel's blend count.
@group(0) @binding(5) var<storage, read_write> out_u: array<u32>;
// The feature index of each output plane.
@group(0) @binding(9) var<storage, read> chans: array<u32>;

@compute @workgroup_size(16, 16, 1)
fn forward(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let x = wg.x * TILE + lid.x;
    let y = wg.y * TILE + lid.y;
    if x >= P.width || y >= P.height {
        return;
    }
    let hw = P.width * P.height;
    let pix = y * P.width + x;
    for (var c = 0u; c < P.nout; c++) {
        out_f[c * hw + pix] = 0.0;
    }
    let tile = wg.y * P.tiles_x + wg.x;
    let a = tiles[tile];
    let b = tiles[tile + 1u];
    var t = 1.0;
    var last = 0u;
    var blends = 0u;
    for (var k = a; k < b; k++) {
        let r = inst[k] * R_STRIDE;
        let h = splat_at(r, x, y);
        if h.alpha <= 0.0 {
            continue;
        }
        let nt = t * (1.0 - h.alpha);
        if nt < T_MIN {
            // Stop: this splat is not blended, T keeps its value.
            break;
        }
        let w = h.alpha * t;
        let row = records[r + 10u] * P.nfp;
        for (var c = 0u; c < P.nout; c++) {
            let o = c * hw + pix;
            out_f[o] = out_f[o] + w * feats[row + chans[c]];
        }
        t = nt;
        last = k - a + 1u;
        blends++;
    }
    out_f[P.nout * hw + pix] = t;
    out_u[pix] = last;
    out_u[hw + pix] = blends;
}
