//! `frames.csv` of a run: one row per processed frame with what the loop
//! did (tracking loss before/after, LOST, mapping, keyframe, map size and
//! wall times), so the run report plots the loop from the run folder
//! instead of parsing `log.txt` or re-running anything.
//!
//! Values not defined for a frame (tracking on frame 0, mapping losses on a
//! frame that was not mapped) are empty fields.

use super::system::FrameResult;
use crate::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// The header line (column names in order).
pub const HEADER: &str = "t,keyframe,mapped,lost,track_loss_before,track_loss_after,\
track_pixels,track_iterations,map_iterations,map_loss_before,map_loss_after,added,pruned,\
gaussians,tracking_s,mapping_s";

/// One row of `frames.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameRecord {
    /// Sequence position t (0-based).
    pub t: usize,
    pub keyframe: bool,
    /// A mapping round ran on this frame.
    pub mapped: bool,
    /// Tracking found no map coverage (the pose is the motion-model prediction).
    pub lost: bool,
    /// Tracking loss at the initial and at the best pose; NaN on frame 0.
    pub track_loss_before: f64,
    pub track_loss_after: f64,
    /// Pixels in the tracking loss and renders evaluated (0 on frame 0).
    pub track_pixels: usize,
    pub track_iterations: usize,
    /// Mapping iterations and total loss of the first and last iteration;
    /// 0 and NaN when the frame was not mapped.
    pub map_iterations: usize,
    pub map_loss_before: f64,
    pub map_loss_after: f64,
    /// Gaussians added (seeding or densification) and pruned.
    pub added: usize,
    pub pruned: usize,
    /// Map size after the frame.
    pub gaussians: usize,
    /// Wall time of tracking and of densify + mapping + pruning, seconds.
    pub tracking_s: f64,
    pub mapping_s: f64,
}

impl FrameRecord {
    /// The record of one processed frame.
    pub fn from_result(r: &FrameResult) -> Self {
        let nan = f64::NAN;
        Self {
            t: r.t,
            keyframe: r.keyframe,
            mapped: r.mapping.is_some(),
            lost: r.lost,
            track_loss_before: r.tracking.map_or(nan, |k| k.initial_loss),
            track_loss_after: r.tracking.map_or(nan, |k| k.loss),
            track_pixels: r.tracking.map_or(0, |k| k.pixels),
            track_iterations: r.tracking.map_or(0, |k| k.iterations),
            map_iterations: r.mapping.map_or(0, |m| m.iterations),
            map_loss_before: r.mapping.map_or(nan, |m| m.first.total),
            map_loss_after: r.mapping.map_or(nan, |m| m.last.total),
            added: r.added,
            pruned: r.pruned.transparent + r.pruned.too_big,
            gaussians: r.num_gaussians,
            tracking_s: r.tracking_seconds,
            mapping_s: r.mapping_seconds,
        }
    }

    fn csv_line(&self) -> String {
        // `{}` prints the shortest text that reads back to the same f64.
        let f = |v: f64| {
            if v.is_nan() {
                String::new()
            } else {
                v.to_string()
            }
        };
        let b = |v: bool| if v { "1" } else { "0" };
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.t,
            b(self.keyframe),
            b(self.mapped),
            b(self.lost),
            f(self.track_loss_before),
            f(self.track_loss_after),
            self.track_pixels,
            self.track_iterations,
            self.map_iterations,
            f(self.map_loss_before),
            f(self.map_loss_after),
            self.added,
            self.pruned,
            self.gaussians,
            f(self.tracking_s),
            f(self.mapping_s)
        )
    }
}

/// Writes `records` as CSV (header first) to `path`.
pub fn write_csv(path: &Path, records: &[FrameRecord]) -> Result<()> {
    let mut s = String::from(HEADER);
    s.push('\n');
    for r in records {
        let _ = writeln!(s, "{}", r.csv_line());
    }
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}

