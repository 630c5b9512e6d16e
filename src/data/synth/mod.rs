//! Procedural indoor RGB-D + semantics generator (the project's benchmark).
//!
//! A [`Generator`] builds a room from a [`SynthConfig`], plans the camera
//! path and renders any frame on demand: exact colour, depth and labels by
//! ray casting, then the sensor model and the label corruption, each driven
//! by a ChaCha RNG seeded from `(config seed, frame index)` so frames are
//! independent, can be made in parallel, and the output is byte-identical
//! for the same config. [`write_sequence`] writes the Replica / NICE-SLAM
//! layout (see the README section "Synthetic benchmark"); `Generator` also implements
//! [`Dataset`] for use without files.
//!
//! Frames: the world frame is the first camera's frame, so frame 0's
//! camera-to-world pose is the identity (docs/CONVENTIONS.md §1). Depth is metres along the
//! optical axis; labels are class ids of [`CLASS_NAMES`] (0 = unlabelled,
//! never produced inside the closed room).

pub mod bvh;
pub mod camera_path;
pub mod config;
pub mod corrupt;
pub mod furniture;
pub mod layouts;
pub mod raytrace;
pub mod scene;
pub mod segmenter;
pub mod sensor;
pub mod texture;
pub mod writer;

pub use config::SynthConfig;
pub use scene::{CLASS_NAMES, NUM_CLASSES, Scene};
pub use writer::{WriteOptions, write_sequence};

use crate::Result;
use crate::data::{Dataset, Frame};
use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Frame rate used for timestamps (`index / FPS` seconds).
pub const FPS: f64 = 30.0;

/// SplitMix64-style mixing of the master seed, a stream tag and an index, so
/// every (purpose, frame) pair gets an independent, reproducible RNG.
pub fn mix_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed
        ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ index.wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const STREAM_SENSOR: u64 = 0x5e05;
const STREAM_LABELS: u64 = 0x1abe;
/// Geometric faults of the sensor ([`sensor::faults`]).
const STREAM_FAULTS: u64 = 0xfa17;
/// The segmenter models ([`segmenter::apply`]), one stream each from this tag on.
const STREAM_SEGMENTER: u64 = 0x5e60;

/// Everything generated for one frame.
#[derive(Clone, Debug)]
pub struct SynthFrame {
    pub index: usize,
    /// Colour after the sensor model, RGB in [0, 1] (not yet 8-bit quantised).
    pub color: Image,
    /// Depth after the sensor model, metres, 0 = missing.
    pub depth: Image,
    /// Exact depth, metres along the optical axis.
    pub depth_exact: Image,
    /// Exact colour before noise.
    pub color_exact: Image,
    /// Clean labels (evaluation ground truth).
    pub labels_clean: LabelMap,
    /// Input labels after the configured corruption.
    pub labels_input: LabelMap,
    /// Camera-to-world pose (world = frame 0's camera).
    pub pose_wc: Pose,
}

/// A configured synthetic sequence: scene, intrinsics and camera path.
pub struct Generator {
    cfg: SynthConfig,
    scene: Scene,
    intrinsics: Intrinsics,
    /// Camera-to-room poses (used for ray casting).
    poses_rc: Vec<Pose>,
    /// Camera-to-world poses (world = first camera).
    poses_wc: Vec<Pose>,
    classes: Vec<u16>,
}

impl Generator {
    /// Validates the config, builds the room and plans the camera path.
    pub fn new(cfg: &SynthConfig) -> Result<Self> {
        cfg.validate()?;
        let intrinsics = cfg.intrinsics()?;
        let s = &cfg.scene;
        let scene = layouts::build(s.layout, s.size, s.furniture_jitter, s.ambient, cfg.seed);
        let poses_rc = camera_path::camera_to_room(&scene, &cfg.path, cfg.frames, cfg.seed)?;
        let inv0 = poses_rc[0].inverse();
        let mut poses_wc: Vec<Pose> = poses_rc.iter().map(|p| inv0.compose(p)).collect();
        poses_wc[0] = Pose::IDENTITY; // exact, not a rounded T⁻¹T
        let classes = scene.classes_used();
        Ok(Self {
            cfg: cfg.resolved()?,
            scene,
            intrinsics,
            poses_rc,
            poses_wc,
            classes,
        })
    }

