//! Evaluation metrics against hand values and reference implementations.
//!
//! One test binary per area (each `tests/<area>/` file is a module), so the
//! suite links a few binaries instead of one per file.

mod image;
mod lpips;
mod semantic;
mod trajectory;
