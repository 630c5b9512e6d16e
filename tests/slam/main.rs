//! The SLAM loop: configs, tracking, densification, determinism, end-to-end runs, errors.
//!
//! One test binary per area (each `tests/<area>/` file is a module), so the
//! suite links a few binaries instead of one per file.

mod configs;
mod densify;
mod determinism;
mod end_to_end;
mod errors;
mod finish;
mod fusion;
mod glitch;
mod run_support;
mod slam_common;
mod stop_resume;
mod tracking;
