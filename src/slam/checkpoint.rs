//! Checkpoints of a run: `runs/<name>/checkpoint.safetensors`, everything
//! the loop needs to continue with the same bits (docs/ARCHITECTURE.md,
//! "Checkpoints"): the map, the keyframes with their poses and images, the
//! pending last frame, every pose so far (the constant-velocity model reads
//! the last two), the ChaCha8 sampler's exact position, the scene radius, the
//! timing, and the run driver's per-frame records. Optimiser state is not in
//! it: every mapping round and every tracked frame starts a fresh Adam.
//!
//! The file is a standard safetensors file (little-endian tensors, a JSON
//! header). Its metadata holds `format` = [`FORMAT`], `version` =
//! [`VERSION`], the resolved config as TOML and the integer counts; every
//! float lives in a tensor, so nothing goes through decimal text. It is
//! written to `checkpoint.safetensors.tmp`, synced and renamed over the
//! previous checkpoint, so a crash mid-write leaves the previous one intact.
//! Reading validates the format, the version, every tensor's dtype and shape
//! and the counts against each other; errors name the file.

use super::config::SlamConfig;
use super::frame_log::FrameRecord;
use super::keyframes::Keyframe;
use super::system::{RngState, System, SystemState, Timing};
use crate::eval::report::SkippedFrame;
use crate::geom::{Intrinsics, Pose};
use crate::img::{Image, LabelMap};
use crate::map::{GaussianMap, ScaleKind};
use crate::{Error, Result};
use glam::{DQuat, DVec3};
use safetensors::tensor::{Dtype, TensorView};
use std::borrow::Cow;
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of the checkpoint inside the run folder.
pub const FILE: &str = "checkpoint.safetensors";
/// Temporary name it is written under before the rename.
pub const TEMP_FILE: &str = "checkpoint.safetensors.tmp";
/// Value of the `format` metadata key.
pub const FORMAT: &str = "vcs-slam checkpoint";
/// Layout version; a reader rejects any other.
/// (2: adds `last_mapped`, which the new-content mapping trigger reads;
/// 3: adds `residual_reference`, which the residual trigger reads.)
pub const VERSION: u32 = 3;

/// The run driver's progress: which frames were read and what they gave.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunProgress {
    /// Frames in the run (after start/end/stride and `--frames`).
    pub frames_total: usize,
    /// Dataset index of the next frame to read.
    pub next_frame: usize,
    /// Dataset index of every processed (not skipped) frame, in order.
    pub processed: Vec<usize>,
    /// Their timestamps, seconds.
    pub timestamps: Vec<f64>,
    /// Their ground-truth camera-to-world poses, when known.
    pub gt_wc: Vec<Option<Pose>>,
    /// Their `frames.csv` rows.
    pub records: Vec<FrameRecord>,
    /// Frames skipped as bad, with the reason.
    pub skipped: Vec<SkippedFrame>,
    /// Seconds spent reading frames, and wall seconds of the run so far.
    pub io_seconds: f64,
    pub wall_seconds: f64,
}

/// A checkpoint as read back.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub config: SlamConfig,
    pub intrinsics: Intrinsics,
    pub system: SystemState,
    pub progress: RunProgress,
}

/// The bytes of a little-endian value slice: borrowed on little-endian
/// hosts, converted elsewhere.
fn le<T: bytemuck::Pod>(v: &[T], to_le: fn(&T) -> Vec<u8>) -> Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        Cow::Borrowed(bytemuck::cast_slice(v))
    } else {
        Cow::Owned(v.iter().flat_map(to_le).collect())
    }
}
fn le_f32(v: &[f32]) -> Cow<'_, [u8]> {
    le(v, |x| x.to_le_bytes().to_vec())
}
fn le_f64(v: &[f64]) -> Cow<'_, [u8]> {
    le(v, |x| x.to_le_bytes().to_vec())
}
fn le_u32(v: &[u32]) -> Cow<'_, [u8]> {
    le(v, |x| x.to_le_bytes().to_vec())
}
fn le_u16(v: &[u16]) -> Cow<'_, [u8]> {
    le(v, |x| x.to_le_bytes().to_vec())
}
fn le_u64(v: &[u64]) -> Cow<'_, [u8]> {
    le(v, |x| x.to_le_bytes().to_vec())
}

