//! `vcs-slam synth`: generate a synthetic RGB-D + semantics sequence.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use vcs_slam::data::synth::{Generator, SynthConfig, WriteOptions, write_sequence};

/// Arguments of `vcs-slam synth`.
#[derive(clap::Args)]
pub struct Args {
    /// Generator config (TOML), e.g. configs/synth/room0.toml.
    #[arg(long)]
    config: PathBuf,
    /// Output folder (Replica / NICE-SLAM layout); created if missing.
    #[arg(long)]
    out: PathBuf,
    /// Override the number of frames.
    #[arg(long)]
    frames: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Also write DIR/preview/frame%06d.png grids
    /// (colour | depth | clean labels | input labels).
    #[arg(long)]
    preview: bool,
    /// Preview every n-th frame.
    #[arg(long, default_value_t = 30)]
    preview_every: usize,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let mut cfg = SynthConfig::from_file(&args.config)?;
    if let Some(n) = args.frames {
        cfg.frames = n;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    let t0 = Instant::now();
    let generator = Generator::new(&cfg)?;
    let k = generator.intrinsics();
    eprintln!(
        "synth: {:?} room, {} frames {}x{}, fx {} fy {} cx {} cy {}, {} classes present, -> {}",
        cfg.scene.layout,
        generator.num_frames(),
        k.width,
        k.height,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        generator.classes().len(),
        args.out.display()
    );
    let bar = indicatif::ProgressBar::new(generator.num_frames() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} frames  {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let done = AtomicUsize::new(0);
    let opts = WriteOptions {
        preview: args.preview,
        preview_every: args.preview_every.max(1),
    };
    write_sequence(&generator, &args.out, &opts, &|| {
        done.fetch_add(1, Ordering::Relaxed);
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    eprintln!(
        "synth: wrote {} frames in {secs:.1} s ({:.1} frames/s){}",
        done.load(Ordering::Relaxed),
        generator.num_frames() as f64 / secs.max(1e-9),
        if args.preview {
            format!(", previews in {}", args.out.join("preview").display())
        } else {
            String::new()
        }
    );
    Ok(())
}
