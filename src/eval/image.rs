//! Image metrics in f64: PSNR (plain and SplaTAM's masked compat form), SSIM
//! (the 3DGS form), MS-SSIM (the pytorch_msssim form SplaTAM reports as
//! "SSIM") and depth L1.
//!
//! Colour images are planar RGB in [0, 1]; depth images are 1 channel in
//! metres with 0 = no measurement. Every reduction runs in a fixed order
//! (per-row partial sums, then a sequential sum), so results do not depend on
//! the rayon thread count.

use crate::img::Image;
use crate::{Error, Result};
use rayon::prelude::*;

/// SSIM window size (pixels) and Gaussian σ (pixels).
pub const SSIM_WINDOW: usize = 11;
pub const SSIM_SIGMA: f64 = 1.5;
/// SSIM stabilisers for data range 1: C1 = 0.01², C2 = 0.03².
pub const SSIM_C1: f64 = 0.01 * 0.01;
pub const SSIM_C2: f64 = 0.03 * 0.03;
/// MS-SSIM scale weights, finest scale first.
pub const MS_SSIM_WEIGHTS: [f64; 5] = [0.0448, 0.2856, 0.3001, 0.2363, 0.1333];
/// Smallest image side MS-SSIM accepts: the coarsest scale (side / 16,
/// rounded down) must still hold one 11×11 window.
pub const MS_SSIM_MIN_SIDE: usize = SSIM_WINDOW << 4;

pub(crate) fn check_pair(what: &str, a: &Image, b: &Image) -> Result<()> {
    if !a.same_shape(b) {
        return Err(Error::invalid(
            what,
            format!(
                "size mismatch: {}x{}x{} vs {}x{}x{}",
                a.width, a.height, a.channels, b.width, b.height, b.channels
            ),
        ));
    }
    if a.plane_len() == 0 || a.channels == 0 {
        return Err(Error::invalid(what, "empty image"));
    }
    a.check_finite(what)?;
    b.check_finite(what)
}

/// `20·log10(1/sqrt(mse))` = `−10·log10(mse)`; +∞ for `mse = 0`.
pub fn psnr_from_mse(mse: f64) -> f64 {
    -10.0 * mse.log10()
}

/// Plain PSNR (dB) over all pixels and channels of images in [0, 1];
/// +∞ for identical images.
pub fn psnr(rendered: &Image, reference: &Image) -> Result<f64> {
    check_pair("PSNR input", rendered, reference)?;
    let se = ordered_sum(rendered.data.len(), |i| {
        let d = rendered.data[i] as f64 - reference.data[i] as f64;
        d * d
    });
    Ok(psnr_from_mse(se / rendered.data.len() as f64))
}

/// SplaTAM's PSNR (compat): both images are multiplied by the valid-depth
/// mask (`sensor_depth > 0`), the MSE is taken per channel over ALL pixels
/// (masked pixels count as zero error) and the per-channel PSNRs are averaged.
pub fn psnr_splatam_compat(
    rendered: &Image,
    reference: &Image,
    sensor_depth: &Image,
) -> Result<f64> {
    check_pair("PSNR input", rendered, reference)?;
    sensor_depth.check_shape("sensor depth", rendered.width, rendered.height, 1)?;
    sensor_depth.check_finite("sensor depth")?;
    let n = rendered.plane_len();
    let mask = sensor_depth.plane(0);
    let mut total = 0.0;
    for c in 0..rendered.channels {
        let (a, b) = (rendered.plane(c), reference.plane(c));
        let se = ordered_sum(n, |i| {
            if mask[i] > 0.0 {
                let d = a[i] as f64 - b[i] as f64;
                d * d
            } else {
                0.0
            }
        });
        total += psnr_from_mse(se / n as f64);
    }
    Ok(total / rendered.channels as f64)
}

/// Depth L1 over valid sensor pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthL1 {
    /// Mean `|D − D_obs|` in cm; NaN when there is no valid pixel.
    pub cm: f64,
    /// Pixels with `D_obs > 0`.
    pub valid_pixels: usize,
}

/// Mean `|rendered − sensor|` (cm) over pixels with `sensor > 0`.
/// Errors on size mismatch or non-finite values in either image.
pub fn depth_l1(rendered: &Image, sensor: &Image) -> Result<DepthL1> {
    sensor.check_shape("sensor depth", rendered.width, rendered.height, 1)?;
    rendered.check_shape("rendered depth", sensor.width, sensor.height, 1)?;
    rendered.check_finite("rendered depth")?;
    sensor.check_finite("sensor depth")?;
    let (r, s) = (rendered.plane(0), sensor.plane(0));
    let valid = s.iter().filter(|&&v| v > 0.0).count();
    let sum = ordered_sum(r.len(), |i| {
        if s[i] > 0.0 {
            (r[i] as f64 - s[i] as f64).abs()
        } else {
            0.0
        }
    });
    Ok(DepthL1 {
        cm: 100.0 * sum / valid as f64,
        valid_pixels: valid,
    })
}

