//! Where the loop's time goes: wall-clock seconds per stage of tracking and
//! mapping, accumulated over frames. Printed by `vcs-slam bench` and at the
//! end of `log.txt`, so anyone can see the split of their own run.

/// Tracking stages, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrackTimes {
    /// Forward renders (colour, depth, silhouette).
    pub render: f64,
    /// Mask, loss value and its image gradients; for the Gauss–Newton step
    /// also the per-pixel pose Jacobians and the normal equations.
    pub loss: f64,
    /// Backward passes to the pose gradient.
    pub backward: f64,
    /// Pose updates (Adam step or the damped Gauss–Newton solve).
    pub optimiser: f64,
}

/// Mapping stages, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapTimes {
    /// Densification: the render at the tracked pose, the mask, seeding.
    pub densify: f64,
    /// Overlap sampling and keyframe-window selection.
    pub keyframes: f64,
    /// The window's visibility test and moving the visible Gaussians into
    /// and out of the round's sub-map.
    pub cull: f64,
    /// Forward renders of window frames.
    pub render: f64,
    /// Mapping loss (depth, colour, SSIM, semantics) and its image gradients.
    pub loss: f64,
    /// Backward passes to the parameter gradients.
    pub backward: f64,
    /// Adam steps on every parameter group.
    pub optimiser: f64,
    /// Pruning and the map check after the round.
    pub prune: f64,
}

impl TrackTimes {
    pub fn total(&self) -> f64 {
        self.render + self.loss + self.backward + self.optimiser
    }
    pub fn add(&mut self, o: &TrackTimes) {
        self.render += o.render;
        self.loss += o.loss;
        self.backward += o.backward;
        self.optimiser += o.optimiser;
    }
}

impl MapTimes {
    pub fn total(&self) -> f64 {
        self.densify
            + self.keyframes
            + self.cull
            + self.render
            + self.loss
            + self.backward
            + self.optimiser
            + self.prune
    }
    pub fn add(&mut self, o: &MapTimes) {
        self.densify += o.densify;
        self.keyframes += o.keyframes;
        self.cull += o.cull;
        self.render += o.render;
        self.loss += o.loss;
        self.backward += o.backward;
        self.optimiser += o.optimiser;
        self.prune += o.prune;
    }
}

/// The split as text: per stage, milliseconds per frame and share of the
/// stage group, for `frames` frames.
pub fn breakdown(track: &TrackTimes, map: &MapTimes, frames: usize) -> String {
    let n = frames.max(1) as f64;
    let row = |name: &str, s: f64, total: f64| {
        let share = if total > 0.0 { 100.0 * s / total } else { 0.0 };
        format!("  {name:<18} {:9.1} ms/frame {share:5.1} %\n", 1e3 * s / n)
    };
    let (tt, mt) = (track.total(), map.total());
    let mut out = format!("tracking {:.1} ms/frame\n", 1e3 * tt / n);
    out += &row("render", track.render, tt);
    out += &row("loss + jacobians", track.loss, tt);
    out += &row("backward", track.backward, tt);
    out += &row("optimiser", track.optimiser, tt);
    out += &format!("mapping {:.1} ms/frame\n", 1e3 * mt / n);
    out += &row("densify", map.densify, mt);
    out += &row("keyframe window", map.keyframes, mt);
    out += &row("window culling", map.cull, mt);
    out += &row("render", map.render, mt);
    out += &row("loss", map.loss, mt);
    out += &row("backward", map.backward, mt);
    out += &row("optimiser", map.optimiser, mt);
    out += &row("prune + check", map.prune, mt);
    out.pop();
    out
}
