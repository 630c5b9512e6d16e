//! Rasterizer and map I/O: gradients against finite differences and the f64 reference, invariants, PLY round trips.
//!
//! One test binary per area (each `tests/<area>/` file is a module), so the
//! suite links a few binaries instead of one per file.

mod grad;
mod invariants;
mod ply_roundtrip;
mod raster_support;
mod wgpu_backend;
