//! What a finished run writes besides the metrics: trajectories (TUM,
//! camera-to-world) and the renders of the eval frames in the project-wide
//! layout read by `vcs-slam eval` (see [`crate::eval::RenderPaths`]).

use crate::eval::RenderPaths;
use crate::geom::Pose;
use crate::geom::tum::{Stamped, write_tum};
use crate::img::{Image, LabelMap};
use crate::render::RenderOutput;
use crate::{Error, Result, io};
use std::path::Path;

/// Argmax over the semantic channels `1..C` (channel 0 = "unlabelled" is
/// never predicted); ties go to the lowest id. Unrestricted: the eval's
/// `visible-subset` protocol then counts a class absent from the frame's GT
/// as a miss, which is stricter than SGS-SLAM's restricted argmax.
pub fn argmax_labels(logits: &Image) -> LabelMap {
    let (n, c) = (logits.plane_len(), logits.channels);
    let mut out = LabelMap::zeros(logits.width, logits.height);
    if c < 2 {
        return out;
    }
    for p in 0..n {
        let (mut best, mut k) = (logits.data[n + p], 1usize);
        for ch in 2..c {
            let v = logits.data[ch * n + p];
            if v > best {
                best = v;
                k = ch;
            }
        }
        out.data[p] = k as u16;
    }
    out
}

/// CAUW uncertainty `1 − C = 1 − 1/(1 + γV)`, `V = max(D2 − D², 1e-8)`
/// (the map the error-detection AUROC scores; written for every method, so
/// the baseline is scored with the same rule on its own map).
pub fn uncertainty(depth: &Image, depth2: &Image, gamma: f32) -> Image {
    let mut u = Image::zeros(depth.width, depth.height, 1);
    for ((o, &d), &d2) in u.data.iter_mut().zip(&depth.data).zip(&depth2.data) {
        let v = (d2 - d * d).max(1e-8);
        *o = 1.0 - 1.0 / (1.0 + gamma * v);
    }
    u
}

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
        let labels = argmax_labels(logits);
        io::write_labels_png(&p.sem, &labels)?;
        io::write_palette_png(&dir.join(format!("sem_palette_{t:06}.png")), &labels)?;
        let d2 = out.depth2.as_ref().ok_or_else(|| missing("depth²"))?;
        io::write_exr(&p.uncert, &uncertainty(depth, d2, gamma), 0)?;
    }
    Ok(())
}

/// Writes `traj_est.txt` (estimated `T_wc = T_cw⁻¹`) and, when every frame
/// has one, `traj_gt.txt` (GT made relative to its first pose, SPEC §1).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmax_skips_channel_zero_and_breaks_ties_low() {
        // 2 pixels, 3 channels.
        let l = Image::from_vec(2, 1, 3, vec![9.0, 9.0, 1.0, 0.5, 1.0, 2.0]).unwrap();
        assert_eq!(argmax_labels(&l).data, vec![1, 2]);
        let u = uncertainty(
            &Image::filled(1, 1, 1, 2.0),
            &Image::filled(1, 1, 1, 4.01),
            100.0,
        );
        assert!((u.data[0] - 0.5).abs() < 1e-3);
    }
}
