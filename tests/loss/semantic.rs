//! Closed-form cases, switches, validation and determinism of `L_sem`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vcs_slam::Image;
use vcs_slam::img::LabelMap;
use vcs_slam::loss::reliability::depth_uncertainty;
use vcs_slam::loss::semantic::{
    EdgeSource, SemanticConfig, SemanticInputs, SemanticLoss, depth_confidence, mean_cross_entropy,
    semantic_loss,
};

struct Owned {
    logits: Image,
    depth: Image,
    depth2: Image,
    sensor: Image,
    labels: LabelMap,
}

impl Owned {
    fn inputs(&self) -> SemanticInputs<'_> {
        SemanticInputs {
            logits: &self.logits,
            depth: &self.depth,
            depth2: &self.depth2,
            sensor_depth: &self.sensor,
            labels: &self.labels,
        }
    }
    fn run(&self, cfg: &SemanticConfig) -> SemanticLoss {
        semantic_loss(&self.inputs(), cfg, true).unwrap()
    }
}

fn random(seed: u64, w: usize, h: usize, c: usize) -> Owned {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = w * h;
    let mut v = |lo: f32, hi: f32, k: usize| (0..k).map(|_| rng.random_range(lo..hi)).collect();
    let logits = Image::from_vec(w, h, c, v(-4.0, 4.0, c * n)).unwrap();
    let depth = Image::from_vec(w, h, 1, v(0.5, 3.0, n)).unwrap();
    let mut depth2 = depth.clone();
    let extra: Vec<f32> = v(0.0, 0.02, n);
    depth2
        .data
        .iter_mut()
        .zip(&extra)
        .for_each(|(d, e)| *d = *d * *d + e);
    let mut sensor = depth.clone();
    let noise: Vec<f32> = v(-0.1, 0.1, n);
    sensor
        .data
        .iter_mut()
        .zip(&noise)
        .for_each(|(d, e)| *d += e);
    sensor.data[0] = 0.0;
    let labels = (0..n).map(|p| (p % c) as u16).collect();
    Owned {
        logits,
        depth,
        depth2,
        sensor,
        labels: LabelMap::from_vec(w, h, labels).unwrap(),
    }
}

fn all_off() -> SemanticConfig {
    SemanticConfig {
        vcsu: false,
        cauw: false,
        scea: false,
        ..SemanticConfig::default()
    }
}

#[test]
fn everything_off_is_plain_mean_ce_exactly() {
    let o = random(1, 33, 21, 7);
    let plain = mean_cross_entropy(&o.logits, &o.labels).unwrap();
    assert_eq!(o.run(&all_off()).value, plain);
    assert_eq!(o.run(&SemanticConfig::baseline()).value, plain);
    // And plain mean CE is what it says (f64 direct computation).
    let (n, c) = (33 * 21, 7);
    let (mut s, mut k) = (0.0f64, 0);
    for p in 0..n {
        let l = o.labels.data[p] as usize;
        if l == 0 {
            continue;
        }
        let z: f64 = (0..c)
            .map(|j| (o.logits.data[j * n + p] as f64).exp())
            .sum();
        s += z.ln() - o.logits.data[l * n + p] as f64;
        k += 1;
    }
    assert!(
        (plain - s / k as f64).abs() < 1e-6,
        "{plain} vs {}",
        s / k as f64
    );
    // The full method differs.
    assert!((o.run(&SemanticConfig::default()).value - plain).abs() > 1e-4);
}

#[test]
fn one_hot_logit_cross_entropy() {
    let (w, h, c, a) = (4, 3, 5, 2.5f32);
    let mut o = random(2, w, h, c);
    o.logits = Image::zeros(w, h, c);
    for p in 0..w * h {
        let l = o.labels.data[p] as usize;
        o.logits.data[l * w * h + p] = a;
    }
    let out = o.run(&all_off());
    let expect = ((a as f64).exp() + (c - 1) as f64).ln() - a as f64;
    let maps = out.maps.unwrap();
    for p in 0..w * h {
        let want = if o.labels.data[p] == 0 { 0.0 } else { expect };
        assert!((maps.ce.data[p] as f64 - want).abs() < 1e-6);
    }
    assert!((out.value - expect).abs() < 1e-6);
}