/// Reads a `frames.csv`. Errors name the file, line and column: a wrong
/// header, a wrong field count, a malformed or non-finite number, a flag
/// other than 0/1, or rows whose `t` does not increase (it skips the frames
/// a run left out under `dataset.on_bad_frame = "skip"`).
pub fn read_csv(path: &Path) -> Result<Vec<FrameRecord>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == HEADER => {}
        _ => {
            return Err(Error::parse(
                path,
                Some(1),
                format!("expected the header `{HEADER}`"),
            ));
        }
    }
    let names: Vec<&str> = HEADER.split(',').collect();
    let mut out = Vec::new();
    for (i, line) in lines {
        let ln = Some(i + 1);
        if line.trim().is_empty() {
            continue;
        }
        let v: Vec<&str> = line.split(',').map(str::trim).collect();
        if v.len() != names.len() {
            return Err(Error::parse(
                path,
                ln,
                format!("{} fields, expected {}", v.len(), names.len()),
            ));
        }
        let bad = |k: usize, what: &str| {
            Error::parse(
                path,
                ln,
                format!("column `{}`: {what} `{}`", names[k], v[k]),
            )
        };
        let int = |k: usize| v[k].parse::<usize>().map_err(|_| bad(k, "not a count"));
        let flag = |k: usize| match v[k] {
            "0" => Ok(false),
            "1" => Ok(true),
            _ => Err(bad(k, "not 0 or 1")),
        };
        // Empty = undefined for this frame; anything else must be finite.
        let num = |k: usize| -> Result<f64> {
            if v[k].is_empty() {
                return Ok(f64::NAN);
            }
            match v[k].parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(bad(k, "not a finite number")),
            }
        };
        let r = FrameRecord {
            t: int(0)?,
            keyframe: flag(1)?,
            mapped: flag(2)?,
            lost: flag(3)?,
            track_loss_before: num(4)?,
            track_loss_after: num(5)?,
            track_pixels: int(6)?,
            track_iterations: int(7)?,
            map_iterations: int(8)?,
            map_loss_before: num(9)?,
            map_loss_after: num(10)?,
            added: int(11)?,
            pruned: int(12)?,
            gaussians: int(13)?,
            tracking_s: num(14)?,
            mapping_s: num(15)?,
        };
        if let Some(prev) = out.last().map(|p: &FrameRecord| p.t) {
            if r.t <= prev {
                return Err(Error::parse(
                    path,
                    ln,
                    format!("frame t = {} after t = {prev} (rows in increasing t)", r.t),
                ));
            }
        }
        out.push(r);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t: usize) -> FrameRecord {
        FrameRecord {
            t,
            keyframe: t == 0,
            mapped: t == 0,
            lost: t == 1,
            track_loss_before: if t == 0 { f64::NAN } else { 1234.5 },
            track_loss_after: if t == 0 { f64::NAN } else { 0.1 + 0.2 },
            track_pixels: 10,
            track_iterations: 3,
            map_iterations: if t == 0 { 150 } else { 0 },
            map_loss_before: if t == 0 { 2.0 } else { f64::NAN },
            map_loss_after: if t == 0 { 1e-3 } else { f64::NAN },
            added: 7,
            pruned: 1,
            gaussians: 100 + t,
            tracking_s: 0.25,
            mapping_s: 1.0 / 3.0,
        }
    }

    #[test]
    fn round_trip_keeps_every_bit_and_nan() {
        let dir = std::env::temp_dir().join(format!("vcs_frame_log_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("frames.csv");
        let recs = vec![rec(0), rec(1)];
        write_csv(&p, &recs).unwrap();
        let back = read_csv(&p).unwrap();
        assert_eq!(back.len(), 2);
        assert!(back[0].track_loss_before.is_nan() && back[1].map_loss_after.is_nan());
        assert_eq!(back[1].track_loss_after, 0.1 + 0.2);
        assert_eq!(back[0].mapping_s, 1.0 / 3.0);
        // (NaN != NaN, so whole records compare by their text.)
        assert_eq!(back[1].csv_line(), recs[1].csv_line());
        assert_eq!(
            (back[1].lost, back[1].gaussians, back[0].map_iterations),
            (true, 101, 150)
        );

        let text = std::fs::read_to_string(&p).unwrap();
        for (bad, needle) in [
            (
                text.replacen(",1234.5,", ",x,", 1),
                ":3: column `track_loss_before`",
            ),
            (text.replacen("1,0,0,1,", "1,0,0,2,", 1), "column `lost`"),
            (text.replacen("\n1,", "\n0,", 1), "frame t = 0 after t = 0"),
            (text.replacen("t,", "frame,", 1), ":1:"),
            (text.replacen(",0.25,", ",", 1), "fields"),
        ] {
            std::fs::write(&p, bad).unwrap();
            let e = read_csv(&p).unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
