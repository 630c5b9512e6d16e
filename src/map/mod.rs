//! The Gaussian map (struct-of-arrays) and its PLY file format.

pub mod gaussians;
pub mod ply;

pub use gaussians::{GaussianMap, MapGrads, ScaleKind};
