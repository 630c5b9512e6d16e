//! Small text formats shared by the loaders: 4×4 matrices (one per line or
//! four lines of four), and TUM `timestamp path` lists. Errors name the file
//! and the 1-based line.

use crate::{Error, Result};
use std::path::Path;

/// Reads a whole text file; a missing file is an error naming it.
pub fn read_text(path: &Path) -> Result<String> {
    if !path.exists() {
        return Err(Error::parse(path, None, "file not found"));
    }
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// Parses whitespace-separated numbers on one line. Non-finite values
/// (`inf`, `nan`) are returned as such; the caller decides what they mean.
pub fn numbers(line: &str, path: &Path, line_no: usize) -> Result<Vec<f64>> {
    line.split_whitespace()
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| Error::parse(path, Some(line_no), format!("malformed number `{s}`")))
        })
        .collect()
}

/// One row-major 4×4 matrix per non-empty line (Replica `traj.txt`), each
/// with its 1-based line number. Wrong counts are errors with the line.
pub fn matrices_per_line(text: &str, path: &Path) -> Result<Vec<([f64; 16], usize)>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v = numbers(line, path, i + 1)?;
        let m: [f64; 16] = v.as_slice().try_into().map_err(|_| {
            Error::parse(
                path,
                Some(i + 1),
                format!(
                    "expected 16 numbers (a row-major 4x4 matrix), found {}",
                    v.len()
                ),
            )
        })?;
        out.push((m, i + 1));
    }
    Ok(out)
}

/// A 4×4 matrix written as four lines of four numbers (ScanNet pose and
/// intrinsic files), row-major. Blank lines are ignored.
pub fn matrix_4x4(text: &str, path: &Path) -> Result<[f64; 16]> {
    let mut m = [0.0; 16];
    let mut rows = 0;
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v = numbers(line, path, i + 1)?;
        if v.len() != 4 {
            return Err(Error::parse(
                path,
                Some(i + 1),
                format!(
                    "expected 4 numbers per row of a 4x4 matrix, found {}",
                    v.len()
                ),
            ));
        }
        if rows == 4 {
            return Err(Error::parse(
                path,
                Some(i + 1),
                "more than 4 rows in a 4x4 matrix",
            ));
        }
        m[rows * 4..rows * 4 + 4].copy_from_slice(&v);
        rows += 1;
    }
    if rows != 4 {
        return Err(Error::parse(
            path,
            None,
            format!("expected 4 rows of a 4x4 matrix, found {rows}"),
        ));
    }
    Ok(m)
}

/// One entry of a TUM `rgb.txt` / `depth.txt` list.
#[derive(Clone, Debug, PartialEq)]
pub struct ListEntry {
    /// Seconds.
    pub timestamp: f64,
    /// Relative to the sequence folder.
    pub file: String,
}

/// Parses a TUM `timestamp path` list; `#` lines and blank lines skipped.
pub fn tum_list(text: &str, path: &Path) -> Result<Vec<ListEntry>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let ln = Some(i + 1);
        let parts: Vec<&str> = line.split_whitespace().collect();
        if parts.len() != 2 {
            return Err(Error::parse(
                path,
                ln,
                format!("expected `timestamp path`, found {} fields", parts.len()),
            ));
        }
        let t: f64 = parts[0]
            .parse()
            .map_err(|_| Error::parse(path, ln, format!("malformed timestamp `{}`", parts[0])))?;
        if !t.is_finite() {
            return Err(Error::parse(
                path,
                ln,
                format!("non-finite timestamp `{}`", parts[0]),
            ));
        }
        out.push(ListEntry {
            timestamp: t,
            file: parts[1].to_string(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_reports_lines() {
        let p = Path::new("x.txt");
        assert!(numbers("1 -inf nan", p, 1).unwrap()[1].is_infinite());
        let e = numbers("1 2,5", p, 7).unwrap_err().to_string();
        assert!(e.contains("x.txt:7") && e.contains("2,5"), "{e}");
        let id = "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1";
        let m = matrices_per_line(&format!("{id}\n\n{id}\n"), p).unwrap();
        assert_eq!(m[1].1, 3);
        let e = matrices_per_line("1 2 3\n", p).unwrap_err().to_string();
        assert!(e.contains("x.txt:1") && e.contains("found 3"), "{e}");
        let m = matrix_4x4("1 2 3 4\n5 6 7 8\n9 10 11 12\n13 14 15 16\n", p).unwrap();
        assert_eq!(m[6], 7.0);
        assert!(matrix_4x4("1 2 3 4\n", p).is_err());
        let e = matrix_4x4("1 2 3\n", p).unwrap_err().to_string();
        assert!(e.contains("x.txt:1"), "{e}");
        let l = tum_list("# c\n1.5 rgb/a.png\n", p).unwrap();
        assert_eq!(l[0].file, "rgb/a.png");
        let e = tum_list("# c\nabc rgb/a.png\n", p).unwrap_err().to_string();
        assert!(e.contains("x.txt:2") && e.contains("abc"), "{e}");
    }
}
