//! The generator's TOML configuration (`configs/synth/*.toml`).
//!
//! Every section has `deny_unknown_fields` and defaults, so a config names only
//! what differs from the clean default. [`SynthConfig::from_toml`] parses and
//! validates; every error names the offending key. The fully resolved config
//! is written into `scene.json` so a sequence records how it was made.

use crate::geom::Intrinsics;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which procedural room to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    LivingRoom,
    Office,
    Bedroom,
    Kitchen,
}

/// Colour file format in `results/`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorFormat {
    /// Lossless 8-bit PNG (`frame%06d.png`).
    Png,
    /// JPEG with `output.jpeg_quality` (`frame%06d.jpg`, like the Replica release).
    Jpg,
}

/// The whole generator config.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthConfig {
    /// Master seed: scene variation, per-frame sensor noise and label corruption.
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Number of frames.
    #[serde(default = "d_frames")]
    pub frames: usize,
    #[serde(default)]
    pub camera: CameraConfig,
    #[serde(default)]
    pub scene: SceneConfig,
    #[serde(default)]
    pub path: PathConfig,
    #[serde(default)]
    pub render: RenderConfig,
    #[serde(default)]
    pub sensor: SensorConfig,
    #[serde(default)]
    pub corruption: CorruptionConfig,
    #[serde(default)]
    pub output: OutputConfig,
}

/// `[camera]`: pinhole intrinsics in pixels, pixel centres at integers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    pub width: usize,
    pub height: usize,
    pub fx: f32,
    pub fy: f32,
    /// Principal point; `None` = centred, `(W - 1) / 2`.
    #[serde(default)]
    pub cx: Option<f32>,
    /// Principal point; `None` = centred, `(H - 1) / 2`.
    #[serde(default)]
    pub cy: Option<f32>,
}

/// `[scene]`: the room.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    pub layout: Layout,
    /// Interior extent (x, y, height) in metres.
    pub size: [f32; 3],
    /// Random offsets of furniture positions, metres (seeded, 0 = the canonical layout).
    #[serde(default = "d_jitter")]
    pub furniture_jitter: f32,
    /// Ambient light term in [0, 1].
    #[serde(default = "d_ambient")]
    pub ambient: f32,
}

/// `[path]`: the handheld camera trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathConfig {
    /// Mean camera speed, metres per frame (Replica: ~0.01–0.02).
    #[serde(default = "d_speed")]
    pub speed: f32,
    /// Largest deviation (degrees) of the viewing direction from "across the
    /// room"; it wanders smoothly with periods of 3–8 s.
    #[serde(default = "d_wander")]
    pub look_wander: f32,
    /// Mean camera height above the floor, metres.
    #[serde(default = "d_height")]
    pub height: f32,
    /// Amplitude of the low-frequency hand jitter, metres.
    #[serde(default = "d_jitter_m")]
    pub jitter: f32,
    /// Minimum clearance between the camera and any wall or furniture, metres.
    #[serde(default = "d_margin")]
    pub margin: f32,
    /// Path time per frame, in frames of the path above: frame `i` is the
    /// path at time `i · frame_step`, like keeping every `frame_step`-th
    /// frame of a sequence (3 with `speed = 0.015` gives ≈ 4.5 cm and
    /// 2–3° per frame, a handheld camera at 10 Hz). Jitter and wander then
    /// move `frame_step` times as fast per frame too.
    #[serde(default = "d_frame_step")]
    pub frame_step: f32,
}

fn d_frame_step() -> f32 {
    1.0
}

/// `[render]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderConfig {
    /// Colour uses `supersample²` rays per pixel (1 = centre ray only); depth
    /// and labels always come from the exact ray through the pixel centre.
    #[serde(default = "d_ss")]
    pub supersample: usize,
}

