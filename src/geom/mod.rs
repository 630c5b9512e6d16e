//! Geometry: pinhole intrinsics, rigid poses on SE(3), TUM trajectory files
//! and the camera JSON file of `vcs-slam render`.

pub mod camera;
pub mod camera_file;
pub mod pose;
pub mod tum;

pub use camera::Intrinsics;
pub use camera_file::read_camera_json;
pub use pose::Pose;
