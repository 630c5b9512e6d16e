// Forward preparation on the device (src/render/forward.rs `prepare` and
// src/render/bin.rs): projection of every Gaussian, compaction of the
// survivors in Gaussian order, then — around the sorts of
// src/render/gpu/sort.rs — the depth ranks, packed records and feature
// rows, the tile instances, and the (tile, depth, index) order of each
// tile's list. Each invocation writes its own slots: integer results that
// do not depend on scheduling, and no floats are summed at all.

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> map: array<f32>;
// Per Gaussian: z, px, py, Qa, Qb, Qc, o, x0, x1, y0, y1, then padding.
@group(0) @binding(2) var<storage, read_write> proj: array<u32>;
// Per Gaussian 1 if it survives, then (scanned) its position among them.
@group(0) @binding(3) var<storage, read_write> scan: array<u32>;
// Gaussian index per position (ascending).
@group(0) @binding(4) var<storage, read_write> ids: array<u32>;
// Sort pairs: (depth bits, position), then (tile, unsorted instance).
@group(0) @binding(5) var<storage, read_write> keys: array<u32>;
@group(0) @binding(6) var<storage, read_write> vals: array<u32>;
// Depth rank per position.
@group(0) @binding(7) var<storage, read_write> rank_of: array<u32>;
// Instances per depth rank, then (scanned) each rank's first instance.
@group(0) @binding(8) var<storage, read_write> offs: array<u32>;
// Packed records (src/render/layout.rs) per depth rank, and feature rows
// per position.
@group(0) @binding(9) var<storage, read_write> records: array<u32>;
@group(0) @binding(10) var<storage, read_write> feats: array<f32>;
// Depth rank per unsorted instance; rank per sorted slot; sorted slot per
// unsorted instance (each rank's are in row-major tile order).
@group(0) @binding(11) var<storage, read_write> inst_rank: array<u32>;
@group(0) @binding(12) var<storage, read_write> inst: array<u32>;
@group(0) @binding(13) var<storage, read_write> slots: array<u32>;
// First slot of each tile (ntiles + 1 entries).
@group(0) @binding(14) var<storage, read_write> tiles: array<u32>;

const TILE_PX: u32 = 16u;
const PROJ: u32 = 16u;
const R_STRIDE: u32 = 14u;

fn index(wg: vec3<u32>, nwg: vec3<u32>, li: u32) -> u32 {
    return (wg.y * nwg.x + wg.x) * 256u + li;
}

@compute @workgroup_size(256, 1, 1)
fn project_all(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let i = index(wg, nwg, li);
    if i >= P.n {
        return;
    }
    let s = project(i);
    scan[i] = select(0u, 1u, s.ok);
    if !s.ok {
        return;
    }
    let b = i * PROJ;
    proj[b] = bitcast<u32>(s.z);
    proj[b + 1u] = bitcast<u32>(s.px);
    proj[b + 2u] = bitcast<u32>(s.py);
    proj[b + 3u] = bitcast<u32>(s.qa);
    proj[b + 4u] = bitcast<u32>(s.qb);
    proj[b + 5u] = bitcast<u32>(s.qc);
    proj[b + 6u] = bitcast<u32>(s.o);
    proj[b + 7u] = s.x0;
    proj[b + 8u] = s.x1;
    proj[b + 9u] = s.y0;
    proj[b + 10u] = s.y1;
}

@compute @workgroup_size(256, 1, 1)
fn compact(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let i = index(wg, nwg, li);
    if i >= P.n || scan[i + 1u] == scan[i] {
        return;
    }
    let pos = scan[i];
    ids[pos] = i;
    // z ≥ NEAR > 0: the bits order like the values; ties keep position
    // (Gaussian) order through the stable sort.
    keys[pos] = proj[i * PROJ];
    vals[pos] = pos;
}

