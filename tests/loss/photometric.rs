//! Masked L1 and SSIM: values against an independent f64 reference, the
//! SSIM gradient against central finite differences of that reference,
//! closed forms, and input validation.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vcs_slam::Image;
use vcs_slam::loss::photometric::{Reduction, l1, ssim, ssim_window};

fn random_image(rng: &mut ChaCha8Rng, w: usize, h: usize, c: usize) -> Image {
    let data = (0..w * h * c)
        .map(|_| rng.random_range(0.0..1.0f32))
        .collect();
    Image::from_vec(w, h, c, data).unwrap()
}

/// Direct 11×11 windowed SSIM in f64 with zero padding (no separability).
fn ssim_ref(x: &[f64], y: &[f64], w: usize, h: usize, c: usize) -> f64 {
    let g: Vec<f64> = ssim_window().iter().map(|&v| v as f64).collect();
    let (c1, c2) = (1e-4, 9e-4);
    let n = w * h;
    let mut total = 0.0;
    for ch in 0..c {
        for py in 0..h as isize {
            for px in 0..w as isize {
                let (mut mx, mut my, mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0, 0.0, 0.0);
                for dy in -5..=5isize {
                    for dx in -5..=5isize {
                        let (qx, qy) = (px + dx, py + dy);
                        if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                            continue;
                        }
                        let wt = g[(dx + 5) as usize] * g[(dy + 5) as usize];
                        let i = ch * n + qy as usize * w + qx as usize;
                        mx += wt * x[i];
                        my += wt * y[i];
                        xx += wt * x[i] * x[i];
                        yy += wt * y[i] * y[i];
                        xy += wt * x[i] * y[i];
                    }
                }
                let (sxx, syy, sxy) = (xx - mx * mx, yy - my * my, xy - mx * my);
                total += (2.0 * mx * my + c1) * (2.0 * sxy + c2)
                    / ((mx * mx + my * my + c1) * (sxx + syy + c2));
            }
        }
    }
    total / (n * c) as f64
}

fn to64(img: &Image) -> Vec<f64> {
    img.data.iter().map(|&v| v as f64).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Value and every gradient entry of SSIM against the f64 reference.
    #[test]
    fn ssim_matches_reference_and_finite_differences(
        seed in any::<u64>(), w in 1usize..15, h in 1usize..13, c in 1usize..4,
        same in any::<bool>(),
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let target = random_image(&mut rng, w, h, c);
        // Near-identical pairs probe the region around the optimum.
        let pred = if same {
            let mut p = target.clone();
            p.data.iter_mut().for_each(|v| *v += rng.random_range(-0.05..0.05f32));
            p
        } else {
            random_image(&mut rng, w, h, c)
        };
        let (val, grad) = ssim(&pred, &target).unwrap();
        let (x, y) = (to64(&pred), to64(&target));
        let r = ssim_ref(&x, &y, w, h, c);
        prop_assert!((val - r).abs() < 2e-5, "value {val} vs reference {r}");
        let scale = grad.data.iter().fold(0.0f32, |m, v| m.max(v.abs())) as f64;
        let step = 1e-5;
        for i in 0..x.len() {
            let mut xp = x.clone();
            xp[i] += step;
            let mut xm = x.clone();
            xm[i] -= step;
            let fd = (ssim_ref(&xp, &y, w, h, c) - ssim_ref(&xm, &y, w, h, c)) / (2.0 * step);
            let a = grad.data[i] as f64;
            prop_assert!(
                (a - fd).abs() <= 2e-3 * scale + 1e-6,
                "d/dpred[{i}]: analytic {a} vs fd {fd} (scale {scale})"
            );
        }
    }

    /// L1 sum and mean with a random mask against a direct computation.
    #[test]
    fn l1_matches_direct_sum(seed in any::<u64>(), w in 1usize..9, h in 1usize..9, c in 1usize..4) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (p, t) = (random_image(&mut rng, w, h, c), random_image(&mut rng, w, h, c));
        let mask: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.6)).collect();
        let count = mask.iter().filter(|&&m| m).count();
        let mut sum = 0.0f64;
        for ch in 0..c {
            for (q, &m) in mask.iter().enumerate() {
                if m {
                    sum += (p.data[ch * w * h + q] as f64 - t.data[ch * w * h + q] as f64).abs();
                }
            }
        }
        let (vs, gs) = l1(&p, &t, Some(&mask), Reduction::Sum).unwrap();
        let (vm, gm) = l1(&p, &t, Some(&mask), Reduction::Mean).unwrap();
        prop_assert!((vs - sum).abs() < 1e-9 * sum.max(1.0));
        let mean = if count == 0 { 0.0 } else { sum / (count * c) as f64 };
        prop_assert!((vm - mean).abs() < 1e-12);
        for i in 0..p.data.len() {
            let d = p.data[i] - t.data[i];
            let s = if !mask[i % (w * h)] || d == 0.0 { 0.0 } else { d.signum() };
            prop_assert_eq!(gs.data[i], s);
            let k = if count == 0 { 0.0 } else { (1.0 / (count * c) as f64) as f32 };
            prop_assert_eq!(gm.data[i], s * k);
        }
    }
}

