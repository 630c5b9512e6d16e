//! Fuzzing every reader of user files with mutated valid files (proptest):
//! PLY maps, TUM trajectories, the Replica loader (`traj.txt`, `scene.json`,
//! 16-bit depth and label PNGs, colour PNGs), the TUM (`rgb.txt`,
//! `depth.txt`) and ScanNet (`pose/*.txt`, intrinsics) text files, camera
//! JSON, TOML configs, EXR images and run checkpoints. Each case must return — `Ok`, or an
//! error whose message names the file — and never panic. Seeds are the
//! committed fixtures or files written by the library itself.
//!
//! `FUZZ_CASES` cases per reader (`PROPTEST_CASES` overrides); each test
//! prints how many it ran. Memory-exhaustion headers (a PLY claiming 10^12
//! vertices, PNG and EXR headers claiming 10^6 × 10^6 pixels) must fail at
//! once, before anything that size is allocated.

use crate::run_support;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestRunner};
use std::path::{Path, PathBuf};
use vcs_slam::geom::tum::read_tum;
use vcs_slam::img::{Image, LabelMap};
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::{Error, io};

const FUZZ_CASES: u32 = 500;

/// Text fragments that tend to reach the corners of a parser.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e39",
    "-1e39",
    "1e308",
    "18446744073709551616",
    "4294967296",
    "\n",
    "\r\n",
    " ",
    "\t",
    "-",
    ".",
    "\"",
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "=",
    "#",
    "\0",
    "\u{feff}",
    "é",
    "end_header\n",
    "element vertex 1000000000000\n",
    "property float x\n",
    "comment vcs-slam scale isotropic\n",
    "[mapping]\n",
    "true",
];

#[derive(Clone, Debug)]
enum Edit {
    Set(Index, u8),
    Flip(Index, u8),
    Truncate(Index),
    Delete(Index, usize),
    Insert(Index, Vec<u8>),
    Token(Index, &'static str),
    Duplicate(Index, Index),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<Index>(), 0u8..8).prop_map(|(i, b)| Edit::Flip(i, b)),
        any::<Index>().prop_map(Edit::Truncate),
        (any::<Index>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, v)| Edit::Insert(i, v)),
        (any::<Index>(), prop::sample::select(TOKENS)).prop_map(|(i, t)| Edit::Token(i, t)),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::Duplicate(a, b)),
    ]
}

fn mutate(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for e in edits {
        let at = |i: &Index, v: &Vec<u8>| i.index(v.len() + 1);
        match e {
            Edit::Set(i, b) if !v.is_empty() => {
                let k = i.index(v.len());
                v[k] = *b;
            }
            Edit::Flip(i, bit) if !v.is_empty() => {
                let k = i.index(v.len());
                v[k] ^= 1 << bit;
            }
            Edit::Truncate(i) => v.truncate(at(i, &v)),
            Edit::Delete(i, n) => {
                let k = at(i, &v).min(v.len());
                let end = (k + n).min(v.len());
                v.drain(k..end);
            }
            Edit::Insert(i, bytes) => {
                let k = at(i, &v);
                v.splice(k..k, bytes.iter().copied());
            }
            Edit::Token(i, t) => {
                let k = at(i, &v);
                v.splice(k..k, t.bytes());
            }
            Edit::Duplicate(a, b) if !v.is_empty() => {
                let (s, e) = {
                    let (x, y) = (a.index(v.len()), b.index(v.len()));
                    (x.min(y), (x.max(y) + 1).min(x.min(y) + 256))
                };
                let chunk = v[s..e].to_vec();
                v.splice(e..e, chunk);
            }
            _ => {}
        }
    }
    v
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(FUZZ_CASES)
}

