//! Generating a synthetic benchmark scene on first use (the data/synth
//! generator's library API), so `vcs-slam run` works with no arguments.

use crate::data::synth::{Generator, SynthConfig, WriteOptions, write_sequence};
use crate::{Error, Result};
use std::path::Path;

/// Generates the scene described by the generator config `scene_cfg` into
/// `out` (Replica layout). The sequence is first written to a sibling
/// temporary folder and renamed, so an interrupted generation never leaves a
/// half-written dataset that a later run would take as complete.
pub fn generate(scene_cfg: &Path, out: &Path) -> Result<String> {
    generate_config(&SynthConfig::from_file(scene_cfg)?, scene_cfg, out)
}

/// [`generate`] from a parsed generator config (`origin` names it in the message).
pub fn generate_config(cfg: &SynthConfig, origin: &Path, out: &Path) -> Result<String> {
    let scene_cfg = origin;
    let g = Generator::new(cfg)?;
    let start = std::time::Instant::now();
    let name = out.file_name().ok_or_else(|| {
        Error::config(
            "dataset.path",
            format!("{} has no folder name", out.display()),
        )
    })?;
    let tmp = out.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    write_sequence(&g, &tmp, &WriteOptions::default(), &|| {})?;
    std::fs::rename(&tmp, out).map_err(|e| Error::io(out, e))?;
    Ok(format!(
        "generated {} frames ({}x{}) from {} into {} in {:.1}s",
        g.num_frames(),
        g.intrinsics().width,
        g.intrinsics().height,
        scene_cfg.display(),
        out.display(),
        start.elapsed().as_secs_f64()
    ))
}
