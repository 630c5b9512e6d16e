//! What a finished run writes besides the metrics: trajectories (TUM,
//! camera-to-world) and the renders of the eval frames in the project-wide
//! layout read by `vcs-slam eval` (see [`crate::eval::RenderPaths`]).

use crate::eval::RenderPaths;
use crate::geom::Pose;
use crate::geom::tum::{Stamped, write_tum};
use crate::img::{ArgmaxRule, argmax_labels};
use crate::loss::reliability::depth_uncertainty;
use crate::render::RenderOutput;
use crate::{Error, Result, io};
use std::path::Path;

/// Writes the renders of frame `t`: `color_%06d.png`, `depth_%06d.exr`
/// (metres, unnormalised `Σ w z`), and with semantics `sem_%06d.png` (16-bit
/// ids), `sem_palette_%06d.png` and `uncert_%06d.exr`.
pub fn write_renders(dir: &Path, t: usize, out: &RenderOutput, gamma: f32) -> Result<()> {
    let p = RenderPaths::new(dir, t);
    let missing = |w: &str| Error::invalid("render", format!("{w} missing for export"));
    let color = out.color.as_ref().ok_or_else(|| missing("colour"))?;
    let depth = out.depth.as_ref().ok_or_else(|| missing("depth"))?;
    io::write_color_png(&p.color, color)?;
    io::write_exr(&p.depth, depth, 0)?;
    if let Some(logits) = out.semantics.as_ref().filter(|l| l.channels >= 2) {
        let labels = argmax_labels(logits, ArgmaxRule::Labelled)?;
        io::write_labels_png(&p.sem, &labels)?;
        io::write_palette_png(&dir.join(format!("sem_palette_{t:06}.png")), &labels)?;
        let d2 = out.depth2.as_ref().ok_or_else(|| missing("depth²"))?;
        io::write_exr(&p.uncert, &depth_uncertainty(depth, d2, gamma)?, 0)?;
    }
    Ok(())
}

/// Writes `traj_est.txt` (estimated `T_wc = T_cw⁻¹`) and, when every frame
/// has one, `traj_gt.txt` (GT made relative to its first pose, docs/CONVENTIONS.md §1).
/// Returns the estimated trajectory.
pub fn write_trajectories(
    dir: &Path,
    timestamps: &[f64],
    est_cw: &[Pose],
    gt_wc: &[Option<Pose>],
) -> Result<Vec<Stamped>> {
    let est: Vec<Stamped> = timestamps
        .iter()
        .zip(est_cw)
        .map(|(&timestamp, p)| Stamped {
            timestamp,
            pose: p.inverse(),
        })
        .collect();
    write_tum(&dir.join("traj_est.txt"), &est)?;
    if let Some(first) = gt_wc.iter().flatten().next() {
        let inv = first.inverse();
        let gt: Vec<Stamped> = timestamps
            .iter()
            .zip(gt_wc)
            .filter_map(|(&timestamp, g)| {
                g.map(|g| Stamped {
                    timestamp,
                    pose: inv.compose(&g),
                })
            })
            .collect();
        write_tum(&dir.join("traj_gt.txt"), &gt)?;
    }
    Ok(est)
}
