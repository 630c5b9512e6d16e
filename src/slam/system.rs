//! The online loop (SplaTAM schedule with VCS-SLAM's mapping interval):
//! frame 0 seeds the map; every frame t ≥ 1 is tracked; every N frames the
//! map is densified at the tracked pose, optimised over a keyframe window
//! and pruned; frame 0 and every 5th frame become keyframes.

use super::config::SlamConfig;
use super::densify::{PruneStats, densify_mask, prune};
use super::keyframes::{Keyframe, sample_points, select_window};
use super::mapper::{MappingStats, map_round};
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
    /// Renders for tracking, densification and mapping, reusing its
    /// buffers from frame to frame.
    rasterizer: Rasterizer,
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
            rasterizer,
        })
    }

    /// The rasterizer every stage renders with (its backend, device and
    /// host–device traffic).
    pub fn rasterizer(&self) -> &Rasterizer {
        &self.rasterizer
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

    fn check_frame(&self, f: &Frame) -> Result<()> {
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
            keyframe: false,
            tracking_seconds: 0.0,
            mapping_seconds: 0.0,
        };
        if t == 0 {
            let opts = self.seed_options(0);
            res.added = self.map.seed_from_rgbd(
                &frame.color,
                &frame.depth,
                labels,
                &self.intr,
                &Pose::IDENTITY,
                None,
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
            let tr = track(
                &mut self.rasterizer,
                &self.map,
                &self.intr,
                &frame.color,
                &frame.depth,
                &init,
                &self.cfg.tracking,
            )?;
            self.timing.track.add(&tr.times);
            res.lost = tr.pixels == 0;
            res.pose_cw = tr.pose_cw;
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
        if t % self.cfg.mapping.every == 0 {
            let (added, stats, pruned) = self.map_at(&current, t > 0)?;
            if t > 0 {
                res.added = added;
            }
            res.mapping = Some(stats);
            res.pruned = pruned;
        }
        res.keyframe = t % self.cfg.mapping.keyframe_every == 0;
        let mapped = t % self.cfg.mapping.every == 0;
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
        if self.poses_cw.is_empty() {
            mcfg.iterations = mcfg.first_iterations;
        }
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
        let opts = self.seed_options(kf.index);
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
}
