//! TUM trajectory files (`timestamp tx ty tz qx qy qz qw`, `#` comments) and
//! timestamp association. The pose on each line is camera-to-world (`T_wc`).

use super::Pose;
use crate::{Error, Result};
use glam::{DQuat, DVec3};
use std::io::Write;
use std::path::Path;

/// One stamped pose; by TUM convention `pose` is camera-to-world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamped {
    pub timestamp: f64,
    pub pose: Pose,
}

/// The lines of a TUM-style text file that carry data: trimmed, with blank
/// lines and `#` comments skipped, each with its 1-based line number.
pub fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// Parses TUM trajectory text. `path` is only used in error messages.
/// Blank lines and lines starting with `#` are skipped; every other line must
/// have exactly 8 finite numbers and a non-zero quaternion.
pub fn parse_tum(text: &str, path: &Path) -> Result<Vec<Stamped>> {
    let mut out = Vec::new();
    for (i, line) in data_lines(text) {
        let ln = Some(i);
        let vals: Vec<&str> = line.split_whitespace().collect();
        if vals.len() != 8 {
            return Err(Error::parse(
                path,
                ln,
                format!(
                    "expected 8 values (t tx ty tz qx qy qz qw), found {}",
                    vals.len()
                ),
            ));
        }
        let mut v = [0.0f64; 8];
        for (k, s) in vals.iter().enumerate() {
            v[k] = s
                .parse::<f64>()
                .map_err(|_| Error::parse(path, ln, format!("malformed number `{s}`")))?;
            if !v[k].is_finite() {
                return Err(Error::parse(path, ln, format!("non-finite value `{s}`")));
            }
        }
        let q = DQuat::from_xyzw(v[4], v[5], v[6], v[7]);
        let pose = Pose::new(q, DVec3::new(v[1], v[2], v[3]))
            .map_err(|e| Error::parse(path, ln, e.to_string()))?;
        out.push(Stamped {
            timestamp: v[0],
            pose,
        });
    }
    Ok(out)
}

/// Reads a TUM trajectory file.
pub fn read_tum(path: &Path) -> Result<Vec<Stamped>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_tum(&text, path)
}

/// Writes a TUM trajectory file (poses camera-to-world), full f64 precision.
pub fn write_tum(path: &Path, traj: &[Stamped]) -> Result<()> {
    let mut f =
        std::io::BufWriter::new(std::fs::File::create(path).map_err(|e| Error::io(path, e))?);
    let mut body = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for s in traj {
        let t = s.pose.translation;
        let q = s.pose.rotation;
        body.push_str(&format!(
            "{:.6} {} {} {} {} {} {} {}\n",
            s.timestamp, t.x, t.y, t.z, q.x, q.y, q.z, q.w
        ));
    }
    f.write_all(body.as_bytes())
        .map_err(|e| Error::io(path, e))?;
    f.flush().map_err(|e| Error::io(path, e))
}

/// For each query timestamp, the index of the nearest reference timestamp
/// within `max_dt` seconds (`None` if there is none). Ties go to the earlier
/// reference. `reference` need not be sorted.
pub fn associate(query: &[f64], reference: &[f64], max_dt: f64) -> Vec<Option<usize>> {
    let mut order: Vec<usize> = (0..reference.len()).collect();
    order.sort_by(|&a, &b| reference[a].total_cmp(&reference[b]).then(a.cmp(&b)));
    let sorted: Vec<f64> = order.iter().map(|&i| reference[i]).collect();
    query
        .iter()
        .map(|&q| {
            let k = sorted.partition_point(|&r| r < q);
            let mut best: Option<(f64, usize)> = None;
            for j in [k.wrapping_sub(1), k] {
                if let Some(&r) = sorted.get(j) {
                    let d = (r - q).abs();
                    if d <= max_dt && best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, j));
                    }
                }
            }
            best.map(|(_, j)| order[j])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_errors() {
        let p = Path::new("gt.txt");
        let t = parse_tum(
            "# c\n1.0 1 2 3 0 0 0 1\n\n2.5 0 0 0 0 0 0.7071068 0.7071068\n",
            p,
        )
        .unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].pose.translation, DVec3::new(1.0, 2.0, 3.0));
        let e = parse_tum("1 2 3\n", p).unwrap_err().to_string();
        assert!(e.contains("gt.txt:1") && e.contains("expected 8"), "{e}");
        let e = parse_tum("# x\n1 2 3 4 a 0 0 1\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gt.txt:2") && e.contains("malformed"), "{e}");
        let e = parse_tum("1 2 3 4 0 0 0 nan\n", p).unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
    }

    #[test]
    fn association() {
        let r = [0.0, 0.1, 0.2, 0.5];
        let a = associate(&[0.04, 0.16, 0.35, 0.9, 0.05], &r, 0.08);
        assert_eq!(a, vec![Some(0), Some(2), None, None, Some(0)]);
    }
}
