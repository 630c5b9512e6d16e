//! PSNR / SSIM / MS-SSIM / depth L1 against closed forms.

use vcs_slam::Image;
use vcs_slam::eval::image::{
    MS_SSIM_MIN_SIDE, MS_SSIM_WEIGHTS, depth_l1, ms_ssim, psnr, psnr_splatam_compat, ssim,
    ssim_valid,
};

const C1: f64 = 1e-4;
const C2: f64 = 9e-4;

/// Deterministic pseudo-random texture in [0.2, 0.8].
fn texture(w: usize, h: usize, c: usize) -> Image {
    let mut img = Image::zeros(w, h, c);
    let mut s: u32 = 12345;
    for v in img.data.iter_mut() {
        s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
        *v = 0.2 + 0.6 * ((s >> 8) as f32 / (1u32 << 24) as f32);
    }
    img
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn psnr_closed_forms() {
    let a = Image::filled(8, 6, 3, 0.5);
    let b = Image::filled(8, 6, 3, 0.6);
    // MSE = 0.01 -> 20 dB (f32 0.6 − 0.5 is not exactly 0.1: tolerance).
    assert!(close(psnr(&a, &b).unwrap(), 20.0, 1e-5));
    assert_eq!(psnr(&a, &a).unwrap(), f64::INFINITY);
    // A known shift of a texture: MSE = δ² = 0.0025 -> 26.0206 dB.
    let t = texture(16, 9, 3);
    let mut s = t.clone();
    s.data.iter_mut().for_each(|v| *v += 0.05);
    let expect = -10.0 * 0.0025f64.log10();
    assert!(close(psnr(&s, &t).unwrap(), expect, 1e-4));
}

#[test]
fn psnr_compat_masks_and_averages_channels() {
    // Channel deltas 0.1, 0.2, 0.05; half the pixels have sensor depth.
    let (w, h) = (4, 2);
    let a = Image::filled(w, h, 3, 0.25);
    let mut b = a.clone();
    for (c, d) in [0.1f32, 0.2, 0.05].iter().enumerate() {
        b.plane_mut(c).iter_mut().for_each(|v| *v += d);
    }
    let mut depth = Image::zeros(w, h, 1);
    depth.plane_mut(0)[..4].fill(1.5);
    let expect = [0.1f64, 0.2, 0.05]
        .iter()
        .map(|d| -10.0 * (0.5 * d * d).log10())
        .sum::<f64>()
        / 3.0;
    assert!(close(
        psnr_splatam_compat(&b, &a, &depth).unwrap(),
        expect,
        1e-4
    ));
    let bad = Image::zeros(3, 2, 1);
    assert!(psnr_splatam_compat(&b, &a, &bad).is_err());
}

#[test]
fn ssim_identical_is_one() {
    let t = texture(40, 30, 3);
    assert!(close(ssim(&t, &t).unwrap(), 1.0, 1e-12));
    assert!(close(
        ms_ssim(&texture(180, 190, 1), &texture(180, 190, 1)).unwrap(),
        1.0,
        1e-12
    ));
}

/// Window mass inside the image at 1-D position `x` of `n`, zero padding.
fn mass(g: &[f64; 11], x: usize, n: usize) -> f64 {
    (0..11)
        .filter(|&t| (x + t) >= 5 && x + t - 5 < n)
        .map(|t| g[t])
        .sum()
}

#[test]
fn ssim_constant_images_closed_form() {
    // Constant a vs b. With zero padding a pixel sees window mass m = mx·my:
    // μ = a m, σ² = a² m(1 − m), σ12 = a b m(1 − m), so
    // SSIM = (2ab m² + C1)(2ab m(1−m) + C2) / (((a²+b²) m² + C1)((a²+b²) m(1−m) + C2)).
    let (w, h) = (30, 20);
    let (a, b) = (0.25f64, 0.75f64);
    let mut g = [0.0f64; 11];
    for (i, v) in g.iter_mut().enumerate() {
        let d = i as f64 - 5.0;
        *v = (-d * d / 4.5).exp();
    }
    let s: f64 = g.iter().sum();
    g.iter_mut().for_each(|v| *v /= s);
    let mut total = 0.0;
    for y in 0..h {
        for x in 0..w {
            let m = mass(&g, x, w) * mass(&g, y, h);
            let v = m * (1.0 - m);
            total += (2.0 * a * b * m * m + C1) * (2.0 * a * b * v + C2)
                / (((a * a + b * b) * m * m + C1) * ((a * a + b * b) * v + C2));
        }
    }
    let expect = total / (w * h) as f64;
    let ia = Image::filled(w, h, 2, a as f32);
    let ib = Image::filled(w, h, 2, b as f32);
    assert!(close(ssim(&ia, &ib).unwrap(), expect, 1e-9));
    // Far from the border (m = 1) the value is (2ab + C1)/(a² + b² + C1); the
    // border pixels make the mean differ from it.
    let interior = (2.0 * a * b + C1) / (a * a + b * b + C1);
    assert!((expect - interior).abs() > 1e-3);
}

#[test]
fn ms_ssim_constant_images_closed_form() {
    // Valid windows only: σ = 0 everywhere, cs = 1 at every scale, and the
    // coarsest scale gives l = (2ab + C1)/(a² + b² + C1): MS-SSIM = l^w5.
    let (a, b) = (0.25f64, 0.5f64);
    let n = MS_SSIM_MIN_SIDE;
    let ia = Image::filled(n + 7, n, 3, a as f32);
    let ib = Image::filled(n + 7, n, 3, b as f32);
    let l = (2.0 * a * b + C1) / (a * a + b * b + C1);
    assert!(close(
        ms_ssim(&ia, &ib).unwrap(),
        l.powf(MS_SSIM_WEIGHTS[4]),
        1e-12
    ));
}

#[test]
fn ms_ssim_too_small_is_an_error() {
    let n = MS_SSIM_MIN_SIDE;
    assert_eq!(n, 176);
    let a = Image::filled(300, n - 1, 1, 0.5);
    let e = ms_ssim(&a, &a).unwrap_err().to_string();
    assert!(e.contains("176"), "{e}");
}

#[test]
fn depth_l1_hand_case() {
    let sensor = Image::from_vec(4, 1, 1, vec![0.0, 1.0, 2.0, 3.0]).unwrap();
    let rendered = Image::from_vec(4, 1, 1, vec![5.0, 1.1, 1.8, 3.0]).unwrap();
    // Valid: 3 pixels, errors 0.1, 0.2, 0 m -> mean 0.1 m = 10 cm.
    let d = depth_l1(&rendered, &sensor).unwrap();
    assert_eq!(d.valid_pixels, 3);
    assert!(close(d.cm, 10.0, 1e-5), "{d:?}");
    assert!(
        depth_l1(&rendered, &Image::zeros(4, 1, 1))
            .unwrap()
            .cm
            .is_nan()
    );
    let nan = Image::from_vec(4, 1, 1, vec![f32::NAN, 1.0, 2.0, 3.0]).unwrap();
    assert!(depth_l1(&nan, &sensor).is_err());
}

#[test]
fn mismatched_or_non_finite_images_are_errors() {
    let a = Image::filled(8, 6, 3, 0.5);
    assert!(psnr(&a, &Image::filled(8, 5, 3, 0.5)).is_err());
    assert!(ssim(&a, &Image::filled(8, 6, 1, 0.5)).is_err());
    let mut n = a.clone();
    n.data[7] = f32::INFINITY;
    assert!(ssim(&a, &n).unwrap_err().to_string().contains("non-finite"));
}

#[test]
fn same_bits_for_any_thread_count() {
    let t = texture(200, 180, 3);
    let mut u = t.clone();
    u.data
        .iter_mut()
        .enumerate()
        .for_each(|(i, v)| *v += 0.01 * ((i % 7) as f32));
    let run = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| {
                (
                    ssim(&t, &u).unwrap(),
                    ms_ssim(&t, &u).unwrap(),
                    psnr(&t, &u).unwrap(),
                )
            })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.0.to_bits(), b.0.to_bits());
    assert_eq!(a.1.to_bits(), b.1.to_bits());
    assert_eq!(a.2.to_bits(), b.2.to_bits());
}

