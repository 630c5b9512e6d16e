//! Metrics: trajectories (ATE, RPE), images (PSNR, SSIM, MS-SSIM, LPIPS, depth L1),
//! semantics (mIoU protocols, boundary F1, depth-inconsistent mIoU, AUROC),
//! timing, the `metrics.json` report, and the evaluation pipeline behind
//! `vcs-slam eval`. Definitions follow docs/CONVENTIONS.md §5; each module documents its own.

pub mod auroc;
pub mod boundary;
pub mod image;
pub mod lpips;
pub mod pipeline;
pub mod report;
pub mod semantic;
pub mod timing;
pub mod trajectory;

pub use pipeline::{EvalOptions, RenderPaths, evaluate};
pub use report::Metrics;
pub use semantic::MiouProtocol;
pub use timing::{PhaseTimes, Timer};

/// True for the frames that are rendered and evaluated: frame 0 and every
/// `t` with `(t + 1) % 5 == 0` (docs/CONVENTIONS.md §5; `t` = dataset frame index).
pub fn is_eval_frame(t: usize) -> bool {
    t == 0 || (t + 1) % 5 == 0
}

/// The eval frames among `0..num_frames`, ascending.
pub fn eval_frames(num_frames: usize) -> Vec<usize> {
    (0..num_frames).filter(|&t| is_eval_frame(t)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_frame_rule() {
        assert_eq!(eval_frames(15), vec![0, 4, 9, 14]);
        assert_eq!(eval_frames(0), Vec::<usize>::new());
        assert_eq!(eval_frames(2000).len(), 401);
    }
}
