//! systemd integration: readiness, status and the service watchdog (`sd_notify`).
//!
//! Nothing here runs in the tick. The loop only bumps atomic counters; a separate thread
//! sends `STATUS=` when the supervisor state changes and `WATCHDOG=1` only while the tick
//! counter advances, so a loop that hangs stops feeding the watchdog and systemd can kill
//! and restart the service (`WatchdogSec=`).

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use sd_notify::NotifyState;
use tracing::warn;
use wbc_ipc::{ControllerState, SafeReason};

/// What the loop publishes for the notifier thread.
#[derive(Debug, Default)]
pub struct LoopHealth {
    /// Ticks done; the watchdog is fed only while this advances.
    pub ticks: AtomicU64,
    /// [`ControllerState`] as u32.
    pub state: AtomicU32,
    /// [`SafeReason`] code, 0 when not safe.
    pub safe_reason: AtomicU32,
    /// Set when the loop has ended; the thread then exits.
    pub done: AtomicBool,
}

/// Whether the process was started by systemd with `Type=notify` (or `notify-reload`).
pub fn enabled() -> bool {
    std::env::var_os("NOTIFY_SOCKET").is_some()
}

fn send(states: &[NotifyState]) {
    if let Err(e) = sd_notify::notify(states) {
        warn!("sd_notify failed: {e}");
    }
}

/// `READY=1` with a first status line.
pub fn ready(status: &str) {
    if enabled() {
        send(&[NotifyState::Ready, NotifyState::Status(status)]);
    }
}

/// `STOPPING=1`.
pub fn stopping() {
    if enabled() {
        send(&[NotifyState::Stopping, NotifyState::Status("stopping")]);
    }
}

fn status_text(state: u32, reason: u32) -> String {
    match ControllerState::try_from(state) {
        Ok(ControllerState::Waiting) => "waiting for the robot".into(),
        Ok(ControllerState::Checking) => "checking the robot".into(),
        Ok(ControllerState::Blending) => "blending into torque control".into(),
        Ok(ControllerState::Balancing) => "balancing".into(),
        Ok(ControllerState::Safe) => format!("safe: {}", SafeReason::describe_code(reason)),
        Err(_) => format!("unknown state {state}"),
    }
}

/// Starts the notifier thread when running under systemd; `None` otherwise.
pub fn spawn(health: Arc<LoopHealth>) -> Option<JoinHandle<()>> {
    if !enabled() {
        return None;
    }
    let watchdog = sd_notify::watchdog_enabled();
    // Pet at half the watchdog period, as sd_watchdog_enabled(3) recommends; without a
    // watchdog only the status is forwarded.
    let interval = watchdog.map_or(Duration::from_millis(100), |w| {
        (w / 2).min(Duration::from_millis(100))
    });
    let spawned = std::thread::Builder::new()
        .name("sd-notify".into())
        .spawn(move || {
            let mut last_ticks = health.ticks.load(Ordering::Relaxed);
            let mut last_status = (u32::MAX, u32::MAX);
            while !health.done.load(Ordering::Relaxed) {
                std::thread::sleep(interval);
                let status = (
                    health.state.load(Ordering::Relaxed),
                    health.safe_reason.load(Ordering::Relaxed),
                );
                if status != last_status {
                    send(&[NotifyState::Status(&status_text(status.0, status.1))]);
                    last_status = status;
                }
                let ticks = health.ticks.load(Ordering::Relaxed);
                if watchdog.is_some() && ticks != last_ticks {
                    send(&[NotifyState::Watchdog]);
                }
                last_ticks = ticks;
            }
        });
    match spawned {
        Ok(h) => Some(h),
        Err(e) => {
            warn!("cannot start the sd-notify thread ({e}): no watchdog pings");
            None
        }
    }
}
