//! Losses on rendered images: values and gradient images, nothing about
//! Gaussians (the rasterizer's backward turns image gradients into parameter
//! gradients).
//!
//! - [`photometric`]: masked L1 (sum / mean) and the SSIM loss.
//! - [`semantic`]: cross entropy, VCSU, CAUW, reliability-weighted fidelity,
//!   and the assembled `L_sem`.
//! - [`edge`]: SCEA surface-coupled edge alignment (Sobel, channel max).
//! - [`reliability`]: per-pixel `M_vis`, `C`, `ρ`.

mod ce;
pub mod edge;
pub mod photometric;
pub mod reliability;
pub mod semantic;
