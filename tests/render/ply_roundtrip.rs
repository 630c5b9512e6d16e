//! PLY map files (docs/CONVENTIONS.md §7): round trip, header layout, and rejection of
//! malformed, mistyped, truncated and non-finite files.

use std::path::PathBuf;
use vcs_slam::map::ply::{read_ply, write_ply};
use vcs_slam::map::{GaussianMap, ScaleKind};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vcs_ply_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sample(kind: ScaleKind, c: usize) -> GaussianMap {
    let mut m = GaussianMap::new(kind, c);
    for i in 0..7 {
        let f = i as f32;
        let ls: Vec<f32> = (0..kind.dim())
            .map(|j| -3.0 + 0.1 * f + 0.2 * j as f32)
            .collect();
        let sem: Vec<f32> = (0..c).map(|j| f - j as f32).collect();
        m.push(
            [f, -0.5 * f, 1.0 + f],
            &ls,
            [1.0, 0.1 * f, -0.2, 0.3],
            f - 3.0,
            [0.1 * f, 0.5, 1.0 - 0.1 * f],
            &sem,
            i * 5,
        )
        .unwrap();
    }
    m
}

fn assert_same(a: &GaussianMap, b: &GaussianMap) {
    assert_eq!(a.scale_kind, b.scale_kind);
    assert_eq!(a.num_classes, b.num_classes);
    assert_eq!(a.means, b.means);
    assert_eq!(a.log_scales, b.log_scales);
    assert_eq!(a.quats, b.quats);
    assert_eq!(a.opacity_logits, b.opacity_logits);
    assert_eq!(a.semantics, b.semantics);
    assert_eq!(a.added_at, b.added_at);
    for (x, y) in a.colors.iter().zip(&b.colors) {
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn roundtrip_iso_aniso_with_and_without_semantics() {
    let d = dir("rt");
    for kind in [ScaleKind::Isotropic, ScaleKind::Anisotropic] {
        for c in [0, 3] {
            let m = sample(kind, c);
            let p = d.join(format!("{kind:?}_{c}.ply"));
            write_ply(&p, &m).unwrap();
            assert_same(&m, &read_ply(&p).unwrap());
        }
    }
    let empty = GaussianMap::new(ScaleKind::Isotropic, 2);
    write_ply(&d.join("empty.ply"), &empty).unwrap();
    assert_same(&empty, &read_ply(&d.join("empty.ply")).unwrap());
}

#[test]
fn header_is_standard_3dgs() {
    let d = dir("hdr");
    let p = d.join("m.ply");
    write_ply(&p, &sample(ScaleKind::Isotropic, 2)).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap();
    let head = std::str::from_utf8(&bytes[..end]).unwrap();
    let props: Vec<&str> = head
        .lines()
        .filter_map(|l| l.strip_prefix("property float "))
        .collect();
    assert_eq!(
        props,
        [
            "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0",
            "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3", "sem_0", "sem_1", "added_at"
        ]
    );
    assert!(head.starts_with("ply\nformat binary_little_endian 1.0\n"));
    // Vertex 1: isotropic scale written three times, f_dc from rgb, normals 0.
    let data = &bytes[end + 11..];
    let v = |i: usize, j: usize| {
        let o = (i * 20 + j) * 4;
        f32::from_le_bytes(data[o..o + 4].try_into().unwrap())
    };
    assert_eq!(data.len(), 7 * 20 * 4);
    assert_eq!((v(1, 3), v(1, 4), v(1, 5)), (0.0, 0.0, 0.0));
    assert_eq!(v(1, 10), v(1, 11));
    assert_eq!(v(1, 10), v(1, 12));
    assert!((v(1, 6) - (0.1 - 0.5) / 0.282_094_8).abs() < 1e-6);
    assert_eq!(v(1, 19), 5.0);
}

fn write_raw(path: &PathBuf, header: &str, floats: &[f32]) {
    let mut b = header.as_bytes().to_vec();
    for f in floats {
        b.extend_from_slice(&f.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

const STD: &str = "property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\nproperty float opacity\nproperty float scale_0\nproperty float scale_1\nproperty float scale_2\nproperty float rot_0\nproperty float rot_1\nproperty float rot_2\nproperty float rot_3\n";

fn row() -> Vec<f32> {
    vec![
        0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.5, -3.0, -3.1, -3.2, 1.0, 0.0, 0.0, 0.0,
    ]
}

#[test]
fn reads_a_foreign_3dgs_file_and_ignores_sh_rest() {
    let d = dir("foreign");
    let p = d.join("inria.ply");
    let head = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex 2\n{STD}property float f_rest_0\nproperty float f_rest_1\nend_header\n"
    );
    let mut v = row();
    v.extend([0.7, 0.8]);
    v.extend(row());
    v.extend([0.0, 0.0]);
    write_raw(&p, &head, &v);
    let m = read_ply(&p).unwrap();
    assert_eq!(m.scale_kind, ScaleKind::Anisotropic);
    assert_eq!(m.len(), 2);
    assert_eq!(m.num_classes, 0);
    assert_eq!(&m.log_scales[..3], &[-3.0, -3.1, -3.2]);
}

#[test]
fn rejects_bad_files_with_clear_errors() {
    let d = dir("bad");
    let ok_head =
        format!("ply\nformat binary_little_endian 1.0\nelement vertex 1\n{STD}end_header\n");
    let cases: Vec<(&str, String, Vec<f32>, &str)> = vec![
        (
            "ascii",
            ok_head.replace("binary_little_endian", "ascii"),
            row(),
            "format",
        ),
        (
            "noply",
            ok_head.replacen("ply\n", "plx\n", 1),
            row(),
            "first line",
        ),
        (
            "double",
            ok_head.replace("property float x\n", "property double x\n"),
            row(),
            "type `double`",
        ),
        (
            "missing",
            ok_head.replace("property float rot_3\n", ""),
            row()[..16].to_vec(),
            "missing property `rot_3`",
        ),
        (
            "unknown",
            ok_head.replace("end_header", "property float foo\nend_header"),
            [row(), vec![1.0]].concat(),
            "unknown property `foo`",
        ),
        (
            "truncated",
            ok_head.clone(),
            row()[..10].to_vec(),
            "truncated",
        ),
        (
            "trailing",
            ok_head.clone(),
            [row(), vec![1.0]].concat(),
            "trailing",
        ),
        (
            "nan",
            ok_head.clone(),
            {
                let mut r = row();
                r[1] = f32::NAN;
                r
            },
            "non-finite",
        ),
        (
            "inf",
            ok_head.clone(),
            {
                let mut r = row();
                r[9] = f32::INFINITY;
                r
            },
            "non-finite",
        ),
        (
            "zeroquat",
            ok_head.clone(),
            {
                let mut r = row();
                r[13] = 0.0;
                r
            },
            "zero quaternion",
        ),
        (
            "count",
            ok_head.replace("vertex 1", "vertex x"),
            row(),
            "vertex count",
        ),
        (
            "face",
            ok_head.replace("end_header", "element face 0\nend_header"),
            row(),
            "element `face`",
        ),
        (
            "semgap",
            ok_head.replace("end_header", "property float sem_1\nend_header"),
            [row(), vec![1.0]].concat(),
            "sem_0 missing",
        ),
        (
            "isodiff",
            ok_head.replace("element", "comment vcs-slam scale isotropic\nelement"),
            row(),
            "isotropic",
        ),
        (
            "noheader",
            "ply\nformat binary_little_endian 1.0\n".into(),
            vec![],
            "end_header",
        ),
    ];
    for (name, head, data, want) in cases {
        let p = d.join(format!("{name}.ply"));
        write_raw(&p, &head, &data);
        let e = read_ply(&p).expect_err(name).to_string();
        assert!(e.contains(want), "{name}: `{e}` should mention `{want}`");
        assert!(
            e.contains(&format!("{name}.ply")),
            "{name}: `{e}` should name the file"
        );
    }
    assert!(read_ply(&d.join("does_not_exist.ply")).is_err());
}
