//! SIGINT / SIGTERM for `vcs-slam run`: the first signal asks the run to
//! stop after the current frame (it then writes its partial outputs and a
//! checkpoint); a second one ends the process at once, by that signal.
//!
//! A signal handler can only reach process-level state, so the one flag
//! lives here, in the binary; the library only sees a stop callback
//! ([`vcs_slam::slam::run::RunOptions::stop`]).

use std::sync::atomic::{AtomicI32, Ordering};

/// The first signal received (0 = none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    // Only async-signal-safe calls here: an atomic swap, signal, raise.
    if RECEIVED.swap(sig, Ordering::SeqCst) != 0 {
        // SAFETY: both are async-signal-safe; the default action ends the
        // process when the handler returns (the signal is blocked inside it).
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
    }
}

/// Installs the handler for SIGINT and SIGTERM (no-op where unsupported).
pub fn install() {
    #[cfg(unix)]
    {
        let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        // SAFETY: `on_signal` is an `extern "C" fn(c_int)` that only makes
        // async-signal-safe calls.
        unsafe {
            libc::signal(libc::SIGINT, handler);
            libc::signal(libc::SIGTERM, handler);
        }
    }
}

/// The number of the first signal received, if any.
pub fn received() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The stop reason for the run driver once a signal arrived.
pub fn stop_reason() -> Option<String> {
    received().map(|s| {
        let name = match s {
            2 => "SIGINT (Ctrl-C)",
            15 => "SIGTERM",
            _ => "a signal",
        };
        format!("{name} received; press Ctrl-C again to quit at once")
    })
}
