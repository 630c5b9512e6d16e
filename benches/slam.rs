//! Frames per second of the full SLAM loop (tracking every frame,
//! densification + mapping every 8, pruning) on a small in-memory synthetic
//! sequence. For the benchmark scene itself use `vcs-slam bench`.

use criterion::{Criterion, criterion_group, criterion_main};
use vcs_slam::data::Dataset;
use vcs_slam::data::synth::{Generator, SynthConfig};
use vcs_slam::slam::{SlamConfig, System};

const SCENE: &str = r#"
seed = 3
frames = 9
[camera]
width = 80
height = 60
fx = 55.0
fy = 55.0
[scene]
layout = "living_room"
size = [5.0, 4.0, 2.7]
[render]
supersample = 1
"#;

fn bench(c: &mut Criterion) {
    let g = Generator::new(&SynthConfig::from_toml(SCENE).unwrap()).unwrap();
    let frames: Vec<_> = (0..g.len())
        .map(|i| Dataset::frame(&g, i).unwrap())
        .collect();
    let cfg = SlamConfig::default();
    let mut group = c.benchmark_group("slam");
    group.sample_size(10);
    group.bench_function("full loop, 9 frames 80x60 (frames/s = 9 / time)", |b| {
        b.iter(|| {
            let mut sys =
                System::new(cfg.clone(), g.intrinsics(), g.num_classes().unwrap()).unwrap();
            for f in &frames {
                sys.process(f).unwrap();
            }
            sys.map().len()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
