//! mIoU protocols, depth-inconsistent mask, boundary F1 and AUROC on small
//! hand-made label maps and score lists.

use vcs_slam::Image;
use vcs_slam::eval::auroc::{AurocAccumulator, auroc, error_detection_auroc};
use vcs_slam::eval::boundary::{BoundaryF1Accumulator, boundary_map, frame_boundary_f1};
use vcs_slam::eval::semantic::{Confusion, MiouAccumulator, MiouProtocol, depth_inconsistent_mask};
use vcs_slam::img::{ArgmaxRule, LabelMap, argmax_labels};

fn lm(w: usize, h: usize, v: &[u16]) -> LabelMap {
    LabelMap::from_vec(w, h, v.to_vec()).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn protocols_differ_on_hand_case() {
    // Frame 1: GT all class 1, predicted correctly; an unlabelled GT pixel
    // predicted 7 must be dropped.
    let g1 = lm(5, 1, &[1, 1, 1, 1, 0]);
    let p1 = lm(5, 1, &[1, 1, 1, 1, 7]);
    // Frame 2: GT all class 2, half predicted 3.
    let g2 = lm(4, 1, &[2, 2, 2, 2]);
    let p2 = lm(4, 1, &[2, 2, 3, 3]);
    let mut acc = MiouAccumulator::new();
    acc.add_maps(&g1, &p1, None).unwrap();
    acc.add_maps(&g2, &p2, None).unwrap();
    let r = acc.result();
    // visible-subset: frame 2 scores only class 2: IoU 2/4 -> (1 + 0.5)/2.
    assert!(close(r.visible_subset, 0.75), "{r:?}");
    // per-frame: frame 2 also scores class 3 (IoU 0) -> (1 + 0.25)/2.
    assert!(close(r.per_frame, 0.625), "{r:?}");
    // dataset: classes 1, 2, 3 -> (1 + 0.5 + 0)/3.
    assert!(close(r.dataset, 0.5), "{r:?}");
    assert_eq!(r.dataset_per_class, vec![(1, 1.0), (2, 0.5), (3, 0.0)]);
    for p in MiouProtocol::ALL {
        assert_eq!(r.get(p), [0.75, 0.625, 0.5][p as usize]);
    }
    assert_eq!((r.frames, r.frames_empty), (2, 0));
}

#[test]
fn iou_counts_false_positives_and_predicted_zero() {
    // GT 1 1 2 2, pred 1 2 2 0: class 1 TP1 FN1 -> 1/2; class 2 TP1 FP1 FN1 -> 1/3.
    // A predicted 0 is a miss, never a class.
    let c = Confusion::from_maps(&lm(4, 1, &[1, 1, 2, 2]), &lm(4, 1, &[1, 2, 2, 0]), None).unwrap();
    assert_eq!(
        c.class_iou(MiouProtocol::PerFrame),
        vec![(1, 0.5), (2, 1.0 / 3.0)]
    );
    assert!(close(
        c.miou(MiouProtocol::VisibleSubset),
        (0.5 + 1.0 / 3.0) / 2.0
    ));
}

#[test]
fn empty_frames_are_counted_not_averaged() {
    let mut acc = MiouAccumulator::new();
    acc.add_maps(&lm(2, 1, &[0, 0]), &lm(2, 1, &[1, 2]), None)
        .unwrap();
    let r = acc.result();
    assert!(r.visible_subset.is_nan() && r.dataset.is_nan());
    assert_eq!((r.frames, r.frames_empty), (0, 1));
    assert!(
        acc.add_maps(&lm(2, 1, &[1, 1]), &lm(1, 2, &[1, 1]), None)
            .is_err()
    );
}

#[test]
fn depth_inconsistent_mask_and_miou() {
    let sensor = Image::from_vec(4, 1, 1, vec![1.0, 1.0, 0.0, 2.0]).unwrap();
    let rendered = Image::from_vec(4, 1, 1, vec![1.04, 1.2, 5.0, 1.9]).unwrap();
    let m = depth_inconsistent_mask(&rendered, &sensor, 0.05).unwrap();
    // |Δ| = 0.04 (no), 0.2 (yes), no sensor depth (no), 0.1 (yes).
    assert_eq!(m, vec![false, true, false, true]);
    let m2 = depth_inconsistent_mask(&rendered, &sensor, 0.15).unwrap();
    assert_eq!(m2, vec![false, true, false, false]);
    // Restricted to the mask: pixel 1 (GT 1, pred 2) and pixel 3 (GT 2, pred 2).
    let c =
        Confusion::from_maps(&lm(4, 1, &[1, 1, 2, 2]), &lm(4, 1, &[1, 2, 1, 2]), Some(&m)).unwrap();
    // class 1: TP0 FN1 -> 0; class 2: TP1 FP1 -> 1/2.
    assert!(close(c.miou(MiouProtocol::Dataset), 0.25));
    assert!(depth_inconsistent_mask(&rendered, &sensor, f64::NAN).is_err());
}

#[test]
fn restricted_argmax_only_takes_gt_classes() {
    // 3 classes + channel 0; pixel 0 prefers class 3 (absent from GT) then 2.
    let (w, h) = (2, 1);
    let logits = Image::from_vec(w, h, 4, vec![9.0, 9.0, 0.0, 3.0, 1.0, 2.0, 5.0, 0.0]).unwrap();
    let gt = lm(w, h, &[1, 2]);
    let rule = ArgmaxRule::PresentIn(&gt);
    assert_eq!(argmax_labels(&logits, rule).unwrap().data, vec![2, 1]);
    // Unrestricted, pixel 0 takes class 3.
    let all = argmax_labels(&logits, ArgmaxRule::Labelled).unwrap();
    assert_eq!(all.data, vec![3, 1]);
}

#[test]
fn boundary_map_definition() {
    let l = lm(3, 2, &[1, 1, 2, 0, 1, 2]);
    // (0,0)1: right 1, below 0 -> boundary; (1,0): right 2 -> yes; (2,0)2: left 1 -> yes;
    // (0,1)0 never; (1,1)1: left 0 -> yes; (2,1)2: left 1 -> yes.
    assert_eq!(boundary_map(&l), vec![1, 1, 2, 0, 1, 2]);
    assert_eq!(boundary_map(&lm(2, 2, &[4, 4, 4, 4])), vec![0; 4]);
}

/// 7×7 class 1 with one class-2 pixel at `(x, y)`.
fn dot(x: usize, y: usize) -> LabelMap {
    let mut v = vec![1u16; 49];
    v[y * 7 + x] = 2;
    lm(7, 7, &v)
}

#[test]
fn boundary_f1_euclidean_tolerance() {
    let (gt, pred) = (dot(1, 1), dot(3, 3));
    // θ = 2.5: the class-2 pixels are 2√2 ≈ 2.83 apart -> F2 = 0. Class 1
    // boundaries are the 4-neighbours; two of four match (√2) each way -> F1 = 0.5.
    assert!(close(
        frame_boundary_f1(&gt, &pred, 2.5).unwrap().unwrap(),
        0.25
    ));
    // θ = 3: everything within 2√2 -> 1.
    assert!(close(
        frame_boundary_f1(&gt, &pred, 3.0).unwrap().unwrap(),
        1.0
    ));
    assert!(close(
        frame_boundary_f1(&gt, &gt, 0.0).unwrap().unwrap(),
        1.0
    ));
}

#[test]
fn boundary_f1_shifted_edge() {
    // GT: x < 3 class 1 else 2; pred: x < 5 class 1 else 2: boundaries 2 px apart.
    let mk = |edge: usize| {
        let v: Vec<u16> = (0..36).map(|i| if i % 6 < edge { 1 } else { 2 }).collect();
        lm(6, 6, &v)
    };
    let (gt, pred) = (mk(3), mk(5));
    assert!(close(
        frame_boundary_f1(&gt, &pred, 2.0).unwrap().unwrap(),
        1.0
    ));
    assert!(close(
        frame_boundary_f1(&gt, &pred, 1.0).unwrap().unwrap(),
        0.0
    ));
    assert!(frame_boundary_f1(&gt, &pred, -1.0).is_err());
}

#[test]
fn boundary_f1_empty_cases() {
    let flat = lm(4, 4, &[1; 16]);
    // No boundary anywhere: undefined, counted.
    assert_eq!(frame_boundary_f1(&flat, &flat, 3.0).unwrap(), None);
    // GT has boundaries, prediction none: recall 0, precision 0 -> F = 0.
    let two = lm(4, 4, &[1, 1, 2, 2, 1, 1, 2, 2, 1, 1, 2, 2, 1, 1, 2, 2]);
    assert_eq!(frame_boundary_f1(&two, &flat, 3.0).unwrap(), Some(0.0));
    // Predicted boundaries on unlabelled GT pixels are not scored.
    let unl = lm(4, 4, &[0; 16]);
    assert_eq!(frame_boundary_f1(&unl, &two, 3.0).unwrap(), None);
    let mut acc = BoundaryF1Accumulator::new(3.0);
    acc.add_maps(&flat, &flat).unwrap();
    acc.add_maps(&two, &two).unwrap();
    acc.add_maps(&two, &flat).unwrap();
    let r = acc.result();
    assert!(
        close(r.f1, 0.5) && r.frames == 2 && r.frames_without_boundary == 1,
        "{r:?}"
    );
}

#[test]
fn auroc_hand_cases() {
    let a = auroc(&[0.9, 0.8, 0.1, 0.2], &[true, true, false, false]).unwrap();
    assert_eq!((a.auroc, a.positives, a.negatives), (1.0, 2, 2));
    assert_eq!(
        auroc(&[0.1, 0.2, 0.9], &[true, true, false]).unwrap().auroc,
        0.0
    );
    // Ties: pos {0.5, 0.7}, neg {0.5, 0.1}: pairs 0.5 + 1 + 1 + 1 -> 3.5/4.
    let t = auroc(&[0.5, 0.7, 0.5, 0.1], &[true, true, false, false]).unwrap();
    assert_eq!(t.auroc, 0.875);
    assert_eq!(
        auroc(&[0.3; 5], &[true, false, true, false, false])
            .unwrap()
            .auroc,
        0.5
    );
    // Empty classes -> NaN.
    assert!(auroc(&[0.1, 0.2], &[false, false]).unwrap().auroc.is_nan());
    assert!(auroc(&[0.1, 0.2], &[true, true]).unwrap().auroc.is_nan());
    assert!(auroc(&[], &[]).unwrap().auroc.is_nan());
    // NaN scores dropped and counted; ∞ ranks last.
    let n = auroc(
        &[f32::NAN, f32::INFINITY, 0.2, f32::NAN],
        &[false, true, false, true],
    )
    .unwrap();
    assert_eq!(
        (n.auroc, n.nan_dropped, n.positives, n.negatives),
        (1.0, 2, 1, 1)
    );
    assert!(auroc(&[0.1], &[true, false]).is_err());
}

#[test]
fn error_detection_auroc_on_label_maps() {
    let gt = lm(5, 1, &[1, 1, 2, 2, 0]);
    let pred = lm(5, 1, &[1, 2, 2, 1, 1]);
    // Labelled pixels 0..4: errors at 1, 3; scores 0.1 0.6 0.3 0.6 (pixel 4 unlabelled).
    let u = Image::from_vec(5, 1, 1, vec![0.1, 0.6, 0.3, 0.6, 99.0]).unwrap();
    let a = error_detection_auroc(&gt, &pred, &u).unwrap();
    assert_eq!((a.auroc, a.positives, a.negatives), (1.0, 2, 2));
    let mut acc = AurocAccumulator::new();
    acc.add(&a);
    acc.add(&error_detection_auroc(&gt, &gt, &u).unwrap());
    let s = acc.result();
    assert_eq!((s.mean_auroc, s.frames, s.frames_undefined), (1.0, 1, 1));
    assert!(error_detection_auroc(&gt, &pred, &Image::zeros(4, 1, 1)).is_err());
}
