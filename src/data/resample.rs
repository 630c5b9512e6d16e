//! Image resampling for the loaders, with the pixel-centre convention of
//! docs/CONVENTIONS.md §1: destination pixel `u` samples source coordinate
//! `(u + 0.5) * src / dst - 0.5`, which is what [`crate::Intrinsics::resized`]
//! assumes. Depth and class ids are only ever resampled nearest (an
//! interpolated depth at an edge is a surface that does not exist, an
//! interpolated id is a different class).

use crate::img::{Image, LabelMap};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Colour resampling filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResizeFilter {
    /// Bilinear interpolation at the mapped pixel centre (edges clamped).
    Bilinear,
    /// Box filter: each destination pixel averages the source area it covers
    /// (exact fractional coverage); the right choice for downsampling.
    #[default]
    Area,
}

/// Source index nearest to the centre of destination pixel `d`:
/// `floor((d + 0.5) * src / dst)`, in exact integer arithmetic.
#[inline]
fn nearest_src(d: usize, src: usize, dst: usize) -> usize {
    (((2 * d + 1) * src) / (2 * dst)).min(src - 1)
}

/// Nearest-neighbour resize of every channel (used for depth).
pub fn resize_nearest(img: &Image, width: usize, height: usize) -> Image {
    let mut out = Image::zeros(width, height, img.channels);
    if img.width == 0 || img.height == 0 {
        return out;
    }
    let xs: Vec<usize> = (0..width)
        .map(|x| nearest_src(x, img.width, width))
        .collect();
    for c in 0..img.channels {
        let src = img.plane(c);
        let dst = out.plane_mut(c);
        for y in 0..height {
            let row = nearest_src(y, img.height, height) * img.width;
            for (x, &sx) in xs.iter().enumerate() {
                dst[y * width + x] = src[row + sx];
            }
        }
    }
    out
}

/// Nearest-neighbour resize of a label map.
pub fn resize_labels(labels: &LabelMap, width: usize, height: usize) -> LabelMap {
    let mut out = LabelMap::zeros(width, height);
    if labels.width == 0 || labels.height == 0 {
        return out;
    }
    let xs: Vec<usize> = (0..width)
        .map(|x| nearest_src(x, labels.width, width))
        .collect();
    for y in 0..height {
        let row = nearest_src(y, labels.height, height) * labels.width;
        for (x, &sx) in xs.iter().enumerate() {
            out.data[y * width + x] = labels.data[row + sx];
        }
    }
    out
}

/// Resize of a colour (or any continuous-valued) image with `filter`.
pub fn resize_color(img: &Image, width: usize, height: usize, filter: ResizeFilter) -> Image {
    if img.width == width && img.height == height {
        return img.clone();
    }
    if img.width == 0 || img.height == 0 {
        return Image::zeros(width, height, img.channels);
    }
    let wx = axis_weights(img.width, width, filter);
    let wy = axis_weights(img.height, height, filter);
    let mut out = Image::zeros(width, height, img.channels);
    let mut tmp = vec![0.0f32; img.height * width];
    for c in 0..img.channels {
        let src = img.plane(c);
        // Horizontal pass into `tmp` (src height x dst width), then vertical.
        // Rows are independent, so rayon over rows cannot change any value.
        tmp.par_chunks_mut(width).enumerate().for_each(|(y, t)| {
            let row = &src[y * img.width..(y + 1) * img.width];
            for (tx, taps) in t.iter_mut().zip(&wx) {
                *tx = taps.iter().map(|&(i, w)| row[i] * w).sum();
            }
        });
        let tmp = &tmp;
        out.plane_mut(c)
            .par_chunks_mut(width)
            .zip(&wy)
            .for_each(|(d, taps)| {
                for &(i, w) in taps {
                    let t = &tmp[i * width..(i + 1) * width];
                    for (dv, &tv) in d.iter_mut().zip(t) {
                        *dv += tv * w;
                    }
                }
            });
    }
    out
}

