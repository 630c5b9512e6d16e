//! Optimisers: Adam on flat parameter groups, on a whole [`GaussianMap`]
//! with per-group learning rates, and on a camera pose through its SE(3)
//! tangent (left perturbation).
//!
//! [`GaussianMap`]: crate::map::GaussianMap

pub mod adam;

pub use adam::{Adam, AdamSettings, DeviceAdam, MapAdam, MapLearningRates, PoseAdam};
