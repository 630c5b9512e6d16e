//! The online SLAM system: tracking, mapping, densification, semantic fusion.
//!
//! - [`config`]: the TOML configuration, presets and `--set` overrides.
//! - [`tracker`]: pose-only Adam against the fixed map.
//! - [`densify`]: where new Gaussians go; pruning.
//! - [`keyframes`]: keyframe storage and the overlap-ranked window.
//! - [`mapper`]: the mapping loss and one mapping round.
//! - [`system`]: the online loop ([`System::process`]).
//! - [`run`]: a whole run and its output folder; [`export`]: trajectories and
//!   renders; [`frame_log`]: the per-frame record `frames.csv`;
//!   [`checkpoint`]: the checkpoint file a run continues from.

pub mod config;
pub mod densify;
pub mod keyframes;
pub mod mapper;
pub mod stages;
pub mod system;
pub mod tracker;

pub use config::{Preset, RenderConfig, SlamConfig, TrackOptimizer};
pub use system::{FrameResult, RngState, System, SystemState, Timing};
pub mod ablation;
pub mod checkpoint;
pub mod export;
pub mod frame_log;
pub mod generate;
pub mod run;
