//! Trajectory metrics: ATE after rigid Umeyama alignment (the convention of
//! `evo_ape tum GT EST -a`), SplaTAM's compat "ATE", and per-step RPE.
//!
//! All poses here are camera-to-world `T_wc` (as in TUM files and datasets);
//! the camera centre is the translation of `T_wc`. Distances are reported in
//! centimetres, angles in degrees.

use crate::geom::Pose;
use crate::geom::tum::{Stamped, associate};
use crate::{Error, Result};
use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Summary statistics of a list of non-negative errors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    pub rmse: f64,
    pub mean: f64,
    /// Median; for an even count, the mean of the two middle values.
    pub median: f64,
    pub max: f64,
    /// Number of errors summarised.
    pub count: usize,
}

impl ErrorStats {
    /// Statistics of `errors` (summed in index order). Errors on an empty list.
    pub fn from_errors(errors: &[f64]) -> Result<Self> {
        if errors.is_empty() {
            return Err(Error::invalid("error list", "no values to summarise"));
        }
        let n = errors.len() as f64;
        let sum: f64 = errors.iter().sum();
        let sq: f64 = errors.iter().map(|e| e * e).sum();
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let m = sorted.len();
        let median = if m % 2 == 1 {
            sorted[m / 2]
        } else {
            0.5 * (sorted[m / 2 - 1] + sorted[m / 2])
        };
        Ok(Self {
            rmse: (sq / n).sqrt(),
            mean: sum / n,
            median,
            max: sorted[m - 1],
            count: m,
        })
    }

    fn scaled(self, s: f64) -> Self {
        Self {
            rmse: self.rmse * s,
            mean: self.mean * s,
            median: self.median * s,
            max: self.max * s,
            count: self.count,
        }
    }
}

/// A rigid transform `x -> R x + t` found by alignment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidAlignment {
    pub rotation: DMat3,
    pub translation: DVec3,
}

impl RigidAlignment {
    /// Applies the transform to a point.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }
}

/// Rigid (rotation + translation, no scale) least-squares alignment of
/// `source` onto `target` (Umeyama 1991): minimises `Σ |target_i − (R source_i + t)|²`.
/// The SVD of the cross-covariance is computed with faer; the reflection fix
/// (`S = diag(1, 1, sign(det U det V))`) keeps `R` a proper rotation.
/// Errors on empty or differently sized inputs, or non-finite points.
pub fn umeyama_rigid(source: &[DVec3], target: &[DVec3]) -> Result<RigidAlignment> {
    if source.len() != target.len() {
        return Err(Error::invalid(
            "alignment input",
            format!("{} source vs {} target points", source.len(), target.len()),
        ));
    }
    if source.is_empty() {
        return Err(Error::invalid("alignment input", "no points"));
    }
    if source.iter().chain(target).any(|p| !p.is_finite()) {
        return Err(Error::invalid("alignment input", "non-finite point"));
    }
    let n = source.len() as f64;
    let mu_s = source.iter().fold(DVec3::ZERO, |a, &p| a + p) / n;
    let mu_t = target.iter().fold(DVec3::ZERO, |a, &p| a + p) / n;
    // Cross-covariance Σ = 1/n Σ (t_i − μ_t)(s_i − μ_s)ᵀ, row i col j.
    let mut cov = [[0.0f64; 3]; 3];
    for (s, t) in source.iter().zip(target) {
        let (ds, dt) = (*s - mu_s, *t - mu_t);
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c += dt[i] * ds[j];
            }
        }
    }
    let m = faer::Mat::<f64>::from_fn(3, 3, |i, j| cov[i][j] / n);
    let svd = m
        .svd()
        .map_err(|e| Error::invalid("alignment", format!("SVD did not converge: {e:?}")))?;
    let (u, v) = (svd.U(), svd.V());
    let to_glam = |a: faer::MatRef<'_, f64>| {
        DMat3::from_cols(
            DVec3::new(*a.get(0, 0), *a.get(1, 0), *a.get(2, 0)),
            DVec3::new(*a.get(0, 1), *a.get(1, 1), *a.get(2, 1)),
            DVec3::new(*a.get(0, 2), *a.get(1, 2), *a.get(2, 2)),
        )
    };
    let (u, v) = (to_glam(u), to_glam(v));
    let sign = if u.determinant() * v.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let s = DMat3::from_diagonal(DVec3::new(1.0, 1.0, sign));
    let rotation = u * s * v.transpose();
    let translation = mu_t - rotation * mu_s;
    Ok(RigidAlignment {
        rotation,
        translation,
    })
}

