//! Losses on rendered images: values and gradient images, nothing about
//! Gaussians (the rasterizer's backward turns image gradients into parameter
//! gradients).
//!
//! - [`photometric`]: masked L1 (sum / mean) and the SSIM loss.
//! - [`semantic`]: cross entropy, VCSU, CAUW, reliability-weighted fidelity.
//! - [`edge`]: SCEA surface-coupled edge alignment.

pub mod edge;
pub mod photometric;
pub mod semantic;