/// Fuzzes `read` on mutations of `seed` written to `path`: it must return,
/// and an error must name the file.
fn fuzz(what: &str, seed: &[u8], path: &Path, read: impl Fn(&Path) -> Result<(), Error>) {
    // The unmutated seed must be valid, or the fuzzing proves little.
    std::fs::write(path, seed).unwrap();
    read(path).unwrap_or_else(|e| panic!("{what}: the seed itself fails: {e}"));
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let mut cfg = Config::with_cases(cases());
    cfg.failure_persistence = None;
    let mut runner = TestRunner::new_with_rng(
        cfg,
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    );
    let ran = std::cell::Cell::new(0u32);
    let (mut ok, mut err) = (std::cell::Cell::new(0u32), std::cell::Cell::new(0u32));
    runner
        .run(&prop::collection::vec(edit(), 1..5), |edits| {
            ran.set(ran.get() + 1);
            let bytes = mutate(seed, &edits);
            std::fs::write(path, &bytes).unwrap();
            match read(path) {
                Ok(()) => ok.set(ok.get() + 1),
                Err(e) => {
                    err.set(err.get() + 1);
                    let msg = e.to_string();
                    prop_assert!(
                        msg.contains(&name),
                        "{what}: error does not name {name}: {msg}"
                    );
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    std::fs::write(path, seed).unwrap();
    eprintln!(
        "fuzz {what}: {} cases ({} read, {} errors naming the file), 0 panics",
        ran.get(),
        ok.get_mut(),
        err.get_mut()
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

#[test]
fn fuzz_ply() {
    let dir = run_support::tmp("fuzz_ply");
    let mut map = GaussianMap::new(ScaleKind::Isotropic, 3);
    for i in 0..4 {
        let f = i as f32;
        map.push(
            [f, 0.5, 2.0],
            &[-3.0],
            [1.0, 0.0, 0.0, 0.0],
            0.2,
            [0.1, 0.5, 0.9],
            &[f, 1.0, -1.0],
            i,
        )
        .unwrap();
    }
    let seed_path = dir.join("seed.ply");
    vcs_slam::map::ply::write_ply(&seed_path, &map).unwrap();
    let seed = std::fs::read(&seed_path).unwrap();
    fuzz("PLY map", &seed, &dir.join("map.ply"), |p| {
        vcs_slam::map::ply::read_ply(p).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fuzz_tum_trajectory() {
    let dir = run_support::tmp("fuzz_tum");
    let seed = std::fs::read(fixture("tum/groundtruth.txt")).unwrap();
    fuzz("TUM trajectory", &seed, &dir.join("groundtruth.txt"), |p| {
        read_tum(p).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fuzz_camera_json() {
    let dir = run_support::tmp("fuzz_cam");
    let seed = br#"{
  "intrinsics": { "fx": 600.0, "fy": 600.0, "cx": 599.5, "cy": 339.5,
                  "width": 1200, "height": 680 },
  "camera_to_world": [1, 0, 0, 0,
                      0, 1, 0, 0,
                      0, 0, 1, 0,
                      0, 0, 0, 1]
}"#;
    fuzz("camera JSON", seed, &dir.join("camera.json"), |p| {
        vcs_slam::geom::camera_file::read_camera_json(p).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fuzz_toml_config() {
    let dir = run_support::tmp("fuzz_toml");
    let seed = vcs_slam::slam::SlamConfig::default().to_toml().unwrap();
    fuzz("TOML config", seed.as_bytes(), &dir.join("run.toml"), |p| {
        vcs_slam::slam::SlamConfig::resolve(Some(p), None, &[]).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fuzz_exr() {
    let dir = run_support::tmp("fuzz_exr");
    let mut img = Image::zeros(8, 6, 1);
    for (i, v) in img.data.iter_mut().enumerate() {
        *v = i as f32 * 0.25;
    }
    let seed_path = dir.join("seed.exr");
    io::write_exr(&seed_path, &img, 0).unwrap();
    let seed = std::fs::read(&seed_path).unwrap();
    fuzz("EXR", &seed, &dir.join("depth.exr"), |p| {
        io::read_exr(p).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Replica loader over a copy of `fixtures/replica`, one of its files
/// mutated: opening (which parses `traj.txt` and `scene.json` and reads
/// image headers) and, when that works, decoding frame 0.
fn fuzz_replica_file(what: &str, tag: &str, file: &str) {
    let dir = run_support::tmp(tag);
    let root = dir.join("seq");
    copy_dir(&fixture("replica"), &root);
    let seed = std::fs::read(root.join(file)).unwrap();
    let cfg = vcs_slam::data::DatasetConfig::new(vcs_slam::data::DatasetKind::Replica, &root);
    fuzz(what, &seed, &root.join(file), |_| {
        let (ds, _) = vcs_slam::data::open_quiet(&cfg)?;
        ds.frame(0).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

/// A loader over a copy of `fixtures/<layout>` with `file` mutated.
fn fuzz_layout_file(
    what: &str,
    tag: &str,
    layout: &str,
    file: &str,
    cfg: impl Fn(&Path) -> vcs_slam::data::DatasetConfig,
) {
    let dir = run_support::tmp(tag);
    let root = dir.join("seq");
    copy_dir(&fixture(layout), &root);
    let seed = std::fs::read(root.join(file)).unwrap();
    let cfg = cfg(&root);
    fuzz(what, &seed, &root.join(file), |_| {
        let (ds, _) = vcs_slam::data::open_quiet(&cfg)?;
        ds.frame(0).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

fn tum_config(root: &Path) -> vcs_slam::data::DatasetConfig {
    let mut c = vcs_slam::data::DatasetConfig::new(vcs_slam::data::DatasetKind::Tum, root);
    // The fixture's frames are 64×48, not a TUM camera's 640×480.
    c.intrinsics = Some(vcs_slam::data::IntrinsicsOverride {
        fx: 50.0,
        fy: 50.0,
        cx: 31.5,
        cy: 23.5,
    });
    c
}

fn scannet_config(root: &Path) -> vcs_slam::data::DatasetConfig {
    let mut c = vcs_slam::data::DatasetConfig::new(vcs_slam::data::DatasetKind::Scannet, root);
    c.label_dir = Some("label-filt".into());
    c
}

#[test]
fn fuzz_tum_lists() {
    fuzz_layout_file("TUM rgb.txt", "fuzz_tum_rgb", "tum", "rgb.txt", tum_config);
    fuzz_layout_file(
        "TUM depth.txt",
        "fuzz_tum_depth",
        "tum",
        "depth.txt",
        tum_config,
    );
}

#[test]
fn fuzz_scannet_text() {
    let pose = "pose/0.txt";
    fuzz_layout_file(
        "ScanNet pose",
        "fuzz_sn_pose",
        "scannet",
        pose,
        scannet_config,
    );
    let k = "intrinsic/intrinsic_color.txt";
    fuzz_layout_file(
        "ScanNet intrinsics",
        "fuzz_sn_k",
        "scannet",
        k,
        scannet_config,
    );
}

#[test]
fn fuzz_replica_traj_txt() {
    fuzz_replica_file("Replica traj.txt", "fuzz_traj", "traj.txt");
}

#[test]
fn fuzz_replica_scene_json() {
    fuzz_replica_file("Replica scene.json", "fuzz_scene", "scene.json");
}

#[test]
fn fuzz_replica_depth_png() {
    fuzz_replica_file("16-bit depth PNG", "fuzz_depth", "results/depth000000.png");
}

#[test]
fn fuzz_replica_label_png() {
    fuzz_replica_file(
        "label PNG",
        "fuzz_label",
        "semantic_class/semantic_class_0.png",
    );
}

#[test]
fn fuzz_replica_color_png() {
    fuzz_replica_file("colour PNG", "fuzz_color", "results/frame000000.png");
}

#[test]
fn fuzz_png_readers_directly() {
    let dir = run_support::tmp("fuzz_png");
    let mut d = Image::zeros(9, 7, 1);
    d.data
        .iter_mut()
        .enumerate()
        .for_each(|(i, v)| *v = 0.1 * i as f32);
    let dp = dir.join("seed_d.png");
    io::write_depth_png(&dp, &d, 6553.5).unwrap();
    let seed = std::fs::read(&dp).unwrap();
    fuzz("depth PNG (io)", &seed, &dir.join("d.png"), |p| {
        io::read_depth_png(p, 6553.5).map(|_| ())
    });
    let l = LabelMap::from_vec(3, 2, vec![0, 3, 300, 7, 1, 2]).unwrap();
    let lp = dir.join("seed_l.png");
    io::write_labels_png(&lp, &l).unwrap();
    let seed = std::fs::read(&lp).unwrap();
    fuzz("label PNG (io)", &seed, &dir.join("l.png"), |p| {
        io::read_labels_png(p).map(|_| ())
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fuzz_checkpoint() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use vcs_slam::slam::run::{RunOptions, run_with};
    let dir = run_support::tmp("fuzz_ckpt");
    let data = run_support::dataset(&dir);
    let cfg = run_support::config(&data, "ck", &["eval.renders=false"]);
    let done = AtomicUsize::new(0);
    let stop = || (done.load(Ordering::SeqCst) >= 2).then(|| "stop".to_string());
    let opts = RunOptions {
        stop: Some(&stop),
        ..Default::default()
    };
    let _ = run_with(&cfg, &dir.join("runs"), &opts, &mut |_, _, _| {
        done.fetch_add(1, Ordering::SeqCst);
    });
    let ck = dir.join("runs/ck").join(vcs_slam::slam::checkpoint::FILE);
    let seed = std::fs::read(&ck).unwrap();
    fuzz("checkpoint", &seed, &dir.join("ck.safetensors"), |p| {
        let c = vcs_slam::slam::checkpoint::read(p)?;
        vcs_slam::slam::System::from_state(c.config, c.intrinsics, c.system)
            .map(|_| ())
            .map_err(|e| Error::parse(p, None, e.to_string()))
    });
    let _ = std::fs::remove_dir_all(&dir);
}

// --- Memory-exhaustion headers: an error at once, before allocating. ---

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn png_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend((data.len() as u32).to_be_bytes());
    let mut body = kind.to_vec();
    body.extend(data);
    out.extend(&body);
    out.extend(crc32(&body).to_be_bytes());
}

/// A PNG whose header claims `w × h` pixels of `bit_depth`-bit `colour`
/// type, with a token IDAT.
fn huge_png(w: u32, h: u32, bit_depth: u8, colour: u8) -> Vec<u8> {
    let mut v = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([bit_depth, colour, 0, 0, 0]);
    png_chunk(&mut v, b"IHDR", &ihdr);
    png_chunk(
        &mut v,
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    );
    png_chunk(&mut v, b"IEND", &[]);
    v
}

#[test]
fn huge_headers_fail_fast() {
    let dir = run_support::tmp("huge");
    // PLY: 10^12 vertices claimed, a few bytes of data.
    let ply = dir.join("huge.ply");
    let mut header =
        "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n".to_string();
    for p in [
        "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0",
        "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3",
    ] {
        header += &format!("property float {p}\n");
    }
    header += "end_header\n";
    let mut bytes = header.into_bytes();
    bytes.extend([0u8; 68]);
    std::fs::write(&ply, bytes).unwrap();
    let e = vcs_slam::map::ply::read_ply(&ply).unwrap_err().to_string();
    assert!(e.contains("huge.ply") && e.contains("1000000000000"), "{e}");
    // PNGs: 10^6 × 10^6, as 16-bit grey (depth, labels) and 8-bit RGB.
    let png = dir.join("huge.png");
    std::fs::write(&png, huge_png(1_000_000, 1_000_000, 16, 0)).unwrap();
    for e in [
        io::read_depth_png(&png, 1000.0).map(|_| ()),
        io::read_labels_png(&png).map(|_| ()),
    ] {
        let e = e.unwrap_err().to_string();
        assert!(
            e.contains("huge.png") && e.contains("1000000x1000000"),
            "{e}"
        );
    }
    std::fs::write(&png, huge_png(1_000_000, 1_000_000, 8, 2)).unwrap();
    let e = io::read_color(&png).unwrap_err().to_string();
    assert!(
        e.contains("huge.png") && e.contains("1000000x1000000"),
        "{e}"
    );
    // EXR: a valid file whose data and display windows are patched to
    // 10^6 × 10^6.
    let exr = dir.join("huge.exr");
    io::write_exr(&exr, &Image::zeros(4, 3, 1), 0).unwrap();
    let mut b = std::fs::read(&exr).unwrap();
    for attr in [&b"dataWindow\0box2i\0"[..], b"displayWindow\0box2i\0"] {
        let at = b.windows(attr.len()).position(|w| w == attr).unwrap() + attr.len() + 4;
        b[at + 8..at + 12].copy_from_slice(&999_999i32.to_le_bytes());
        b[at + 12..at + 16].copy_from_slice(&999_999i32.to_le_bytes());
    }
    std::fs::write(&exr, &b).unwrap();
    let e = io::read_exr(&exr).unwrap_err().to_string();
    assert!(e.contains("huge.exr"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
