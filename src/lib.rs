//! # vcs-slam
//!
//! A pure-Rust, CPU-first reference implementation of VCS-SLAM: online RGB-D
//! semantic SLAM on a 3D Gaussian map, where every 2D semantic label is fused
//! according to how far the geometry supports it (VCSU, SCEA, CAUW).
//!
//! Conventions (see `README.md`): metres, radians, seconds; OpenCV camera axes
//! (x right, y down, z forward); pixel (u, v) has its centre at integer
//! coordinates; the renderer takes world-to-camera poses `T_cw`, datasets give
//! camera-to-world poses `T_wc`; quaternions are (w, x, y, z).

pub mod data;
pub mod error;
pub mod eval;
pub mod geom;
pub mod img;
pub mod io;
pub mod loss;
pub mod map;
pub mod optim;
pub mod render;
pub mod report;
mod serde_util;
pub mod slam;

pub use error::{Error, Result};
pub use geom::{Intrinsics, Pose};
pub use img::Image;
pub use map::GaussianMap;