/// Normalised 1-D Gaussian of [`SSIM_WINDOW`] taps, σ = [`SSIM_SIGMA`].
pub fn gaussian_kernel() -> [f64; SSIM_WINDOW] {
    let mut k = [0.0; SSIM_WINDOW];
    let c = (SSIM_WINDOW / 2) as f64;
    for (i, v) in k.iter_mut().enumerate() {
        let d = i as f64 - c;
        *v = (-d * d / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp();
    }
    let s: f64 = k.iter().sum();
    k.map(|v| v / s)
}

/// Window placement: `Same` = output the input size, zero padding (3DGS);
/// `Valid` = only full windows, no padding (pytorch_msssim).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Same,
    Valid,
}

/// Separable Gaussian filter of a `w × h` plane. Returns (values, out_w, out_h).
fn filter(p: &[f64], w: usize, h: usize, mode: Mode) -> (Vec<f64>, usize, usize) {
    let k = gaussian_kernel();
    let r = SSIM_WINDOW / 2;
    let (ow, oh) = match mode {
        Mode::Same => (w, h),
        Mode::Valid => (w + 1 - SSIM_WINDOW, h + 1 - SSIM_WINDOW),
    };
    // Output index o covers input o - r .. o + r (Same) or o .. o + 2r (Valid).
    let off = |o: usize, t: usize| -> Option<usize> {
        match mode {
            Mode::Same => (o + t).checked_sub(r),
            Mode::Valid => Some(o + t),
        }
    };
    // Horizontal pass on a zero-padded copy of each row, so the inner loop is
    // a branch-free 11-tap dot product.
    let pad = if mode == Mode::Same { r } else { 0 };
    let mut tmp = vec![0.0; ow * h];
    tmp.par_chunks_mut(ow.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            let mut src = vec![0.0; w + 2 * pad];
            src[pad..pad + w].copy_from_slice(&p[y * w..(y + 1) * w]);
            for (x, o) in row.iter_mut().enumerate() {
                let win = &src[x..x + SSIM_WINDOW];
                *o = k.iter().zip(win).map(|(a, b)| a * b).sum();
            }
        });
    let mut out = vec![0.0; ow * oh];
    out.par_chunks_mut(ow.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (t, kt) in k.iter().enumerate() {
                if let Some(yy) = off(y, t).filter(|&i| i < h) {
                    let src = &tmp[yy * ow..(yy + 1) * ow];
                    for (o, s) in row.iter_mut().zip(src) {
                        *o += kt * s;
                    }
                }
            }
        });
    (out, ow, oh)
}

/// Means of the SSIM map and of the contrast-structure map of one plane pair.
fn ssim_plane(a: &[f64], b: &[f64], w: usize, h: usize, mode: Mode) -> (f64, f64) {
    let prod = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f64> {
        a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect()
    };
    let (mu1, ow, oh) = filter(a, w, h, mode);
    let (mu2, _, _) = filter(b, w, h, mode);
    let (e11, _, _) = filter(&prod(&|x, _| x * x), w, h, mode);
    let (e22, _, _) = filter(&prod(&|_, y| y * y), w, h, mode);
    let (e12, _, _) = filter(&prod(&|x, y| x * y), w, h, mode);
    let n = ow * oh;
    let map = |i: usize| -> (f64, f64) {
        let (m1, m2) = (mu1[i], mu2[i]);
        let s11 = e11[i] - m1 * m1;
        let s22 = e22[i] - m2 * m2;
        let s12 = e12[i] - m1 * m2;
        let cs = (2.0 * s12 + SSIM_C2) / (s11 + s22 + SSIM_C2);
        let l = (2.0 * m1 * m2 + SSIM_C1) / (m1 * m1 + m2 * m2 + SSIM_C1);
        (l * cs, cs)
    };
    let rows: Vec<(f64, f64)> = (0..oh)
        .into_par_iter()
        .map(|y| {
            (0..ow).fold((0.0, 0.0), |(s, c), x| {
                let (v, cs) = map(y * ow + x);
                (s + v, c + cs)
            })
        })
        .collect();
    let (s, c) = rows.iter().fold((0.0, 0.0), |(s, c), r| (s + r.0, c + r.1));
    (s / n as f64, c / n as f64)
}

fn planes_f64(img: &Image) -> Vec<Vec<f64>> {
    (0..img.channels)
        .map(|c| img.plane(c).iter().map(|&v| v as f64).collect())
        .collect()
}

