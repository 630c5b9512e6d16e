// One Adam step on the device's copy of the map (src/optim/adam.rs, the
// form of torch.optim.Adam, f32 as on the host): per parameter group its
// step size lr/(1 − β1ᵗ); √(1 − β2ᵗ), β1, β2 and ε shared. `check` runs
// first and records the first non-finite gradient (an integer atomicMin:
// the result does not depend on the order); `step` then changes nothing
// when one was found, like the host optimiser.

struct AdamParams {
    // Group starts in the packed map (means, log-scales, quaternions,
    // opacity logits, colours, semantics) and the total length.
    starts: array<vec4<u32>, 2>,
    // Per group: step size, 1 if the group is optimised (lr > 0).
    group: array<vec4<f32>, 6>,
    // β1, β2, ε, √(1 − β2ᵗ).
    hyper: vec4<f32>,
}

@group(0) @binding(0) var<uniform> A: AdamParams;
@group(0) @binding(1) var<storage, read_write> params: array<f32>;
@group(0) @binding(2) var<storage, read> grads: array<f32>;
@group(0) @binding(3) var<storage, read_write> m: array<f32>;
@group(0) @binding(4) var<storage, read_write> v: array<f32>;
// The first packed index with a non-finite gradient (0xffffffff: none).
@group(0) @binding(5) var<storage, read_write> bad: atomic<u32>;

fn total() -> u32 {
    return A.starts[1].z;
}

fn group_of(e: u32) -> u32 {
    var g = 0u;
    for (var k = 1u; k < 6u; k++) {
        if e >= A.starts[k / 4u][k % 4u] {
            g = k;
        }
    }
    return g;
}

fn index(wg: vec3<u32>, nwg: vec3<u32>, li: u32) -> u32 {
    return (wg.y * nwg.x + wg.x) * 256u + li;
}

@compute @workgroup_size(256, 1, 1)
fn check(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let e = index(wg, nwg, li);
    if e >= total() || A.group[group_of(e)].y == 0.0 {
        return;
    }
    if (bitcast<u32>(grads[e]) & 0x7f800000u) == 0x7f800000u {
        atomicMin(&bad, e);
    }
}

@compute @workgroup_size(256, 1, 1)
fn step(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let e = index(wg, nwg, li);
    if e >= total() || atomicLoad(&bad) != 0xffffffffu {
        return;
    }
    let gp = A.group[group_of(e)];
    if gp.y == 0.0 {
        return;
    }
    let b1 = A.hyper.x;
    let b2 = A.hyper.y;
    let eps = A.hyper.z;
    let gi = grads[e];
    let mi = b1 * m[e] + (1.0 - b1) * gi;
    let vi = b2 * v[e] + (1.0 - b2) * gi * gi;
    m[e] = mi;
    v[e] = vi;
    params[e] = params[e] - gp.x * mi / (sqrt(vi) / A.hyper.w + eps);
}