/// Reference values for a fixed 200×180 RGB pair (values k/255 in f32):
/// scikit-image 0.26 `structural_similarity(gaussian_weights=True, sigma=1.5,
/// use_sample_covariance=False, data_range=1, channel_axis=2)` for the
/// unpadded form, and scipy.ndimage `correlate1d` (zero padding / valid
/// cropping, 2×2 mean pooling) for the 3DGS SSIM and MS-SSIM.
#[test]
fn matches_scikit_image_and_scipy_references() {
    let (w, h) = (200usize, 180usize);
    let mut a = Image::zeros(w, h, 3);
    let mut b = Image::zeros(w, h, 3);
    for c in 0..3 {
        for y in 0..h {
            for x in 0..w {
                let ka = (x * x + 3 * y + 7 * c) % 251;
                let kb = (x * x + 3 * y + 7 * c + (x * y * c + x) % 5) % 251;
                a.set(c, x, y, ka as f32 / 255.0);
                b.set(c, x, y, kb as f32 / 255.0);
            }
        }
    }
    assert!(close(
        ssim_valid(&a, &b).unwrap(),
        0.9599511864800698,
        1e-12
    ));
    assert!(close(ssim(&a, &b).unwrap(), 0.9609306294741495, 1e-12));
    assert!(close(ms_ssim(&a, &b).unwrap(), 0.9807922773941846, 1e-12));
    assert!(ssim_valid(&Image::zeros(10, 30, 1), &Image::zeros(10, 30, 1)).is_err());
}
