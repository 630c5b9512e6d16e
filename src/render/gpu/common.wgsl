// Shared by both kernels (prepended to each): the packed splat record of
// src/render/layout.rs and the α arithmetic of src/render/window.rs.

const TILE: u32 = 16u;
const R_STRIDE: u32 = 14u;
const ALPHA_MAX: f32 = 0.99;
const ALPHA_MIN: f32 = 1.0 / 255.0;
const T_MIN: f32 = 1e-4;

// Records are read as u32 words (the pixel box and feature row are integer
// bits; a float load could flush those denormal patterns).
@group(0) @binding(1) var<storage, read> records: array<u32>;
@group(0) @binding(2) var<storage, read> feats: array<f32>;
// First instance slot of each tile (ntiles + 1), and the depth rank (record)
// of each instance slot: the device binning's output (prep.wgsl).
@group(0) @binding(3) var<storage, read> tiles: array<u32>;
@group(0) @binding(8) var<storage, read> inst: array<u32>;

fn rf(r: u32, j: u32) -> f32 {
    return bitcast<f32>(records[r + j]);
}

// exp(−s) for s ≥ 0 as window.rs computes it: s clamped to [0, 30], the
// integer part by round-to-nearest-even, Cody–Waite reduction with the same
// ln 2 split, the same degree-6 polynomial (Estrin), times 2ⁿ from bits.
fn exp_neg(s: f32) -> f32 {
    let x = -max(min(s, 30.0), 0.0);
    let n = round(x * 1.442695);
    let r = (x - n * 0.69314575) - n * 1.4286068e-6;
    let r2 = r * r;
    let r4 = r2 * r2;
    let lo = (1.0 + r) + r2 * (0.5 + r * (1.0 / 6.0));
    let hi = (1.0 / 24.0 + r * (1.0 / 120.0)) + r2 * (1.0 / 720.0);
    let p = lo + r4 * hi;
    return bitcast<f32>(u32(i32(n) + 127) << 23u) * p;
}

// One splat at one pixel.
struct Hit {
    // α (0 where the pixel is skipped), exp(−σ), offsets from the centre.
    alpha: f32,
    e: f32,
    dx: f32,
    dy: f32,
}

// The forward's per-pixel test for the splat whose record starts at word
// `r`, at pixel (x, y): inside its pixel box (rows and columns), σ ≥ 0 and
// α = min(0.99, o e^{−σ}) ≥ 1/255; otherwise α = 0.
fn splat_at(r: u32, x: u32, y: u32) -> Hit {
    var h: Hit;
    let u = f32(x);
    let v = f32(y);
    h.dx = u - rf(r, 0u);
    h.dy = v - rf(r, 1u);
    let qa = rf(r, 2u);
    let qb = rf(r, 3u);
    let qc = rf(r, 4u);
    let o = rf(r, 5u);
    let quad = (qa * h.dx) * h.dx + (qc * h.dy) * h.dy;
    let sg = 0.5 * quad + (qb * h.dx) * h.dy;
    h.e = exp_neg(sg);
    let a = min(o * h.e, ALPHA_MAX);
    let in_box = x >= records[r + 6u] && x <= records[r + 7u] && y >= records[r + 8u]
        && y <= records[r + 9u];
    h.alpha = select(0.0, a, in_box && sg >= 0.0 && a >= ALPHA_MIN);
    return h;
}