/// `[sensor]`: realism of depth and colour. All zeros = exact data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Depth noise σ = k·z² (metres, z in metres), Gaussian.
    #[serde(default)]
    pub depth_noise_k: f32,
    /// Depth jump (metres) between 4-neighbours that marks a discontinuity
    /// whose pixels lose their depth; 0 = off.
    #[serde(default)]
    pub edge_missing_threshold: f32,
    /// Dilation (pixels, square) of the missing-depth discontinuity mask.
    #[serde(default)]
    pub edge_missing_dilate: usize,
    /// Depth beyond this range (metres) is missing; 0 = no limit.
    #[serde(default)]
    pub max_range: f32,
    /// Colour noise σ (colour in [0, 1]), Gaussian per channel.
    #[serde(default)]
    pub color_noise: f32,
    /// Flying pixels (Kinect-like edge noise): pixels within this many pixels
    /// (Chebyshev) of a depth jump > `flying_threshold` take, with probability
    /// `flying_rate`, a depth uniform between the nearest and farthest exact
    /// depth of that window; 0 = off.
    #[serde(default)]
    pub flying_px: usize,
    /// Flying pixels: the depth jump (metres) between 4-neighbours that counts as an edge.
    #[serde(default = "d_flying_thr")]
    pub flying_threshold: f32,
    /// Flying pixels: share of the pixels near an edge that fly, [0, 1].
    #[serde(default = "d_flying_rate")]
    pub flying_rate: f32,
    /// Colour–depth misregistration: the depth image is shifted by this
    /// many pixels `[x, y]` against colour and labels (pixels shifted in
    /// from outside have no depth); `[0, 0]` = off.
    #[serde(default)]
    pub depth_shift_px: [i32; 2],
}

/// `[corruption]`: what happens to the INPUT labels (clean labels are kept).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorruptionConfig {
    /// Depth jump (metres) between neighbours that counts as an occlusion edge
    /// for bleeding types (a) and (b), at depths up to 1 m; beyond, it scales
    /// with depth (`edge_threshold · z`).
    #[serde(default = "d_edge")]
    pub edge_threshold: f32,
    /// (a) A nearer object's label spreads this many pixels onto the surface behind it; 0 = off.
    #[serde(default)]
    pub occlusion_bleed_px: usize,
    /// (a) Share of the image (smooth random patches) where occlusion bleeding acts, [0, 1].
    #[serde(default = "d_one")]
    pub occlusion_bleed_rate: f32,
    /// (b) At label boundaries without a depth edge one label spreads this many pixels; 0 = off.
    #[serde(default)]
    pub surface_bleed_px: usize,
    /// (b) Share of the image (smooth random patches) where surface bleeding acts, [0, 1].
    #[serde(default = "d_one")]
    pub surface_bleed_rate: f32,
    /// (c) Mean number of wrong-class blobs per frame (Poisson); 0 = off.
    #[serde(default)]
    pub blobs_per_frame: f32,
    /// (c) Largest blob radius, pixels (each blob draws a radius in [r/2, r]).
    #[serde(default = "d_blob_r")]
    pub blob_radius: f32,
    /// Seed of the label-noise RNG streams; absent = the config's `seed`
    /// (so two label-noise seeds share the scene, the path and the sensor noise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Class confusion: probability in [0, 1] that a whole 4-connected segment
    /// takes a similar class (`segmenter::CONFUSABLE`); 0 = off.
    #[serde(default)]
    pub confusion_rate: f32,
    /// Boundary bands: largest band width, pixels (Chebyshev) on either side
    /// of a label boundary; 0 = off.
    #[serde(default)]
    pub band_px: usize,
    /// Boundary bands: smallest band width, pixels (the width varies
    /// smoothly along the boundary between this and `band_px`).
    #[serde(default = "d_band_min")]
    pub band_min_px: usize,
    /// Low-resolution prediction: labels decided per block of this many
    /// pixels on a side and upsampled by nearest neighbour; 0 or 1 = off.
    #[serde(default)]
    pub lowres_factor: usize,
    /// Label–depth misregistration: largest per-frame label shift, pixels
    /// (each axis uniform in ±this, never (0, 0)); 0 = off.
    #[serde(default)]
    pub misreg_shift_px: usize,
    /// Label–depth misregistration: largest per-frame in-plane rotation of the
    /// labels about the image centre, degrees; 0 = off.
    #[serde(default)]
    pub misreg_rotation_deg: f32,
    /// Label–depth misregistration: probability in [0, 1] that a frame gets
    /// the previous frame's labels (a segmenter one frame late); 0 = off.
    #[serde(default)]
    pub misreg_previous_rate: f32,
    /// Missing labels: mean number of holes (id 0) per frame (Poisson); 0 = off.
    #[serde(default)]
    pub holes_per_frame: f32,
    /// Missing labels: largest hole radius, pixels (each draws one in [r/2, r]).
    #[serde(default = "d_blob_r")]
    pub hole_radius: f32,
}

