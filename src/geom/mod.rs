//! Geometry: pinhole intrinsics, rigid poses on SE(3), TUM trajectory files.

pub mod camera;
pub mod pose;
pub mod tum;

pub use camera::Intrinsics;
pub use pose::Pose;
