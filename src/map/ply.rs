//! 3DGS binary PLY map files (docs/CONVENTIONS.md §7).
//!
//! Layout: `format binary_little_endian 1.0`, one `vertex` element, every
//! property `float`, in the standard order
//! `x y z nx ny nz f_dc_0 f_dc_1 f_dc_2 opacity scale_0 scale_1 scale_2
//! rot_0 rot_1 rot_2 rot_3`, then `sem_0 … sem_{C-1}` (semantic logits) and
//! `added_at` (frame index, stored as a float). Normals are written as 0,
//! `opacity` is the logit, `scale_*` the natural-log scale, `rot_*` the
//! quaternion (w, x, y, z), `f_dc = (rgb − 0.5) / C0` with C0 the degree-0
//! SH constant.
//!
//! Isotropic maps write their log-scale three times and mark the file with
//! the header line `comment vcs-slam scale isotropic`; reading such a file
//! gives an isotropic map (and errors if the three values differ). Files
//! without the comment (e.g. from other 3DGS tools) read as anisotropic.
//! Reading ignores `f_rest_*` (higher SH bands: this project has no SH) and
//! rejects anything else it does not know.

use crate::map::{GaussianMap, ScaleKind};
use crate::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Degree-0 spherical-harmonics constant.
pub const SH_C0: f32 = 0.282_094_8;

const STANDARD: [&str; 17] = [
    "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1",
    "scale_2", "rot_0", "rot_1", "rot_2", "rot_3",
];
const ISO_COMMENT: &str = "comment vcs-slam scale isotropic";