#[test]
fn ssim_of_identical_images_is_one_with_zero_gradient() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let a = random_image(&mut rng, 20, 17, 3);
    let (v, g) = ssim(&a, &a).unwrap();
    assert!((v - 1.0).abs() < 1e-6, "{v}");
    assert!(g.data.iter().all(|x| x.abs() < 1e-6));
}

/// Constant images a, b: with zero padding the window mass inside the
/// image is `W(p) = wx(x)·wy(y)`, so `μx = aW`, `σx² = a²W(1−W)`,
/// `σxy = abW(1−W)`.
#[test]
fn ssim_of_constant_images_has_closed_form() {
    let (w, h, a, b) = (23usize, 14usize, 0.8f64, 0.3f64);
    let g: Vec<f64> = ssim_window().iter().map(|&v| v as f64).collect();
    let mass = |x: usize, n: usize| -> f64 {
        (0..11)
            .filter(|&k| {
                let q = x as isize + k as isize - 5;
                q >= 0 && q < n as isize
            })
            .map(|k| g[k])
            .sum()
    };
    let (c1, c2) = (1e-4, 9e-4);
    let mut expect = 0.0;
    for y in 0..h {
        for x in 0..w {
            let m = mass(x, w) * mass(y, h);
            let v = m * (1.0 - m);
            expect += (2.0 * a * b * m * m + c1) * (2.0 * a * b * v + c2)
                / ((a * a + b * b) * m * m + c1)
                / ((a * a + b * b) * v + c2);
        }
    }
    expect /= (w * h) as f64;
    let (pa, pb) = (
        Image::filled(w, h, 1, a as f32),
        Image::filled(w, h, 1, b as f32),
    );
    let (v, _) = ssim(&pa, &pb).unwrap();
    // f32 moments: σ² = E[x²] − μ² cancels to ~1e-7 against C2 = 9e-4.
    assert!((v - expect).abs() < 5e-5, "{v} vs {expect}");
    // Interior pixels (W = 1) alone would give (2ab + C1)/(a² + b² + C1).
    let interior = (2.0 * a * b + c1) / (a * a + b * b + c1);
    assert!((v - interior).abs() > 1e-3, "zero padding must matter");
}

#[test]
fn l1_empty_mask_is_zero() {
    let a = Image::filled(4, 3, 2, 1.0);
    let b = Image::zeros(4, 3, 2);
    let mask = vec![false; 12];
    let (v, g) = l1(&a, &b, Some(&mask), Reduction::Mean).unwrap();
    assert_eq!(v, 0.0);
    assert!(g.data.iter().all(|&x| x == 0.0));
    let (v, g) = l1(&a, &b, None, Reduction::Mean).unwrap();
    assert_eq!(v, 1.0);
    assert!(g.data.iter().all(|&x| x == 1.0 / 24.0));
}

#[test]
fn bad_inputs_are_rejected_with_a_name() {
    let a = Image::zeros(4, 3, 1);
    let mut nan = a.clone();
    nan.data[5] = f32::NAN;
    let mut inf = a.clone();
    inf.data[0] = f32::INFINITY;
    let e = ssim(&nan, &a).unwrap_err().to_string();
    assert!(e.contains("predicted image") && e.contains("(1, 1)"), "{e}");
    let e = ssim(&a, &inf).unwrap_err().to_string();
    assert!(e.contains("target image"), "{e}");
    let e = l1(&a, &nan, None, Reduction::Sum).unwrap_err().to_string();
    assert!(e.contains("target image"), "{e}");
    let e = l1(&a, &Image::zeros(3, 3, 1), None, Reduction::Sum)
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 4x3x1"), "{e}");
    let e = l1(&a, &a, Some(&[true; 5]), Reduction::Sum)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mask"), "{e}");
    assert!(ssim(&Image::zeros(0, 0, 1), &Image::zeros(0, 0, 1)).is_err());
}

/// Same bits for 1 and 3 worker threads.
#[test]
fn ssim_is_deterministic_across_thread_counts() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (a, b) = (
        random_image(&mut rng, 64, 48, 3),
        random_image(&mut rng, 64, 48, 3),
    );
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
            .install(|| ssim(&a, &b).unwrap())
    };
    let (r1, r3) = (run(1), run(3));
    assert_eq!(r1.0.to_bits(), r3.0.to_bits());
    assert_eq!(r1.1, r3.1);
}