/// Absolute trajectory error of camera centres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ate {
    /// Position errors (cm) after rigid Umeyama alignment of the estimated
    /// centres onto GT: `rmse` is the TUM / `evo_ape -a` ATE.
    pub cm: ErrorStats,
    /// SplaTAM's printed "ATE RMSE" (cm), a compat value: both trajectories
    /// are made relative to their first pose, the translation columns of the
    /// world-to-camera matrices are rigidly aligned and the MEAN error is taken.
    pub splatam_compat_cm: f64,
}

/// The ATE alignment of a trajectory pair, pose by pose: what [`ate`]
/// summarises, kept per pose for plots.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignedPoses {
    /// Rigid transform taking estimated camera centres onto GT (world frame).
    pub alignment: RigidAlignment,
    /// Aligned estimated camera centres, metres (GT world frame).
    pub est_centres: Vec<DVec3>,
    /// Per pose: `|c_gt − (R c_est + t)|`, metres.
    pub position_m: Vec<f64>,
    /// Per pose: angle of `R_gt⁻¹ (R R_est)`, degrees (evo's APE rotation part).
    pub rotation_deg: Vec<f64>,
}

/// Aligns `est` onto `gt` (both camera-to-world, paired by index) as [`ate`]
/// does and returns the per-pose errors.
pub fn align_poses(gt: &[Pose], est: &[Pose]) -> Result<AlignedPoses> {
    check_pairs(gt, est)?;
    let gc: Vec<DVec3> = gt.iter().map(|p| p.translation).collect();
    let ec: Vec<DVec3> = est.iter().map(|p| p.translation).collect();
    let alignment = umeyama_rigid(&ec, &gc)?;
    let est_centres: Vec<DVec3> = ec.iter().map(|&c| alignment.apply(c)).collect();
    let position_m = est_centres
        .iter()
        .zip(&gc)
        .map(|(e, g)| (*g - *e).length())
        .collect();
    let r = DQuat::from_mat3(&alignment.rotation);
    let rotation_deg = gt
        .iter()
        .zip(est)
        .map(|(g, e)| {
            let d = Pose {
                rotation: g.rotation.inverse() * r * e.rotation,
                translation: DVec3::ZERO,
            };
            d.rotation_angle().to_degrees()
        })
        .collect();
    Ok(AlignedPoses {
        alignment,
        est_centres,
        position_m,
        rotation_deg,
    })
}

/// ATE of `est` against `gt` (both camera-to-world, paired by index).
pub fn ate(gt: &[Pose], est: &[Pose]) -> Result<Ate> {
    let cm = ErrorStats::from_errors(&align_poses(gt, est)?.position_m)?.scaled(100.0);
    // Compat: translation columns of T_cw = (T_wc0⁻¹ T_wc)⁻¹ for both.
    let w2c_t = |traj: &[Pose]| -> Vec<DVec3> {
        let inv0 = traj[0].inverse();
        traj.iter()
            .map(|p| inv0.compose(p).inverse().translation)
            .collect()
    };
    let compat = ErrorStats::from_errors(&aligned_errors(&w2c_t(est), &w2c_t(gt))?)?;
    Ok(Ate {
        cm,
        splatam_compat_cm: compat.mean * 100.0,
    })
}

fn aligned_errors(src: &[DVec3], dst: &[DVec3]) -> Result<Vec<f64>> {
    let a = umeyama_rigid(src, dst)?;
    Ok(src
        .iter()
        .zip(dst)
        .map(|(s, d)| (*d - a.apply(*s)).length())
        .collect())
}

