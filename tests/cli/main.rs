//! The `vcs-slam` binary: commands run as a user would, outputs checked on disk.
//!
//! One test binary per area (each `tests/<area>/` file is a module), so the
//! suite links a few binaries instead of one per file.

mod ablate;
mod eval;
mod render;
mod report;
#[path = "../slam/run_support.rs"]
mod run_support;
mod signal;