/// `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    #[serde(default = "d_fmt")]
    pub color_format: ColorFormat,
    /// JPEG quality 1..=100 (only for `color_format = "jpg"`).
    #[serde(default = "d_quality")]
    pub jpeg_quality: u8,
}

fn d_flying_thr() -> f32 {
    0.05
}
fn d_flying_rate() -> f32 {
    0.5
}
fn d_band_min() -> usize {
    1
}
fn d_seed() -> u64 {
    1
}
fn d_frames() -> usize {
    300
}
fn d_jitter() -> f32 {
    0.05
}
fn d_ambient() -> f32 {
    0.35
}
fn d_speed() -> f32 {
    0.012
}
fn d_wander() -> f32 {
    25.0
}
fn d_height() -> f32 {
    1.4
}
fn d_jitter_m() -> f32 {
    0.03
}
fn d_margin() -> f32 {
    0.3
}
fn d_ss() -> usize {
    2
}
fn d_edge() -> f32 {
    0.05
}
fn d_one() -> f32 {
    1.0
}
fn d_blob_r() -> f32 {
    12.0
}
fn d_fmt() -> ColorFormat {
    ColorFormat::Png
}
fn d_quality() -> u8 {
    95
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            fx: 220.0,
            fy: 220.0,
            cx: None,
            cy: None,
        }
    }
}
impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            layout: Layout::LivingRoom,
            size: [5.0, 4.0, 2.7],
            furniture_jitter: d_jitter(),
            ambient: d_ambient(),
        }
    }
}
impl Default for PathConfig {
    fn default() -> Self {
        Self {
            speed: d_speed(),
            look_wander: d_wander(),
            height: d_height(),
            jitter: d_jitter_m(),
            margin: d_margin(),
            frame_step: d_frame_step(),
        }
    }
}
impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            supersample: d_ss(),
        }
    }
}
impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            depth_noise_k: 0.0,
            edge_missing_threshold: 0.0,
            edge_missing_dilate: 0,
            max_range: 0.0,
            color_noise: 0.0,
            flying_px: 0,
            flying_threshold: d_flying_thr(),
            flying_rate: d_flying_rate(),
            depth_shift_px: [0, 0],
        }
    }
}
impl Default for CorruptionConfig {
    fn default() -> Self {
        Self {
            edge_threshold: d_edge(),
            occlusion_bleed_px: 0,
            occlusion_bleed_rate: 1.0,
            surface_bleed_px: 0,
            surface_bleed_rate: 1.0,
            blobs_per_frame: 0.0,
            blob_radius: d_blob_r(),
            seed: None,
            confusion_rate: 0.0,
            band_px: 0,
            band_min_px: d_band_min(),
            lowres_factor: 0,
            misreg_shift_px: 0,
            misreg_rotation_deg: 0.0,
            misreg_previous_rate: 0.0,
            holes_per_frame: 0.0,
            hole_radius: d_blob_r(),
        }
    }
}
impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            color_format: d_fmt(),
            jpeg_quality: d_quality(),
        }
    }
}
impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            seed: d_seed(),
            frames: d_frames(),
            camera: CameraConfig::default(),
            scene: SceneConfig::default(),
            path: PathConfig::default(),
            render: RenderConfig::default(),
            sensor: SensorConfig::default(),
            corruption: CorruptionConfig::default(),
            output: OutputConfig::default(),
        }
    }
}