#[test]
fn ce_is_invariant_to_a_common_logit_offset() {
    let mut o = random(3, 12, 9, 6);
    let cfg = SemanticConfig::default();
    let before = o.run(&cfg);
    o.logits.data.iter_mut().for_each(|v| *v += 7.25);
    let after = o.run(&cfg);
    // SCEA reads probabilities by default, so the whole objective is invariant.
    assert!((before.value - after.value).abs() < 1e-5);
    for (a, b) in before.grad_logits.data.iter().zip(&after.grad_logits.data) {
        assert!((a - b).abs() < 1e-5);
    }
}

#[test]
fn rho_is_one_where_depth_matches_and_variance_is_zero() {
    let mut o = random(4, 8, 6, 3);
    o.depth.data.iter_mut().for_each(|d| *d = 1.5);
    o.depth2.data.iter_mut().for_each(|d| *d = 2.25); // = 1.5² exactly
    o.sensor = o.depth.clone();
    let maps = o.run(&SemanticConfig::default()).maps.unwrap();
    for p in 0..48 {
        assert_eq!(maps.m_vis.data[p], 1.0);
        // The variance floor 1e-8 leaves C = 1/(1 + 1e-6).
        assert!(
            (maps.rho.data[p] - 1.0).abs() < 2e-6,
            "{}",
            maps.rho.data[p]
        );
    }
    let c = depth_confidence(&o.depth, &o.depth2, 100.0).unwrap();
    assert_eq!(c.data, maps.confidence.data);
    // The exported uncertainty 1 − C (the AUROC score) from the same f64 C.
    let u = depth_uncertainty(&o.depth, &o.depth2, 100.0).unwrap();
    assert!(
        u.data.iter().all(|&v| (0.0..2e-6).contains(&v)),
        "{:?}",
        &u.data[..4]
    );
}

/// Two classes split at column 5 and a depth step at the same column:
/// every semantic edge has full depth support, so `L_edge` ≈ 0 (only the
/// ε floor of flat regions remains); moving the depth step away opens it.
#[test]
fn edge_term_vanishes_where_depth_supports_every_semantic_edge() {
    let (w, h, c) = (12, 7, 3);
    let mut o = random(5, w, h, c);
    let split = |x: usize| if x < 5 { 1usize } else { 2 };
    o.labels = LabelMap::from_vec(w, h, (0..w * h).map(|p| split(p % w) as u16).collect()).unwrap();
    o.logits = Image::zeros(w, h, c);
    for p in 0..w * h {
        o.logits.data[split(p % w) * w * h + p] = 4.0;
    }
    let step = |at: usize| {
        Image::from_vec(
            w,
            h,
            1,
            (0..w * h)
                .map(|p| if p % w < at { 1.0 } else { 2.0 })
                .collect(),
        )
        .unwrap()
    };
    o.depth = step(5);
    let cfg = SemanticConfig {
        edge_eps: 1e-30,
        ..SemanticConfig::default()
    };
    for src in [EdgeSource::Probabilities, EdgeSource::Logits] {
        let cfg = SemanticConfig {
            edge_source: src,
            ..cfg.clone()
        };
        let supported = o.run(&cfg);
        assert!(supported.edge < 1e-12, "{}", supported.edge);
        o.depth = step(9);
        let moved = o.run(&cfg).edge;
        o.depth = step(5);
        assert!(moved > 1e-2, "{moved}");
    }
}

#[test]
fn switches_reach_the_maps() {
    let o = random(6, 9, 8, 4);
    let m = o.run(&all_off()).maps.unwrap();
    assert!(m.m_vis.data.iter().all(|&v| v == 1.0));
    assert!(m.confidence.data.iter().all(|&v| v == 1.0));
    let m = o.run(&SemanticConfig::default()).maps.unwrap();
    assert_eq!(
        m.m_vis.data[0], 0.0,
        "no sensor depth -> rho = 0 by default"
    );
    assert!(m.confidence.data.iter().all(|&v| v < 1.0));
    let out = o.run(&SemanticConfig::default());
    assert!(out.grad_depth.is_none() && out.grad_depth2.is_none());
    let out = o.run(&SemanticConfig {
        stop_grad_rho: false,
        ..SemanticConfig::default()
    });
    assert!(out.grad_depth.is_some() && out.grad_depth2.is_some());
}

