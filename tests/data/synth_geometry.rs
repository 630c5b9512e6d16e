//! Ray-cast geometry: depth is z along the optical axis at pixel centres,
//! labels are the visible surface's class, the BVH equals brute force, and
//! the benchmark camera paths are smooth and stay inside the room.

use glam::{DMat3, DQuat, DVec3, Vec3};
use vcs_slam::data::synth::furniture::mat;
use vcs_slam::data::synth::scene::{Face, Light, Object, Scene, Shape, class};
use vcs_slam::data::synth::texture::Texture;
use vcs_slam::data::synth::{Generator, SynthConfig, raytrace};
use vcs_slam::{Intrinsics, Pose};

fn empty_room() -> Scene {
    let m = mat([0.5; 3], [0.7; 3], Texture::Noise { scale: 0.2 });
    let mut s = Scene {
        size: Vec3::new(5.0, 4.0, 2.5),
        objects: Vec::new(),
        decals: Vec::new(),
        wall: m,
        floor: m,
        ceiling: m,
        lights: vec![Light {
            pos: Vec3::new(2.5, 2.0, 2.4),
            intensity: 0.8,
        }],
        ambient: 0.3,
        free: [1.0, 1.0, 4.0, 3.0],
        bvh: Default::default(),
    };
    s.rebuild_bvh();
    s
}

/// Camera at `p` looking along room +x, OpenCV axes (right = -y, down = -z).
fn looking_x(p: DVec3) -> Pose {
    let r = DMat3::from_cols(-DVec3::Y, -DVec3::Z, DVec3::X);
    Pose::new(DQuat::from_mat3(&r), p).unwrap()
}

#[test]
fn depth_is_distance_along_optical_axis_and_labels_match() {
    let mut scene = empty_room();
    let k = Intrinsics::new(40.0, 40.0, 32.0, 24.0, 65, 49).unwrap();
    let pose = looking_x(DVec3::new(2.0, 1.5, 1.2));
    let r = raytrace::render(&scene, &k, &pose, 1);
    // Centre pixel: the wall x = 5 is 3 m ahead.
    assert!((r.depth.get(0, 32, 24) - 3.0).abs() < 1e-5);
    assert_eq!(r.labels.get(32, 24), class::WALL);
    // Bottom row, centre column: ray (0, 0.6, 1) in camera = (1, 0, -0.6) in
    // the room hits the floor at t = 1.2 / 0.6 = 2 (depth along the axis 2 m).
    assert!((r.depth.get(0, 32, 48) - 2.0).abs() < 1e-5);
    assert_eq!(r.labels.get(32, 48), class::FLOOR);
    // An off-axis wall pixel: depth is z, not the Euclidean ray length.
    // Pixel u = 40: camera ray (0.2, 0, 1) -> room (1, -0.2, 0), length 1.02·t.
    assert!((r.depth.get(0, 40, 24) - 3.0).abs() < 1e-5);
    // Top row: ray (1, 0, 0.6) hits the ceiling z = 2.5 at t = 1.3 / 0.6.
    assert!((r.depth.get(0, 32, 0) - 1.3 / 0.6).abs() < 1e-4);
    assert_eq!(r.labels.get(32, 0), class::CEILING);

    // A box 1 m ahead occludes the wall at the centre; a decal on the far wall
    // changes the label but not the depth.
    scene.objects.push(Object {
        shape: Shape::Box {
            min: Vec3::new(3.0, 1.3, 1.0),
            max: Vec3::new(3.5, 1.7, 1.4),
        },
        class: class::TABLE,
        material: scene.wall,
    });
    scene.decals.push(vs_decal(&scene));
    scene.rebuild_bvh();
    let r = raytrace::render(&scene, &k, &pose, 2);
    assert!((r.depth.get(0, 32, 24) - 1.0).abs() < 1e-5);
    assert_eq!(r.labels.get(32, 24), class::TABLE);
    // Pixel u = 4: camera x = -0.7 at z 3 -> room y = 1.5 + 2.1 = 3.6 (left of
    // the camera); the decal covers y in [3.0, 3.9] on the wall x = 5.
    assert_eq!(r.labels.get(4, 24), class::PICTURE);
    assert!((r.depth.get(0, 4, 24) - 3.0).abs() < 1e-5);
    for v in &r.color.data {
        assert!((0.0..=1.0).contains(v));
    }
}

fn vs_decal(scene: &Scene) -> vcs_slam::data::synth::scene::Decal {
    vcs_slam::data::synth::scene::Decal {
        face: Face::WallX1,
        rect: [3.0, 0.5, 3.9, 2.0],
        class: class::PICTURE,
        material: scene.wall,
    }
}

fn load(name: &str) -> SynthConfig {
    let path = format!("{}/configs/synth/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    SynthConfig::from_file(std::path::Path::new(&path)).unwrap()
}

#[test]
fn bvh_matches_brute_force() {
    for name in ["room0", "office", "bedroom", "kitchen"] {
        let g = Generator::new(&load(name)).unwrap();
        let scene = g.scene();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        for p in g.poses_room().iter().step_by(7) {
            let o = p.translation_f32();
            for _ in 0..300 {
                let d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                let a = scene.trace(o, d);
                let b = scene.trace_brute(o, d);
                assert_eq!((a.t, a.class, a.object), (b.t, b.class, b.object), "{name}");
            }
        }
    }
}

#[test]
fn benchmark_paths_are_smooth_and_inside() {
    for name in ["room0", "office", "bedroom", "kitchen", "room0_replica"] {
        let cfg = load(name);
        let g = Generator::new(&cfg).unwrap();
        assert_eq!(
            g.poses_wc()[0],
            Pose::IDENTITY,
            "{name}: world = first camera"
        );
        let scene = g.scene();
        assert!(
            scene.classes_used().len() >= 12,
            "{name}: {:?}",
            scene.classes_used()
        );
        let rc = g.poses_room();
        let mut total_t = 0.0;
        let mut total_r = 0.0;
        for i in 0..rc.len() {
            let c = rc[i].translation;
            let clearance = scene.clearance(c.as_vec3());
            assert!(
                clearance >= cfg.path.margin,
                "{name} frame {i}: clearance {clearance}"
            );
            if i == 0 {
                continue;
            }
            let step = rc[i - 1].inverse().compose(&rc[i]);
            let dt = step.translation.length();
            let dr = step.rotation_angle().to_degrees();
            assert!(dt > 0.002 && dt < 0.03, "{name} frame {i}: step {dt} m");
            assert!(dr < 2.0, "{name} frame {i}: turn {dr} deg");
            total_t += dt;
            total_r += dr;
            if i >= 2 {
                let acc = c - 2.0 * rc[i - 1].translation + rc[i - 2].translation;
                assert!(acc.length() < 0.003, "{name} frame {i}: acceleration {acc}");
                let prev = rc[i - 2].inverse().compose(&rc[i - 1]);
                let dd = (step.rotation_angle() - prev.rotation_angle())
                    .abs()
                    .to_degrees();
                assert!(dd < 0.2, "{name} frame {i}: angular acceleration {dd} deg");
            }
        }
        let n = (rc.len() - 1) as f64;
        let (mt, mr) = (total_t / n, total_r / n);
        eprintln!(
            "{name}: {} classes, mean step {:.2} cm, mean turn {:.2} deg/frame",
            scene.classes_used().len(),
            100.0 * mt,
            mr
        );
        assert!(mt > 0.01 && mt < 0.02, "{name}: mean step {mt} m");
        assert!(mr > 0.2 && mr < 1.2, "{name}: mean turn {mr} deg");
    }
}
