//! Photometric and depth terms: masked L1 and SSIM (SPEC §4).

use crate::Result;
use crate::img::Image;

/// How a masked L1 is reduced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduction {
    /// Sum over masked pixels and channels (tracking).
    Sum,
    /// Sum divided by (masked pixels × channels) (mapping); 0 if the mask is empty.
    Mean,
}

/// `Σ |pred - target|` over pixels where `mask` (row-major, `width*height`,
/// `None` = all) is true, reduced by `reduction`. Returns the value and
/// `∂value/∂pred` (sign subgradient, 0 where pred == target or masked out).
pub fn l1(
    pred: &Image,
    target: &Image,
    mask: Option<&[bool]>,
    reduction: Reduction,
) -> Result<(f64, Image)> {
    let _ = (pred, target, mask, reduction);
    Err(crate::Error::invalid("loss", "not built yet"))
}

/// Mean SSIM over all channels and pixels (11×11 Gaussian window, σ = 1.5,
/// zero padding, C1 = 0.01², C2 = 0.03²), and `∂ssim/∂pred`.
pub fn ssim(pred: &Image, target: &Image) -> Result<(f64, Image)> {
    let _ = (pred, target);
    Err(crate::Error::invalid("loss", "not built yet"))
}