fn finite_in(key: &str, v: f32, lo: f32, hi: f32) -> Result<()> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(Error::config(
            key,
            format!("{v} must be finite and in [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

impl SynthConfig {
    /// Parses TOML text and validates it. Unknown keys, wrong types and
    /// out-of-range values give [`Error::Config`] naming the key.
    pub fn from_toml(text: &str) -> Result<Self> {
        let cfg: SynthConfig = toml::from_str(text).map_err(|e| toml_error(e, text))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a config file; errors name the file and the key.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml(&text).map_err(|e| match e {
            Error::Config { key, msg } => Error::Config {
                key,
                msg: format!("{msg} (in {})", path.display()),
            },
            other => other,
        })
    }

    /// Range checks of every numeric key.
    pub fn validate(&self) -> Result<()> {
        if self.frames == 0 {
            return Err(Error::config("frames", "must be at least 1"));
        }
        let c = &self.camera;
        if c.width < 2 || c.height < 2 || c.width > 16384 || c.height > 16384 {
            return Err(Error::config(
                "camera.width",
                format!(
                    "image size {}x{} must be within 2..=16384",
                    c.width, c.height
                ),
            ));
        }
        finite_in("camera.fx", c.fx, 1e-3, 1e7)?;
        finite_in("camera.fy", c.fy, 1e-3, 1e7)?;
        if let Some(cx) = c.cx {
            finite_in("camera.cx", cx, -1e7, 1e7)?;
        }
        if let Some(cy) = c.cy {
            finite_in("camera.cy", cy, -1e7, 1e7)?;
        }
        let s = &self.scene;
        for (i, (v, lo)) in s.size.iter().zip([3.0f32, 3.0, 2.2]).enumerate() {
            finite_in(&format!("scene.size[{i}]"), *v, lo, 50.0)?;
        }
        finite_in("scene.furniture_jitter", s.furniture_jitter, 0.0, 0.3)?;
        finite_in("scene.ambient", s.ambient, 0.0, 1.0)?;
        let p = &self.path;
        finite_in("path.speed", p.speed, 0.0, 0.2)?;
        finite_in("path.look_wander", p.look_wander, 0.0, 180.0)?;
        finite_in("path.height", p.height, 0.5, s.size[2] - 0.3)?;
        finite_in("path.jitter", p.jitter, 0.0, 0.2)?;
        finite_in("path.margin", p.margin, 0.05, 1.0)?;
        finite_in("path.frame_step", p.frame_step, 0.01, 100.0)?;
        if !(1..=8).contains(&self.render.supersample) {
            return Err(Error::config("render.supersample", "must be in 1..=8"));
        }
        let n = &self.sensor;
        finite_in("sensor.depth_noise_k", n.depth_noise_k, 0.0, 1.0)?;
        finite_in(
            "sensor.edge_missing_threshold",
            n.edge_missing_threshold,
            0.0,
            100.0,
        )?;
        if n.edge_missing_dilate > 64 {
            return Err(Error::config("sensor.edge_missing_dilate", "must be <= 64"));
        }
        finite_in("sensor.max_range", n.max_range, 0.0, 1000.0)?;
        finite_in("sensor.color_noise", n.color_noise, 0.0, 1.0)?;
        if n.flying_px > 64 {
            return Err(Error::config("sensor.flying_px", "must be <= 64"));
        }
        finite_in("sensor.flying_threshold", n.flying_threshold, 1e-4, 100.0)?;
        finite_in("sensor.flying_rate", n.flying_rate, 0.0, 1.0)?;
        if n.depth_shift_px.iter().any(|v| v.abs() > 64) {
            return Err(Error::config(
                "sensor.depth_shift_px",
                "each must be within ±64",
            ));
        }
        let k = &self.corruption;
        finite_in("corruption.edge_threshold", k.edge_threshold, 1e-4, 100.0)?;
        finite_in(
            "corruption.occlusion_bleed_rate",
            k.occlusion_bleed_rate,
            0.0,
            1.0,
        )?;
        finite_in(
            "corruption.surface_bleed_rate",
            k.surface_bleed_rate,
            0.0,
            1.0,
        )?;
        if k.occlusion_bleed_px > 256 {
            return Err(Error::config(
                "corruption.occlusion_bleed_px",
                "must be <= 256",
            ));
        }
        if k.surface_bleed_px > 256 {
            return Err(Error::config(
                "corruption.surface_bleed_px",
                "must be <= 256",
            ));
        }
        finite_in("corruption.blobs_per_frame", k.blobs_per_frame, 0.0, 100.0)?;
        finite_in("corruption.blob_radius", k.blob_radius, 1.0, 1000.0)?;
        finite_in("corruption.confusion_rate", k.confusion_rate, 0.0, 1.0)?;
        if k.band_px > 64 {
            return Err(Error::config("corruption.band_px", "must be <= 64"));
        }
        if k.band_px > 0 && !(1..=k.band_px).contains(&k.band_min_px) {
            return Err(Error::config(
                "corruption.band_min_px",
                format!("must be in 1..=band_px ({})", k.band_px),
            ));
        }
        if k.lowres_factor > 64 {
            return Err(Error::config("corruption.lowres_factor", "must be <= 64"));
        }
        if k.misreg_shift_px > 64 {
            return Err(Error::config("corruption.misreg_shift_px", "must be <= 64"));
        }
        finite_in(
            "corruption.misreg_rotation_deg",
            k.misreg_rotation_deg,
            0.0,
            45.0,
        )?;
        finite_in(
            "corruption.misreg_previous_rate",
            k.misreg_previous_rate,
            0.0,
            1.0,
        )?;
        finite_in("corruption.holes_per_frame", k.holes_per_frame, 0.0, 100.0)?;
        finite_in("corruption.hole_radius", k.hole_radius, 1.0, 1000.0)?;
        if !(1..=100).contains(&self.output.jpeg_quality) {
            return Err(Error::config("output.jpeg_quality", "must be in 1..=100"));
        }
        self.intrinsics()?;
        Ok(())
    }

    /// The camera intrinsics (principal point defaulted to the image centre).
    pub fn intrinsics(&self) -> Result<Intrinsics> {
        let c = &self.camera;
        let cx = c.cx.unwrap_or((c.width as f32 - 1.0) * 0.5);
        let cy = c.cy.unwrap_or((c.height as f32 - 1.0) * 0.5);
        Intrinsics::new(c.fx, c.fy, cx, cy, c.width, c.height)
            .map_err(|e| Error::config("camera", e.to_string()))
    }

    /// The resolved config with its principal point filled in (for `scene.json`).
    pub fn resolved(&self) -> Result<Self> {
        let k = self.intrinsics()?;
        let mut r = self.clone();
        r.camera.cx = Some(k.cx);
        r.camera.cy = Some(k.cy);
        Ok(r)
    }
}

/// Turns a TOML/serde error into [`Error::Config`] naming the key. The error
/// span points at the offending key or value; the dotted key is rebuilt from
/// that line and the last `[section]` header above it. Missing fields have no
/// span, but serde names them in backticks.
fn toml_error(e: toml::de::Error, text: &str) -> Error {
    let msg = e.message().trim().to_string();
    let Some(span) = e.span() else {
        let key = msg.split('`').nth(1).unwrap_or("toml").to_string();
        return Error::config(key, msg);
    };
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = text[line_start..line_end].trim();
    let lineno = text[..start].matches('\n').count() + 1;
    let header = |l: &str| l.trim_matches(|c| c == '[' || c == ']').trim().to_string();
    let key = if line.starts_with('[') {
        header(line)
    } else {
        let k = line.split('=').next().unwrap_or("").trim().to_string();
        let section = text[..line_start]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('['))
            .map(header);
        match section {
            Some(s) if !s.is_empty() => format!("{s}.{k}"),
            _ => k,
        }
    };
    // A missing field is reported at its table: name the field inside it.
    let key = match msg
        .strip_prefix("missing field `")
        .and_then(|r| r.split('`').next())
    {
        Some(field) if line.starts_with('[') => format!("{key}.{field}"),
        Some(field) => field.to_string(),
        None => key,
    };
    let key = if key.is_empty() {
        "toml".to_string()
    } else {
        key
    };
    Error::config(key, format!("{msg} (line {lineno})"))
}