/// Writes `map` (validated first) as a binary little-endian 3DGS PLY file.
pub fn write_ply(path: &Path, map: &GaussianMap) -> Result<()> {
    map.validate()?;
    let c = map.num_classes;
    let mut head = String::from("ply\nformat binary_little_endian 1.0\n");
    head += "comment written by vcs-slam\n";
    if map.scale_kind == ScaleKind::Isotropic {
        head += ISO_COMMENT;
        head += "\n";
    }
    head += &format!("element vertex {}\n", map.len());
    for name in STANDARD {
        head += &format!("property float {name}\n");
    }
    for k in 0..c {
        head += &format!("property float sem_{k}\n");
    }
    head += "property float added_at\nend_header\n";
    let nprop = STANDARD.len() + c + 1;
    let mut buf = Vec::with_capacity(head.len() + map.len() * nprop * 4);
    buf.extend_from_slice(head.as_bytes());
    let d = map.scale_kind.dim();
    let mut row = Vec::with_capacity(nprop);
    for i in 0..map.len() {
        row.clear();
        row.extend_from_slice(&map.means[3 * i..3 * i + 3]);
        row.extend_from_slice(&[0.0; 3]);
        row.extend(
            map.colors[3 * i..3 * i + 3]
                .iter()
                .map(|v| (v - 0.5) / SH_C0),
        );
        row.push(map.opacity_logits[i]);
        if d == 1 {
            row.extend_from_slice(&[map.log_scales[i]; 3]);
        } else {
            row.extend_from_slice(&map.log_scales[3 * i..3 * i + 3]);
        }
        row.extend_from_slice(&map.quats[4 * i..4 * i + 4]);
        row.extend_from_slice(&map.semantics[c * i..c * (i + 1)]);
        row.push(map.added_at[i] as f32);
        for v in &row {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    if let Some(p) = path.parent() {
        if !p.as_os_str().is_empty() {
            std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
        }
    }
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(&buf).map_err(|e| Error::io(path, e))
}

/// What a property column holds.
#[derive(Clone, Copy, PartialEq)]
enum Col {
    Std(usize),
    Sem(usize),
    AddedAt,
    Ignored,
}

/// Reads a map written by [`write_ply`] (or a standard 3DGS PLY file).
/// Errors name the file and the problem (header line, vertex, property).
pub fn read_ply(path: &Path) -> Result<GaussianMap> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let perr = |line: Option<usize>, msg: String| Error::parse(path, line, msg);
    let marker = b"end_header\n";
    let end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or_else(|| {
            perr(
                None,
                "no `end_header` line: not a PLY file or truncated header".into(),
            )
        })?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| perr(None, "header is not UTF-8 text".into()))?;
    let data = &bytes[end + marker.len()..];
    let mut lines = header
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    if lines.next().map(|l| l.1) != Some("ply") {
        return Err(perr(Some(1), "first line must be `ply`".into()));
    }
    let mut iso = false;
    let mut count: Option<usize> = None;
    let mut format_ok = false;
    let mut cols: Vec<Col> = Vec::new();
    let mut names: Vec<String> = Vec::new();
    for (ln, line) in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] => {}
            ["format", "binary_little_endian", "1.0"] => format_ok = true,
            ["format", f, ..] => {
                return Err(perr(
                    Some(ln),
                    format!("format `{f}` not supported (binary_little_endian 1.0 only)"),
                ));
            }
            ["comment", ..] | ["obj_info", ..] => iso |= line.trim() == ISO_COMMENT,
            ["element", "vertex", n] => {
                if count.is_some() {
                    return Err(perr(Some(ln), "second `element vertex`".into()));
                }
                count = Some(
                    n.parse()
                        .map_err(|_| perr(Some(ln), format!("bad vertex count `{n}`")))?,
                );
            }
            ["element", name, ..] => {
                return Err(perr(
                    Some(ln),
                    format!("unexpected element `{name}` (only `vertex`)"),
                ));
            }
            ["property", ty, name] => {
                if count.is_none() {
                    return Err(perr(Some(ln), "property before `element vertex`".into()));
                }
                if *ty != "float" && *ty != "float32" {
                    return Err(perr(
                        Some(ln),
                        format!("property `{name}` has type `{ty}`, expected `float`"),
                    ));
                }
                let col = if let Some(k) = STANDARD.iter().position(|s| s == name) {
                    Col::Std(k)
                } else if let Some(k) = name.strip_prefix("sem_").and_then(|k| k.parse().ok()) {
                    Col::Sem(k)
                } else if *name == "added_at" {
                    Col::AddedAt
                } else if name.starts_with("f_rest_") {
                    Col::Ignored
                } else {
                    return Err(perr(Some(ln), format!("unknown property `{name}`")));
                };
                if col != Col::Ignored && cols.contains(&col) {
                    return Err(perr(Some(ln), format!("property `{name}` given twice")));
                }
                cols.push(col);
                names.push(name.to_string());
            }
            ["property", "list", ..] => {
                return Err(perr(Some(ln), "list properties are not supported".into()));
            }
            _ => return Err(perr(Some(ln), format!("malformed header line `{line}`"))),
        }
    }
    if !format_ok {
        return Err(perr(
            None,
            "missing `format binary_little_endian 1.0`".into(),
        ));
    }
    let n = count.ok_or_else(|| perr(None, "missing `element vertex`".into()))?;
    for (k, name) in STANDARD.iter().enumerate() {
        if !cols.contains(&Col::Std(k)) {
            return Err(perr(None, format!("missing property `{name}`")));
        }
    }
    let c = cols.iter().filter(|c| matches!(c, Col::Sem(_))).count();
    for k in 0..c {
        if !cols.contains(&Col::Sem(k)) {
            return Err(perr(
                None,
                format!(
                    "semantic properties must be sem_0..sem_{}; sem_{k} missing",
                    c - 1
                ),
            ));
        }
    }
    let np = cols.len();
    let need = n
        .checked_mul(np * 4)
        .ok_or_else(|| perr(None, "vertex count too large".into()))?;
    if data.len() != need {
        return Err(perr(
            None,
            format!(
                "{} data bytes for {n} vertices × {np} float properties (= {need} bytes): {}",
                data.len(),
                if data.len() < need {
                    "truncated"
                } else {
                    "trailing bytes"
                }
            ),
        ));
    }
    let kind = if iso {
        ScaleKind::Isotropic
    } else {
        ScaleKind::Anisotropic
    };
    let mut map = GaussianMap::new(kind, c);
    let mut std_v = [0.0f32; 17];
    let mut sem = vec![0.0f32; c];
    for i in 0..n {
        let mut added = 0.0f32;
        for (j, col) in cols.iter().enumerate() {
            let o = (i * np + j) * 4;
            let v = f32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]);
            if !v.is_finite() && *col != Col::Ignored {
                return Err(perr(
                    None,
                    format!("vertex {i}: property `{}` is {v} (non-finite)", names[j]),
                ));
            }
            match *col {
                Col::Std(k) => std_v[k] = v,
                Col::Sem(k) => sem[k] = v,
                Col::AddedAt => added = v,
                Col::Ignored => {}
            }
        }
        let s = [std_v[10], std_v[11], std_v[12]];
        if iso && (s[0] != s[1] || s[0] != s[2]) {
            return Err(perr(
                None,
                format!("vertex {i}: file is marked isotropic but scale_0..2 = {s:?} differ"),
            ));
        }
        if !(added >= 0.0 && added <= u32::MAX as f32 && added.fract() == 0.0) {
            return Err(perr(
                None,
                format!("vertex {i}: added_at = {added} is not a frame index"),
            ));
        }
        let rgb = [std_v[6], std_v[7], std_v[8]].map(|f| f * SH_C0 + 0.5);
        let q = [std_v[13], std_v[14], std_v[15], std_v[16]];
        map.push(
            [std_v[0], std_v[1], std_v[2]],
            &s[..kind.dim()],
            q,
            std_v[9],
            rgb,
            &sem,
            added as u32,
        )
        .map_err(|e| perr(None, format!("vertex {i}: {e}")))?;
    }
    map.validate().map_err(|e| perr(None, e.to_string()))?;
    Ok(map)
}
