//! Same config and seed → bit-identical trajectory and map for 1, 2 and 4
//! rayon threads (the whole online loop: seeding, tracking, densification,
//! mapping with semantics, pruning).

use crate::slam_common;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use slam_common::*;
use vcs_slam::geom::Pose;
use vcs_slam::map::GaussianMap;
use vcs_slam::map::ScaleKind;
use vcs_slam::map::gaussians::SeedOptions;
use vcs_slam::render::Rasterizer;
use vcs_slam::slam::keyframes::Keyframe;
use vcs_slam::slam::mapper::map_round;
use vcs_slam::slam::{SlamConfig, System};

fn run_with(threads: usize) -> (Vec<Pose>, GaussianMap) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let intr = intrinsics(48, 36);
        let cfg = SlamConfig::resolve(
            None,
            None,
            &[
                "tracking.iterations=8".into(),
                "mapping.iterations=6".into(),
                "mapping.every=3".into(),
                "mapping.keyframe_every=2".into(),
                "seed=7".into(),
            ],
        )
        .unwrap();
        let mut sys = System::new(cfg, intr, CLASSES).unwrap();
        for i in 0..7 {
            sys.process(&frame(i, &intr, &trajectory(i))).unwrap();
        }
        // The stage split lies inside the phase spans it splits.
        let t = sys.timing();
        let (tr, mp) = (t.track.total(), t.map.total());
        assert!(
            tr > 0.0 && tr <= t.tracking_seconds,
            "{tr} vs {}",
            t.tracking_seconds
        );
        assert!(t.map.render > 0.0 && t.map.backward > 0.0, "{:?}", t.map);
        assert!(
            mp > 0.0 && mp <= t.mapping_seconds,
            "{mp} vs {}",
            t.mapping_seconds
        );
        (sys.trajectory_cw().to_vec(), sys.map().clone())
    })
}

#[test]
fn identical_bits_for_1_2_and_4_threads() {
    let (t1, m1) = run_with(1);
    for n in [2, 4] {
        same_bits(&t1, &m1, run_with(n));
    }
}

