//! Dataset loaders, resampling, bad input, and the synthetic scene generator.
//!
//! One test binary per area (each `tests/<area>/` file is a module), so the
//! suite links a few binaries instead of one per file.

mod bad_input;
mod data_fixtures;
mod fuzz_readers;
mod loaders;
mod resample;
#[path = "../slam/run_support.rs"]
mod run_support;
mod synth_corrupt;
mod synth_geometry;
mod synth_output;
mod synth_replica_loader;
mod synth_segmenter;
