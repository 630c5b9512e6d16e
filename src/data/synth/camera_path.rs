//! A smooth handheld-like camera path inside the room.
//!
//! Position: a deformed closed ellipse inside the layout's free rectangle,
//! walked at a constant arc-length speed (`path.speed` metres per frame),
//! plus a height wave and low-frequency 3D hand jitter (sums of sines with
//! periods of 3–9 s at 30 fps). Orientation: the camera looks across the
//! room, away from its side of the ellipse (so it sees the far walls and the
//! furniture in front of them rather than a wall at arm's length), with a yaw
//! that wanders by up to `path.look_wander` degrees, a pitch that looks
//! slightly down and a small roll. The mean turning rate is then
//! 360° · speed / perimeter (about 0.6–0.9° per frame for the benchmark rooms). Everything is a smooth function of the frame index, so
//! velocities and accelerations are bounded. Every position is checked to
//! keep `path.margin` metres from walls and furniture bounding boxes.

use super::config::PathConfig;
use super::scene::Scene;
use crate::geom::Pose;
use crate::{Error, Result};
use glam::{DMat3, DQuat, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// Camera-to-room poses (OpenCV camera axes) for `frames` frames.
pub fn camera_to_room(
    scene: &Scene,
    cfg: &PathConfig,
    frames: usize,
    seed: u64,
) -> Result<Vec<Pose>> {
    let mut rng = ChaCha8Rng::seed_from_u64(super::mix_seed(seed, 0xca3e, 0));
    let mut phase = || rng.random_range(0.0..TAU);
    let [x0, y0, x1, y1] = scene.free.map(f64::from);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (a, b) = (0.42 * (x1 - x0), 0.42 * (y1 - y0));
    let (p1, p2, p3) = (phase(), phase(), phase());
    let curve = |s: f64| {
        DVec3::new(
            cx + a * s.cos() + 0.12 * a * (2.0 * s + p1).cos(),
            cy + b * s.sin() + 0.12 * b * (3.0 * s + p2).sin(),
            0.08 * (2.0 * s + p3).sin(),
        )
    };
    // Arc-length table of the horizontal curve for constant-speed walking.
    const M: usize = 4096;
    let mut cum = Vec::with_capacity(M + 1);
    cum.push(0.0f64);
    let mut prev = curve(0.0);
    for j in 1..=M {
        let q = curve(TAU * j as f64 / M as f64);
        let step = ((q.x - prev.x).powi(2) + (q.y - prev.y).powi(2)).sqrt();
        cum.push(cum[j - 1] + step);
        prev = q;
    }
    let total = cum[M];
    let start = rng.random_range(0.0..total);
    let param_at = |dist: f64| {
        let d = dist.rem_euclid(total);
        let j = cum.partition_point(|&c| c <= d).clamp(1, M);
        let f = (d - cum[j - 1]) / (cum[j] - cum[j - 1]).max(1e-12);
        TAU * (j as f64 - 1.0 + f) / M as f64
    };
    let jit_ph: Vec<f64> = (0..9).map(|_| rng.random_range(0.0..TAU)).collect();
    let ang_ph: Vec<f64> = (0..5).map(|_| rng.random_range(0.0..TAU)).collect();
    let periods = [97.0, 157.0, 263.0];
    let weights = [0.5, 0.3, 0.2];
    let (speed, wander) = (cfg.speed as f64, (cfg.look_wander as f64).to_radians());
    let (height, jitter, margin) = (cfg.height as f64, cfg.jitter as f64, cfg.margin as f64);

    let mut out = Vec::with_capacity(frames);
    let frame_step = cfg.frame_step as f64;
    for i in 0..frames {
        let t = i as f64 * frame_step;
        let dist = start + speed * t;
        let mut p = curve(param_at(dist));
        p.z += height;
        for axis in 0..3 {
            let mut j = 0.0;
            for k in 0..3 {
                j += weights[k] * (TAU * t / periods[k] + jit_ph[3 * axis + k]).sin();
            }
            p[axis] += jitter * j;
        }
        // Looking back across the ellipse, at the angle of the walked arc-length
        // fraction (not the curve parameter) so the turn rate is constant.
        let away = TAU * (dist / total) + std::f64::consts::PI;
        let yaw = away
            + wander
                * (0.75 * (TAU * t / 300.0 + ang_ph[0]).sin()
                    + 0.25 * (TAU * t / 150.0 + ang_ph[1]).sin());
        let pitch = -0.15
            + 0.12 * (TAU * t / 311.0 + ang_ph[2]).sin()
            + 0.03 * (TAU * t / 83.0 + ang_ph[3]).sin();
        let roll = 0.035 * (TAU * t / 173.0 + ang_ph[4]).sin();
        let pose = look(p, yaw, pitch, roll)?;
        let c = scene.clearance(p.as_vec3()) as f64;
        if c < margin {
            return Err(Error::config(
                "path",
                format!(
                    "frame {i}: camera at ({:.2}, {:.2}, {:.2}) is {c:.2} m from a wall or \
                     furniture, below path.margin = {margin} (lower path.jitter, \
                     scene.furniture_jitter or path.margin, or change path.height)",
                    p.x, p.y, p.z
                ),
            ));
        }
        out.push(pose);
    }
    Ok(out)
}

/// Camera-to-room pose at `p` looking along (yaw, pitch) in the room's z-up
/// frame, rolled about the viewing axis. Camera axes: x right, y down, z forward.
fn look(p: DVec3, yaw: f64, pitch: f64, roll: f64) -> Result<Pose> {
    let f = DVec3::new(
        pitch.cos() * yaw.cos(),
        pitch.cos() * yaw.sin(),
        pitch.sin(),
    );
    let right = f.cross(DVec3::Z).normalize();
    let down = f.cross(right);
    let (s, c) = roll.sin_cos();
    let r2 = right * c + down * s;
    let d2 = down * c - right * s;
    let m = DMat3::from_cols(r2, d2, f);
    Pose::new(DQuat::from_mat3(&m), p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_axes_are_opencv() {
        // Looking along +x with z up: camera x (right) = -y, camera y (down) = -z.
        let p = look(DVec3::ZERO, 0.0, 0.0, 0.0).unwrap();
        let r = p.rotation_matrix();
        assert!((r.x_axis - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12);
        assert!((r.y_axis - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12);
        assert!((r.z_axis - DVec3::X).length() < 1e-12);
    }
}
