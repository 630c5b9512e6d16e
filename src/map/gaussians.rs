//! Struct-of-arrays Gaussian map (docs/CONVENTIONS.md §2).
//!
//! Every parameter group is one flat `Vec<f32>` so that optimisers and
//! gradients can treat groups uniformly:
//!
//! | group            | per Gaussian | meaning                                        |
//! |------------------|--------------|------------------------------------------------|
//! | `means`          | 3            | centre in world coordinates, metres            |
//! | `log_scales`     | 1 or 3       | natural log of the standard deviation, metres  |
//! | `quats`          | 4            | unnormalised rotation quaternion (w, x, y, z)  |
//! | `opacity_logits` | 1            | opacity = sigmoid(logit)                       |
//! | `colors`         | 3            | RGB in [0, 1], used directly (no SH)           |
//! | `semantics`      | C            | semantic logits; channel k = class id k        |
//!
//! [`GaussianMap::views`] gives every group as a zero-copy `ndarray` view,
//! one row per Gaussian.

use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap, NON_FINITE, non_finite_bits};
use crate::{Error, Result};
use ndarray::{ArrayView1, ArrayView2};

/// Isotropic (one log-scale per Gaussian, as SplaTAM) or anisotropic (three).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScaleKind {
    Isotropic,
    Anisotropic,
}

impl ScaleKind {
    /// Log-scale values per Gaussian (1 or 3).
    pub fn dim(self) -> usize {
        match self {
            ScaleKind::Isotropic => 1,
            ScaleKind::Anisotropic => 3,
        }
    }
}

/// A quaternion [`GaussianMap::validate`] rejects as zero.
#[inline]
fn zero_quat(q: &[f32]) -> bool {
    q.iter().map(|v| v * v).sum::<f32>() < 1e-20
}

/// Names of the parameter groups, in storage order (used in error messages).
pub const GROUP_NAMES: [&str; 6] = [
    "means",
    "log_scales",
    "quats",
    "opacity_logits",
    "colors",
    "semantics",
];

/// The Gaussian map. See the module docs for the layout of each group.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianMap {
    pub scale_kind: ScaleKind,
    /// Number of semantic channels C (0 allowed).
    pub num_classes: usize,
    pub means: Vec<f32>,
    pub log_scales: Vec<f32>,
    pub quats: Vec<f32>,
    pub opacity_logits: Vec<f32>,
    pub colors: Vec<f32>,
    pub semantics: Vec<f32>,
    /// Frame index at which each Gaussian was added.
    pub added_at: Vec<u32>,
}

/// Zero-copy `ndarray` views of a [`GaussianMap`]'s parameter groups
/// ([`GaussianMap::views`]): `[i, j]` is value `j` of Gaussian `i`.
#[derive(Clone, Debug)]
pub struct MapViews<'a> {
    /// `(N, 3)`: centre x, y, z in world coordinates, metres.
    pub means: ArrayView2<'a, f32>,
    /// `(N, 1)` isotropic or `(N, 3)` anisotropic: log standard deviations.
    pub log_scales: ArrayView2<'a, f32>,
    /// `(N, 4)`: unnormalised quaternion (w, x, y, z).
    pub quats: ArrayView2<'a, f32>,
    /// `(N)`: opacity logits.
    pub opacity_logits: ArrayView1<'a, f32>,
    /// `(N, 3)`: RGB in [0, 1].
    pub colors: ArrayView2<'a, f32>,
    /// `(N, C)`: semantic logits, column k = class id k.
    pub semantics: ArrayView2<'a, f32>,
}

/// Gradients (or any per-parameter quantity, e.g. Adam moments) laid out
/// exactly like the parameter groups of a [`GaussianMap`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapGrads {
    pub means: Vec<f32>,
    pub log_scales: Vec<f32>,
    pub quats: Vec<f32>,
    pub opacity_logits: Vec<f32>,
    pub colors: Vec<f32>,
    pub semantics: Vec<f32>,
}

impl MapGrads {
    /// The groups in [`GROUP_NAMES`] order, to write.
    #[cfg_attr(not(feature = "wgpu"), allow(dead_code))]
    pub(crate) fn groups_mut(&mut self) -> [&mut Vec<f32>; 6] {
        [
            &mut self.means,
            &mut self.log_scales,
            &mut self.quats,
            &mut self.opacity_logits,
            &mut self.colors,
            &mut self.semantics,
        ]
    }