#[test]
fn bad_inputs_are_rejected_with_a_name() {
    let o = random(7, 6, 5, 3);
    let err = |o: &Owned| {
        semantic_loss(&o.inputs(), &SemanticConfig::default(), false)
            .unwrap_err()
            .to_string()
    };
    let mut b = random(7, 6, 5, 3);
    b.logits.data[40] = f32::NAN;
    assert!(err(&b).contains("semantic logits"), "{}", err(&b));
    let mut b = random(7, 6, 5, 3);
    b.depth.data[3] = f32::INFINITY;
    assert!(err(&b).contains("rendered depth") && err(&b).contains("(3, 0)"));
    let mut b = random(7, 6, 5, 3);
    b.depth2.data[3] = f32::NEG_INFINITY;
    assert!(err(&b).contains("rendered depth²"));
    let mut b = random(7, 6, 5, 3);
    b.sensor.data[7] = f32::NAN;
    assert!(err(&b).contains("sensor depth"));
    let mut b = random(7, 6, 5, 3);
    b.sensor.data[7] = -1.0;
    assert!(err(&b).contains("negative"));
    let mut b = random(7, 6, 5, 3);
    b.labels.data[13] = 3;
    let e = err(&b);
    assert!(e.contains("class id 3") && e.contains("(1, 2)"), "{e}");
    let mut b = random(7, 6, 5, 3);
    b.depth = Image::zeros(5, 5, 1);
    assert!(err(&b).contains("rendered depth (vs logits)"));
    let mut b = random(7, 6, 5, 3);
    b.labels = LabelMap::zeros(6, 4);
    assert!(err(&b).contains("label map"));
    let bad = SemanticConfig {
        beta: 1.5,
        ..SemanticConfig::default()
    };
    let e = semantic_loss(&o.inputs(), &bad, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`beta`"), "{e}");
    let bad = SemanticConfig {
        sigma_vis: f32::NAN,
        ..SemanticConfig::default()
    };
    assert!(semantic_loss(&o.inputs(), &bad, false).is_err());
}

#[test]
fn config_reads_partial_toml_and_rejects_unknown_keys() {
    let cfg: SemanticConfig =
        toml::from_str("beta = 0.5\nedge_source = \"logits\"\nmissing_depth = \"visible\"")
            .unwrap();
    assert_eq!(cfg.beta, 0.5);
    assert_eq!(cfg.edge_source, EdgeSource::Logits);
    assert_eq!(cfg.gamma, SemanticConfig::default().gamma);
    assert!(toml::from_str::<SemanticConfig>("betta = 0.5").is_err());
}

#[test]
fn no_labels_and_no_channels_give_zero_fidelity() {
    let mut o = random(8, 5, 4, 3);
    o.labels = LabelMap::zeros(5, 4);
    let out = o.run(&SemanticConfig::default());
    assert_eq!(out.fidelity, 0.0);
    o.logits = Image::zeros(5, 4, 0);
    let out = o.run(&SemanticConfig::default());
    assert_eq!((out.fidelity, out.edge), (0.0, 0.0));
}

/// Same bits with 1, 2 and 3 worker threads, all modules and paths on.
#[test]
fn deterministic_across_thread_counts() {
    let o = random(9, 70, 37, 11);
    let cfg = SemanticConfig {
        stop_grad_rho: false,
        stop_grad_edge_depth: false,
        ..SemanticConfig::default()
    };
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
            .install(|| o.run(&cfg))
    };
    let bits = |i: &vcs_slam::Image| i.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let a = run(1);
    for t in [2, 3] {
        let b = run(t);
        assert_eq!(a.value.to_bits(), b.value.to_bits(), "{t} threads");
        assert_eq!(bits(&a.grad_logits), bits(&b.grad_logits), "{t} threads");
        let (da, db) = (a.grad_depth.as_ref(), b.grad_depth.as_ref());
        assert_eq!(bits(da.unwrap()), bits(db.unwrap()), "{t} threads");
        let (da, db) = (a.grad_depth2.as_ref(), b.grad_depth2.as_ref());
        assert_eq!(bits(da.unwrap()), bits(db.unwrap()), "{t} threads");
    }
}
