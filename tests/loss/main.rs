//! Losses: photometric terms and the VCS semantic objective, values and gradients.
//!
//! One test binary per area (each `tests/<area>/` file is a module), so the
//! suite links a few binaries instead of one per file.

mod photometric;
mod semantic;
mod semantic_fd;
