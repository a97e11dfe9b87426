//! What every wbc process asks of the operating system, in one place:
//!
//! * [`clock`]: `CLOCK_MONOTONIC` in nanoseconds and the absolute-time sleep of the loops
//!   (re-exported by `wbc-ipc`, whose message stamps use the same clock);
//! * [`thread`]: `mlockall`, CPU pinning, `SCHED_FIFO` — each a plain call returning the
//!   system's error, so that each caller words its warning for its own settings;
//! * [`EventFd`]: a wake-up counter another thread writes and a loop waits on;
//! * [`stop_on_signals`]: the stop flag that SIGINT and SIGTERM set;
//! * [`init_logging`]: `tracing` to stderr, `RUST_LOG`-filtered, colour only on a terminal;
//! * [`Failure`] and [`exit_code!`]: the binaries' exit status (0 ok, 1 a runtime
//!   error, 2 a bad command line or configuration).
//!
//! Linux only (the iCub's machines and the developers' are).

pub mod clock;
mod eventfd;
pub mod thread;

use std::fmt;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

pub use clock::{monotonic_ns, sleep_until};
pub use eventfd::EventFd;

/// `tracing`, for [`exit_code!`] (the caller's module stays the events' target).
#[doc(hidden)]
pub use tracing as __tracing;

/// A signal handler that could not be installed.
#[derive(Debug)]
pub struct SignalError {
    /// The signal number.
    pub signal: i32,
    /// What the system said.
    pub source: std::io::Error,
}

impl fmt::Display for SignalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "cannot install the handler of signal {}: {}",
            self.signal, self.source
        )
    }
}

impl std::error::Error for SignalError {}

/// A flag that SIGINT and SIGTERM set (and nothing clears): the loops poll it and finish
/// cleanly — go safe, flush, write their summary — instead of dying mid-write.
pub fn stop_on_signals() -> Result<Arc<AtomicBool>, SignalError> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|source| SignalError { signal, source })?;
    }
    Ok(stop)
}

/// Colour escapes only on a terminal, never into a log file or a pipe, and never when
/// `NO_COLOR` is set to anything non-empty (<https://no-color.org>).
pub fn log_colour() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// Logs to stderr at `RUST_LOG`'s levels (`info` without it). Under the journal
/// (`journal`), without time stamps (the journal adds its own) and without colours (it
/// does not render them).
pub fn init_logging(journal: bool) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(!journal && log_colour());
    if journal {
        builder.without_time().init();
    } else {
        builder.init();
    }
}

/// Why a binary stops early, which decides its exit status.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// A bad command line or configuration: exit status 2.
    Usage(String),
    /// Something failed while running: exit status 1.
    Runtime(String),
}

impl Failure {
    /// The exit status.
    pub fn status(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Runtime(_) => 1,
        }
    }

    /// What to log.
    pub fn message(&self) -> &str {
        match self {
            Failure::Usage(m) | Failure::Runtime(m) => m,
        }
    }
}

/// The exit code of a `Result<ExitCode, Failure>`: the code itself, or the failure logged
/// as an error (from the calling module) and its [`Failure::status`].
#[macro_export]
macro_rules! exit_code {
    ($result:expr) => {
        match $result {
            Ok(code) => code,
            Err(failure) => {
                let failure: $crate::Failure = failure;
                $crate::__tracing::error!("{}", failure.message());
                ::std::process::ExitCode::from(failure.status())
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_map_to_their_exit_status() {
        assert_eq!(Failure::Usage("x".into()).status(), 2);
        assert_eq!(Failure::Runtime("y".into()).status(), 1);
        assert_eq!(Failure::Runtime("y".into()).message(), "y");
    }
}
