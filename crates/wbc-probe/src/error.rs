//! The probe's error type.

use std::path::PathBuf;

use wbc_ipc::IpcError;

/// Everything that can make a subcommand fail. Messages name the file (and line) or the
/// channel involved.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    /// A channel operation failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// A raw iceoryx2 operation (listing, ping services) failed.
    #[error("iceoryx2: {0}")]
    Iceoryx(String),
    /// Reading or writing a file failed.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A recording or JSON input is malformed.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A command-line value is invalid.
    #[error("{0}")]
    Usage(String),
    /// Drawing a figure failed.
    #[error("plot {}: {message}", path.display())]
    Plot {
        /// The figure.
        path: PathBuf,
        /// plotters' reason.
        message: String,
    },
    /// Anything else (e.g. the peer of `ping` did not answer).
    #[error("{0}")]
    Other(String),
}

impl ProbeError {
    /// A file error with the path attached.
    pub fn file(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.into(),
            message: e.to_string(),
        }
    }

    /// True when the user gave a bad argument (exit status 2), as opposed to a failure
    /// while running (exit status 1).
    pub fn is_usage(&self) -> bool {
        matches!(self, Self::Usage(_))
    }
}
