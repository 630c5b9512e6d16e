//! The generator's output is a Replica sequence: `crate::data::open` reads
//! it back (PNG and JPEG colour) with the generator's intrinsics, classes,
//! depth, input and clean labels and camera-to-world poses.

use vcs_slam::data::synth::config::ColorFormat;
use vcs_slam::data::synth::{Generator, SynthConfig, WriteOptions, write_sequence};
use vcs_slam::data::{DatasetConfig, DatasetKind, open_quiet};

fn cfg(fmt: ColorFormat) -> SynthConfig {
    let mut c = SynthConfig::from_toml(
        r#"
seed = 3
frames = 5
[camera]
width = 64
height = 48
fx = 44.0
fy = 44.0
[scene]
layout = "kitchen"
size = [4.6, 3.8, 2.6]
[sensor]
depth_noise_k = 0.003
edge_missing_threshold = 0.1
[corruption]
occlusion_bleed_px = 2
blobs_per_frame = 1.0
blob_radius = 5.0
"#,
    )
    .unwrap();
    c.output.color_format = fmt;
    c
}

#[test]
fn replica_loader_reads_generated_sequences() {
    for fmt in [ColorFormat::Png, ColorFormat::Jpg] {
        let dir =
            std::env::temp_dir().join(format!("vcs_synth_replica_{fmt:?}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let g = Generator::new(&cfg(fmt)).unwrap();
        write_sequence(&g, &dir, &WriteOptions::default(), &|| {}).unwrap();
        let (ds, summary) = open_quiet(&DatasetConfig::new(DatasetKind::Replica, &dir)).unwrap();
        assert_eq!(ds.len(), 5, "{summary}");
        assert_eq!(ds.intrinsics(), g.intrinsics());
        assert_eq!(ds.num_classes(), Some(27));
        let tol = if fmt == ColorFormat::Png {
            0.5 / 255.0 + 1e-6
        } else {
            0.2
        };
        for i in 0..5 {
            let want = g.frame(i).unwrap();
            let got = ds.frame(i).unwrap();
            for (a, b) in got.depth.data.iter().zip(&want.depth.data) {
                assert!((a - b).abs() <= 0.5 / 6553.5 + 1e-6);
            }
            let mean_err: f64 = got
                .color
                .data
                .iter()
                .zip(&want.color.data)
                .map(|(a, b)| {
                    assert!((a - b).abs() <= tol);
                    (a - b).abs() as f64
                })
                .sum::<f64>()
                / want.color.data.len() as f64;
            assert!(
                mean_err < 0.02,
                "{fmt:?} frame {i}: mean colour error {mean_err}"
            );
            assert_eq!(got.labels.as_ref(), Some(&want.labels_input));
            assert_eq!(got.eval_labels.as_ref(), Some(&want.labels_clean));
            let p = got.gt_pose_wc.unwrap();
            let e = p.inverse().compose(&want.pose_wc);
            assert!(e.translation.length() < 1e-9 && e.rotation_angle() < 1e-7);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
