//! LPIPS against the reference implementation (fixtures/lpips/reference.json,
//! written by tools/lpips_reference.py with the authors' `lpips` package),
//! thread-count determinism, and bad-input errors.
//!
//! The image pairs are rebuilt here with the integer recipes of
//! tools/lpips_pairs.py (keep the two in step).

use std::path::{Path, PathBuf};
use vcs_slam::Image;
use vcs_slam::eval::lpips::{LPIPS_MIN_SIDE, Lpips, lpips};

/// Agreement required with the reference (absolute). The weights are stored
/// as f16: on these pairs that moves LPIPS by up to 1.2e-5 (the fixture's
/// `lpips_f16_weights`: the reference run with f16-rounded weights).
const TOL: f64 = 1e-4;
/// Agreement required with the reference run on the same f16-rounded
/// weights: what is left is f32 summation order.
const TOL_SAME_WEIGHTS: f64 = 2e-6;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/lpips")
        .join(name)
}

/// 8-bit planar RGB, `v[(c·h + y)·w + x]`.
#[derive(Clone)]
struct U8Img {
    w: usize,
    h: usize,
    v: Vec<u8>,
}

impl U8Img {
    fn map(&self, f: impl Fn(usize, usize, usize) -> u8) -> U8Img {
        let mut v = vec![0u8; self.v.len()];
        for c in 0..3 {
            for y in 0..self.h {
                for x in 0..self.w {
                    v[(c * self.h + y) * self.w + x] = f(c, y, x);
                }
            }
        }
        U8Img { v, ..*self }
    }
    fn at(&self, c: usize, y: usize, x: usize) -> u8 {
        self.v[(c * self.h + y) * self.w + x]
    }
    fn to_image(&self) -> Image {
        let data = self.v.iter().map(|&b| b as f32 / 255.0).collect();
        Image::from_vec(self.w, self.h, 3, data).unwrap()
    }
}

fn pattern(w: usize, h: usize, seed: i64) -> U8Img {
    let img = U8Img {
        w,
        h,
        v: vec![0; 3 * w * h],
    };
    let (cx, cy) = ((w / 2) as i64, (h / 2) as i64);
    img.map(|c, y, x| {
        let (c, y, x) = (c as i64, y as i64, x as i64);
        let r2 = (x - cx).pow(2) + (y - cy).pow(2);
        let v = (x * (c + 1) * 7 + y * (3 - c) * 5) / 4
            + ((x / 23 + y / 17 + c + seed) % 3) * 60
            + r2 / (64 + 32 * c);
        (v % 256) as u8
    })
}

fn hash3(x: u32, y: u32, c: u32, seed: u32) -> u32 {
    let mut h =
        x.wrapping_mul(73856093) ^ y.wrapping_mul(19349663) ^ (c * 3 + seed).wrapping_mul(83492791);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5BD1_E995);
    h ^ (h >> 15)
}

fn clamp8(v: i64) -> u8 {
    v.clamp(0, 255) as u8
}

fn apply(a: &U8Img, op: &str) -> U8Img {
    let args: Vec<&str> = op.split(':').collect();
    let int = |i: usize| args[i].parse::<i64>().unwrap();
    match args[0] {
        "same" => a.clone(),
        "noise" => {
            let (amp, seed) = (int(1), int(2) as u32);
            a.map(|c, y, x| {
                let n = (hash3(x as u32, y as u32, c as u32, seed) % (2 * amp as u32 + 1)) as i64;
                clamp8(a.at(c, y, x) as i64 + n - amp)
            })
        }
        "blur" => a.map(|c, y, x| {
            let mut s = 0i64;
            for dy in 0..3 {
                for dx in 0..3 {
                    let yy = (y + dy).saturating_sub(1).min(a.h - 1);
                    let xx = (x + dx).saturating_sub(1).min(a.w - 1);
                    s += a.at(c, yy, xx) as i64;
                }
            }
            ((s + 4) / 9) as u8
        }),
        "shift" => {
            let (dx, dy) = (int(1) as usize, int(2) as usize);
            a.map(|c, y, x| a.at(c, (y + dy).min(a.h - 1), (x + dx).min(a.w - 1)))
        }
        "bright" => a.map(|c, y, x| clamp8(a.at(c, y, x) as i64 + int(1))),
        "pattern" => pattern(a.w, a.h, int(1)),
        "png" => read_png(args[1]),
        _ => panic!("unknown op {op}"),
    }
}

fn read_png(name: &str) -> U8Img {
    let img = vcs_slam::io::read_color(&fixture(name)).unwrap();
    let v = img
        .data
        .iter()
        .map(|&f| (f * 255.0).round() as u8)
        .collect();
    U8Img {
        w: img.width,
        h: img.height,
        v,
    }
}

