//! The online loop (SplaTAM schedule with VCS-SLAM's mapping interval):
//! frame 0 seeds the map; every frame t ≥ 1 is tracked; every N frames the
//! map is densified at the tracked pose, optimised over a keyframe window
//! and pruned; frame 0 and every 5th frame become keyframes.

use super::config::SlamConfig;
use super::densify::{PruneStats, cap_mask, densify_mask, prune};
use super::keyframes::{Keyframe, sample_points, select_window};
use super::mapper::{MappingStats, map_round, new_content_round};
use super::stages::{MapTimes, TrackTimes};
use super::tracker::{TrackResult, constant_velocity, track};
use crate::data::Frame;
use crate::eval::timing::Timer;
use crate::geom::{Intrinsics, Pose};
use crate::map::GaussianMap;
use crate::map::gaussians::SeedOptions;
use crate::render::{Rasterizer, RenderOutput, RenderRequest};
use crate::{Error, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// What happened on one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameResult {
    /// Sequence position t (0-based, order of `process` calls).
    pub t: usize,
    /// Estimated world-to-camera pose (world = first camera frame).
    pub pose_cw: Pose,
    /// Tracking outcome (`None` on frame 0).
    pub tracking: Option<TrackResult>,
    /// True when tracking found no pixel where the map covers the frame;
    /// the pose is then the motion-model prediction.
    pub lost: bool,
    /// Mapping round statistics when this frame was mapped.
    pub mapping: Option<MappingStats>,
    /// Gaussians added (seeding or densification).
    pub added: usize,
    pub pruned: PruneStats,
    /// Map size after this frame.
    pub num_gaussians: usize,
    /// When `map.max_gaussians` limited this frame's seeding or
    /// densification: the number of candidate pixels (`added` were added).
    pub limited_from: Option<usize>,
    pub keyframe: bool,
    /// Wall time of tracking and of densify + mapping + pruning, seconds.
    pub tracking_seconds: f64,
    pub mapping_seconds: f64,
}

/// Accumulated wall time (seconds) and frame count.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    pub frames: usize,
    pub tracking_seconds: f64,
    pub mapping_seconds: f64,
    pub total_seconds: f64,
    /// Tracking time split by stage.
    pub track: TrackTimes,
    /// Mapping time split by stage.
    pub map: MapTimes,
}

impl Timing {
    /// The per-stage split as text (milliseconds per frame and shares).
    pub fn breakdown(&self) -> String {
        super::stages::breakdown(&self.track, &self.map, self.frames)
    }

    /// Frames per second of tracking, mapping and the whole loop (docs/CONVENTIONS.md §5).
    pub fn fps(&self) -> (f64, f64, f64) {
        let f = self.frames as f64;
        let d = |s: f64| if s > 0.0 { f / s } else { f64::NAN };
        (
            d(self.tracking_seconds),
            d(self.mapping_seconds),
            d(self.total_seconds),
        )
    }
}

/// The online SLAM system. Feed frames in order with [`System::process`].
pub struct System {
    cfg: SlamConfig,
    intr: Intrinsics,
    map: GaussianMap,
    keyframes: Vec<Keyframe>,
    poses_cw: Vec<Pose>,
    rng: ChaCha8Rng,
    scene_radius: f32,
    timing: Timing,
    /// The last frame, kept until a later frame is mapped, for [`System::finish`].
    pending: Option<Keyframe>,
    /// Sequence position of the latest mapped frame (the seeding one at first).
    last_mapped: usize,
    /// Mean tracking loss per masked pixel of the first frame tracked after
    /// `last_mapped` (`mapping.residual_trigger`); `None` until that frame.
    residual_reference: Option<f64>,
    /// Renders for tracking, densification and mapping, reusing its
    /// buffers from frame to frame.
    rasterizer: Rasterizer,
    /// Candidate count of the latest seeding or densification when
    /// `map.max_gaussians` limited it (reported, not state: reset each round).
    limited_from: Option<usize>,
}