fn same_bits(t1: &[Pose], m1: &GaussianMap, (t4, m4): (Vec<Pose>, GaussianMap)) {
    assert_eq!(t1.len(), 7);
    for (a, b) in t1.iter().zip(&t4) {
        // Pose is f64; compare bit patterns, not values within a tolerance.
        let bits = |p: &Pose| {
            [
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
                p.translation.x,
                p.translation.y,
                p.translation.z,
            ]
            .map(f64::to_bits)
        };
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(m1.len(), m4.len());
    assert!(!m1.is_empty());
    same_map_bits(m1, &m4);
    assert_eq!(m1.added_at, m4.added_at);
    // The run did real work: the map changed from its seed and grew.
    assert!(
        m1.added_at.iter().any(|&t| t > 0),
        "densification never added"
    );
}

/// A mapping round on the Gaussians its window may see (the default) gives
/// the same bits as one on the whole map, and really leaves some out: the
/// map is seeded from a frame looking forward and one looking backward, the
/// window holds only forward-looking keyframes.
#[test]
fn window_culling_changes_no_bit() {
    let (intr, map, kfs) = two_sided_scene();
    let window = [&kfs[0], &kfs[1]];
    let cfg = SlamConfig::default();
    let round = |culling: bool| {
        let mut mcfg = cfg.mapping.clone();
        mcfg.iterations = 5;
        mcfg.window_culling = culling;
        let mut m = map.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let st = map_round(
            &mut Rasterizer::default(),
            &mut m,
            &intr,
            &window,
            &mcfg,
            &cfg.semantic,
            &mut rng,
        )
        .unwrap();
        (m, st.active)
    };
    let (culled, active) = round(true);
    let (full, all) = round(false);
    assert_eq!(all, map.len());
    assert!(active < map.len() * 3 / 4, "{active} of {}", map.len());
    same_map_bits(&culled, &full);
    // The round did change the visible part.
    assert_ne!(bits(&culled.means), bits(&map.means));
}

/// `mapping.current_share = 1` renders the current frame (the window's last
/// member) in every iteration: the same bits as a window of that frame alone.
#[test]
fn current_share_one_maps_only_the_current_frame() {
    let (intr, map, kfs) = two_sided_scene();
    let cfg = SlamConfig::default();
    let round = |window: &[&Keyframe], share: f64| {
        let mut mcfg = cfg.mapping.clone();
        mcfg.iterations = 4;
        mcfg.current_share = share;
        let mut m = map.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        map_round(
            &mut Rasterizer::default(),
            &mut m,
            &intr,
            window,
            &mcfg,
            &cfg.semantic,
            &mut rng,
        )
        .unwrap();
        m
    };
    let only = round(&[&kfs[1]], 0.0);
    same_map_bits(&round(&[&kfs[0], &kfs[2], &kfs[1]], 1.0), &only);
    // With share 0 the other members are drawn too, and the map differs.
    assert_ne!(
        bits(&round(&[&kfs[0], &kfs[2], &kfs[1]], 0.0).means),
        bits(&only.means)
    );
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn same_map_bits(a: &GaussianMap, b: &GaussianMap) {
    for (x, y) in [
        (&a.means, &b.means),
        (&a.log_scales, &b.log_scales),
        (&a.quats, &b.quats),
        (&a.opacity_logits, &b.opacity_logits),
        (&a.colors, &b.colors),
        (&a.semantics, &b.semantics),
    ] {
        assert_eq!(bits(x), bits(y));
    }
}

/// A map seeded from a frame looking forward and one looking backward, and
/// three keyframes: forward (t = 0, 3) and backward.
fn two_sided_scene() -> (vcs_slam::geom::Intrinsics, GaussianMap, Vec<Keyframe>) {
    let intr = intrinsics(48, 36);
    let back = Pose::exp(&[0.0, 0.0, 1.0, 0.0, std::f64::consts::PI, 0.0]);
    let poses_wc = [trajectory(0), trajectory(3), back];
    let mut map = GaussianMap::new(ScaleKind::Isotropic, CLASSES);
    let kfs: Vec<Keyframe> = poses_wc
        .iter()
        .enumerate()
        .map(|(i, wc)| {
            let f = frame(i, &intr, wc);
            let pose_cw = wc.inverse();
            if i != 1 {
                map.seed_from_rgbd(
                    &f.color,
                    &f.depth,
                    f.labels.as_ref(),
                    &intr,
                    &pose_cw,
                    None,
                    1,
                    &SeedOptions::default(),
                )
                .unwrap();
            }
            Keyframe {
                index: i,
                pose_cw,
                color: f.color,
                depth: f.depth,
                labels: f.labels,
            }
        })
        .collect();
    (intr, map, kfs)
}

/// `mapping.share_new_content`: a round that densified more than the share
/// of the frame gets that fraction as its share and enough iterations for the
/// window members to keep theirs (at most twice the count); a share of 0
/// (SplaTAM's uniform draw) and the flag off change nothing.
#[test]
fn new_content_raises_the_share_and_the_iterations() {
    use vcs_slam::slam::mapper::new_content_round;
    let mut m = SlamConfig::default().mapping;
    assert_eq!((m.current_share, m.iterations), (0.25, 45));
    assert!(m.share_new_content);
    assert_eq!(new_content_round(&m, 100, 1000), (0.25, 45));
    assert_eq!(new_content_round(&m, 250, 1000), (0.25, 45));
    // 45·0.75 = 33.75 window iterations: ⌈33.75 / 0.6⌉ = 57.
    assert_eq!(new_content_round(&m, 400, 1000), (0.4, 57));
    assert_eq!(new_content_round(&m, 900, 1000), (0.9, 90));
    assert_eq!(new_content_round(&m, 4000, 1000), (1.0, 90));
    assert_eq!(new_content_round(&m, 400, 0), (0.25, 45));
    m.share_new_content = false;
    assert_eq!(new_content_round(&m, 400, 1000), (0.25, 45));
    m.share_new_content = true;
    m.current_share = 0.0;
    assert_eq!(new_content_round(&m, 400, 1000), (0.0, 45));
}

/// On fast motion (~17 cm and 6° a frame on the box room, a mapping round
/// every 2 frames; the round at frame 4 densifies about a third of the
/// frame) the raised share and iterations change the map, while with
/// `current_share = 0` the flag changes no bit.
#[test]
fn share_new_content_acts_only_on_rounds_with_much_new_content() {
    let intr = intrinsics(48, 36);
    let run = |sets: &[&str]| {
        let base = [
            "tracking.iterations=6",
            "mapping.iterations=6",
            "mapping.first_iterations=6",
            "mapping.every=2",
            "seed=4",
        ];
        let cfg = overridden(&base, sets);
        let mut sys = System::new(cfg, intr, CLASSES).unwrap();
        let mut most = 0.0f64;
        for i in 0..5 {
            let r = sys.process(&frame(i, &intr, &trajectory(15 * i))).unwrap();
            if r.mapping.is_some() && i > 0 {
                most = most.max(r.added as f64 / (intr.width * intr.height) as f64);
            }
        }
        (sys.map().clone(), most)
    };
    let (on, most) = run(&[]);
    let (off, _) = run(&["mapping.share_new_content=false"]);
    assert!(most > 0.25, "largest densified fraction {most}");
    assert_ne!(bits(&on.means), bits(&off.means));
    let (u_on, _) = run(&["mapping.current_share=0"]);
    let (u_off, _) = run(&["mapping.current_share=0", "mapping.share_new_content=false"]);
    same_map_bits(&u_on, &u_off);
}

/// `mapping.new_content_trigger`: on fast motion (~17 cm and 6° a frame on
/// the box room) a frame whose tracked pose sees more new content than the
/// trigger is mapped before `every` frames have passed, and its
/// densification adds exactly the share the tracker measured (same map, same
/// pose, same rule). On slow motion nothing triggers, and the run has the
/// bits of the fixed interval.
#[test]
fn new_content_trigger_maps_when_the_view_is_new() {
    let intr = intrinsics(48, 36);
    let px = (intr.width * intr.height) as f64;
    let run = |step: usize, sets: &[&str]| {
        let base = [
            "tracking.iterations=6",
            "mapping.iterations=6",
            "mapping.first_iterations=6",
            "mapping.every=4",
            "mapping.residual_trigger=0",
            "seed=4",
        ];
        let cfg = overridden(&base, sets);
        let mut sys = System::new(cfg, intr, CLASSES).unwrap();
        let mut rows = Vec::new();
        for i in 0..6 {
            let r = sys
                .process(&frame(i, &intr, &trajectory(step * i)))
                .unwrap();
            let fresh = r.tracking.and_then(|t| t.new_content);
            rows.push((i, r.mapping.is_some(), fresh, r.added));
        }
        (sys.trajectory_cw().to_vec(), sys.map().clone(), rows)
    };
    let (_, _, fast) = run(15, &["mapping.new_content_trigger=0.15"]);
    let mut last = 0;
    for &(i, mapped, fresh, added) in &fast[1..] {
        let fresh = fresh.expect("the trigger asks the tracker for the share");
        assert_eq!(mapped, i - last >= 4 || fresh >= 0.15, "{fast:?}");
        if mapped {
            assert_eq!(added as f64 / px, fresh, "{fast:?}");
            last = i;
        }
    }
    assert!(
        fast.iter().any(|&(i, m, ..)| m && i % 4 != 0),
        "nothing triggered: {fast:?}"
    );
    let (t_on, m_on, slow) = run(1, &["mapping.new_content_trigger=0.5"]);
    let (t_off, m_off, fixed) = run(1, &["mapping.new_content_trigger=0"]);
    assert!(
        slow[1..].iter().all(|r| r.2.is_some_and(|f| f < 0.5)),
        "{slow:?}"
    );
    assert!(fixed.iter().all(|r| r.2.is_none()));
    let when = |rows: &[(usize, bool, Option<f64>, usize)]| {
        rows.iter().filter(|r| r.1).map(|r| r.0).collect::<Vec<_>>()
    };
    assert_eq!(when(&slow), [0, 4]);
    assert_eq!(when(&fixed), [0, 4]);
    assert_eq!(t_on, t_off);
    same_map_bits(&m_on, &m_off);
}

/// `mapping.residual_trigger` (the new-content trigger off): every decision
/// follows the rule — a tracked frame maps once `every` frames have passed
/// or its mean loss per masked pixel reaches the ratio times that of the
/// first frame tracked after the latest mapped one. The light halves from
/// frame 7 on, so the map stops explaining the view: frame 7 maps, three
/// frames before the fixed interval would; with the trigger off it does not.
#[test]
fn residual_trigger_maps_when_the_tracking_residual_grows() {
    let intr = intrinsics(48, 36);
    let run = |ratio: f64| {
        let ratio = format!("mapping.residual_trigger={ratio}");
        let sets = [
            "tracking.iterations=6",
            "mapping.iterations=6",
            "mapping.first_iterations=6",
            "mapping.every=5",
            "mapping.new_content_trigger=0",
            ratio.as_str(),
            "seed=4",
        ];
        let cfg = overridden(&sets, &[]);
        let mut sys = System::new(cfg, intr, CLASSES).unwrap();
        (0..9)
            .map(|i| {
                let mut f = frame(i, &intr, &trajectory(3 * i));
                if i >= 7 {
                    f.color.data.iter_mut().for_each(|v| *v *= 0.5);
                }
                let r = sys.process(&f).unwrap();
                let tr = r.tracking.as_ref();
                let mean = tr
                    .filter(|t| t.pixels > 0)
                    .map(|t| t.loss / t.pixels as f64);
                (i, r.mapping.is_some(), mean)
            })
            .collect::<Vec<_>>()
    };
    let rows = run(1.5);
    let (mut last, mut reference) = (0, None);
    for &(i, mapped, mean) in &rows[1..] {
        let drift = matches!((mean, reference), (Some(m), Some(r0)) if m >= 1.5 * r0);
        assert_eq!(mapped, i - last >= 5 || drift, "{rows:?}");
        if mapped {
            (last, reference) = (i, None);
        } else if reference.is_none() {
            reference = mean;
        }
    }
    let when = |rows: &[(usize, bool, Option<f64>)]| {
        rows.iter().filter(|r| r.1).map(|r| r.0).collect::<Vec<_>>()
    };
    assert_eq!(when(&rows), [0, 5, 7], "{rows:?}");
    assert_eq!(when(&run(0.0)), [0, 5]);
}
