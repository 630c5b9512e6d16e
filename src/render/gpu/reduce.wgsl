// Backward, second stage, on the device (src/render/reduce.rs): per
// Gaussian, the fixed-order sum of its instance gradient records (row-major
// tile order, the CPU's), the projection backward, and the map-shaped
// gradients (zeros for culled Gaussians and for channels without an
// upstream gradient); the pose contributions go to one slot per Gaussian
// and are summed by `pose_sum.wgsl`. One invocation per Gaussian, own
// slots only: no atomics.

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> map: array<f32>;
// The preparation's survivor scan, depth ranks, instance ranges and slots.
@group(0) @binding(2) var<storage, read> scan: array<u32>;
@group(0) @binding(3) var<storage, read> rank_of: array<u32>;
@group(0) @binding(4) var<storage, read> offs: array<u32>;
@group(0) @binding(5) var<storage, read> slots: array<u32>;
// Per-instance records of the compositing backward: ∂L/∂(px, py, Qa, Qb,
// Qc, o), then ∂L/∂feature per active channel.
@group(0) @binding(6) var<storage, read> inst_grads: array<f32>;
// Feature index of each active channel (then the upstream planes).
@group(0) @binding(7) var<storage, read> gin: array<u32>;
// Map-shaped gradients (the map's group offsets) and the pose
// contributions: per Gaussian six (value, 0) pairs.
@group(0) @binding(8) var<storage, read_write> grads: array<f32>;
@group(0) @binding(9) var<storage, read_write> pose: array<f32>;

// Sum over instance slots of record float `k`, in slot-list order.
fn inst_sum(a: u32, b: u32, gstride: u32, k: u32) -> f32 {
    var s = 0.0;
    for (var j = a; j < b; j++) {
        s = s + inst_grads[slots[j] * gstride + k];
    }
    return s;
}

@compute @workgroup_size(256, 1, 1)
fn reduce(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let i = (wg.y * nwg.x + wg.x) * 256u + li;
    if i >= P.n {
        return;
    }
    let want_params = (P.want & 1u) != 0u;
    let want_pose = (P.want & 2u) != 0u;
    let gstride = 6u + P.nact;
    let ks = select(1u, 3u, P.aniso != 0u);
    let vis = scan[i + 1u] != scan[i];
    var a = 0u;
    var b = 0u;
    var pg: PGrad;
    pg.mean = vec3<f32>(0.0);
    pg.ls = vec3<f32>(0.0);
    pg.quat = vec4<f32>(0.0);
    pg.ol = 0.0;
    pg.rho = vec3<f32>(0.0);
    pg.phi = vec3<f32>(0.0);
    if vis {
        let r = rank_of[scan[i]];
        a = offs[r];
        b = offs[r + 1u];
        let g = geometry(i);
        let z = camera_point(i).z;
        var dz = 0.0;
        for (var c = 0u; c < P.nact; c++) {
            let fi = gin[c];
            if fi == P.f_depth {
                dz += inst_sum(a, b, gstride, 6u + c);
            } else if fi == P.f_depth2 {
                dz += 2.0 * z * inst_sum(a, b, gstride, 6u + c);
            }
        }
        if g.ok {
            pg = project_backward(
                i,
                g,
                inst_sum(a, b, gstride, 0u),
                inst_sum(a, b, gstride, 1u),
                inst_sum(a, b, gstride, 2u),
                inst_sum(a, b, gstride, 3u),
                inst_sum(a, b, gstride, 4u),
                inst_sum(a, b, gstride, 5u),
                dz,
            );
        }
    }
    if want_params {
        for (var k = 0u; k < 3u; k++) {
            grads[3u * i + k] = pg.mean[k];
            grads[P.off_c + 3u * i + k] = 0.0;
        }
        for (var k = 0u; k < ks; k++) {
            grads[P.off_s + ks * i + k] = pg.ls[k];
        }
        for (var k = 0u; k < 4u; k++) {
            grads[P.off_q + 4u * i + k] = pg.quat[k];
        }
        grads[P.off_o + i] = pg.ol;
        for (var k = 0u; k < P.ncls; k++) {
            grads[P.off_sem + P.ncls * i + k] = 0.0;
        }
        if vis {
            for (var c = 0u; c < P.nact; c++) {
                let fi = gin[c];
                if P.f_color != NONE && fi >= P.f_color && fi < P.f_color + 3u {
                    grads[P.off_c + 3u * i + fi - P.f_color] = inst_sum(a, b, gstride, 6u + c);
                } else if P.f_sem != NONE && fi >= P.f_sem && fi < P.f_sem + P.ncls {
                    grads[P.off_sem + P.ncls * i + fi - P.f_sem] = inst_sum(a, b, gstride, 6u + c);
                }
            }
        }
    }
    if want_pose {
        let v = array<f32, 6>(pg.rho.x, pg.rho.y, pg.rho.z, pg.phi.x, pg.phi.y, pg.phi.z);
        for (var k = 0u; k < 6u; k++) {
            pose[12u * i + 2u * k] = v[k];
            pose[12u * i + 2u * k + 1u] = 0.0;
        }
    }
}
