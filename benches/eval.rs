//! Cost of the per-frame metrics at Replica resolution (1200×680), and of
//! LPIPS per image pair at 320×240 and 1200×680 on 2 threads.
//! `cargo bench --bench eval`

use criterion::{Criterion, criterion_group, criterion_main};
use vcs_slam::Image;
use vcs_slam::eval::{auroc, boundary, image, lpips, semantic};
use vcs_slam::img::LabelMap;

const W: usize = 1200;
const H: usize = 680;

fn texture(seed: u32, c: usize) -> Image {
    texture_sized(seed, W, H, c)
}

fn texture_sized(seed: u32, w: usize, h: usize, c: usize) -> Image {
    let mut img = Image::zeros(w, h, c);
    let mut s = seed;
    for v in img.data.iter_mut() {
        s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
        *v = (s >> 8) as f32 / (1u32 << 24) as f32;
    }
    img
}

/// Blocky label map: 40×40 px cells, ids 1..=30.
fn labels(shift: usize) -> LabelMap {
    let data = (0..W * H)
        .map(|i| {
            let (x, y) = (i % W + shift, i / W);
            ((x / 40 * 7 + y / 40 * 3) % 30 + 1) as u16
        })
        .collect();
    LabelMap::from_vec(W, H, data).unwrap()
}

fn bench(c: &mut Criterion) {
    let (a, b) = (texture(1, 3), texture(2, 3));
    let (gt, pred) = (labels(0), labels(2));
    let u = texture(3, 1);
    let mut g = c.benchmark_group("eval_1200x680");
    g.sample_size(10);
    g.bench_function("psnr", |z| z.iter(|| image::psnr(&a, &b).unwrap()));
    g.bench_function("ssim", |z| z.iter(|| image::ssim(&a, &b).unwrap()));
    g.bench_function("ms_ssim", |z| z.iter(|| image::ms_ssim(&a, &b).unwrap()));
    g.bench_function("confusion", |z| {
        z.iter(|| semantic::Confusion::from_maps(&gt, &pred, None).unwrap())
    });
    g.bench_function("boundary_f1", |z| {
        z.iter(|| boundary::frame_boundary_f1(&gt, &pred, 3.0).unwrap())
    });
    g.bench_function("auroc", |z| {
        z.iter(|| auroc::error_detection_auroc(&gt, &pred, &u).unwrap())
    });
    g.finish();
}

fn bench_lpips(c: &mut Criterion) {
    let net = lpips::Lpips::alex().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut g = c.benchmark_group("lpips_2threads");
    g.sample_size(10);
    for (w, h) in [(320, 240), (W, H)] {
        let (a, b) = (texture_sized(1, w, h, 3), texture_sized(2, w, h, 3));
        g.bench_function(format!("{w}x{h}"), |z| {
            pool.install(|| z.iter(|| net.distance(&a, &b).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench, bench_lpips);
criterion_main!(benches);
