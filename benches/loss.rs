//! The full mapping loss and its image gradients (docs/CONVENTIONS.md §4):
//! `mean|D_obs − D| + 0.8·mean|I − I_obs| + 0.2·(1 − SSIM) + L_sem` with
//! every VCS module on, at 320×240 and 640×480, C = 16, 27 (the SLAM loop's) and 101.
//! Run: `cargo bench --bench loss`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;
use vcs_slam::Image;
use vcs_slam::img::LabelMap;
use vcs_slam::loss::photometric::{Reduction, SsimScratch, l1_into, ssim_with};
use vcs_slam::loss::semantic::{
    SemanticConfig, SemanticInputs, SemanticScratch, semantic_loss_with,
};

struct Frame {
    colour: Image,
    colour_obs: Image,
    depth: Image,
    depth2: Image,
    depth_obs: Image,
    valid: Vec<bool>,
    logits: Image,
    labels: LabelMap,
}

fn frame(w: usize, h: usize, c: usize) -> Frame {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let n = w * h;
    let mut v = |lo: f32, hi: f32, k: usize| -> Vec<f32> {
        (0..k).map(|_| rng.random_range(lo..hi)).collect()
    };
    let colour = Image::from_vec(w, h, 3, v(0.0, 1.0, 3 * n)).unwrap();
    let colour_obs = Image::from_vec(w, h, 3, v(0.0, 1.0, 3 * n)).unwrap();
    let depth = Image::from_vec(w, h, 1, v(0.5, 4.0, n)).unwrap();
    let var = v(0.0, 0.01, n);
    let depth2 = Image::from_vec(
        w,
        h,
        1,
        depth
            .data
            .iter()
            .zip(&var)
            .map(|(d, e)| d * d + e)
            .collect(),
    )
    .unwrap();
    let noise = v(-0.1, 0.1, n);
    let depth_obs = Image::from_vec(
        w,
        h,
        1,
        depth.data.iter().zip(&noise).map(|(d, e)| d + e).collect(),
    )
    .unwrap();
    let valid = depth_obs.data.iter().map(|&d| d > 0.0).collect();
    let logits = Image::from_vec(w, h, c, v(-3.0, 3.0, c * n)).unwrap();
    let labels = LabelMap::from_vec(w, h, (0..n).map(|p| (p % c) as u16).collect()).unwrap();
    Frame {
        colour,
        colour_obs,
        depth,
        depth2,
        depth_obs,
        valid,
        logits,
        labels,
    }
}

/// Buffers kept across iterations, as the mapper keeps them.
#[derive(Default)]
struct Scratch {
    gd: Image,
    gc: Image,
    gs: Image,
    ssim: SsimScratch,
    sem: SemanticScratch,
}

/// Value of the mapping loss (λ_D = 1, λ_C = 1 here: the weights do not
/// change the cost) with all gradient images computed.
fn mapping_loss(f: &Frame, cfg: &SemanticConfig, sc: &mut Scratch) -> f64 {
    let ld = l1_into(
        &f.depth,
        &f.depth_obs,
        Some(&f.valid),
        Reduction::Mean,
        &mut sc.gd,
    )
    .unwrap();
    let lc = l1_into(&f.colour, &f.colour_obs, None, Reduction::Mean, &mut sc.gc).unwrap();
    let s = ssim_with(&f.colour, &f.colour_obs, &mut sc.ssim, &mut sc.gs).unwrap();
    let sem = semantic_loss_with(
        &SemanticInputs {
            logits: &f.logits,
            depth: &f.depth,
            depth2: &f.depth2,
            sensor_depth: &f.depth_obs,
            labels: &f.labels,
        },
        cfg,
        false,
        1.0,
        &mut sc.sem,
    )
    .unwrap();
    black_box((&sc.gd, &sc.gc, &sc.gs, &sem.grad_logits));
    sc.sem.reclaim(sem.grad_logits);
    ld + 0.8 * lc + 0.2 * (1.0 - s) + sem.value
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("mapping_loss");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    let cfg = SemanticConfig::default();
    let mut sc = Scratch::default();
    for (w, h) in [(320, 240), (640, 480)] {
        for classes in [16, 27, 101] {
            let f = frame(w, h, classes);
            g.bench_with_input(
                BenchmarkId::from_parameter(format!("{w}x{h}_C{classes}")),
                &f,
                |b, f| b.iter(|| mapping_loss(f, &cfg, &mut sc)),
            );
        }
        let f = frame(w, h, 1);
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{w}x{h}_ssim_only")),
            &f,
            |b, f| {
                b.iter(|| ssim_with(&f.colour, &f.colour_obs, &mut sc.ssim, &mut sc.gs).unwrap())
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