/// SSIM, 3DGS form: 11×11 Gaussian window (σ 1.5), zero padding so the map
/// has the image size, C1 = 0.01², C2 = 0.03², mean over all pixels and channels.
pub fn ssim(rendered: &Image, reference: &Image) -> Result<f64> {
    check_pair("SSIM input", rendered, reference)?;
    let (pa, pb) = (planes_f64(rendered), planes_f64(reference));
    let (w, h) = (rendered.width, rendered.height);
    let s: f64 = pa
        .iter()
        .zip(&pb)
        .map(|(a, b)| ssim_plane(a, b, w, h, Mode::Same).0)
        .sum();
    Ok(s / rendered.channels as f64)
}

/// SSIM over full windows only (no padding; the map is (W−10)×(H−10)), same
/// window and constants as [`ssim`]. Equals scikit-image's
/// `structural_similarity(gaussian_weights=True, sigma=1.5,
/// use_sample_covariance=False, data_range=1)`; an independent cross-check
/// and the single-scale term of [`ms_ssim`]. Errors when a side is < 11 px.
pub fn ssim_valid(rendered: &Image, reference: &Image) -> Result<f64> {
    check_pair("SSIM input", rendered, reference)?;
    let (w, h) = (rendered.width, rendered.height);
    if w.min(h) < SSIM_WINDOW {
        return Err(Error::invalid(
            "SSIM input",
            format!("image is {w}x{h}; an unpadded window needs both sides ≥ {SSIM_WINDOW}"),
        ));
    }
    let (pa, pb) = (planes_f64(rendered), planes_f64(reference));
    let s: f64 = pa
        .iter()
        .zip(&pb)
        .map(|(a, b)| ssim_plane(a, b, w, h, Mode::Valid).0)
        .sum();
    Ok(s / rendered.channels as f64)
}

/// 2×2 average pooling; an odd last row / column is dropped.
fn pool2(p: &[f64], w: usize, h: usize) -> (Vec<f64>, usize, usize) {
    let (ow, oh) = (w / 2, h / 2);
    let mut out = vec![0.0; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            let i = 2 * y * w + 2 * x;
            out[y * ow + x] = 0.25 * (p[i] + p[i + 1] + p[i + w] + p[i + w + 1]);
        }
    }
    (out, ow, oh)
}

/// MS-SSIM as SplaTAM reports it (pytorch_msssim, data range 1): per channel,
/// 5 scales with weights [`MS_SSIM_WEIGHTS`], 11×11 Gaussian window without
/// padding, 2×2 average pooling between scales, `Π relu(cs_i)^w_i` over the
/// four finer scales times `relu(ssim_5)^w_5`, mean over channels.
/// Pooling drops an odd last row/column (pytorch_msssim zero-pads instead;
/// the two agree whenever every pooled side is even, e.g. 1200×680).
/// Errors when the smaller side is below [`MS_SSIM_MIN_SIDE`] (176 px).
pub fn ms_ssim(rendered: &Image, reference: &Image) -> Result<f64> {
    check_pair("MS-SSIM input", rendered, reference)?;
    let side = rendered.width.min(rendered.height);
    if side < MS_SSIM_MIN_SIDE {
        return Err(Error::invalid(
            "MS-SSIM input",
            format!(
                "image is {}x{}; 5 scales of an {SSIM_WINDOW}-px window need both sides ≥ {MS_SSIM_MIN_SIDE}",
                rendered.width, rendered.height
            ),
        ));
    }
    let (pa, pb) = (planes_f64(rendered), planes_f64(reference));
    let mut total = 0.0;
    for (mut a, mut b) in pa.into_iter().zip(pb) {
        let (mut w, mut h) = (rendered.width, rendered.height);
        let mut v = 1.0;
        for (level, wt) in MS_SSIM_WEIGHTS.iter().enumerate() {
            let (s, cs) = ssim_plane(&a, &b, w, h, Mode::Valid);
            if level + 1 < MS_SSIM_WEIGHTS.len() {
                v *= cs.max(0.0).powf(*wt);
                let (na, nw, nh) = pool2(&a, w, h);
                a = na;
                b = pool2(&b, w, h).0;
                (w, h) = (nw, nh);
            } else {
                v *= s.max(0.0).powf(*wt);
            }
        }
        total += v;
    }
    Ok(total / rendered.channels as f64)
}

/// Sum of `f(0) + … + f(n−1)` in index order, parallel over fixed 4096-item
/// chunks whose partial sums are combined sequentially (thread-count independent).
pub(crate) fn ordered_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    const CHUNK: usize = 4096;
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum())
        .collect();
    parts.iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_normalised_and_symmetric() {
        let k = gaussian_kernel();
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        for i in 0..SSIM_WINDOW {
            assert_eq!(k[i], k[SSIM_WINDOW - 1 - i]);
        }
    }

    #[test]
    fn valid_filter_of_constant_is_constant() {
        let p = vec![0.25; 20 * 15];
        let (o, w, h) = filter(&p, 20, 15, Mode::Valid);
        assert_eq!((w, h), (10, 5));
        assert!(o.iter().all(|v| (v - 0.25).abs() < 1e-15));
    }
}
