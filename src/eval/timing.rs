//! Wall-clock timing of the SLAM loop and the FPS figures of docs/CONVENTIONS.md §5:
//! tracking FPS = frames / tracking time, mapping FPS = frames / mapping time,
//! SLAM FPS = frames / total time (all times in seconds of wall clock).

use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Peak resident set size of this process in bytes (`VmHWM` of
/// `/proc/self/status`); `None` where the kernel does not report it.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// A started stopwatch.
#[derive(Clone, Copy, Debug)]
pub struct Timer(Instant);

impl Timer {
    /// Starts now.
    pub fn start() -> Self {
        Self(Instant::now())
    }
    /// Seconds since start.
    pub fn elapsed_s(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
    /// Adds the seconds since the start or the previous lap to `slot` and
    /// restarts: consecutive laps split a span into stages with no gaps.
    pub fn lap(&mut self, slot: &mut f64) {
        let now = Instant::now();
        *slot += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}

/// Accumulated wall time per SLAM phase, in seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Frames processed (the FPS numerator).
    pub frames: usize,
    pub tracking_s: f64,
    pub mapping_s: f64,
    /// Whole loop, including I/O and everything outside tracking and mapping.
    pub total_s: f64,
}

/// Frames per second, NaN when no time was recorded.
fn fps(frames: usize, s: f64) -> f64 {
    if s > 0.0 { frames as f64 / s } else { f64::NAN }
}

impl PhaseTimes {
    pub fn new() -> Self {
        Self::default()
    }
    /// Runs `f`, adding its wall time to tracking.
    pub fn track<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let t = Timer::start();
        let r = f();
        self.tracking_s += t.elapsed_s();
        r
    }
    /// Runs `f`, adding its wall time to mapping.
    pub fn map<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let t = Timer::start();
        let r = f();
        self.mapping_s += t.elapsed_s();
        r
    }
    /// Adds a measured duration to tracking.
    pub fn add_tracking(&mut self, d: Duration) {
        self.tracking_s += d.as_secs_f64();
    }
    /// Adds a measured duration to mapping.
    pub fn add_mapping(&mut self, d: Duration) {
        self.mapping_s += d.as_secs_f64();
    }
    /// Records the total loop time (seconds) and frame count at the end.
    pub fn finish(&mut self, frames: usize, total: &Timer) {
        self.frames = frames;
        self.total_s = total.elapsed_s();
    }
    pub fn tracking_fps(&self) -> f64 {
        fps(self.frames, self.tracking_s)
    }
    pub fn mapping_fps(&self) -> f64 {
        fps(self.frames, self.mapping_s)
    }
    pub fn slam_fps(&self) -> f64 {
        fps(self.frames, self.total_s)
    }
    /// The figures as a serialisable record.
    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            times: *self,
            tracking_fps: self.tracking_fps(),
            mapping_fps: self.mapping_fps(),
            slam_fps: self.slam_fps(),
        }
    }
}

/// Phase times with the derived FPS values (for `metrics.json`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingSummary {
    pub times: PhaseTimes,
    pub tracking_fps: f64,
    pub mapping_fps: f64,
    pub slam_fps: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_definitions() {
        let p = PhaseTimes {
            frames: 100,
            tracking_s: 4.0,
            mapping_s: 10.0,
            total_s: 20.0,
        };
        assert_eq!(
            (p.tracking_fps(), p.mapping_fps(), p.slam_fps()),
            (25.0, 10.0, 5.0)
        );
        assert!(PhaseTimes::new().slam_fps().is_nan());
        let mut q = PhaseTimes::new();
        let v = q.track(|| 7);
        q.add_mapping(Duration::from_millis(1500));
        assert_eq!(v, 7);
        assert!(q.tracking_s >= 0.0 && (q.mapping_s - 1.5).abs() < 1e-12);
    }
}
