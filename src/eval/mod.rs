//! Metrics: trajectories (ATE, RPE), images (PSNR, SSIM, MS-SSIM, depth L1),
//! semantics (mIoU protocols, boundary F1, depth-inconsistent mIoU, AUROC), timing.