fn build(a: &serde_json::Value, b: &str) -> (U8Img, U8Img) {
    let a = if let Some(p) = a.get("pattern") {
        let p: Vec<i64> = serde_json::from_value(p.clone()).unwrap();
        pattern(p[0] as usize, p[1] as usize, p[2])
    } else {
        read_png(a["png"].as_str().unwrap())
    };
    let b = apply(&a, b);
    (a, b)
}

#[test]
fn matches_the_reference_implementation() {
    let text = std::fs::read_to_string(fixture("reference.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let pairs = doc["pairs"].as_array().unwrap();
    assert!(pairs.len() >= 10);
    let (mut worst, mut worst16) = ((0.0f64, String::new()), 0.0f64);
    for p in pairs {
        let name = p["name"].as_str().unwrap();
        let (a, b) = build(&p["a"], p["b"].as_str().unwrap());
        assert_eq!(
            (a.w, a.h),
            (
                p["width"].as_u64().unwrap() as usize,
                p["height"].as_u64().unwrap() as usize
            ),
            "{name}"
        );
        let want = p["lpips"].as_f64().unwrap();
        let got = lpips(&a.to_image(), &b.to_image()).unwrap();
        let err = (got - want).abs();
        let want16 = p["lpips_f16_weights"].as_f64().unwrap();
        let err16 = (got - want16).abs();
        println!(
            "{name}: rust {got:.7} reference {want:.7} |diff| {err:.2e}; \
             reference on f16 weights {want16:.7} |diff| {err16:.2e}"
        );
        assert!(err <= TOL, "{name}: rust {got} vs reference {want}");
        assert!(
            err16 <= TOL_SAME_WEIGHTS,
            "{name}: rust {got} vs reference on f16 weights {want16}"
        );
        if err > worst.0 {
            worst = (err, name.to_string());
        }
        worst16 = worst16.max(err16);
    }
    println!(
        "worst |diff| {:.2e} ({}); on f16 weights {worst16:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn identical_images_give_zero_and_the_distance_is_symmetric() {
    let a = pattern(64, 48, 0);
    let b = apply(&a, "noise:30:9");
    let (a, b) = (a.to_image(), b.to_image());
    assert_eq!(lpips(&a, &a).unwrap(), 0.0);
    let (ab, ba) = (lpips(&a, &b).unwrap(), lpips(&b, &a).unwrap());
    assert!(ab > 0.01, "{ab}");
    // Each image's features are computed alone, so swapping only changes
    // the order of the squared difference: bit-identical.
    assert_eq!(ab, ba);
}

#[test]
fn same_bits_for_any_thread_count() {
    let a = pattern(320, 240, 0);
    let (a, b) = (a.to_image(), apply(&a, "shift:2:1").to_image());
    let run = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| lpips(&a, &b).unwrap())
    };
    let one = run(1);
    assert_eq!(one.to_bits(), run(2).to_bits());
    assert_eq!(one.to_bits(), run(3).to_bits());
}

#[test]
fn bad_images_are_errors() {
    let a = pattern(40, 32, 0).to_image();
    let e = lpips(&a, &pattern(40, 33, 0).to_image()).unwrap_err();
    assert!(e.to_string().contains("size mismatch"), "{e}");
    let s = LPIPS_MIN_SIDE - 1;
    let small = pattern(64, s, 0).to_image();
    let e = lpips(&small, &small).unwrap_err().to_string();
    assert!(e.contains("too small") && e.contains("31"), "{e}");
    let ok = pattern(LPIPS_MIN_SIDE, LPIPS_MIN_SIDE, 0).to_image();
    assert!(lpips(&ok, &ok).is_ok());
    let mut nan = a.clone();
    nan.data[5] = f32::NAN;
    assert!(lpips(&a, &nan).unwrap_err().to_string().contains("NaN"));
    let grey = Image::zeros(40, 32, 1);
    let e = lpips(&grey, &grey).unwrap_err().to_string();
    assert!(e.contains("1 channels"), "{e}");
}

#[test]
fn bad_weight_files_are_errors_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("vcs_lpips_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("missing.safetensors");
    let e = Lpips::from_file(&missing).unwrap_err().to_string();
    assert!(e.contains("missing.safetensors"), "{e}");
    let junk = dir.join("junk.safetensors");
    std::fs::write(&junk, b"not a tensor file at all").unwrap();
    let e = Lpips::from_file(&junk).unwrap_err().to_string();
    assert!(
        e.contains("junk.safetensors") && e.contains("safetensors"),
        "{e}"
    );
    // The shipped file, cut short.
    let full =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/lpips_alex.safetensors"))
            .unwrap();
    let cut = dir.join("cut.safetensors");
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    let e = Lpips::from_file(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.safetensors"), "{e}");
    // A valid safetensors file with the wrong tensors.
    let one = [0u8; 8];
    let view =
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![2], &one).unwrap();
    let bytes = safetensors::serialize([("conv1.bias", view)], None).unwrap();
    let wrong = dir.join("wrong.safetensors");
    std::fs::write(&wrong, bytes).unwrap();
    let e = Lpips::from_file(&wrong).unwrap_err().to_string();
    assert!(
        e.contains("wrong.safetensors") && e.contains("1 tensors (conv1.bias)"),
        "{e}"
    );
    // The shipped file loads and gives the embedded network's value.
    let net = Lpips::from_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/lpips_alex.safetensors"),
    )
    .unwrap();
    let a = pattern(48, 40, 1);
    let (a, b) = (a.to_image(), apply(&a, "blur").to_image());
    assert_eq!(net.distance(&a, &b).unwrap(), lpips(&a, &b).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two-eval-frame in-memory dataset (frames 0 and 4 of 5), 48×40, with the
/// fixture pattern as colour; its renders are the noisy variant.
struct PatternDataset;

const PW: usize = 48;
const PH: usize = 40;

impl vcs_slam::data::Dataset for PatternDataset {
    fn name(&self) -> String {
        "pattern".into()
    }
    fn len(&self) -> usize {
        5
    }
    fn intrinsics(&self) -> vcs_slam::Intrinsics {
        vcs_slam::Intrinsics::new(40.0, 40.0, 23.5, 19.5, PW, PH).unwrap()
    }
    fn num_classes(&self) -> Option<usize> {
        None
    }
    fn frame(&self, i: usize) -> vcs_slam::Result<vcs_slam::data::Frame> {
        Ok(vcs_slam::data::Frame {
            index: i,
            timestamp: 0.1 * i as f64,
            color: pattern(PW, PH, i as i64).to_image(),
            depth: Image::filled(PW, PH, 1, 2.0),
            labels: None,
            eval_labels: None,
            gt_pose_wc: Some(vcs_slam::Pose::IDENTITY),
        })
    }
}

#[test]
fn pipeline_reports_lpips_per_frame_and_mean_and_can_turn_it_off() {
    use vcs_slam::eval::{EvalOptions, RenderPaths, evaluate};
    use vcs_slam::geom::tum::Stamped;
    let dir = std::env::temp_dir().join(format!("vcs_lpips_pipe_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ds = PatternDataset;
    let mut want = vec![];
    for t in [0, 4] {
        let gt = pattern(PW, PH, t as i64);
        let render = apply(&gt, &format!("noise:20:{t}"));
        let p = RenderPaths::new(&dir, t);
        vcs_slam::io::write_color_png(&p.color, &render.to_image()).unwrap();
        vcs_slam::io::write_exr(&p.depth, &Image::filled(PW, PH, 1, 2.0), 0).unwrap();
        let back = vcs_slam::io::read_color(&p.color).unwrap();
        want.push(lpips(&back, &gt.to_image()).unwrap());
    }
    let est: Vec<Stamped> = (0..5)
        .map(|i| Stamped {
            timestamp: 0.1 * i as f64,
            pose: vcs_slam::Pose::IDENTITY,
        })
        .collect();
    let on = evaluate(&ds, &est, "est", Some(&dir), &EvalOptions::default()).unwrap();
    let r = on.rendering.as_ref().unwrap();
    let per: Vec<Option<f64>> = r.per_frame.iter().map(|f| f.lpips).collect();
    assert_eq!(per, vec![Some(want[0]), Some(want[1])]);
    assert_eq!(r.lpips, Some((want[0] + want[1]) / 2.0));
    assert!(want.iter().all(|&v| v > 0.001), "{want:?}");
    let row = format!("{:.4}", r.lpips.unwrap());
    assert!(
        on.table()
            .lines()
            .any(|l| l.starts_with("LPIPS") && l.ends_with(&row))
    );
    let off = EvalOptions {
        lpips: false,
        ..Default::default()
    };
    let m = evaluate(&ds, &est, "est", Some(&dir), &off).unwrap();
    let r = m.rendering.as_ref().unwrap();
    assert_eq!(r.lpips, None);
    assert!(r.per_frame.iter().all(|f| f.lpips.is_none()));
    assert!(m.table().contains("n/a (off"));
    // Everything else is unchanged by the switch.
    assert_eq!(r.psnr, on.rendering.as_ref().unwrap().psnr);
    let _ = std::fs::remove_dir_all(&dir);
}
