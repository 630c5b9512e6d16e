//! `vcs-slam render`: render a PLY map from a camera file.

use std::path::PathBuf;
use vcs_slam::geom::read_camera_json;
use vcs_slam::img::Image;
use vcs_slam::img::{ArgmaxRule, argmax_labels};
use vcs_slam::map::ply::read_ply;
use vcs_slam::render::{Rasterizer, RenderRequest};

/// Arguments of `vcs-slam render`.
#[derive(clap::Args)]
pub struct Args {
    /// Map file (3DGS binary PLY, semantic logits as sem_* properties).
    #[arg(long)]
    pub map: PathBuf,
    /// Camera JSON: intrinsics and the row-major 4×4 camera-to-world pose.
    #[arg(long)]
    pub camera: PathBuf,
    /// Output directory (created): color.png, depth.exr, silhouette.png, semantic.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Render backend: `cpu` (default) or `wgpu` (a build with the `wgpu`
    /// feature and an adapter).
    #[arg(long, default_value = "cpu")]
    pub backend: vcs_slam::render::Backend,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let map = read_ply(&args.map)?;
    let (intr, pose_cw) = read_camera_json(&args.camera)?;
    let req = RenderRequest {
        semantics: map.num_classes > 0,
        depth2: false,
        ..RenderRequest::ALL
    };
    let mut rast = Rasterizer::new(args.backend)?;
    let t = std::time::Instant::now();
    let (out, saved) = rast.render(&map, &intr, &pose_cw, &req)?;
    let secs = t.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.out.display()))?;
    let color = out.color.as_ref().expect("requested");
    vcs_slam::io::write_color_png(&args.out.join("color.png"), color)?;
    vcs_slam::io::write_exr(
        &args.out.join("depth.exr"),
        out.depth.as_ref().expect("requested"),
        0,
    )?;
    let s = out.silhouette.as_ref().expect("requested");
    let grey = Image::from_vec(s.width, s.height, 3, s.data.repeat(3))?;
    vcs_slam::io::write_color_png(&args.out.join("silhouette.png"), &grey)?;
    // The labels a run's `sem_*.png` would show for the same logits.
    if let Some(sem) = out.semantics.as_ref().filter(|s| s.channels >= 2) {
        let labels = argmax_labels(sem, ArgmaxRule::Labelled)?;
        vcs_slam::io::write_palette_png(&args.out.join("semantic.png"), &labels)?;
    } else {
        println!(
            "map has {} semantic channels (needs at least 2): semantic.png not written",
            map.num_classes
        );
    }
    println!(
        "rendered {} Gaussians ({} visible) at {}x{} in {:.1} ms -> {}",
        map.len(),
        saved.visible(),
        intr.width,
        intr.height,
        secs * 1e3,
        args.out.display()
    );
    Ok(())
}