fn check_pairs(gt: &[Pose], est: &[Pose]) -> Result<()> {
    if gt.len() != est.len() {
        return Err(Error::invalid(
            "trajectory pairs",
            format!("{} GT vs {} estimated poses", gt.len(), est.len()),
        ));
    }
    if gt.is_empty() {
        return Err(Error::invalid("trajectory pairs", "no poses"));
    }
    if let Some(i) = gt
        .iter()
        .zip(est)
        .position(|(g, e)| !g.is_finite() || !e.is_finite())
    {
        return Err(Error::invalid(
            "trajectory pairs",
            format!("non-finite pose at pair {i}"),
        ));
    }
    Ok(())
}

/// Relative pose error over consecutive pairs (delta = 1 step).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rpe {
    /// Translation error per step, cm.
    pub translation_cm: ErrorStats,
    /// Rotation error per step, degrees.
    pub rotation_deg: ErrorStats,
}

/// RPE: for each step i → i+1, `E = (G_i⁻¹ G_{i+1})⁻¹ (P_i⁻¹ P_{i+1})` with
/// G = GT and P = estimate (camera-to-world); translation error `|t(E)|`,
/// rotation error `angle(E)`. No alignment (RPE is frame invariant). Needs ≥ 2 poses.
pub fn rpe(gt: &[Pose], est: &[Pose]) -> Result<Rpe> {
    let (te, re) = rpe_steps(gt, est)?;
    Ok(Rpe {
        translation_cm: ErrorStats::from_errors(&te)?,
        rotation_deg: ErrorStats::from_errors(&re)?,
    })
}

/// The per-step errors [`rpe`] summarises: for step i → i+1 (entry i), the
/// translation error in cm and the rotation error in degrees.
pub fn rpe_steps(gt: &[Pose], est: &[Pose]) -> Result<(Vec<f64>, Vec<f64>)> {
    check_pairs(gt, est)?;
    if gt.len() < 2 {
        return Err(Error::invalid(
            "trajectory pairs",
            "RPE needs at least 2 poses",
        ));
    }
    let (mut te, mut re) = (Vec::new(), Vec::new());
    for i in 0..gt.len() - 1 {
        let dg = gt[i].inverse().compose(&gt[i + 1]);
        let de = est[i].inverse().compose(&est[i + 1]);
        let e = dg.inverse().compose(&de);
        te.push(e.translation.length() * 100.0);
        re.push(e.rotation_angle().to_degrees());
    }
    Ok((te, re))
}

