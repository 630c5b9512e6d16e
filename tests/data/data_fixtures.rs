//! Generator of the tiny committed sequences in `fixtures/{replica,scannet,tum}`
//! and the closed-form values they hold, so tests can check what a loader
//! reads against what was written. `cargo run --release --example
//! make_data_fixtures` rewrites `fixtures/`; the `data_loaders` test
//! regenerates into a temp dir and compares bytes.
#![allow(dead_code)]

use glam::{DQuat, DVec3};
use std::path::Path;
use vcs_slam::Pose;
use vcs_slam::geom::tum::{self, Stamped};
use vcs_slam::img::{Image, LabelMap};
use vcs_slam::io;

pub const W: usize = 64;
pub const H: usize = 48;
pub const N: usize = 10;
/// Replica fixture intrinsics (also in its scene.json).
pub const REPLICA_K: [f32; 4] = [40.0, 40.0, 31.5, 23.5];
pub const REPLICA_CLASSES: usize = 14;
/// Id painted over an 8x8 block of the *input* labels only.
pub const CORRUPT_ID: u16 = 13;
/// ScanNet colour (and label) size: 1.5x the depth size.
pub const SCANNET_CW: usize = 96;
pub const SCANNET_CH: usize = 72;
/// ScanNet intrinsic_color.txt at 96x72.
pub const SCANNET_K: [f32; 4] = [90.0, 88.0, 47.5, 35.5];
/// ScanNet frame numbers (a subsampled export: gaps, and 5 < 10 numerically).
pub fn scannet_id(i: usize) -> usize {
    i * 5
}
/// The ScanNet frame whose pose file is `-inf` (lost tracking).
pub const SCANNET_LOST: usize = 4;
/// TUM rgb timestamps.
pub fn tum_rgb_t(i: usize) -> f64 {
    1000.0 + 0.2 * i as f64
}
/// The TUM rgb frame with no depth within 0.08 s.
pub const TUM_NO_DEPTH: usize = 6;
/// TUM groundtruth sample times: `1000 - 0.04 + 0.05 k`, k in 0..=30.
pub fn tum_gt_t(k: usize) -> f64 {
    1000.0 - 0.04 + 0.05 * k as f64
}
pub const TUM_GT_SAMPLES: usize = 31;
pub const TUM_K: [f32; 4] = [50.0, 51.0, 31.0, 24.0];

/// Camera-to-world pose of Replica / ScanNet frame `i`: a turn about a
/// tilted axis while moving along a line.
pub fn pose_wc(i: usize) -> Pose {
    let t = i as f64;
    let axis = DVec3::new(0.1, 1.0, 0.2).normalize();
    Pose::new(
        DQuat::from_axis_angle(axis, 0.07 * t),
        DVec3::new(0.1 * t, -0.03 * t, 0.2 + 0.05 * t),
    )
    .unwrap()
}

/// Continuous-time TUM trajectory (camera-to-world) at time `t` seconds.
pub fn tum_pose_wc(t: f64) -> Pose {
    let s = t - 1000.0;
    Pose::new(
        DQuat::from_axis_angle(DVec3::new(0.0, 1.0, 0.2).normalize(), 0.3 * s),
        DVec3::new(0.5 * s, 0.1 * s, -0.2 * s),
    )
    .unwrap()
}

/// Depth in metres written for pixel (x, y) of frame `tag`; 0 on a sparse
/// diagonal pattern (invalid pixels).
pub fn depth_m(x: usize, y: usize, tag: usize) -> f32 {
    if (x + y + tag) % 17 == 0 {
        0.0
    } else {
        0.5 + 0.01 * x as f32 + 0.02 * y as f32 + 0.1 * tag as f32
    }
}

/// 8-bit colour written for pixel (x, y) of frame `i`.
pub fn color_u8(x: usize, y: usize, i: usize) -> [u8; 3] {
    [
        (((x + 2 * i) % 16) * 16) as u8,
        (y * 5) as u8,
        if (x / 8 + y / 8 + i) % 2 == 0 {
            64
        } else {
            192
        },
    ]
}

/// Clean class id for pixel (x, y) of frame `i` (ids 1..=12, 0 left of x = 2).
pub fn label_id(x: usize, y: usize, i: usize) -> u16 {
    if x < 2 {
        0
    } else {
        1 + ((x / 8 + 3 * (y / 8) + i) % 12) as u16
    }
}

/// Input (corrupted) id: the clean one with an 8x8 block of `CORRUPT_ID`.
pub fn corrupt_label_id(x: usize, y: usize, i: usize) -> u16 {
    if (16..24).contains(&x) && (16..24).contains(&y) {
        CORRUPT_ID
    } else {
        label_id(x, y, i)
    }
}

fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) -> Image {
    let mut img = Image::zeros(w, h, 3);
    for y in 0..h {
        for x in 0..w {
            let v = f(x, y);
            for (c, vc) in v.iter().enumerate() {
                img.set(c, x, y, *vc);
            }
        }
    }
    img
}

fn depth_image(tag: usize) -> Image {
    let mut d = Image::zeros(W, H, 1);
    for y in 0..H {
        for x in 0..W {
            d.set(0, x, y, depth_m(x, y, tag));
        }
    }
    d
}

fn labels(w: usize, h: usize, f: impl Fn(usize, usize) -> u16) -> LabelMap {
    let data = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| f(x, y))
        .collect();
    LabelMap::from_vec(w, h, data).unwrap()
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// Row-major 4x4 of a pose, shortest round-trip formatting.
pub fn row_major(p: &Pose) -> [f64; 16] {
    p.to_matrix().transpose().to_cols_array()
}

