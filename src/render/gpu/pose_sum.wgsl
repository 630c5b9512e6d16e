// One level of the pose-gradient sum: entry j of `dst` is the compensated
// (Neumaier) sum of entries 256 j .. 256 j + 255 of `src`, taken in order.
// An entry is six (value, correction) pairs. Levels run until one entry is
// left; the host adds its pairs in f64. A fixed tree in a fixed order, so
// the bits never depend on scheduling, and the compensation keeps the
// f64-like accuracy of the CPU's sum where the contributions cancel.

struct Level {
    n: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> L: Level;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64, 1, 1)
fn pose_sum(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = gid.x;
    let a = 256u * j;
    if a >= L.n {
        return;
    }
    let b = min(a + 256u, L.n);
    for (var k = 0u; k < 6u; k++) {
        var s = 0.0;
        var c = 0.0;
        for (var e = a; e < b; e++) {
            let x = src[12u * e + 2u * k];
            let t = s + x;
            if abs(s) >= abs(x) {
                c += (s - t) + x;
            } else {
                c += (x - t) + s;
            }
            s = t;
            c += src[12u * e + 2u * k + 1u];
        }
        dst[12u * j + 2u * k] = s;
        dst[12u * j + 2u * k + 1u] = c;
    }
}
