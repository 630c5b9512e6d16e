//! Properties of the loaders' resampling for arbitrary sizes: nearest never
//! invents a depth or class id, colour filters stay within the input range
//! and reproduce constant images exactly.

use proptest::prelude::*;
use vcs_slam::data::{ResizeFilter, resample};
use vcs_slam::img::{Image, LabelMap};

fn image(w: usize, h: usize, seed: u64) -> Image {
    let mut img = Image::zeros(w, h, 2);
    let mut s = seed | 1;
    for v in img.data.iter_mut() {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        *v = (s % 1000) as f32 / 100.0;
    }
    img
}

proptest! {
    #[test]
    fn nearest_only_copies(sw in 1usize..40, sh in 1usize..40, dw in 1usize..40, dh in 1usize..40, seed: u64) {
        let img = image(sw, sh, seed);
        let out = resample::resize_nearest(&img, dw, dh);
        prop_assert_eq!((out.width, out.height, out.channels), (dw, dh, 2));
        for c in 0..2 {
            for v in out.plane(c) {
                prop_assert!(img.plane(c).contains(v));
            }
        }
        let ids: Vec<u16> = img.plane(0).iter().map(|v| (v * 10.0) as u16).collect();
        let l = LabelMap::from_vec(sw, sh, ids).unwrap();
        let lo = resample::resize_labels(&l, dw, dh);
        prop_assert!(lo.data.iter().all(|k| l.data.contains(k)));
    }

    #[test]
    fn colour_filters_stay_in_range(sw in 1usize..40, sh in 1usize..40, dw in 1usize..40, dh in 1usize..40, seed: u64, area: bool) {
        let f = if area { ResizeFilter::Area } else { ResizeFilter::Bilinear };
        let img = image(sw, sh, seed);
        let out = resample::resize_color(&img, dw, dh, f);
        for c in 0..2 {
            let p = img.plane(c);
            let (lo, hi) = p.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            for &v in out.plane(c) {
                prop_assert!(v >= lo - 1e-4 && v <= hi + 1e-4, "{} not in [{}, {}]", v, lo, hi);
            }
        }
        let flat = Image::filled(sw, sh, 1, 0.25);
        let o = resample::resize_color(&flat, dw, dh, f);
        prop_assert!(o.data.iter().all(|&v| (v - 0.25).abs() < 1e-6));
    }
}
