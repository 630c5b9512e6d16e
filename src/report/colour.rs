//! Colours of the report: the fixed colours of the plots and the ramps that
//! turn a value in [0, 1] into a colour (errors, depth, uncertainty).

/// 8-bit RGB.
pub type Rgb = [u8; 3];

/// A piecewise-linear colour ramp over evenly spaced stops.
#[derive(Clone, Copy, Debug)]
pub struct Ramp(&'static [Rgb]);

/// Per-frame errors: blue (small) → green → yellow → red (large).
pub const ERROR: Ramp = Ramp(&[[33, 102, 172], [27, 158, 119], [230, 171, 2], [215, 25, 28]]);

/// Depth: dark purple (near) → teal → yellow (far), as viridis.
pub const DEPTH: Ramp = Ramp(&[
    [68, 1, 84],
    [59, 82, 139],
    [33, 145, 140],
    [94, 201, 98],
    [253, 231, 37],
]);

/// Uncertainty 1 − C: black (certain) → red → yellow → white (uncertain).
pub const UNCERTAINTY: Ramp = Ramp(&[[0, 0, 0], [180, 30, 20], [250, 200, 40], [255, 255, 255]]);

impl Ramp {
    /// The colour at `f` (clamped to [0, 1]; NaN gives the first stop).
    pub fn at(&self, f: f64) -> Rgb {
        let f = if f.is_nan() { 0.0 } else { f.clamp(0.0, 1.0) };
        let n = self.0.len() - 1;
        let x = f * n as f64;
        let i = (x.floor() as usize).min(n - 1);
        let w = x - i as f64;
        let (a, b) = (self.0[i], self.0[i + 1]);
        std::array::from_fn(|k| (a[k] as f64 + w * (b[k] as f64 - a[k] as f64)).round() as u8)
    }
}

/// Plot background.
pub const BACKGROUND: Rgb = [255, 255, 255];
/// Ground-truth path and GT series.
pub const GT: Rgb = [120, 120, 120];
/// Estimate when it has no error colour (no GT).
pub const ESTIMATE: Rgb = [33, 102, 172];
/// Start marker (filled circle).
pub const START: Rgb = [0, 170, 60];
/// End marker (filled square).
pub const END: Rgb = [200, 0, 160];
/// Keyframe marker (ring).
pub const KEYFRAME: Rgb = [0, 0, 0];
/// Frames where tracking was LOST.
pub const LOST: Rgb = [230, 40, 40];
/// Frames without an evaluated GT pose.
pub const NO_GT: Rgb = [200, 200, 200];
/// Second series of a panel (after-values, RPE, mapping).
pub const SECOND: Rgb = [230, 120, 0];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_ends_and_middle() {
        assert_eq!(ERROR.at(0.0), [33, 102, 172]);
        assert_eq!(ERROR.at(1.0), [215, 25, 28]);
        assert_eq!(ERROR.at(2.0), [215, 25, 28]);
        assert_eq!(ERROR.at(f64::NAN), [33, 102, 172]);
        // Halfway between stops 1 and 2 of 4.
        assert_eq!(ERROR.at(0.5), [129, 165, 61]);
        assert_eq!(UNCERTAINTY.at(1.0 / 3.0), [180, 30, 20]);
    }
}
