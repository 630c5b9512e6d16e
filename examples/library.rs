//! The README's library example: SLAM over a dataset folder from Rust.
//! `cargo run --release --example library -- data/room0 20` (a Replica-layout
//! folder, e.g. one written by `vcs-slam synth`, and a frame count).

use vcs_slam::data::{DatasetConfig, DatasetKind, open};
use vcs_slam::slam::{SlamConfig, System};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "data/room0".into());
    let frames: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(20);
    let data = open(&DatasetConfig::new(DatasetKind::Replica, path))?;
    let classes = data.num_classes().unwrap_or(0);
    let mut slam = System::new(SlamConfig::default(), data.intrinsics(), classes)?;
    for i in 0..data.len().min(frames) {
        let r = slam.process(&data.frame(i)?)?; // pose, losses, map size, times
        println!("frame {i}: {} Gaussians", r.num_gaussians);
    }
    slam.finish()?; // the final mapping round
    vcs_slam::map::ply::write_ply("map.ply".as_ref(), slam.map())?;
    Ok(())
}
