//! The library's error type. Every error names what was wrong and where
//! (file, line, config key) so that a user can fix the input.

use std::path::PathBuf;

/// Result alias used across the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Library error. Bad user data always ends up here, never in a panic.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O operation on `path` failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A text or binary file could not be parsed; `line` is 1-based when known.
    #[error("{}{}: {msg}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        msg: String,
    },
    /// An image file could not be read, decoded or written.
    #[error("{}: {msg}", path.display())]
    Image { path: PathBuf, msg: String },
    /// A configuration key is missing, malformed or out of range.
    #[error("config key `{key}`: {msg}")]
    Config { key: String, msg: String },
    /// An in-memory value is invalid (NaN/Inf, wrong length, size mismatch, ...).
    #[error("invalid {what}: {msg}")]
    Invalid { what: String, msg: String },
    /// The caller asked the run to stop (e.g. Ctrl-C / SIGTERM, through the
    /// stop callback of [`crate::slam::run::RunOptions`]); `reason` says why.
    #[error("interrupted: {reason}")]
    Interrupted { reason: String },
    /// A run stopped early after `frames` processed frames; `dir` holds its
    /// partial outputs (and a checkpoint when the state was consistent).
    /// `cause` is the error that stopped it.
    #[error("run stopped after {frames} frames (partial outputs in {}): {cause}", dir.display())]
    Stopped {
        dir: PathBuf,
        frames: usize,
        cause: Box<Error>,
    },
    /// An invariant of the library itself failed: a bug, not bad input.
    #[error("internal error (a bug in vcs-slam, please report it): {msg}")]
    Internal { msg: String },
}

impl Error {
    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// Shorthand for [`Error::Parse`].
    pub fn parse(path: impl Into<PathBuf>, line: Option<usize>, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            msg: msg.into(),
        }
    }
    /// Shorthand for [`Error::Image`].
    pub fn image(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Image {
            path: path.into(),
            msg: msg.into(),
        }
    }
    /// Shorthand for [`Error::Config`].
    pub fn config(key: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Config {
            key: key.into(),
            msg: msg.into(),
        }
    }
    /// The error that stopped a run: `cause` of [`Error::Stopped`], this
    /// error itself otherwise.
    pub fn root(&self) -> &Error {
        match self {
            Error::Stopped { cause, .. } => cause.root(),
            e => e,
        }
    }
    /// Shorthand for [`Error::Internal`].
    pub fn internal(msg: impl Into<String>) -> Self {
        Error::Internal { msg: msg.into() }
    }
    /// This error with a [`Error::Config`] key placed under `section`
    /// (`gamma` → `semantic.gamma`), for a sub-config validated on its own;
    /// other errors are returned unchanged.
    pub fn in_section(self, section: &str) -> Self {
        match self {
            Error::Config { key, msg } => Error::Config {
                key: format!("{section}.{key}"),
                msg,
            },
            e => e,
        }
    }
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(what: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            msg: msg.into(),
        }
    }
}
