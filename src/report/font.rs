//! The one font of the report, embedded in the binary (Open Sans Regular,
//! Apache-2.0, `assets/fonts/`), registered with plotters as `sans-serif`
//! so every chart and sheet draws text without a system font.

use crate::{Error, Result};
use std::sync::OnceLock;

/// The family name the font is registered under (plotters' default family).
pub const FAMILY: &str = "sans-serif";

/// The TTF bytes.
pub static TTF: &[u8] = include_bytes!("../../assets/fonts/OpenSans-Regular.ttf");

/// Registers the font once per process; every drawing function calls it first.
pub fn ensure() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, TTF).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "report font",
            "the embedded TTF does not parse",
        ))
    }
}