/// Per destination index, the (source index, weight) taps along one axis;
/// weights sum to 1.
fn axis_weights(src: usize, dst: usize, filter: ResizeFilter) -> Vec<Vec<(usize, f32)>> {
    let s = src as f64 / dst as f64;
    (0..dst)
        .map(|d| match filter {
            ResizeFilter::Bilinear => {
                let x = ((d as f64 + 0.5) * s - 0.5).clamp(0.0, (src - 1) as f64);
                let x0 = x.floor() as usize;
                let x1 = (x0 + 1).min(src - 1);
                let t = x - x0 as f64;
                if x1 == x0 || t == 0.0 {
                    vec![(x0, 1.0)]
                } else {
                    vec![(x0, (1.0 - t) as f32), (x1, t as f32)]
                }
            }
            ResizeFilter::Area => {
                let (a, b) = (d as f64 * s, (d as f64 + 1.0) * s);
                let lo = a.floor() as usize;
                let hi = (b.ceil() as usize).min(src);
                let mut taps: Vec<(usize, f64)> = (lo..hi)
                    .map(|i| (i, (b.min(i as f64 + 1.0) - a.max(i as f64)).max(0.0)))
                    .filter(|&(_, w)| w > 1e-12)
                    .collect();
                let sum: f64 = taps.iter().map(|t| t.1).sum();
                taps.iter_mut().for_each(|t| t.1 /= sum);
                taps.into_iter().map(|(i, w)| (i, w as f32)).collect()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> Image {
        let mut img = Image::zeros(w, h, 1);
        for y in 0..h {
            for x in 0..w {
                img.set(0, x, y, x as f32 + 10.0 * y as f32);
            }
        }
        img
    }

    #[test]
    fn nearest_picks_centre_pixels() {
        let img = ramp(8, 4);
        let half = resize_nearest(&img, 4, 2);
        // dst x=0 covers src 0..2, centre at 0.5 -> floor(1.0) = 1.
        assert_eq!(half.get(0, 0, 0), 1.0 + 10.0);
        assert_eq!(half.get(0, 3, 1), 7.0 + 30.0);
        let same = resize_nearest(&img, 8, 4);
        assert_eq!(same, img);
        let l = LabelMap::from_vec(4, 1, vec![1, 2, 3, 4]).unwrap();
        assert_eq!(resize_labels(&l, 2, 1).data, vec![2, 4]);
        assert_eq!(resize_labels(&l, 8, 1).data, vec![1, 1, 2, 2, 3, 3, 4, 4]);
    }

    #[test]
    fn linear_ramp_is_preserved() {
        // A linear ramp resampled at mapped centres stays linear in the
        // interior, for both filters, when downsampling by an integer factor.
        let img = ramp(12, 6);
        for f in [ResizeFilter::Bilinear, ResizeFilter::Area] {
            let r = resize_color(&img, 4, 2, f);
            for y in 0..2 {
                for x in 0..4 {
                    let sx = (x as f32 + 0.5) * 3.0 - 0.5;
                    let sy = (y as f32 + 0.5) * 3.0 - 0.5;
                    let want = sx + 10.0 * sy;
                    assert!((r.get(0, x, y) - want).abs() < 1e-4, "{f:?} {x} {y}");
                }
            }
        }
    }

    #[test]
    fn area_preserves_mean_for_fractional_factor() {
        let img = ramp(13, 7);
        let r = resize_color(&img, 5, 3, ResizeFilter::Area);
        let mean = |i: &Image| i.data.iter().map(|&v| v as f64).sum::<f64>() / i.data.len() as f64;
        assert!((mean(&img) - mean(&r)).abs() < 1e-3);
    }

    #[test]
    fn same_bits_for_any_thread_count() {
        let mut img = Image::zeros(131, 77, 3);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i * 7919) % 1000) as f32 / 999.0;
        }
        let run = |n: usize, f: ResizeFilter| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| resize_color(&img, 50, 29, f))
        };
        for f in [ResizeFilter::Bilinear, ResizeFilter::Area] {
            let a = run(1, f);
            for n in [2, 3, 7] {
                let b = run(n, f);
                assert!(
                    a.data
                        .iter()
                        .zip(&b.data)
                        .all(|(x, y)| x.to_bits() == y.to_bits())
                );
            }
        }
    }
}
