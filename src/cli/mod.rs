//! One file per subcommand: its clap arguments and its `main`.

pub mod ablate;
pub mod bench;
pub mod eval;
pub mod render;
pub mod report;
pub mod run;
pub mod signal;
pub mod synth;