/// Pose as 7 f64: rotation x, y, z, w, then translation x, y, z.
fn pose7(p: &Pose) -> [f64; 7] {
    let (q, t) = (p.rotation, p.translation);
    [q.x, q.y, q.z, q.w, t.x, t.y, t.z]
}

/// `Timing` as a fixed list of f64 (frame count first).
fn timing_values(t: &Timing) -> Vec<f64> {
    let (k, m) = (&t.track, &t.map);
    vec![
        t.frames as f64,
        t.tracking_seconds,
        t.mapping_seconds,
        t.total_seconds,
        k.render,
        k.loss,
        k.backward,
        k.optimiser,
        m.densify,
        m.keyframes,
        m.cull,
        m.render,
        m.loss,
        m.backward,
        m.optimiser,
        m.prune,
    ]
}
const TIMING_LEN: usize = 16;

fn timing_from(v: &[f64]) -> Timing {
    let mut t = Timing {
        frames: v[0] as usize,
        tracking_seconds: v[1],
        mapping_seconds: v[2],
        total_seconds: v[3],
        ..Default::default()
    };
    (
        t.track.render,
        t.track.loss,
        t.track.backward,
        t.track.optimiser,
    ) = (v[4], v[5], v[6], v[7]);
    let m = &mut t.map;
    (m.densify, m.keyframes, m.cull, m.render) = (v[8], v[9], v[10], v[11]);
    (m.loss, m.backward, m.optimiser, m.prune) = (v[12], v[13], v[14], v[15]);
    t
}

/// A `frames.csv` row as 16 f64 (column order of [`super::frame_log::HEADER`]).
fn record_values(r: &FrameRecord) -> [f64; 16] {
    let b = |v: bool| v as u8 as f64;
    [
        r.t as f64,
        b(r.keyframe),
        b(r.mapped),
        b(r.lost),
        r.track_loss_before,
        r.track_loss_after,
        r.track_pixels as f64,
        r.track_iterations as f64,
        r.map_iterations as f64,
        r.map_loss_before,
        r.map_loss_after,
        r.added as f64,
        r.pruned as f64,
        r.gaussians as f64,
        r.tracking_s,
        r.mapping_s,
    ]
}

/// One tensor to write: name, dtype, shape, little-endian bytes.
type Entry<'a> = (String, Dtype, Vec<usize>, Cow<'a, [u8]>);

/// The tensors gathered before serialising (borrowed where possible).
struct Tensors<'a> {
    list: Vec<Entry<'a>>,
}

impl<'a> Tensors<'a> {
    fn add(
        &mut self,
        name: impl Into<String>,
        dtype: Dtype,
        shape: Vec<usize>,
        data: Cow<'a, [u8]>,
    ) {
        self.list.push((name.into(), dtype, shape, data));
    }
    fn keyframe(&mut self, prefix: &str, kf: &'a Keyframe) {
        let (w, h) = (kf.depth.width, kf.depth.height);
        self.add(
            format!("{prefix}.color"),
            Dtype::F32,
            vec![3, h, w],
            le_f32(&kf.color.data),
        );
        self.add(
            format!("{prefix}.depth"),
            Dtype::F32,
            vec![h, w],
            le_f32(&kf.depth.data),
        );
        if let Some(l) = &kf.labels {
            self.add(
                format!("{prefix}.labels"),
                Dtype::U16,
                vec![h, w],
                le_u16(&l.data),
            );
        }
        let head = pose7(&kf.pose_cw).to_vec();
        self.add(
            format!("{prefix}.pose_cw"),
            Dtype::F64,
            vec![7],
            Cow::Owned(le_f64(&head).into_owned()),
        );
        self.add(
            format!("{prefix}.index"),
            Dtype::U64,
            vec![1],
            Cow::Owned(le_u64(&[kf.index as u64]).into_owned()),
        );
    }
}