fn fmt_row(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

pub fn write_replica(dir: &Path) {
    let mut traj = String::new();
    for i in 0..N {
        let col = image(W, H, |x, y| color_u8(x, y, i).map(|v| v as f32 / 255.0));
        io::write_color_png(&dir.join(format!("results/frame{i:06}.png")), &col).unwrap();
        io::write_depth_png(
            &dir.join(format!("results/depth{i:06}.png")),
            &depth_image(i),
            6553.5,
        )
        .unwrap();
        let clean = labels(W, H, |x, y| label_id(x, y, i));
        let input = labels(W, H, |x, y| corrupt_label_id(x, y, i));
        io::write_labels_png(
            &dir.join(format!("semantic_class/semantic_class_{i}.png")),
            &input,
        )
        .unwrap();
        io::write_labels_png(
            &dir.join(format!("semantic_class_clean/semantic_class_{i}.png")),
            &clean,
        )
        .unwrap();
        traj += &fmt_row(&row_major(&pose_wc(i)));
        traj += "\n";
    }
    write(&dir.join("traj.txt"), &traj);
    let [fx, fy, cx, cy] = REPLICA_K;
    let classes: Vec<String> = (0..REPLICA_CLASSES)
        .map(|k| format!("{{\"id\":{k},\"name\":\"class{k}\"}}"))
        .collect();
    write(
        &dir.join("scene.json"),
        &format!(
            "{{\"intrinsics\":{{\"fx\":{fx},\"fy\":{fy},\"cx\":{cx},\"cy\":{cy},\"width\":{W},\"height\":{H}}},\"depth_scale\":6553.5,\"num_classes\":{REPLICA_CLASSES},\"classes\":[{}],\"generator\":{{\"name\":\"data fixture\"}}}}\n",
            classes.join(",")
        ),
    );
}

/// ScanNet colour at colour pixel (xc, yc): smooth ramps (JPEG-friendly).
pub fn scannet_color(xc: usize, yc: usize) -> [f32; 3] {
    [
        xc as f32 / SCANNET_CW as f32,
        yc as f32 / SCANNET_CH as f32,
        0.5,
    ]
}

/// ScanNet label at colour pixel (xc, yc): constant on 6x6 blocks, which are
/// 4x4 blocks at the depth size, so nearest resampling is exact.
pub fn scannet_label_c(xc: usize, yc: usize) -> u16 {
    1 + ((xc / 6 + 2 * (yc / 6)) % 40) as u16
}

pub fn write_scannet(dir: &Path) {
    let [fx, fy, cx, cy] = SCANNET_K;
    write(
        &dir.join("intrinsic/intrinsic_color.txt"),
        &format!("{fx} 0 {cx} 0\n0 {fy} {cy} 0\n0 0 1 0\n0 0 0 1\n"),
    );
    let col = image(SCANNET_CW, SCANNET_CH, scannet_color);
    let lab = labels(SCANNET_CW, SCANNET_CH, scannet_label_c);
    for i in 0..N {
        let id = scannet_id(i);
        io::write_color_jpeg(&dir.join(format!("color/{id}.jpg")), &col, 95).unwrap();
        io::write_depth_png(
            &dir.join(format!("depth/{id}.png")),
            &depth_image(i),
            1000.0,
        )
        .unwrap();
        io::write_labels_png(&dir.join(format!("label-filt/{id}.png")), &lab).unwrap();
        let pose = if i == SCANNET_LOST {
            "-inf -inf -inf -inf\n".repeat(4)
        } else {
            let m = row_major(&pose_wc(i));
            (0..4)
                .map(|r| fmt_row(&m[4 * r..4 * r + 4]) + "\n")
                .collect()
        };
        write(&dir.join(format!("pose/{id}.txt")), &pose);
    }
}

pub fn write_tum(dir: &Path) {
    let mut rgb = String::from("# color images\n# timestamp filename\n");
    let mut depth = String::from("# depth maps\n# timestamp filename\n");
    for i in 0..N {
        let t = tum_rgb_t(i);
        let col = image(W, H, |x, y| color_u8(x, y, i).map(|v| v as f32 / 255.0));
        io::write_color_png(&dir.join(format!("rgb/{t:.6}.png")), &col).unwrap();
        rgb += &format!("{t:.6} rgb/{t:.6}.png\n");
        if i == TUM_NO_DEPTH {
            continue;
        }
        // A decoy 0.06 s before and the true match 0.03 s after: association
        // must take the nearest.
        let (td, tdecoy) = (t + 0.03, t - 0.06);
        io::write_depth_png(
            &dir.join(format!("depth/{td:.6}.png")),
            &depth_image(i),
            5000.0,
        )
        .unwrap();
        io::write_depth_png(
            &dir.join(format!("depth/{tdecoy:.6}.png")),
            &Image::filled(W, H, 1, 3.0),
            5000.0,
        )
        .unwrap();
        depth += &format!("{tdecoy:.6} depth/{tdecoy:.6}.png\n{td:.6} depth/{td:.6}.png\n");
    }
    write(&dir.join("rgb.txt"), &rgb);
    write(&dir.join("depth.txt"), &depth);
    let gt: Vec<Stamped> = (0..TUM_GT_SAMPLES)
        .map(|k| Stamped {
            timestamp: tum_gt_t(k),
            pose: tum_pose_wc(tum_gt_t(k)),
        })
        .collect();
    tum::write_tum(&dir.join("groundtruth.txt"), &gt).unwrap();
}

/// Writes all three fixtures under `root/{replica,scannet,tum}`.
pub fn write_all(root: &Path) {
    write_replica(&root.join("replica"));
    write_scannet(&root.join("scannet"));
    write_tum(&root.join("tum"));
}