/// The state [`System`] carries from one frame to the next, beyond its
/// config and intrinsics: what a checkpoint must hold to continue a run with
/// the same bits (`slam::checkpoint`). Scratch buffers are not part of it.
#[derive(Clone, Debug)]
pub struct SystemState {
    pub map: GaussianMap,
    pub keyframes: Vec<Keyframe>,
    /// World-to-camera pose of every frame so far (skipped frames included:
    /// their motion-model prediction), in order.
    pub poses_cw: Vec<Pose>,
    /// The mapping-frame sampler, as (seed, stream, word position) of ChaCha8.
    pub rng: RngState,
    /// Metres; 0 before the map is seeded.
    pub scene_radius: f32,
    pub timing: Timing,
    /// The last frame when it was not mapped (for [`System::finish`]).
    pub pending: Option<Keyframe>,
    /// Sequence position of the latest mapped frame (0 before any).
    pub last_mapped: usize,
    /// Mean tracking loss per masked pixel of the first frame tracked after
    /// `last_mapped`, the residual trigger's reference (`None` before it).
    pub residual_reference: Option<f64>,
}

/// The exact position of a ChaCha8 generator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    /// Position in 32-bit words (68 significant bits).
    pub word_pos: u128,
}

impl RngState {
    fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }
    fn rng(&self) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos(self.word_pos);
        r
    }
}

impl System {
    /// A system for frames with intrinsics `intr` and `num_classes` semantic
    /// channels C (class id k = channel k, 0 = unlabelled; 0 disables semantics).
    pub fn new(cfg: SlamConfig, intr: Intrinsics, num_classes: usize) -> Result<Self> {
        cfg.validate()?;
        intr.validate()?;
        let map = GaussianMap::new(cfg.map.scale_kind, num_classes);
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let rasterizer = Rasterizer::new(cfg.render.backend)?;
        Ok(Self {
            cfg,
            intr,
            map,
            keyframes: Vec::new(),
            poses_cw: Vec::new(),
            rng,
            scene_radius: 0.0,
            timing: Timing::default(),
            pending: None,
            last_mapped: 0,
            residual_reference: None,
            rasterizer,
            limited_from: None,
        })
    }

    /// The rasterizer every stage renders with (its backend, device and
    /// host–device traffic).
    pub fn rasterizer(&self) -> &Rasterizer {
        &self.rasterizer
    }

    /// A copy of the state carried between frames (see [`SystemState`]).
    pub fn state(&self) -> SystemState {
        SystemState {
            map: self.map.clone(),
            keyframes: self.keyframes.clone(),
            poses_cw: self.poses_cw.clone(),
            rng: RngState::of(&self.rng),
            scene_radius: self.scene_radius,
            timing: self.timing,
            pending: self.pending.clone(),
            last_mapped: self.last_mapped,
            residual_reference: self.residual_reference,
        }
    }

    /// A system that continues from `state` (taken by [`System::state`] from
    /// a system with the same config, intrinsics and class count): fed the
    /// same later frames it gives the same bits as the original would.
    /// Errors when the state does not fit the config or the intrinsics.
    pub fn from_state(cfg: SlamConfig, intr: Intrinsics, state: SystemState) -> Result<Self> {
        let mut sys = Self::new(cfg, intr, state.map.num_classes)?;
        if state.map.scale_kind != sys.cfg.map.scale_kind {
            return Err(Error::invalid(
                "system state",
                format!(
                    "map is {:?}, the config says map.scale_kind = {:?}",
                    state.map.scale_kind, sys.cfg.map.scale_kind
                ),
            ));
        }
        state.map.validate()?;
        let (w, h) = (intr.width, intr.height);
        for kf in state.keyframes.iter().chain(&state.pending) {
            let what = format!("system state: keyframe {}", kf.index);
            kf.color.check_shape(&what, w, h, 3)?;
            kf.depth.check_shape(&what, w, h, 1)?;
            if kf.index >= state.poses_cw.len() {
                return Err(Error::invalid(
                    what,
                    format!("index beyond the {} poses", state.poses_cw.len()),
                ));
            }
            if let Some(l) = &kf.labels {
                if (l.width, l.height) != (w, h) {
                    return Err(Error::invalid(
                        what,
                        "label map size differs from the camera",
                    ));
                }
            }
        }
        sys.map = state.map;
        sys.keyframes = state.keyframes;
        sys.poses_cw = state.poses_cw;
        sys.rng = state.rng.rng();
        sys.scene_radius = state.scene_radius;
        sys.timing = state.timing;
        sys.pending = state.pending;
        if state.last_mapped >= sys.poses_cw.len().max(1) {
            return Err(Error::invalid(
                "system state",
                format!(
                    "last mapped frame {} beyond the {} poses",
                    state.last_mapped,
                    sys.poses_cw.len()
                ),
            ));
        }
        sys.last_mapped = state.last_mapped;
        if let Some(r) = state
            .residual_reference
            .filter(|r| !r.is_finite() || *r < 0.0)
        {
            return Err(Error::invalid(
                "system state",
                format!("residual reference {r} is not a finite loss >= 0"),
            ));
        }
        sys.residual_reference = state.residual_reference;
        Ok(sys)
    }