/// Writes the checkpoint of `sys` and `progress` into `dir` atomically
/// (temporary file, sync, rename). Returns the path written and its size in
/// bytes.
pub fn write(dir: &Path, sys: &System, progress: &RunProgress) -> Result<(PathBuf, u64)> {
    let map = sys.map();
    let n = map.len();
    let mut t = Tensors { list: Vec::new() };
    t.add("map.means", Dtype::F32, vec![n, 3], le_f32(&map.means));
    let d = map.scale_kind.dim();
    t.add(
        "map.log_scales",
        Dtype::F32,
        vec![n, d],
        le_f32(&map.log_scales),
    );
    t.add("map.quats", Dtype::F32, vec![n, 4], le_f32(&map.quats));
    t.add(
        "map.opacity_logits",
        Dtype::F32,
        vec![n],
        le_f32(&map.opacity_logits),
    );
    t.add("map.colors", Dtype::F32, vec![n, 3], le_f32(&map.colors));
    let c = map.num_classes;
    t.add(
        "map.semantics",
        Dtype::F32,
        vec![n, c],
        le_f32(&map.semantics),
    );
    t.add("map.added_at", Dtype::U32, vec![n], le_u32(&map.added_at));
    let poses: Vec<f64> = sys.trajectory_cw().iter().flat_map(pose7).collect();
    let np = sys.trajectory_cw().len();
    t.add(
        "poses_cw",
        Dtype::F64,
        vec![np, 7],
        Cow::Owned(le_f64(&poses).into_owned()),
    );
    for (k, kf) in sys.keyframes().iter().enumerate() {
        t.keyframe(&format!("keyframe.{k}"), kf);
    }
    if let Some(p) = sys.pending() {
        t.keyframe("pending", p);
    }
    let rng = sys.rng_state();
    t.add(
        "rng.seed",
        Dtype::U8,
        vec![32],
        Cow::Owned(rng.seed.to_vec()),
    );
    let wp = [rng.stream, rng.word_pos as u64, (rng.word_pos >> 64) as u64];
    t.add(
        "rng.position",
        Dtype::U64,
        vec![3],
        Cow::Owned(le_u64(&wp).into_owned()),
    );
    let radius = [sys.scene_radius()];
    t.add(
        "scene_radius",
        Dtype::F32,
        vec![1],
        Cow::Owned(le_f32(&radius).into_owned()),
    );
    let k = sys.intrinsics();
    let kv = [k.fx, k.fy, k.cx, k.cy];
    t.add(
        "intrinsics",
        Dtype::F32,
        vec![4],
        Cow::Owned(le_f32(&kv).into_owned()),
    );
    let tv = timing_values(&sys.timing());
    t.add(
        "timing",
        Dtype::F64,
        vec![TIMING_LEN],
        Cow::Owned(le_f64(&tv).into_owned()),
    );
    // Run driver progress.
    let p = progress;
    let m = p.processed.len();
    let idx: Vec<u64> = p.processed.iter().map(|&i| i as u64).collect();
    t.add(
        "run.processed",
        Dtype::U64,
        vec![m],
        Cow::Owned(le_u64(&idx).into_owned()),
    );
    t.add("run.timestamps", Dtype::F64, vec![m], le_f64(&p.timestamps));
    let gt: Vec<f64> = p
        .gt_wc
        .iter()
        .flat_map(|g| g.map_or([f64::NAN; 7], |g| pose7(&g)))
        .collect();
    t.add(
        "run.gt_wc",
        Dtype::F64,
        vec![m, 7],
        Cow::Owned(le_f64(&gt).into_owned()),
    );
    let known: Vec<u8> = p.gt_wc.iter().map(|g| g.is_some() as u8).collect();
    t.add("run.gt_known", Dtype::U8, vec![m], Cow::Owned(known));
    let rec: Vec<f64> = p.records.iter().flat_map(record_values).collect();
    let nr = p.records.len();
    t.add(
        "run.records",
        Dtype::F64,
        vec![nr, 16],
        Cow::Owned(le_f64(&rec).into_owned()),
    );
    // NaN: no reference yet (a reference is a finite loss ≥ 0).
    let reference = [sys.residual_reference().unwrap_or(f64::NAN)];
    t.add(
        "residual_reference",
        Dtype::F64,
        vec![1],
        Cow::Owned(le_f64(&reference).into_owned()),
    );
    let secs = [p.io_seconds, p.wall_seconds];
    t.add(
        "run.seconds",
        Dtype::F64,
        vec![2],
        Cow::Owned(le_f64(&secs).into_owned()),
    );

    let skipped: Vec<serde_json::Value> = p
        .skipped
        .iter()
        .map(|s| serde_json::json!({"frame": s.frame, "reason": s.reason}))
        .collect();
    let meta: Vec<(String, String)> = [
        ("format", FORMAT.to_string()),
        ("version", VERSION.to_string()),
        ("config", sys.config().to_toml()?),
        ("width", k.width.to_string()),
        ("height", k.height.to_string()),
        ("num_classes", c.to_string()),
        ("scale_kind", format!("{:?}", map.scale_kind).to_lowercase()),
        ("keyframes", sys.keyframes().len().to_string()),
        ("pending", sys.pending().is_some().to_string()),
        ("last_mapped", sys.last_mapped().to_string()),
        ("frames_total", p.frames_total.to_string()),
        ("next_frame", p.next_frame.to_string()),
        ("skipped", serde_json::Value::Array(skipped).to_string()),
    ]
    .into_iter()
    .map(|(a, b)| (a.to_string(), b))
    .collect();

    let final_path = dir.join(FILE);
    let tmp = dir.join(TEMP_FILE);
    let views = t
        .list
        .iter()
        .map(|(name, dt, shape, data)| {
            TensorView::new(*dt, shape.clone(), data)
                .map(|v| (name.clone(), v))
                .map_err(|e| Error::internal(format!("checkpoint tensor `{name}`: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    // Collected into whatever map type safetensors was built with.
    let bytes = safetensors::serialize(views, Some(meta.into_iter().collect()))
        .map_err(|e| Error::internal(format!("cannot serialise the checkpoint: {e}")))?;
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(&bytes)
        .and_then(|_| f.sync_all())
        .map_err(|e| Error::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, &final_path).map_err(|e| Error::io(&final_path, e))?;
    // Make the rename itself durable where the platform allows it.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok((final_path, bytes.len() as u64))
}

/// Reads and validates a checkpoint written by [`write`].
pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse(&bytes, path)
}

/// Parses checkpoint bytes; `path` names the file in errors.
pub fn parse(bytes: &[u8], path: &Path) -> Result<Checkpoint> {
    let bad = |msg: String| Error::parse(path, None, msg);
    let st = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| bad(format!("not a checkpoint (invalid safetensors: {e})")))?;
    let (_, header) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| bad(format!("not a checkpoint (invalid safetensors: {e})")))?;
    let meta = header
        .metadata()
        .clone()
        .ok_or_else(|| bad("not a vcs-slam checkpoint (no metadata)".into()))?;
    let get = |k: &str| {
        meta.get(k)
            .map(String::as_str)
            .ok_or_else(|| bad(format!("metadata key `{k}` missing")))
    };
    if get("format")? != FORMAT {
        return Err(bad(format!("metadata `format` is not `{FORMAT}`")));
    }
    let version = get("version")?;
    if version != VERSION.to_string() {
        return Err(bad(format!(
            "checkpoint version {version}, this build reads version {VERSION} only"
        )));
    }
    let int = |k: &str| -> Result<usize> {
        let v = get(k)?;
        v.parse()
            .map_err(|_| bad(format!("metadata `{k}` = `{v}` is not a count")))
    };
    let flag = |k: &str| -> Result<bool> {
        let v = get(k)?;
        v.parse()
            .map_err(|_| bad(format!("metadata `{k}` = `{v}` is not true/false")))
    };
    let config = SlamConfig::from_toml_str(get("config")?, path)
        .map_err(|e| bad(format!("metadata `config`: {e}")))?;
    config
        .validate()
        .map_err(|e| bad(format!("metadata `config`: {e}")))?;
    let (w, h, c) = (int("width")?, int("height")?, int("num_classes")?);
    let scale_kind = match get("scale_kind")? {
        "isotropic" => ScaleKind::Isotropic,
        "anisotropic" => ScaleKind::Anisotropic,
        s => return Err(bad(format!("metadata `scale_kind` = `{s}`"))),
    };
    let (nk, pending, frames_total, next_frame, last_mapped) = (
        int("keyframes")?,
        flag("pending")?,
        int("frames_total")?,
        int("next_frame")?,
        int("last_mapped")?,
    );
    let skipped: Vec<SkippedFrame> =
        serde_json::from_str::<Vec<serde_json::Value>>(get("skipped")?)
            .map_err(|e| bad(format!("metadata `skipped`: {e}")))?
            .into_iter()
            .map(|v| {
                let frame = v.get("frame").and_then(|f| f.as_u64());
                let reason = v.get("reason").and_then(|r| r.as_str());
                match (frame, reason) {
                    (Some(f), Some(r)) => Ok(SkippedFrame {
                        frame: f as usize,
                        reason: r.to_string(),
                    }),
                    _ => Err(bad(format!(
                        "metadata `skipped`: entry {v} lacks frame or reason"
                    ))),
                }
            })
            .collect::<Result<_>>()?;

    // Tensor access with dtype and shape checks.
    let tensor = |name: &str, dt: Dtype, shape: &[usize]| -> Result<TensorView<'_>> {
        let v = st
            .tensor(name)
            .map_err(|_| bad(format!("tensor `{name}` missing")))?;
        if v.dtype() != dt || v.shape() != shape {
            return Err(bad(format!(
                "tensor `{name}` is {:?} {:?}, expected {dt:?} {shape:?}",
                v.dtype(),
                v.shape()
            )));
        }
        Ok(v)
    };
    let leading = |name: &str| -> Result<usize> {
        st.tensor(name)
            .map_err(|_| bad(format!("tensor `{name}` missing")))?
            .shape()
            .first()
            .copied()
            .ok_or_else(|| bad(format!("tensor `{name}` has no leading dimension")))
    };
    fn f32s(v: &TensorView) -> Vec<f32> {
        v.data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }
    fn f64s(v: &TensorView) -> Vec<f64> {
        v.data()
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            .collect()
    }
    fn u64s(v: &TensorView) -> Vec<u64> {
        v.data()
            .chunks_exact(8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            .collect()
    }
    let pose_of = |v: &[f64], what: &str| -> Result<Pose> {
        if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("{what}: pose is not 7 finite values")));
        }
        Ok(Pose {
            rotation: DQuat::from_xyzw(v[0], v[1], v[2], v[3]),
            translation: DVec3::new(v[4], v[5], v[6]),
        })
    };

    // Map.
    let n = leading("map.opacity_logits")?;
    let d = scale_kind.dim();
    let mut map = GaussianMap::new(scale_kind, c);
    map.means = f32s(&tensor("map.means", Dtype::F32, &[n, 3])?);
    map.log_scales = f32s(&tensor("map.log_scales", Dtype::F32, &[n, d])?);
    map.quats = f32s(&tensor("map.quats", Dtype::F32, &[n, 4])?);
    map.opacity_logits = f32s(&tensor("map.opacity_logits", Dtype::F32, &[n])?);
    map.colors = f32s(&tensor("map.colors", Dtype::F32, &[n, 3])?);
    map.semantics = f32s(&tensor("map.semantics", Dtype::F32, &[n, c])?);
    map.added_at = tensor("map.added_at", Dtype::U32, &[n])?
        .data()
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    map.validate().map_err(|e| bad(format!("map: {e}")))?;

    // Poses.
    let np = leading("poses_cw")?;
    let pv = f64s(&tensor("poses_cw", Dtype::F64, &[np, 7])?);
    let poses_cw = pv
        .chunks_exact(7)
        .enumerate()
        .map(|(i, v)| pose_of(v, &format!("tensor `poses_cw` row {i}")))
        .collect::<Result<Vec<_>>>()?;

    // Keyframes.
    let read_kf = |prefix: &str| -> Result<Keyframe> {
        let color = f32s(&tensor(&format!("{prefix}.color"), Dtype::F32, &[3, h, w])?);
        let depth = f32s(&tensor(&format!("{prefix}.depth"), Dtype::F32, &[h, w])?);
        let labels = match st.tensor(&format!("{prefix}.labels")) {
            Ok(_) => {
                let v = tensor(&format!("{prefix}.labels"), Dtype::U16, &[h, w])?;
                let data = v
                    .data()
                    .chunks_exact(2)
                    .map(|b| u16::from_le_bytes([b[0], b[1]]))
                    .collect();
                Some(LabelMap::from_vec(w, h, data).map_err(|e| bad(format!("{prefix}: {e}")))?)
            }
            Err(_) => None,
        };
        let pose = f64s(&tensor(&format!("{prefix}.pose_cw"), Dtype::F64, &[7])?);
        let index = u64s(&tensor(&format!("{prefix}.index"), Dtype::U64, &[1])?)[0] as usize;
        if index >= np {
            return Err(bad(format!(
                "{prefix}: frame {index} but only {np} poses are stored"
            )));
        }
        let img =
            |c, data| Image::from_vec(w, h, c, data).map_err(|e| bad(format!("{prefix}: {e}")));
        Ok(Keyframe {
            index,
            pose_cw: pose_of(&pose, prefix)?,
            color: img(3, color)?,
            depth: img(1, depth)?,
            labels,
        })
    };
    let keyframes = (0..nk)
        .map(|k| read_kf(&format!("keyframe.{k}")))
        .collect::<Result<Vec<_>>>()?;
    let pending = pending.then(|| read_kf("pending")).transpose()?;

    let seed: [u8; 32] = tensor("rng.seed", Dtype::U8, &[32])?
        .data()
        .try_into()
        .map_err(|_| bad("tensor `rng.seed`: not 32 bytes".into()))?;
    let pos = u64s(&tensor("rng.position", Dtype::U64, &[3])?);
    let rng = RngState {
        seed,
        stream: pos[0],
        word_pos: pos[1] as u128 | ((pos[2] as u128) << 64),
    };
    let reference = f64s(&tensor("residual_reference", Dtype::F64, &[1])?)[0];
    let residual_reference = match reference {
        r if r.is_nan() => None,
        r if r.is_finite() && r >= 0.0 => Some(r),
        r => {
            return Err(bad(format!(
                "residual reference {r} is not a finite loss >= 0"
            )));
        }
    };
    let scene_radius = f32s(&tensor("scene_radius", Dtype::F32, &[1])?)[0];
    if !scene_radius.is_finite() || scene_radius < 0.0 {
        return Err(bad(format!(
            "scene radius {scene_radius} is not a distance"
        )));
    }
    let kv = f32s(&tensor("intrinsics", Dtype::F32, &[4])?);
    let intrinsics = Intrinsics::new(kv[0], kv[1], kv[2], kv[3], w, h)
        .map_err(|e| bad(format!("intrinsics: {e}")))?;
    let tv = f64s(&tensor("timing", Dtype::F64, &[TIMING_LEN])?);
    let timing = timing_from(&tv);

    // Run progress.
    let m = leading("run.processed")?;
    let processed: Vec<usize> = u64s(&tensor("run.processed", Dtype::U64, &[m])?)
        .into_iter()
        .map(|i| i as usize)
        .collect();
    let timestamps = f64s(&tensor("run.timestamps", Dtype::F64, &[m])?);
    let gtv = f64s(&tensor("run.gt_wc", Dtype::F64, &[m, 7])?);
    let known = tensor("run.gt_known", Dtype::U8, &[m])?.data().to_vec();
    let gt_wc = gtv
        .chunks_exact(7)
        .zip(&known)
        .enumerate()
        .map(|(i, (v, &k))| match k {
            0 => Ok(None),
            1 => pose_of(v, &format!("tensor `run.gt_wc` row {i}")).map(Some),
            _ => Err(bad(format!(
                "tensor `run.gt_known` row {i} = {k} is not 0/1"
            ))),
        })
        .collect::<Result<Vec<_>>>()?;
    let rv = f64s(&tensor("run.records", Dtype::F64, &[m, 16])?);
    let records = rv
        .chunks_exact(16)
        .enumerate()
        .map(|(i, v)| {
            record_from(v).ok_or_else(|| {
                bad(format!(
                    "tensor `run.records` row {i} is not a frame record"
                ))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let secs = f64s(&tensor("run.seconds", Dtype::F64, &[2])?);

    // Counts against each other.
    if next_frame > frames_total || np != next_frame {
        return Err(bad(format!(
            "inconsistent counts: {np} poses, next frame {next_frame}, {frames_total} frames"
        )));
    }
    if last_mapped >= np.max(1) {
        return Err(bad(format!(
            "inconsistent counts: last mapped frame {last_mapped} of {np} poses"
        )));
    }
    if m + skipped.len() != next_frame || processed.iter().any(|&i| i >= next_frame) {
        return Err(bad(format!(
            "inconsistent counts: {m} processed + {} skipped frames, next frame {next_frame}",
            skipped.len()
        )));
    }
    if map.num_classes != c || config.map.scale_kind != scale_kind {
        return Err(bad("map does not match the config".into()));
    }
    Ok(Checkpoint {
        config,
        intrinsics,
        system: SystemState {
            map,
            keyframes,
            poses_cw,
            rng,
            scene_radius,
            timing,
            pending,
            last_mapped,
            residual_reference,
        },
        progress: RunProgress {
            frames_total,
            next_frame,
            processed,
            timestamps,
            gt_wc,
            records,
            skipped,
            io_seconds: secs[0],
            wall_seconds: secs[1],
        },
    })
}

/// The inverse of [`record_values`]; `None` when a count is not a
/// non-negative integer or a flag not 0/1.
fn record_from(v: &[f64]) -> Option<FrameRecord> {
    let count = |x: f64| (x >= 0.0 && x.fract() == 0.0 && x < 2f64.powi(53)).then_some(x as usize);
    let flag = |x: f64| match x {
        0.0 => Some(false),
        1.0 => Some(true),
        _ => None,
    };
    Some(FrameRecord {
        t: count(v[0])?,
        keyframe: flag(v[1])?,
        mapped: flag(v[2])?,
        lost: flag(v[3])?,
        track_loss_before: v[4],
        track_loss_after: v[5],
        track_pixels: count(v[6])?,
        track_iterations: count(v[7])?,
        map_iterations: count(v[8])?,
        map_loss_before: v[9],
        map_loss_after: v[10],
        added: count(v[11])?,
        pruned: count(v[12])?,
        gaussians: count(v[13])?,
        tracking_s: v[14],
        mapping_s: v[15],
    })
}
