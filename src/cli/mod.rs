//! One file per subcommand: its clap arguments and its `main`.

pub mod eval;
pub mod render;
pub mod synth;