    /// The last frame when it was not mapped (what [`System::finish`] maps).
    pub fn pending(&self) -> Option<&Keyframe> {
        self.pending.as_ref()
    }

    /// Sequence position of the latest mapped frame (0 before any).
    pub fn last_mapped(&self) -> usize {
        self.last_mapped
    }

    /// The residual trigger's reference: mean tracking loss per masked pixel
    /// of the first frame tracked after the latest mapped one.
    pub fn residual_reference(&self) -> Option<f64> {
        self.residual_reference
    }

    /// The exact position of the mapping-frame sampler.
    pub fn rng_state(&self) -> RngState {
        RngState::of(&self.rng)
    }

    /// Candidate pixels of the latest seeding or densification (that of
    /// [`System::finish`] included) when `map.max_gaussians` limited it.
    pub fn last_round_limited(&self) -> Option<usize> {
        self.limited_from
    }

    /// Records the next frame of the sequence as skipped (unreadable or
    /// invalid): its pose is the motion-model prediction the tracker would
    /// have started from (identity before any frame), so tracking of the
    /// next frame continues from it; nothing else changes. Returns that pose.
    pub fn skip(&mut self) -> Pose {
        let t = self.poses_cw.len();
        let pose = match t {
            0 => Pose::IDENTITY,
            1 => self.poses_cw[0],
            _ if self.cfg.tracking.constant_velocity => {
                constant_velocity(&self.poses_cw[t - 2], &self.poses_cw[t - 1])
            }
            _ => self.poses_cw[t - 1],
        };
        // Not counted in `timing.frames`: FPS is over processed frames.
        self.poses_cw.push(pose);
        pose
    }