    /// Zeros shaped like `map`.
    pub fn zeros_like(map: &GaussianMap) -> Self {
        Self {
            means: vec![0.0; map.means.len()],
            log_scales: vec![0.0; map.log_scales.len()],
            quats: vec![0.0; map.quats.len()],
            opacity_logits: vec![0.0; map.opacity_logits.len()],
            colors: vec![0.0; map.colors.len()],
            semantics: vec![0.0; map.semantics.len()],
        }
    }
}

/// Parameters of how new Gaussians are seeded from an RGB-D frame (docs/CONVENTIONS.md §2).
#[derive(Clone, Debug, PartialEq)]
pub struct SeedOptions {
    /// Logit given to the labelled class of a seeded Gaussian (others get 0).
    pub label_logit: f32,
    /// Initial opacity logit (0 → opacity 0.5).
    pub opacity_logit: f32,
    /// Frame index recorded in `added_at`.
    pub frame_index: u32,
}

impl Default for SeedOptions {
    fn default() -> Self {
        Self {
            label_logit: 1.0,
            opacity_logit: 0.0,
            frame_index: 0,
        }
    }
}

impl GaussianMap {
    /// Empty map.
    pub fn new(scale_kind: ScaleKind, num_classes: usize) -> Self {
        Self {
            scale_kind,
            num_classes,
            means: Vec::new(),
            log_scales: Vec::new(),
            quats: Vec::new(),
            opacity_logits: Vec::new(),
            colors: Vec::new(),
            semantics: Vec::new(),
            added_at: Vec::new(),
        }
    }

    /// Number of Gaussians.
    pub fn len(&self) -> usize {
        self.opacity_logits.len()
    }