// Per depth rank: its position's rank, its record, its instance count.
@compute @workgroup_size(256, 1, 1)
fn count(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let r = index(wg, nwg, li);
    if r >= P.nvis {
        return;
    }
    let pos = vals[r];
    rank_of[pos] = r;
    let b = ids[pos] * PROJ;
    let o = r * R_STRIDE;
    for (var k = 0u; k < 10u; k++) {
        records[o + k] = proj[b + 1u + k];
    }
    records[o + 10u] = pos;
    // The span constants of src/render/window.rs (read by the CPU kernels
    // only; kept so a record means the same on both backends).
    let qa = bitcast<f32>(proj[b + 3u]);
    let qb = bitcast<f32>(proj[b + 4u]);
    let qc = bitcast<f32>(proj[b + 5u]);
    let op = bitcast<f32>(proj[b + 6u]);
    records[o + 11u] = bitcast<u32>(log(255.0 * op) + 0.05);
    records[o + 12u] = bitcast<u32>((qa * qc - qb * qb) / qa);
    records[o + 13u] = bitcast<u32>(1.0 / qa);
    let tx0 = proj[b + 7u] / TILE_PX;
    let tx1 = proj[b + 8u] / TILE_PX;
    let ty0 = proj[b + 9u] / TILE_PX;
    let ty1 = proj[b + 10u] / TILE_PX;
    offs[r] = (tx1 - tx0 + 1u) * (ty1 - ty0 + 1u);
}

// Feature row of each position: colour, depth, depth², silhouette,
// semantic logits (as requested), zero padding.
@compute @workgroup_size(256, 1, 1)
fn features(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let pos = index(wg, nwg, li);
    if pos >= P.nvis {
        return;
    }
    let i = ids[pos];
    let f = pos * P.nfp;
    for (var k = P.nfeat; k < P.nfp; k++) {
        feats[f + k] = 0.0;
    }
    if P.f_color != NONE {
        for (var k = 0u; k < 3u; k++) {
            feats[f + P.f_color + k] = map[P.off_c + 3u * i + k];
        }
    }
    let z = bitcast<f32>(proj[i * PROJ]);
    if P.f_depth != NONE {
        feats[f + P.f_depth] = z;
    }
    if P.f_depth2 != NONE {
        feats[f + P.f_depth2] = z * z;
    }
    if P.f_sil != NONE {
        feats[f + P.f_sil] = 1.0;
    }
    if P.f_sem != NONE {
        for (var k = 0u; k < P.ncls; k++) {
            feats[f + P.f_sem + k] = map[P.off_sem + P.ncls * i + k];
        }
    }
}

// Each rank's instances, in row-major tile order, as (tile, instance)
// pairs for the stable tile sort.
@compute @workgroup_size(256, 1, 1)
fn emit(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let r = index(wg, nwg, li);
    if r >= P.nvis {
        return;
    }
    let o = r * R_STRIDE;
    let tx0 = records[o + 6u] / TILE_PX;
    let tx1 = records[o + 7u] / TILE_PX;
    let ty0 = records[o + 8u] / TILE_PX;
    let ty1 = records[o + 9u] / TILE_PX;
    var u = offs[r];
    for (var ty = ty0; ty <= ty1; ty++) {
        for (var tx = tx0; tx <= tx1; tx++) {
            keys[u] = ty * P.tiles_x + tx;
            vals[u] = u;
            inst_rank[u] = r;
            u++;
        }
    }
}

@compute @workgroup_size(256, 1, 1)
fn finish(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let s = index(wg, nwg, li);
    if s >= P.ninst {
        return;
    }
    let u = vals[s];
    inst[s] = inst_rank[u];
    slots[u] = s;
}

// First sorted slot whose tile is ≥ t (binary search), for t = 0..ntiles.
@compute @workgroup_size(256, 1, 1)
fn tile_ranges(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let t = index(wg, nwg, li);
    let ntiles = P.tiles_x * P.tiles_y;
    if t > ntiles {
        return;
    }
    var lo = 0u;
    var hi = P.ninst;
    while lo < hi {
        let mid = lo + (hi - lo) / 2u;
        if keys[mid] < t {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    tiles[t] = lo;
}