    /// The resolved config.
    pub fn config(&self) -> &SynthConfig {
        &self.cfg
    }

    /// The room (room frame: z up, see [`scene`]).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        self.poses_wc.len()
    }

    /// Camera intrinsics (pixel centres at integers).
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// Camera-to-world poses of all frames (frame 0 = identity).
    pub fn poses_wc(&self) -> &[Pose] {
        &self.poses_wc
    }

    /// Camera-to-room poses (the room frame the scene is modelled in).
    pub fn poses_room(&self) -> &[Pose] {
        &self.poses_rc
    }

    /// Class ids that occur in the scene.
    pub fn classes(&self) -> &[u16] {
        &self.classes
    }

    /// Renders frame `i` (exact images, sensor model, label corruption).
    pub fn frame(&self, i: usize) -> Result<SynthFrame> {
        if i >= self.num_frames() {
            return Err(crate::Error::invalid(
                "frame index",
                format!("{i} out of range (sequence has {})", self.num_frames()),
            ));
        }
        let r = raytrace::render(
            &self.scene,
            &self.intrinsics,
            &self.poses_rc[i],
            self.cfg.render.supersample,
        );
        let seed = self.cfg.seed;
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_SENSOR, i as u64));
        let (mut depth, color) = sensor::apply(&r.depth, &r.color, &self.cfg.sensor, &mut rng);
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_FAULTS, i as u64));
        sensor::faults(&mut depth, &r.depth, &self.cfg.sensor, &mut rng);
        let labels_input = self.input_labels(i, &r.labels, &r.depth, true)?;
        Ok(SynthFrame {
            index: i,
            color,
            depth,
            depth_exact: r.depth,
            color_exact: r.color,
            labels_clean: r.labels,
            labels_input,
            pose_wc: self.poses_wc[i],
        })
    }
}

impl Generator {
    /// The input labels of frame `i` from its clean labels and exact depth:
    /// the models of [`corrupt`], then those of [`segmenter`] (the previous
    /// frame's labels, for `misreg_previous_rate`, only when `allow_previous`).
    fn input_labels(
        &self,
        i: usize,
        clean: &LabelMap,
        depth: &Image,
        allow_previous: bool,
    ) -> Result<LabelMap> {
        let k = &self.cfg.corruption;
        let seed = k.seed.unwrap_or(self.cfg.seed);
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_LABELS, i as u64));
        let mut labels = corrupt::corrupt(clean, depth, k, &self.classes, NUM_CLASSES, &mut rng);
        if !segmenter::any_on(k) {
            return Ok(labels);
        }
        let seeds: [u64; segmenter::STREAMS] =
            std::array::from_fn(|s| mix_seed(seed, STREAM_SEGMENTER + s as u64, i as u64));
        let previous = || -> Option<LabelMap> {
            if !allow_previous || i == 0 {
                return None;
            }
            let r = raytrace::render(
                &self.scene,
                &self.intrinsics,
                &self.poses_rc[i - 1],
                self.cfg.render.supersample,
            );
            // Without misregistration, so the recursion stops at one frame.
            self.input_labels(i - 1, &r.labels, &r.depth, false).ok()
        };
        let mut cfg = k.clone();
        if !allow_previous {
            cfg.misreg_shift_px = 0;
            cfg.misreg_rotation_deg = 0.0;
            cfg.misreg_previous_rate = 0.0;
        }
        segmenter::apply(&mut labels, &previous, &cfg, NUM_CLASSES, seeds);
        Ok(labels)
    }
}

impl Dataset for Generator {
    fn name(&self) -> String {
        format!("synth:{:?}", self.cfg.scene.layout).to_lowercase()
    }
    fn len(&self) -> usize {
        self.num_frames()
    }
    fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }
    fn num_classes(&self) -> Option<usize> {
        Some(NUM_CLASSES)
    }
    /// In-memory frame: colour is not 8-bit quantised and depth not 16-bit
    /// quantised, unlike the files [`write_sequence`] writes.
    fn frame(&self, i: usize) -> Result<Frame> {
        let f = Generator::frame(self, i)?;
        Ok(Frame {
            index: i,
            timestamp: i as f64 / FPS,
            color: f.color,
            depth: f.depth,
            labels: Some(f.labels_input),
            eval_labels: Some(f.labels_clean),
            gt_pose_wc: Some(f.pose_wc),
        })
    }
}