/// Pairs each GT entry with the estimate nearest in time (within `max_dt` s).
/// Returns `(gt_index, est_index)` in GT order. Errors when a GT entry has no
/// estimate, when two GT entries share one estimate, or when nothing matches.
/// `est_name` names the estimate file in messages.
pub fn associate_pairs(
    gt: &[Stamped],
    est: &[Stamped],
    max_dt: f64,
    est_name: &str,
) -> Result<Vec<(usize, usize)>> {
    if !(max_dt.is_finite() && max_dt >= 0.0) {
        return Err(Error::config(
            "max_dt",
            format!("{max_dt} is not a finite value ≥ 0"),
        ));
    }
    let qs: Vec<f64> = gt.iter().map(|s| s.timestamp).collect();
    let rs: Vec<f64> = est.iter().map(|s| s.timestamp).collect();
    let m = associate(&qs, &rs, max_dt);
    let mut used = vec![usize::MAX; est.len()];
    let mut out = Vec::with_capacity(gt.len());
    for (i, j) in m.into_iter().enumerate() {
        let Some(j) = j else {
            return Err(Error::invalid(
                est_name,
                format!(
                    "no pose within {max_dt} s of GT frame {i} (timestamp {:.6})",
                    gt[i].timestamp
                ),
            ));
        };
        if used[j] != usize::MAX {
            return Err(Error::invalid(
                est_name,
                format!(
                    "pose at timestamp {:.6} is the nearest for GT frames {} and {i}: \
                     timestamps must be distinct and one per frame",
                    est[j].timestamp, used[j]
                ),
            ));
        }
        used[j] = i;
        out.push((i, j));
    }
    if out.is_empty() {
        return Err(Error::invalid(est_name, "no timestamps overlap with GT"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_hand_case() {
        // errors 3, 4: rmse = sqrt(12.5), mean 3.5, median 3.5, max 4.
        let s = ErrorStats::from_errors(&[3.0, 4.0]).unwrap();
        assert!((s.rmse - 12.5f64.sqrt()).abs() < 1e-15);
        assert_eq!((s.mean, s.median, s.max, s.count), (3.5, 3.5, 4.0, 2));
        assert!(ErrorStats::from_errors(&[]).is_err());
    }

    #[test]
    fn umeyama_recovers_rotation() {
        let r = DMat3::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 2.5);
        let t = DVec3::new(0.3, -4.0, 1.0);
        let src = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.2),
            DVec3::new(0.0, 2.0, -1.0),
            DVec3::new(0.5, 0.5, 3.0),
        ];
        let dst: Vec<DVec3> = src.iter().map(|p| r * *p + t).collect();
        let a = umeyama_rigid(&src, &dst).unwrap();
        assert!(
            (a.rotation - r)
                .abs()
                .to_cols_array()
                .iter()
                .all(|v| *v < 1e-12)
        );
        assert!((a.translation - t).length() < 1e-12);
    }

    #[test]
    fn aligned_poses_undo_a_rigid_motion_and_keep_a_rotation_error() {
        let gt: Vec<Pose> = (0..12)
            .map(|i| {
                let s = i as f64;
                Pose::exp(&[
                    0.1 * s,
                    0.02 * s * s,
                    -0.05 * s,
                    0.03 * s,
                    -0.02 * s,
                    0.01 * s,
                ])
            })
            .collect();
        // The estimate is GT in another world frame: every error is 0.
        let m = Pose::exp(&[0.4, -1.0, 2.0, 0.3, 0.5, -0.2]);
        let est: Vec<Pose> = gt.iter().map(|g| m.compose(g)).collect();
        let a = align_poses(&gt, &est).unwrap();
        assert!(a.position_m.iter().all(|e| *e < 1e-9), "{:?}", a.position_m);
        // 2 acos|w| resolves angles to about 1e-6 degrees.
        assert!(
            a.rotation_deg.iter().all(|e| *e < 1e-5),
            "{:?}",
            a.rotation_deg
        );
        assert!((a.est_centres[5] - gt[5].translation).length() < 1e-9);
        // Turning one camera about its own centre adds exactly that angle.
        let mut est2 = est.clone();
        est2[3] = est2[3].compose(&Pose::exp(&[0.0, 0.0, 0.0, 0.0, 0.1, 0.0]));
        let b = align_poses(&gt, &est2).unwrap();
        assert!((b.rotation_deg[3] - 0.1f64.to_degrees()).abs() < 1e-5);
        assert!(b.position_m[3] < 1e-9 && b.rotation_deg[4] < 1e-5);
        // ate() summarises the same errors; rpe_steps has one entry per step.
        let ate_cm = ate(&gt, &est2).unwrap().cm;
        let direct = ErrorStats::from_errors(&b.position_m)
            .unwrap()
            .scaled(100.0);
        assert_eq!(ate_cm, direct);
        let (te, re) = rpe_steps(&gt, &est2).unwrap();
        assert_eq!((te.len(), re.len()), (11, 11));
        assert!(re[2] > 5.0 && re[0] < 1e-5);
    }

    #[test]
    fn reflection_is_not_returned() {
        // Target is a mirror image: the best proper rotation has det +1.
        let src = [
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(0.0, 0.0, 0.0),
        ];
        let dst: Vec<DVec3> = src.iter().map(|p| DVec3::new(p.x, p.y, -p.z)).collect();
        let a = umeyama_rigid(&src, &dst).unwrap();
        assert!((a.rotation.determinant() - 1.0).abs() < 1e-12);
    }
}