    /// Zero-copy `ndarray` views of every parameter group, one row per
    /// Gaussian (axis 0 = Gaussian index, axis 1 = the group's values in
    /// the order of the module table). Errors when a group's length is not
    /// `len() ×` its per-Gaussian count.
    pub fn views(&self) -> Result<MapViews<'_>> {
        let n = self.len();
        fn two<'a>(name: &str, v: &'a [f32], n: usize, k: usize) -> Result<ArrayView2<'a, f32>> {
            ArrayView2::from_shape((n, k), v).map_err(|e| {
                Error::invalid(
                    "gaussian map",
                    format!("group `{name}` has {} values for {n} × {k} ({e})", v.len()),
                )
            })
        }
        Ok(MapViews {
            means: two("means", &self.means, n, 3)?,
            log_scales: two("log_scales", &self.log_scales, n, self.scale_kind.dim())?,
            quats: two("quats", &self.quats, n, 4)?,
            opacity_logits: ArrayView1::from(&self.opacity_logits[..]),
            colors: two("colors", &self.colors, n, 3)?,
            semantics: two("semantics", &self.semantics, n, self.num_classes)?,
        })
    }

    /// True when the map has no Gaussians.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends one Gaussian. `log_scale` has `scale_kind.dim()` values and
    /// `semantics` has `num_classes` values.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        mean: [f32; 3],
        log_scale: &[f32],
        quat: [f32; 4],
        opacity_logit: f32,
        color: [f32; 3],
        semantics: &[f32],
        added_at: u32,
    ) -> Result<()> {
        if log_scale.len() != self.scale_kind.dim() {
            return Err(Error::invalid(
                "gaussian",
                format!(
                    "{} log-scales given, map needs {}",
                    log_scale.len(),
                    self.scale_kind.dim()
                ),
            ));
        }
        if semantics.len() != self.num_classes {
            return Err(Error::invalid(
                "gaussian",
                format!(
                    "{} semantic logits given, map has C = {}",
                    semantics.len(),
                    self.num_classes
                ),
            ));
        }
        self.means.extend_from_slice(&mean);
        self.log_scales.extend_from_slice(log_scale);
        self.quats.extend_from_slice(&quat);
        self.opacity_logits.push(opacity_logit);
        self.colors.extend_from_slice(&color);
        self.semantics.extend_from_slice(semantics);
        self.added_at.push(added_at);
        Ok(())
    }

    /// Centre of Gaussian `i` (world).
    #[inline]
    pub fn mean(&self, i: usize) -> [f32; 3] {
        [
            self.means[3 * i],
            self.means[3 * i + 1],
            self.means[3 * i + 2],
        ]
    }

    /// Opacity of Gaussian `i` (sigmoid of its logit).
    #[inline]
    pub fn opacity(&self, i: usize) -> f32 {
        1.0 / (1.0 + (-self.opacity_logits[i]).exp())
    }

    /// Largest scale (standard deviation, metres) of Gaussian `i`.
    pub fn max_scale(&self, i: usize) -> f32 {
        let d = self.scale_kind.dim();
        self.log_scales[d * i..d * (i + 1)]
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| a.max(b))
            .exp()
    }

    /// The parameter groups in [`GROUP_NAMES`] order, with their values per
    /// Gaussian.
    pub(crate) fn groups(&self) -> [(&Vec<f32>, usize); 6] {
        [
            (&self.means, 3),
            (&self.log_scales, self.scale_kind.dim()),
            (&self.quats, 4),
            (&self.opacity_logits, 1),
            (&self.colors, 3),
            (&self.semantics, self.num_classes),
        ]
    }

    /// The parameter groups in [`GROUP_NAMES`] order, to write.
    #[cfg_attr(not(feature = "wgpu"), allow(dead_code))]
    pub(crate) fn groups_mut(&mut self) -> [&mut Vec<f32>; 6] {
        [
            &mut self.means,
            &mut self.log_scales,
            &mut self.quats,
            &mut self.opacity_logits,
            &mut self.colors,
            &mut self.semantics,
        ]
    }

    /// Checks group lengths and that every value is finite.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        for (name, (v, per)) in GROUP_NAMES.into_iter().zip(self.groups()) {
            if v.len() != n * per {
                return Err(Error::invalid(
                    "gaussian map",
                    format!(
                        "group `{name}` has {} values, expected {n} × {per}",
                        v.len()
                    ),
                ));
            }
            if let Some(k) = crate::img::first_non_finite(v) {
                return Err(Error::invalid(
                    "gaussian map",
                    format!(
                        "group `{name}`: non-finite value {} at Gaussian {}",
                        v[k],
                        k / per.max(1)
                    ),
                ));
            }
        }
        if self.added_at.len() != n {
            return Err(Error::invalid(
                "gaussian map",
                format!(
                    "`added_at` has {} values, expected {n}",
                    self.added_at.len()
                ),
            ));
        }
        // Branch-free test per block of Gaussians (it vectorises); the first
        // bad one is located only when a block holds one.
        const QBLOCK: usize = 16;
        for (b, qs) in self.quats.chunks(4 * QBLOCK).enumerate() {
            let any = qs.chunks_exact(4).fold(false, |acc, q| acc | zero_quat(q));
            if any {
                let k = qs.chunks_exact(4).position(zero_quat).unwrap_or(0);
                return Err(Error::invalid(
                    "gaussian map",
                    format!("Gaussian {} has a zero quaternion", b * QBLOCK + k),
                ));
            }
        }
        Ok(())
    }

    /// Whether every group has its length for [`GaussianMap::len`]
    /// Gaussians (the part of [`GaussianMap::validate`] that reads no
    /// values).
    pub(crate) fn lengths_ok(&self) -> bool {
        let n = self.len();
        self.groups().iter().all(|(v, per)| v.len() == n * per) && self.added_at.len() == n
    }

    /// Whether Gaussians `r` have a non-finite mean, log-scale, quaternion
    /// or opacity logit, or a zero quaternion: the values
    /// [`GaussianMap::validate`] checks of their geometry, tested branch-free
    /// (for renderers that check the Gaussians they read as they read them).
    /// The lengths must be right ([`GaussianMap::lengths_ok`]).
    pub(crate) fn geometry_bad(&self, r: std::ops::Range<usize>) -> bool {
        let d = self.scale_kind.dim();
        let (a, b) = (r.start, r.end);
        let f = non_finite_bits(&self.means[3 * a..3 * b])
            | non_finite_bits(&self.log_scales[d * a..d * b])
            | non_finite_bits(&self.quats[4 * a..4 * b])
            | non_finite_bits(&self.opacity_logits[a..b]);
        let zero = (self.quats[4 * a..4 * b].chunks_exact(4)).fold(false, |z, q| z | zero_quat(q));
        f & NON_FINITE != 0 || zero
    }

    /// Whether Gaussian `i` has a non-finite colour (when `color`) or
    /// semantic logit (when `semantics`), tested branch-free.
    #[inline]
    pub(crate) fn features_bad(&self, i: usize, color: bool, semantics: bool) -> bool {
        let c = self.num_classes;
        let mut f = 0;
        if color {
            f |= non_finite_bits(&self.colors[3 * i..3 * i + 3]);
        }
        if semantics {
            f |= non_finite_bits(&self.semantics[c * i..c * (i + 1)]);
        }
        f & NON_FINITE != 0
    }

    /// Keeps the Gaussians for which `keep[i]` is true, preserving order.
    pub fn retain(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.len(), "retain mask length");
        fn filt(v: &mut Vec<f32>, keep: &[bool], per: usize) {
            let mut w = 0;
            for (i, &k) in keep.iter().enumerate() {
                if k {
                    v.copy_within(i * per..(i + 1) * per, w * per);
                    w += 1;
                }
            }
            v.truncate(w * per);
        }
        let d = self.scale_kind.dim();
        let c = self.num_classes;
        filt(&mut self.means, keep, 3);
        filt(&mut self.log_scales, keep, d);
        filt(&mut self.quats, keep, 4);
        filt(&mut self.opacity_logits, keep, 1);
        filt(&mut self.colors, keep, 3);
        filt(&mut self.semantics, keep, c);
        let mut w = 0;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                self.added_at[w] = self.added_at[i];
                w += 1;
            }
        }
        self.added_at.truncate(w);
    }

    /// The Gaussians at `idx` (ascending, in range), in that order, as a new
    /// map; [`GaussianMap::scatter`] writes them back.
    pub fn gather(&self, idx: &[u32]) -> GaussianMap {
        fn take(v: &[f32], idx: &[u32], per: usize) -> Vec<f32> {
            let mut out = Vec::with_capacity(idx.len() * per);
            for &i in idx {
                let i = i as usize;
                out.extend_from_slice(&v[i * per..(i + 1) * per]);
            }
            out
        }
        let (d, c) = (self.scale_kind.dim(), self.num_classes);
        GaussianMap {
            scale_kind: self.scale_kind,
            num_classes: c,
            means: take(&self.means, idx, 3),
            log_scales: take(&self.log_scales, idx, d),
            quats: take(&self.quats, idx, 4),
            opacity_logits: take(&self.opacity_logits, idx, 1),
            colors: take(&self.colors, idx, 3),
            semantics: take(&self.semantics, idx, c),
            added_at: idx.iter().map(|&i| self.added_at[i as usize]).collect(),
        }
    }

    /// Writes the Gaussians of `sub` (made by [`GaussianMap::gather`] with
    /// the same `idx`) back to their places.
    pub fn scatter(&mut self, idx: &[u32], sub: &GaussianMap) {
        assert_eq!(sub.len(), idx.len(), "scatter: sub-map length");
        fn put(v: &mut [f32], idx: &[u32], src: &[f32], per: usize) {
            for (k, &i) in idx.iter().enumerate() {
                let i = i as usize;
                v[i * per..(i + 1) * per].copy_from_slice(&src[k * per..(k + 1) * per]);
            }
        }
        let (d, c) = (self.scale_kind.dim(), self.num_classes);
        put(&mut self.means, idx, &sub.means, 3);
        put(&mut self.log_scales, idx, &sub.log_scales, d);
        put(&mut self.quats, idx, &sub.quats, 4);
        put(&mut self.opacity_logits, idx, &sub.opacity_logits, 1);
        put(&mut self.colors, idx, &sub.colors, 3);
        put(&mut self.semantics, idx, &sub.semantics, c);
    }

    /// Appends every Gaussian of `other` (same scale kind and class count).
    pub fn extend(&mut self, other: &GaussianMap) -> Result<()> {
        if other.scale_kind != self.scale_kind || other.num_classes != self.num_classes {
            return Err(Error::invalid(
                "gaussian map",
                "extend: scale kind or class count differs",
            ));
        }
        self.means.extend_from_slice(&other.means);
        self.log_scales.extend_from_slice(&other.log_scales);
        self.quats.extend_from_slice(&other.quats);
        self.opacity_logits.extend_from_slice(&other.opacity_logits);
        self.colors.extend_from_slice(&other.colors);
        self.semantics.extend_from_slice(&other.semantics);
        self.added_at.extend_from_slice(&other.added_at);
        Ok(())
    }

    /// Seeds Gaussians from an RGB-D frame the way SplaTAM does (docs/CONVENTIONS.md §2):
    /// one Gaussian per pixel with `depth > 0` and `mask` set (row-major,
    /// `None` = all pixels), visiting every `stride`-th pixel in x and y.
    /// Each goes at the back-projected point (world frame via `pose_cw⁻¹`),
    /// with log-scale `ln(D / ((fx + fy) / 2))`, identity rotation, the pixel's
    /// colour, and logits `label_logit` on the labelled class (zeros when
    /// unlabelled). Returns how many were added.
    #[allow(clippy::too_many_arguments)]
    pub fn seed_from_rgbd(
        &mut self,
        color: &Image,
        depth: &Image,
        labels: Option<&LabelMap>,
        intr: &Intrinsics,
        pose_cw: &Pose,
        mask: Option<&[bool]>,
        stride: usize,
        opts: &SeedOptions,
    ) -> Result<usize> {
        let (w, h) = (intr.width, intr.height);
        color.check_shape("colour", w, h, 3)?;
        depth.check_shape("depth", w, h, 1)?;
        if let Some(l) = labels {
            if l.width != w || l.height != h {
                return Err(Error::invalid(
                    "labels",
                    format!("{}x{} vs image {w}x{h}", l.width, l.height),
                ));
            }
        }
        if let Some(m) = mask {
            if m.len() != w * h {
                return Err(Error::invalid(
                    "seed mask",
                    format!("{} values for {w}x{h}", m.len()),
                ));
            }
        }
        let stride = stride.max(1);
        let pose_wc = pose_cw.inverse();
        let r = pose_wc.rotation_f32();
        let t = pose_wc.translation_f32();
        let f = 0.5 * (intr.fx + intr.fy);
        let d = self.scale_kind.dim();
        let c = self.num_classes;
        let mut sem = vec![0.0f32; c];
        let mut added = 0;
        for y in (0..h).step_by(stride) {
            for x in (0..w).step_by(stride) {
                let p = y * w + x;
                let z = depth.data[p];
                if z <= 0.0 || !z.is_finite() || mask.is_some_and(|m| !m[p]) {
                    continue;
                }
                let pc = intr.backproject(x as f32, y as f32, z);
                let pw = r * pc + t;
                let ls = (z / f).ln();
                let rgb = [color.get(0, x, y), color.get(1, x, y), color.get(2, x, y)];
                sem.iter_mut().for_each(|v| *v = 0.0);
                if let Some(l) = labels {
                    let k = l.data[p] as usize;
                    if k > 0 && k < c {
                        sem[k] = opts.label_logit;
                    }
                }
                self.push(
                    pw.to_array(),
                    &[ls; 3][..d],
                    [1.0, 0.0, 0.0, 0.0],
                    opts.opacity_logit,
                    rgb,
                    &sem,
                    opts.frame_index,
                )?;
                added += 1;
            }
        }
        Ok(added)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The views alias the groups (no copy), one row per Gaussian.
    #[test]
    fn views_are_zero_copy_rows_per_gaussian() {
        for (kind, c) in [(ScaleKind::Isotropic, 3), (ScaleKind::Anisotropic, 0)] {
            let mut m = GaussianMap::new(kind, c);
            for i in 0..4 {
                let f = i as f32;
                let ls = vec![-3.0 - f; kind.dim()];
                let sem: Vec<f32> = (0..c).map(|k| f + 0.1 * k as f32).collect();
                m.push(
                    [f, 2.0 * f, 3.0],
                    &ls,
                    [1.0, f, 0.0, 0.0],
                    f,
                    [0.1, 0.2, f / 4.0],
                    &sem,
                    0,
                )
                .unwrap();
            }
            let v = m.views().unwrap();
            assert_eq!(v.means.shape(), &[4, 3]);
            assert_eq!(v.log_scales.shape(), &[4, kind.dim()]);
            assert_eq!(v.quats.shape(), &[4, 4]);
            assert_eq!(v.opacity_logits.shape(), &[4]);
            assert_eq!(v.colors.shape(), &[4, 3]);
            assert_eq!(v.semantics.shape(), &[4, c]);
            assert_eq!(v.means.as_ptr(), m.means.as_ptr());
            assert_eq!(v.semantics.as_ptr(), m.semantics.as_ptr());
            assert_eq!(v.means[[2, 1]], 4.0);
            assert_eq!(v.quats[[3, 1]], 3.0);
            assert_eq!(v.opacity_logits[1], 1.0);
            if c > 0 {
                assert_eq!(v.semantics[[2, 1]], m.semantics[2 * c + 1]);
            }
            let mut bad = m.clone();
            bad.colors.pop();
            let e = bad.views().unwrap_err().to_string();
            assert!(e.contains("colors"), "{e}");
        }
    }

    #[test]
    fn push_retain_validate() {
        let mut m = GaussianMap::new(ScaleKind::Isotropic, 2);
        for i in 0..4 {
            m.push(
                [i as f32, 0.0, 1.0],
                &[-3.0],
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                [0.5; 3],
                &[0.0, 1.0],
                i,
            )
            .unwrap();
        }
        assert!(
            m.push(
                [0.0; 3],
                &[-3.0, 1.0, 1.0],
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                [0.5; 3],
                &[0.0, 1.0],
                0
            )
            .is_err()
        );
        m.validate().unwrap();
        m.retain(&[true, false, true, false]);
        assert_eq!(m.len(), 2);
        assert_eq!(m.mean(1), [2.0, 0.0, 1.0]);
        assert_eq!(m.added_at, vec![0, 2]);
        m.means[0] = f32::NAN;
        assert!(m.validate().is_err());
    }

    /// Every group reports a NaN/±Inf at its first, a middle and its last
    /// Gaussian (and block edges) with the right index; zero quaternions too.
    #[test]
    fn validate_reports_first_bad_gaussian() {
        let n = 70;
        let mut m = GaussianMap::new(ScaleKind::Anisotropic, 3);
        for i in 0..n {
            let f = i as f32;
            m.push(
                [f, 0.5, 1.0],
                &[-3.0, -2.0, -1.0],
                [1.0, 0.1 * f, 0.0, 0.0],
                0.1 * f,
                [0.5; 3],
                &[0.0, 1.0, f],
                i as u32,
            )
            .unwrap();
        }
        m.validate().unwrap();
        for (gi, name) in GROUP_NAMES.iter().enumerate() {
            for g in [0usize, 15, 16, 35, n - 1] {
                for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                    let mut b = m.clone();
                    let v = match gi {
                        0 => &mut b.means,
                        1 => &mut b.log_scales,
                        2 => &mut b.quats,
                        3 => &mut b.opacity_logits,
                        4 => &mut b.colors,
                        _ => &mut b.semantics,
                    };
                    let per = v.len() / n;
                    v[g * per + per - 1] = bad;
                    // A later bad value must not win.
                    if g + 1 < n {
                        v[(g + 1) * per] = f32::NAN;
                    }
                    let e = b.validate().unwrap_err().to_string();
                    assert!(
                        e.contains(&format!(
                            "group `{name}`: non-finite value {bad} at Gaussian {g}"
                        )),
                        "{e}"
                    );
                }
            }
        }
        for g in [0usize, 15, 16, 17, n - 1] {
            let mut b = m.clone();
            b.quats[4 * g..4 * g + 4].fill(0.0);
            if g + 2 < n {
                b.quats[4 * (g + 2)..4 * (g + 2) + 4].fill(0.0);
            }
            let e = b.validate().unwrap_err().to_string();
            assert!(
                e.contains(&format!("Gaussian {g} has a zero quaternion")),
                "{e}"
            );
        }
    }

    #[test]
    fn seeding_backprojects_valid_pixels() {
        let k = Intrinsics::new(10.0, 10.0, 1.5, 1.5, 4, 4).unwrap();
        let color = Image::filled(4, 4, 3, 0.25);
        let mut depth = Image::filled(4, 4, 1, 2.0);
        depth.data[0] = 0.0;
        let mut labels = LabelMap::zeros(4, 4);
        labels.data[5] = 2;
        let mut m = GaussianMap::new(ScaleKind::Isotropic, 3);
        let n = m
            .seed_from_rgbd(
                &color,
                &depth,
                Some(&labels),
                &k,
                &Pose::IDENTITY,
                None,
                1,
                &SeedOptions::default(),
            )
            .unwrap();
        assert_eq!(n, 15);
        // Pixel (1, 1) is Gaussian 4 (pixel 0 skipped).
        let g = 4;
        assert_eq!(
            m.mean(g),
            [(1.0 - 1.5) * 2.0 / 10.0, (1.0 - 1.5) * 2.0 / 10.0, 2.0]
        );
        assert_eq!(&m.semantics[3 * g..3 * g + 3], &[0.0, 0.0, 1.0]);
        assert!((m.log_scales[g] - (0.2f32).ln()).abs() < 1e-6);
    }
}
