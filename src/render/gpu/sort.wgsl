// Deterministic device primitives (host side: sort.rs): an exclusive prefix
// sum of u32 words and a stable LSD radix sort of (key, value) pairs.
//
// Every result is a pure function of the input: integer arithmetic only, no
// atomics, and each invocation works on a fixed contiguous run of elements,
// so the schedule of invocations and workgroups cannot change any bit.
//
// A block is the 8192 elements one workgroup handles: invocation i owns the
// contiguous run [block * BLOCK + i * PER, + PER). Grids are 2D (x, y) since
// one dimension is limited to 65535 workgroups; block = y * nx + x, and the
// padding workgroups of the last row return at once.

const WG: u32 = 256u;
const PER: u32 = 32u;
const BLOCK: u32 = 8192u;

// Per-dispatch parameters (one record per dispatch in a uniform buffer,
// selected by a dynamic offset).
struct Params {
    // Elements of the array handled by this dispatch.
    n: u32,
    // Blocks of the array (= workgroups doing work).
    nblocks: u32,
    // Sort: the digit is (key >> shift) & mask.
    shift: u32,
    mask: u32,
    // Scan downsweep: 1 when block b adds the scanned block sum upper[b].
    add_upper: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> p: Params;

// Scan bindings.
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> upper: array<u32>;

// Sort bindings.
@group(0) @binding(3) var<storage, read_write> keys_in: array<u32>;
@group(0) @binding(4) var<storage, read_write> vals_in: array<u32>;
@group(0) @binding(5) var<storage, read_write> hist: array<u32>;
@group(0) @binding(6) var<storage, read_write> keys_out: array<u32>;
@group(0) @binding(7) var<storage, read_write> vals_out: array<u32>;

// Workgroup exclusive scan: 16 rows of 16 invocations, each row summed
// serially by one invocation, then the 16 row sums by one invocation. Few
// barriers matter more than parallel depth on CPU (lavapipe) devices.
var<workgroup> sc: array<u32, 256>;
// Exclusive row offsets, then the workgroup total at [16].
var<workgroup> sc_rows: array<u32, 17>;

// Exclusive prefix of `v` over invocations 0..i (wrapping); the total is in
// sc_rows[16] until the next call. Must be called in uniform control flow.
fn wg_exclusive_scan(i: u32, v: u32) -> u32 {
    sc[i] = v;
    workgroupBarrier();
    if i < 16u {
        var acc = 0u;
        for (var k = 0u; k < 16u; k++) {
            acc += sc[i * 16u + k];
            sc[i * 16u + k] = acc;
        }
        sc_rows[i] = acc;
    }
    workgroupBarrier();
    if i == 0u {
        var acc = 0u;
        for (var k = 0u; k < 16u; k++) {
            let t = sc_rows[k];
            sc_rows[k] = acc;
            acc += t;
        }
        sc_rows[16] = acc;
    }
    workgroupBarrier();
    let r = sc[i] - v + sc_rows[i / 16u];
    // Callers may call again at once and overwrite sc.
    workgroupBarrier();
    return r;
}

// Sum of this invocation's run of data[0..n] in block b.
fn run_sum(i: u32, b: u32) -> u32 {
    let base = b * BLOCK + i * PER;
    var s = 0u;
    for (var k = 0u; k < PER; k++) {
        let idx = base + k;
        if idx < p.n {
            s += data[idx];
        }
    }
    return s;
}

// Scan, up: upper[b] = sum of block b of data[0..n].
@compute @workgroup_size(256)
fn scan_reduce(
    @builtin(local_invocation_index) i: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let b = wg.y * nwg.x + wg.x;
    if b >= p.nblocks {
        return;
    }
    let s = run_sum(i, b);
    _ = wg_exclusive_scan(i, s);
    if i == 0u {
        upper[b] = sc_rows[16];
    }
}

// Scan, down (in place): each block's exclusive scan, plus upper[b] (the
// scanned block sums) when add_upper; the last block writes the total to
// data[n]. With one block and no upper this is the whole scan.
@compute @workgroup_size(256)
fn scan_down(
    @builtin(local_invocation_index) i: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let b = wg.y * nwg.x + wg.x;
    if b >= p.nblocks {
        return;
    }
    let base = b * BLOCK + i * PER;
    let s = run_sum(i, b);
    var block_off = 0u;
    if p.add_upper != 0u {
        block_off = upper[b];
    }
    var off = wg_exclusive_scan(i, s) + block_off;
    let total = sc_rows[16];
    for (var k = 0u; k < PER; k++) {
        let idx = base + k;
        if idx < p.n {
            let v = data[idx];
            data[idx] = off;
            off += v;
        }
    }
    if i == 0u && b == p.nblocks - 1u {
        data[p.n] = block_off + total;
    }
}

// Radix sort, 4-bit digits. lavapipe turns every memory access with a
// per-invocation address into a loop over the SIMD lanes, while arithmetic
// is cheap: so per-run digit counts and next positions live in registers
// (vec4s, digits selected by comparison), and per-key memory traffic is the
// key and value loads and stores themselves.

const C0123: vec4<u32> = vec4<u32>(0u, 1u, 2u, 3u);

// This invocation's run: per-digit counts, 8 bits each (a run has at most
// PER = 32 < 256 keys): digit d in byte d & 3 of component d >> 2.
fn count_run(i: u32, b: u32) -> vec4<u32> {
    var c = vec4<u32>(0u);
    let base = b * BLOCK + i * PER;
    for (var k = 0u; k < PER; k++) {
        let idx = base + k;
        if idx < p.n {
            let d = (keys_in[idx] >> p.shift) & p.mask;
            c += select(vec4<u32>(0u), vec4<u32>(1u << ((d & 3u) * 8u)), vec4<u32>(d >> 2u) == C0123);
        }
    }
    return c;
}

// Run counts widened to 16-bit lanes (a block has at most BLOCK = 8192 keys
// per digit, so sums never carry across lanes): word j holds digits
// 2j (low) and 2j + 1 (high). Stored as cnt[j * WG + i].
var<workgroup> cnt: array<u32, 2048>;

fn store_pairs(i: u32, c: vec4<u32>) {
    for (var q = 0u; q < 4u; q++) {
        let w = c[q];
        cnt[(2u * q) * WG + i] = (w & 0xffu) | ((w & 0xff00u) << 8u);
        cnt[(2u * q + 1u) * WG + i] = ((w >> 16u) & 0xffu) | ((w >> 8u) & 0xff0000u);
    }
}

// Sort, histogram: hist[d * nblocks + b] = keys of block b with digit d.
@compute @workgroup_size(256)
fn sort_hist(
    @builtin(local_invocation_index) i: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let b = wg.y * nwg.x + wg.x;
    if b >= p.nblocks {
        return;
    }
    store_pairs(i, count_run(i, b));
    workgroupBarrier();
    // Row j's 256 columns in 16 segments of 16, then the segments.
    if i < 128u {
        let j = i / 16u;
        let s = i % 16u;
        var acc = 0u;
        for (var k = 0u; k < 16u; k++) {
            acc += cnt[j * WG + s * 16u + k];
        }
        sc[i] = acc;
    }
    workgroupBarrier();
    if i < 8u {
        var acc = 0u;
        for (var k = 0u; k < 16u; k++) {
            acc += sc[i * 16u + k];
        }
        hist[(2u * i) * p.nblocks + b] = acc & 0xffffu;
        hist[(2u * i + 1u) * p.nblocks + b] = acc >> 16u;
    }
}

// Sort, scatter: with hist scanned (the global start of digit d's keys from
// block b), every key goes to hist[d * nblocks + b] + (keys of digit d in
// earlier runs of the block) + (keys of digit d earlier in its own run):
// equal digits keep their input order, so each pass is stable.
@compute @workgroup_size(256)
fn sort_scatter(
    @builtin(local_invocation_index) i: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let b = wg.y * nwg.x + wg.x;
    if b >= p.nblocks {
        return;
    }
    store_pairs(i, count_run(i, b));
    workgroupBarrier();
    // Flat exclusive scan of cnt (row-major), invocation i owning words
    // [8i, 8i + 8), both lanes at once. Within a row, the flat prefix minus
    // the row's start is the count of that digit in earlier runs.
    var s = 0u;
    for (var k = 0u; k < 8u; k++) {
        s += cnt[i * 8u + k];
    }
    var off = wg_exclusive_scan(i, s);
    for (var k = 0u; k < 8u; k++) {
        let w = cnt[i * 8u + k];
        cnt[i * 8u + k] = off;
        off += w;
    }
    workgroupBarrier();
    // Next output position of each digit (digit 4q + c in next[q][c]).
    var next: array<vec4<u32>, 4>;
    for (var q = 0u; q < 4u; q++) {
        var v: vec4<u32>;
        for (var c = 0u; c < 4u; c++) {
            let d = 4u * q + c;
            let j = d >> 1u;
            let sh = (d & 1u) * 16u;
            let local = ((cnt[j * WG + i] >> sh) & 0xffffu) - ((cnt[j * WG] >> sh) & 0xffffu);
            v[c] = hist[d * p.nblocks + b] + local;
        }
        next[q] = v;
    }
    var n0 = next[0];
    var n1 = next[1];
    var n2 = next[2];
    var n3 = next[3];
    let base = b * BLOCK + i * PER;
    for (var k = 0u; k < PER; k++) {
        let idx = base + k;
        if idx < p.n {
            let key = keys_in[idx];
            let d = vec4<u32>((key >> p.shift) & p.mask);
            let m0 = d == C0123;
            let m1 = d == C0123 + 4u;
            let m2 = d == C0123 + 8u;
            let m3 = d == C0123 + 12u;
            let z = vec4<u32>(0u);
            let e = select(z, n0, m0) + select(z, n1, m1) + select(z, n2, m2) + select(z, n3, m3);
            let pos = e.x + e.y + e.z + e.w;
            let one = vec4<u32>(1u);
            n0 += select(z, one, m0);
            n1 += select(z, one, m1);
            n2 += select(z, one, m2);
            n3 += select(z, one, m3);
            keys_out[pos] = key;
            vals_out[pos] = vals_in[idx];
        }
    }
}
