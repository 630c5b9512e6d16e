//! Frame loading cost: one Replica-sized frame (1200x680 PNG colour, depth,
//! labels) and one ScanNet-sized frame (1296x968 JPEG resized to the 640x480
//! depth), plus the colour resize alone. `cargo bench --bench data`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::path::Path;
use vcs_slam::data::{DatasetConfig, DatasetKind, ResizeFilter, open_quiet, resample};
use vcs_slam::img::{Image, LabelMap};
use vcs_slam::io;

fn textured(w: usize, h: usize) -> Image {
    let mut img = Image::zeros(w, h, 3);
    for c in 0..3 {
        for y in 0..h {
            for x in 0..w {
                let v = ((x * (c + 3) + y * 7) % 251) as f32 / 250.0;
                img.set(c, x, y, v);
            }
        }
    }
    img
}

fn depth(w: usize, h: usize) -> Image {
    let mut d = Image::zeros(w, h, 1);
    for y in 0..h {
        for x in 0..w {
            d.set(0, x, y, 0.5 + 0.003 * x as f32 + 0.002 * y as f32);
        }
    }
    d
}

fn write_replica(dir: &Path) {
    let (w, h) = (1200, 680);
    io::write_color_png(&dir.join("results/frame000000.png"), &textured(w, h)).unwrap();
    io::write_depth_png(&dir.join("results/depth000000.png"), &depth(w, h), 6553.5).unwrap();
    let l = LabelMap::from_vec(w, h, (0..w * h).map(|i| ((i / 97) % 50) as u16).collect()).unwrap();
    io::write_labels_png(&dir.join("semantic_class/semantic_class_0.png"), &l).unwrap();
    std::fs::write(dir.join("traj.txt"), "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n").unwrap();
}

fn write_scannet(dir: &Path) {
    io::write_color_jpeg(&dir.join("color/0.jpg"), &textured(1296, 968), 90).unwrap();
    io::write_depth_png(&dir.join("depth/0.png"), &depth(640, 480), 1000.0).unwrap();
    std::fs::create_dir_all(dir.join("pose")).unwrap();
    std::fs::write(
        dir.join("pose/0.txt"),
        "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
}

fn bench(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("vcs_bench_data_{}", std::process::id()));
    write_replica(&root.join("replica"));
    write_scannet(&root.join("scannet"));
    let replica = open_quiet(&DatasetConfig::new(
        DatasetKind::Replica,
        root.join("replica"),
    ))
    .unwrap()
    .0;
    let scannet = open_quiet(&DatasetConfig::new(
        DatasetKind::Scannet,
        root.join("scannet"),
    ))
    .unwrap()
    .0;
    let mut g = c.benchmark_group("data");
    g.sample_size(10);
    g.bench_function("replica_frame_1200x680", |b| {
        b.iter(|| replica.frame(0).unwrap())
    });
    g.bench_function("scannet_frame_1296x968_to_640x480", |b| {
        b.iter(|| scannet.frame(0).unwrap())
    });
    let img = textured(1296, 968);
    for f in [ResizeFilter::Area, ResizeFilter::Bilinear] {
        g.bench_function(format!("resize_{f:?}_1296x968_to_640x480"), |b| {
            b.iter(|| resample::resize_color(&img, 640, 480, f))
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, bench);
criterion_main!(benches);
