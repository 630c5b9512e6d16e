mod slam_common;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use slam_common::*;
use vcs_slam::geom::Pose;
use vcs_slam::loss::photometric::*;
use vcs_slam::map::gaussians::SeedOptions;
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::*;
use vcs_slam::slam::config::{MappingConfig, TrackingConfig};
use vcs_slam::slam::keyframes::Keyframe;
use vcs_slam::slam::mapper::map_round;

#[test]
fn scratch() {
    let intr = intrinsics(80, 60);
    let f0 = frame(0, &intr, &Pose::IDENTITY);
    let mut map = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    map.seed_from_rgbd(
        &f0.color,
        &f0.depth,
        f0.labels.as_ref(),
        &intr,
        &Pose::IDENTITY,
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    let kf = Keyframe {
        index: 0,
        pose_cw: Pose::IDENTITY,
        color: f0.color.clone(),
        depth: f0.depth.clone(),
        labels: f0.labels.clone(),
    };
    let mcfg = MappingConfig {
        iterations: 60,
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let st = map_round(
        &mut map,
        &intr,
        &[&kf],
        &mcfg,
        &Default::default(),
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    eprintln!("map {:?} {:.2}s", st, t.elapsed().as_secs_f64());
    let gt_wc = Pose::exp(&[0.015, -0.01, 0.008, 0.01, -0.012, 0.004]);
    let f1 = frame(1, &intr, &gt_wc);
    let cfg = TrackingConfig::default();
    let lossf = |p: &Pose, mask: Option<&Vec<bool>>| {
        let (out, saved) = render(&map, &intr, p, &RenderRequest::TRACKING).unwrap();
        let m: Vec<bool> = match mask {
            Some(m) => m.clone(),
            None => f1
                .depth
                .data
                .iter()
                .zip(&out.silhouette.as_ref().unwrap().data)
                .map(|(&o, &s)| o > 0.0 && s > cfg.silhouette_threshold)
                .collect(),
        };
        let (ld, gd) = l1(
            out.depth.as_ref().unwrap(),
            &f1.depth,
            Some(&m),
            Reduction::Sum,
        )
        .unwrap();
        let (lc, mut gc) = l1(
            out.color.as_ref().unwrap(),
            &f1.color,
            Some(&m),
            Reduction::Sum,
        )
        .unwrap();
        gc.data.iter_mut().for_each(|g| *g *= 0.5);
        (ld + 0.5 * lc, m, gd, gc, saved)
    };
    let p0 = Pose::IDENTITY;
    let (l0, m, gd, gc, saved) = lossf(&p0, None);
    let t = std::time::Instant::now();
    let g = render_backward(
        &map,
        &intr,
        &p0,
        &saved,
        &ImageGrads {
            color: Some(gc),
            depth: Some(gd),
            ..Default::default()
        },
        GradRequest {
            params: false,
            pose: true,
        },
    )
    .unwrap();
    eprintln!("bwd {:.3}s", t.elapsed().as_secs_f64());
    eprintln!("loss {l0} grad {:?}", g.pose);
    // true direction towards gt: log(gt_cw)
    eprintln!("target tangent {:?}", gt_wc.inverse().log());
    for i in 0..6 {
        let mut d = [0.0; 6];
        let e = 1e-4;
        d[i] = e;
        let lp = lossf(&p0.retract_left(&d), Some(&m)).0;
        d[i] = -e;
        let lm = lossf(&p0.retract_left(&d), Some(&m)).0;
        eprintln!("fd {i}: {}", (lp - lm) / (2.0 * e));
    }
    let t = std::time::Instant::now();
    for _ in 0..10 {
        let _ = render(&map, &intr, &p0, &RenderRequest::TRACKING).unwrap();
    }
    eprintln!(
        "fwd {:.4}s/iter, {} gaussians",
        t.elapsed().as_secs_f64() / 10.0,
        map.len()
    );
}

#[test]
fn scratch2() {
    let intr = intrinsics(80, 60);
    let f0 = frame(0, &intr, &Pose::IDENTITY);
    let mut map = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    map.seed_from_rgbd(
        &f0.color,
        &f0.depth,
        f0.labels.as_ref(),
        &intr,
        &Pose::IDENTITY,
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    let p0 = Pose::exp(&[0.01, 0.02, -0.01, 0.01, 0.01, 0.0]);
    for (name, which) in [("depth", 0), ("color", 1)] {
        let lossf = |p: &Pose| {
            let (out, saved) = render(&map, &intr, p, &RenderRequest::TRACKING).unwrap();
            let img = if which == 0 {
                out.depth.unwrap()
            } else {
                out.color.unwrap()
            };
            let l: f64 = img
                .data
                .iter()
                .enumerate()
                .map(|(i, &v)| v as f64 * (1.0 + (i % 7) as f64))
                .sum();
            let mut g = img.clone();
            g.data
                .iter_mut()
                .enumerate()
                .for_each(|(i, v)| *v = 1.0 + (i % 7) as f32);
            (l, g, saved)
        };
        let (_, g, saved) = lossf(&p0);
        let gi = if which == 0 {
            ImageGrads {
                depth: Some(g),
                ..Default::default()
            }
        } else {
            ImageGrads {
                color: Some(g),
                ..Default::default()
            }
        };
        let an = render_backward(
            &map,
            &intr,
            &p0,
            &saved,
            &gi,
            GradRequest {
                params: false,
                pose: true,
            },
        )
        .unwrap()
        .pose
        .unwrap();
        for i in 0..6 {
            let mut d = [0.0; 6];
            let e = 1e-4;
            d[i] = e;
            let lp = lossf(&p0.retract_left(&d)).0;
            d[i] = -e;
            let lm = lossf(&p0.retract_left(&d)).0;
            eprintln!(
                "{name} {i}: an {:.3} fd {:.3}",
                an[i],
                (lp - lm) / (2.0 * e)
            );
        }
    }
}

#[test]
fn scratch3() {
    use vcs_slam::optim::*;
    let intr = intrinsics(80, 60);
    let f0 = frame(0, &intr, &Pose::IDENTITY);
    let mut map = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    map.seed_from_rgbd(
        &f0.color,
        &f0.depth,
        f0.labels.as_ref(),
        &intr,
        &Pose::IDENTITY,
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    let kf = Keyframe {
        index: 0,
        pose_cw: Pose::IDENTITY,
        color: f0.color.clone(),
        depth: f0.depth.clone(),
        labels: f0.labels.clone(),
    };
    let iters: usize = std::env::var("MAPIT")
        .map(|s| s.parse().unwrap())
        .unwrap_or(60);
    let mcfg = MappingConfig {
        iterations: iters,
        ..Default::default()
    };
    map_round(
        &mut map,
        &intr,
        &[&kf],
        &mcfg,
        &Default::default(),
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    let gt_wc = Pose::exp(&[0.015, -0.01, 0.008, 0.01, -0.012, 0.004]);
    let gt_cw = gt_wc.inverse();
    let f1 = frame(1, &intr, &gt_wc);
    let cfg = TrackingConfig {
        silhouette_threshold: std::env::var("SIL")
            .map(|s| s.parse().unwrap())
            .unwrap_or(0.99),
        ..Default::default()
    };
    for (nm, pp) in [
        ("gt", gt_cw),
        (
            "gt+1cmx",
            Pose::exp(&[0.01, 0.0, 0.0, 0.0, 0.0, 0.0]).compose(&gt_cw),
        ),
        (
            "gt-1cmx",
            Pose::exp(&[-0.01, 0.0, 0.0, 0.0, 0.0, 0.0]).compose(&gt_cw),
        ),
    ] {
        let (out, _) = render(&map, &intr, &pp, &RenderRequest::TRACKING).unwrap();
        let m: Vec<bool> = f1
            .depth
            .data
            .iter()
            .zip(&out.silhouette.as_ref().unwrap().data)
            .map(|(&o, &s)| o > 0.0 && s > cfg.silhouette_threshold)
            .collect();
        let (ld, _) = l1(
            out.depth.as_ref().unwrap(),
            &f1.depth,
            Some(&m),
            Reduction::Sum,
        )
        .unwrap();
        let (lc, _) = l1(
            out.color.as_ref().unwrap(),
            &f1.color,
            Some(&m),
            Reduction::Sum,
        )
        .unwrap();
        eprintln!(
            "it {nm}: {} ({ld} {lc}) px {}",
            ld + 0.5 * lc,
            m.iter().filter(|&&b| b).count()
        );
    }
    let mut pose = Pose::IDENTITY;
    let mut opt =
        PoseAdam::from_splatam(cfg.lr_translation, cfg.lr_rotation, AdamSettings::default());
    for it in 0..100 {
        let (out, saved) = render(&map, &intr, &pose, &RenderRequest::TRACKING).unwrap();
        let m: Vec<bool> = f1
            .depth
            .data
            .iter()
            .zip(&out.silhouette.as_ref().unwrap().data)
            .map(|(&o, &s)| o > 0.0 && s > cfg.silhouette_threshold)
            .collect();
        let (ld, gd) = l1(
            out.depth.as_ref().unwrap(),
            &f1.depth,
            Some(&m),
            Reduction::Sum,
        )
        .unwrap();
        let (lc, mut gc) = l1(
            out.color.as_ref().unwrap(),
            &f1.color,
            Some(&m),
            Reduction::Sum,
        )
        .unwrap();
        gc.data.iter_mut().for_each(|g| *g *= 0.5);
        let g = render_backward(
            &map,
            &intr,
            &pose,
            &saved,
            &ImageGrads {
                color: Some(gc),
                depth: Some(gd),
                ..Default::default()
            },
            GradRequest {
                params: false,
                pose: true,
            },
        )
        .unwrap()
        .pose
        .unwrap();
        let e = pose.compose(&gt_cw.inverse()).log();
        if it % 5 == 0 {
            eprintln!(
                "it {it} loss {:.2} ({:.1} {:.1}) px {} err {:?} g {:?}",
                ld + 0.5 * lc,
                ld,
                lc,
                m.iter().filter(|&&b| b).count(),
                e.map(|v| (v * 1e4).round() / 1e4),
                g.map(|v| v.round())
            );
        }
        pose = opt.step(&pose, &g).unwrap();
    }
}

#[test]
fn scratch4() {
    let intr = intrinsics(80, 60);
    let f0 = frame(0, &intr, &Pose::IDENTITY);
    let mut map = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    map.seed_from_rgbd(
        &f0.color,
        &f0.depth,
        f0.labels.as_ref(),
        &intr,
        &Pose::IDENTITY,
        None,
        1,
        &SeedOptions::default(),
    )
    .unwrap();
    let kf = Keyframe {
        index: 0,
        pose_cw: Pose::IDENTITY,
        color: f0.color.clone(),
        depth: f0.depth.clone(),
        labels: f0.labels.clone(),
    };
    let mcfg = MappingConfig {
        iterations: 30,
        ..Default::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for r in 0..8 {
        let st = map_round(
            &mut map,
            &intr,
            &[&kf],
            &mcfg,
            &Default::default(),
            &mut rng,
        )
        .unwrap();
        let (out, _) = render(&map, &intr, &Pose::IDENTITY, &RenderRequest::ALL).unwrap();
        let s = out.silhouette.unwrap();
        let smean: f32 = s.data.iter().sum::<f32>() / s.data.len() as f32;
        let op: f32 = (0..map.len()).map(|i| map.opacity(i)).sum::<f32>() / map.len() as f32;
        let sc: f32 = (0..map.len()).map(|i| map.max_scale(i)).sum::<f32>() / map.len() as f32;
        eprintln!(
            "round {r}: {:?} S {smean:.4} op {op:.3} scale {sc:.4}",
            st.last
        );
    }
}