    pub fn config(&self) -> &SlamConfig {
        &self.cfg
    }
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intr
    }
    pub fn map(&self) -> &GaussianMap {
        &self.map
    }
    /// Estimated world-to-camera poses, one per processed frame.
    pub fn trajectory_cw(&self) -> &[Pose] {
        &self.poses_cw
    }
    pub fn keyframes(&self) -> &[Keyframe] {
        &self.keyframes
    }
    pub fn timing(&self) -> Timing {
        self.timing
    }
    /// Scene radius (max depth of frame 0 / divisor), metres; 0 before frame 0.
    pub fn scene_radius(&self) -> f32 {
        self.scene_radius
    }

    /// Renders the current map at a world-to-camera pose (every channel;
    /// semantics only when C > 0).
    pub fn render(&mut self, pose_cw: &Pose) -> Result<RenderOutput> {
        let req = RenderRequest {
            semantics: self.map.num_classes > 0,
            ..RenderRequest::ALL
        };
        (self.rasterizer).render_images(&self.map, &self.intr, pose_cw, &req)
    }

    /// Checks that `f` fits this system (sizes, finite colour and depth,
    /// non-negative depth, label ids below C) without changing anything;
    /// [`System::process`] runs it first.
    pub fn check_frame(&self, f: &Frame) -> Result<()> {
        let (w, h) = (self.intr.width, self.intr.height);
        let what = |s: &str| format!("frame {} {s}", f.index);
        f.color.check_shape(&what("colour"), w, h, 3)?;
        f.depth.check_shape(&what("depth"), w, h, 1)?;
        f.color.check_finite(&what("colour"))?;
        f.depth.check_finite(&what("depth"))?;
        if let Some(i) = f.depth.data.iter().position(|&d| d < 0.0) {
            return Err(Error::invalid(
                what("depth"),
                format!(
                    "negative depth {} at pixel ({}, {})",
                    f.depth.data[i],
                    i % w,
                    i / w
                ),
            ));
        }
        if let Some(l) = &f.labels {
            if l.width != w || l.height != h {
                return Err(Error::invalid(
                    what("labels"),
                    format!("{}x{} vs camera {w}x{h}", l.width, l.height),
                ));
            }
            let c = self.map.num_classes;
            if c > 0 && l.max_id() as usize >= c {
                return Err(Error::invalid(
                    what("labels"),
                    format!(
                        "class id {} but the map has C = {c} channels (ids 0..{c})",
                        l.max_id()
                    ),
                ));
            }
        }
        Ok(())
    }

    fn seed_options(&self, t: usize) -> SeedOptions {
        SeedOptions {
            label_logit: self.cfg.map.label_logit,
            opacity_logit: self.cfg.map.opacity_logit,
            frame_index: t as u32,
        }
    }

    /// Processes the next frame of the sequence.
    pub fn process(&mut self, frame: &Frame) -> Result<FrameResult> {
        let start = Instant::now();
        self.check_frame(frame)?;
        let t = self.poses_cw.len();
        // The first frame that is not skipped seeds the map (frame 0 unless
        // the run skipped bad frames at the start).
        let seeding = self.keyframes.is_empty();
        let labels = if self.map.num_classes > 0 {
            frame.labels.as_ref()
        } else {
            None
        };
        let mut res = FrameResult {
            t,
            pose_cw: Pose::IDENTITY,
            tracking: None,
            lost: false,
            mapping: None,
            added: 0,
            pruned: PruneStats::default(),
            num_gaussians: 0,
            limited_from: None,
            keyframe: false,
            tracking_seconds: 0.0,
            mapping_seconds: 0.0,
        };
        self.limited_from = None;
        if seeding {
            let opts = self.seed_options(t);
            let cap = self.cap(&frame.depth, None);
            res.added = self.map.seed_from_rgbd(
                &frame.color,
                &frame.depth,
                labels,
                &self.intr,
                &Pose::IDENTITY,
                cap.as_deref(),
                self.cfg.map.stride,
                &opts,
            )?;
            if res.added == 0 {
                return Err(Error::invalid(
                    format!("frame {}", frame.index),
                    "the first frame has no valid depth pixel: cannot initialise the map",
                ));
            }
            let max_depth = frame.depth.data.iter().fold(0.0f32, |a, &b| a.max(b));
            self.scene_radius = max_depth / self.cfg.prune.scene_radius_divisor;
        } else {
            let prev = self.poses_cw[t - 1];
            let init = if t >= 2 && self.cfg.tracking.constant_velocity {
                constant_velocity(&self.poses_cw[t - 2], &prev)
            } else {
                prev
            };
            // The new-content share is only read by the trigger.
            let probe = (self.cfg.mapping.new_content_trigger > 0.0).then_some(&self.cfg.densify);
            let tr = track(
                &mut self.rasterizer,
                &self.map,
                &self.intr,
                &frame.color,
                &frame.depth,
                &init,
                &self.cfg.tracking,
                probe,
            )?;
            self.timing.track.add(&tr.times);
            res.lost = tr.pixels == 0;
            res.pose_cw = tr.pose_cw;
            let k = self.cfg.tracking.perturb_every;
            if k > 0 && t % k == 0 {
                res.pose_cw = glitch(self.cfg.seed, t, &self.cfg.tracking).compose(&res.pose_cw);
            }
            res.tracking = Some(tr);
            if !res.pose_cw.is_finite() {
                return Err(Error::invalid(
                    format!("frame {}", frame.index),
                    "tracking produced a non-finite pose",
                ));
            }
        }
        res.tracking_seconds = start.elapsed().as_secs_f64();
        let map_start = Instant::now();
        let current = Keyframe {
            index: t,
            pose_cw: res.pose_cw,
            color: frame.color.clone(),
            depth: frame.depth.clone(),
            labels: labels.cloned(),
        };
        let residual = res
            .tracking
            .as_ref()
            .filter(|tr| tr.pixels > 0)
            .map(|tr| tr.loss / tr.pixels as f64);
        let mapped = seeding || self.mapping_due(t, res.tracking.as_ref(), residual);
        if !mapped && self.residual_reference.is_none() {
            self.residual_reference = residual;
        }
        if mapped {
            self.last_mapped = t;
            self.residual_reference = None;
            let (added, stats, pruned) = self.map_at(&current, !seeding)?;
            if !seeding {
                res.added = added;
            }
            res.mapping = Some(stats);
            res.pruned = pruned;
        }
        res.limited_from = self.limited_from;
        res.keyframe = seeding || t % self.cfg.mapping.keyframe_every == 0;
        self.pending = None;
        if res.keyframe {
            if !mapped {
                self.pending = Some(current.clone());
            }
            self.keyframes.push(current);
        } else if !mapped {
            self.pending = Some(current);
        }
        self.poses_cw.push(res.pose_cw);
        res.num_gaussians = self.map.len();
        res.mapping_seconds = map_start.elapsed().as_secs_f64();
        self.timing.frames += 1;
        self.timing.tracking_seconds += res.tracking_seconds;
        self.timing.mapping_seconds += res.mapping_seconds;
        self.timing.total_seconds += start.elapsed().as_secs_f64();
        Ok(res)
    }

    /// Whether tracked frame `t` is a mapping frame: every `every`-th frame
    /// while both triggers are off; otherwise `every` frames after the last
    /// mapped one, or as soon as the tracked pose sees
    /// `mapping.new_content_trigger` of new content (while the map has room
    /// to grow), or its mean loss per masked pixel (`residual`) reaches
    /// `mapping.residual_trigger` times the reference.
    fn mapping_due(&self, t: usize, tracked: Option<&TrackResult>, residual: Option<f64>) -> bool {
        let m = &self.cfg.mapping;
        if m.new_content_trigger <= 0.0 && m.residual_trigger <= 0.0 {
            return t % m.every == 0;
        }
        let max = self.cfg.map.max_gaussians;
        let room = max == 0 || self.map.len() < max;
        let fresh = tracked.and_then(|tr| tr.new_content).unwrap_or(0.0);
        let content = m.new_content_trigger > 0.0 && room && fresh >= m.new_content_trigger;
        let drift = match (m.residual_trigger > 0.0, residual, self.residual_reference) {
            (true, Some(r), Some(r0)) => r >= m.residual_trigger * r0,
            _ => false,
        };
        t.saturating_sub(self.last_mapped) >= m.every || content || drift
    }

    /// Densify at `current` (when `densify`), map over its keyframe window
    /// plus `current`, then prune.
    fn map_at(
        &mut self,
        current: &Keyframe,
        densify: bool,
    ) -> Result<(usize, MappingStats, PruneStats)> {
        let mut lap = Timer::start();
        let mut times = MapTimes::default();
        let added = if densify { self.densify(current)? } else { 0 };
        lap.lap(&mut times.densify);
        let pts = sample_points(
            &current.depth,
            &self.intr,
            &current.pose_cw,
            self.cfg.mapping.overlap_samples,
        );
        let ids = select_window(&self.keyframes, &pts, &self.intr, self.cfg.mapping.window);
        let mut window: Vec<&Keyframe> = ids.iter().map(|&i| &self.keyframes[i]).collect();
        window.push(current);
        lap.lap(&mut times.keyframes);
        let mut mcfg = self.cfg.mapping.clone();
        // The seeding frame's round (no keyframe stored yet).
        if self.keyframes.is_empty() {
            mcfg.iterations = mcfg.first_iterations;
        }
        let covered = added * self.cfg.map.stride.pow(2);
        (mcfg.current_share, mcfg.iterations) =
            new_content_round(&mcfg, covered, current.depth.data.len());
        let stats = map_round(
            &mut self.rasterizer,
            &mut self.map,
            &self.intr,
            &window,
            &mcfg,
            &self.cfg.semantic,
            &mut self.rng,
        )?;
        let mut lap = Timer::start();
        let max_scale = self.cfg.prune.max_scale_fraction * self.scene_radius;
        let pruned = prune(&mut self.map, self.cfg.prune.min_opacity, max_scale);
        self.map.validate()?;
        lap.lap(&mut times.prune);
        times.add(&stats.times);
        self.timing.map.add(&times);
        Ok((added, stats, pruned))
    }

    /// Ends the sequence. When the last frame was not a mapping frame and
    /// `mapping.final_round` is set, it is densified and mapped once more, so
    /// content first seen in the last frames is in the final map (with
    /// `every = 8` up to 7 frames would otherwise never be mapped). Returns
    /// the statistics of that round, if one ran. Its time counts as mapping.
    pub fn finish(&mut self) -> Result<Option<(usize, MappingStats, PruneStats)>> {
        let Some(current) = self.pending.take() else {
            return Ok(None);
        };
        if !self.cfg.mapping.final_round {
            return Ok(None);
        }
        let start = Instant::now();
        self.limited_from = None;
        let out = self.map_at(&current, true)?;
        let dt = start.elapsed().as_secs_f64();
        self.timing.mapping_seconds += dt;
        self.timing.total_seconds += dt;
        Ok(Some(out))
    }

    /// Adds Gaussians at the pixels [`densify_mask`] selects, seen from the
    /// frame's tracked pose.
    fn densify(&mut self, kf: &Keyframe) -> Result<usize> {
        let req = RenderRequest {
            depth: true,
            silhouette: true,
            ..Default::default()
        };
        let out = (self.rasterizer).render_images(&self.map, &self.intr, &kf.pose_cw, &req)?;
        let (Some(d), Some(s)) = (&out.depth, &out.silhouette) else {
            return Err(Error::internal(
                "densification render lacks a requested output",
            ));
        };
        let dc = &self.cfg.densify;
        let mask = densify_mask(
            s,
            d,
            &kf.depth,
            dc.silhouette_threshold,
            dc.depth_error_factor,
        );
        // The render's planes go back to the rasterizer for the next render.
        self.rasterizer.recycle(out);
        let opts = self.seed_options(kf.index);
        let mask = self.cap(&kf.depth, Some(&mask)).unwrap_or(mask);
        self.map.seed_from_rgbd(
            &kf.color,
            &kf.depth,
            kf.labels.as_ref(),
            &self.intr,
            &kf.pose_cw,
            Some(&mask),
            self.cfg.map.stride,
            &opts,
        )
    }

    /// The seeding mask under `map.max_gaussians` ([`cap_mask`]), `None`
    /// when there is no limit or everything fits; records the candidate count.
    fn cap(&mut self, depth: &crate::img::Image, mask: Option<&[bool]>) -> Option<Vec<bool>> {
        let max = self.cfg.map.max_gaussians;
        if max == 0 {
            return None;
        }
        let room = max.saturating_sub(self.map.len());
        let (m, n) = cap_mask(depth, mask, self.cfg.map.stride, room)?;
        self.limited_from = Some(n);
        Some(m)
    }
}

/// The tracking glitch of frame `t` (`tracking.perturb_*`): a camera-frame
/// motion of `perturb_m` metres and `perturb_rad` radians along directions
/// drawn uniformly on the sphere from a ChaCha RNG seeded by (`seed`, `t`).
pub fn glitch(seed: u64, t: usize, cfg: &super::config::TrackingConfig) -> Pose {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(crate::data::synth::mix_seed(
        seed, 0x617c, t as u64,
    ));
    let mut dir = || loop {
        let v: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 1e-3 && n <= 1.0 {
            return v.map(|x| x / n);
        }
    };
    let (a, b) = (dir(), dir());
    let (m, r) = (cfg.perturb_m, cfg.perturb_rad);
    Pose::exp(&[m * a[0], m * a[1], m * a[2], r * b[0], r * b[1], r * b[2]])
}
