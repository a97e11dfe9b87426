//! `wbc-probe ping`: the raw round trip of the iceoryx2 transport on this machine.
//!
//! Two parties — this thread and a peer thread, or a peer process — exchange one message
//! over two publish–subscribe services of their own (unique names, nothing to do with the
//! wbc channels): the initiator stamps and publishes, the peer takes it and publishes it
//! back, the initiator takes the answer and stamps again. Two ways to wait:
//!
//! * `busy`: both sides spin on `receive` — the transport alone, no scheduler involved;
//! * `event`: each publish is followed by an event notification and the other side
//!   blocks on a listener — what the lock-stepped plant and an event-driven controller
//!   pay, wake-ups included.
//!
//! Comparing these with `latency`'s sensor-to-torque figure separates what the transport
//! costs from what the controller costs.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use wbc_ipc::iceoryx2::port::listener::Listener;
use wbc_ipc::iceoryx2::port::notifier::Notifier;
use wbc_ipc::iceoryx2::port::publisher::Publisher;
use wbc_ipc::iceoryx2::port::subscriber::Subscriber;
use wbc_ipc::iceoryx2::prelude::*;
use wbc_ipc::{create_node, monotonic_ns, FtMeasure, IpcNode, IpcService, JointState, Message};

use crate::stats::{DurationHistogram, Percentiles};
use crate::ProbeError;

/// How the two sides wait for each other's message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Wake {
    /// Spin on `receive`.
    Busy,
    /// Block on an event listener; the sender notifies after publishing.
    Event,
}

impl Wake {
    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Wake::Busy => "busy",
            Wake::Event => "event",
        }
    }

    /// Parses the command-line spelling.
    pub fn parse(s: &str) -> Result<Self, ProbeError> {
        match s {
            "busy" => Ok(Wake::Busy),
            "event" => Ok(Wake::Event),
            other => Err(ProbeError::Usage(format!(
                "`{other}` is not a wake mode: busy or event"
            ))),
        }
    }
}

/// The message exchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Payload {
    /// An `FtMeasure` (72 bytes), the smallest wbc message.
    Ft,
    /// A `JointState` (1008 bytes), the size of the plant's state.
    State,
}

impl Payload {
    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Payload::Ft => "ft",
            Payload::State => "state",
        }
    }

    /// Parses the command-line spelling.
    pub fn parse(s: &str) -> Result<Self, ProbeError> {
        match s {
            "ft" => Ok(Payload::Ft),
            "state" => Ok(Payload::State),
            other => Err(ProbeError::Usage(format!(
                "`{other}` is not a payload: ft or state"
            ))),
        }
    }

    /// Payload size in bytes.
    pub fn bytes(self) -> usize {
        match self {
            Payload::Ft => core::mem::size_of::<FtMeasure>(),
            Payload::State => core::mem::size_of::<JointState>(),
        }
    }
}

/// Where the peer runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Peer {
    /// A thread of this process.
    Thread,
    /// A child process: this executable, run as `EXE ping-peer …`.
    Process(PathBuf),
}

/// What `ping` measures.
#[derive(Debug, Clone)]
pub struct PingOptions {
    /// Measured round trips per wake mode.
    pub count: u64,
    /// Unmeasured round trips first (page faults, connection set-up, caches).
    pub warmup: u64,
    /// Message.
    pub payload: Payload,
    /// Wake modes to measure, in order.
    pub wakes: Vec<Wake>,
    /// Peer placement.
    pub peer: Peer,
}

/// One measured wake mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PingResult {
    /// Wake mode.
    pub wake: Wake,
    /// Round-trip time, µs.
    pub round_trip_us: Percentiles,
}

/// The result of `ping` (also its `--json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PingReport {
    /// `thread` or `process`.
    pub peer: String,
    /// Payload kind.
    pub payload: Payload,
    /// Payload size, bytes.
    pub payload_bytes: usize,
    /// Round trips measured per mode.
    pub count: u64,
    /// One entry per wake mode.
    pub results: Vec<PingResult>,
}

/// The sequence number that tells the peer to exit.
const BYE: u64 = u64::MAX;
/// How long either side waits for the other before giving up.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(2);

fn ice(what: &str, e: impl core::fmt::Debug) -> ProbeError {
    ProbeError::Iceoryx(format!("{what}: {e:?}"))
}

/// A fresh service root for one measurement, unique on the machine.
pub fn unique_root() -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "/wbc-probe-ping/{}-{}-{}",
        std::process::id(),
        monotonic_ns() % 1_000_000_000,
        N.fetch_add(1, Ordering::Relaxed)
    )
}

struct Ports<T: Message> {
    tx: Publisher<IpcService, T, ()>,
    rx: Subscriber<IpcService, T, ()>,
    notify: Notifier<IpcService>,
    wait: Listener<IpcService>,
}

fn service_name(s: &str) -> Result<ServiceName, ProbeError> {
    ServiceName::new(s).map_err(|e| ice(&format!("service name {s}"), e))
}

/// Opens the ports of one side: it publishes on `{root}/{out}` and receives on
/// `{root}/{inp}`, with an event service of the same names.
fn ports<T: Message>(node: &IpcNode, root: &str, out: &str, inp: &str) -> Result<Ports<T>, ProbeError> {
    let pubsub = |leg: &str| {
        let name = format!("{root}/{leg}");
        node.service_builder(&service_name(&name)?)
            .publish_subscribe::<T>()
            .max_publishers(1)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ice(&format!("service {name}"), e))
    };
    let event = |leg: &str| {
        let name = format!("{root}/{leg}");
        node.service_builder(&service_name(&name)?)
            .event()
            .max_notifiers(1)
            .max_listeners(1)
            .open_or_create()
            .map_err(|e| ice(&format!("event {name}"), e))
    };
    Ok(Ports {
        tx: pubsub(out)?
            .publisher_builder()
            .create()
            .map_err(|e| ice("publisher", e))?,
        rx: pubsub(inp)?
            .subscriber_builder()
            .create()
            .map_err(|e| ice("subscriber", e))?,
        notify: event(out)?
            .notifier_builder()
            .create()
            .map_err(|e| ice("notifier", e))?,
        wait: event(inp)?
            .listener_builder()
            .create()
            .map_err(|e| ice("listener", e))?,
    })
}

impl<T: Message> Ports<T> {
    fn send(&self, msg: &T, wake: Wake) -> Result<(), ProbeError> {
        self.tx.send_copy(*msg).map_err(|e| ice("send", e))?;
        if wake == Wake::Event {
            self.notify.notify().map_err(|e| ice("notify", e))?;
        }
        Ok(())
    }

    /// The next message, waiting as `wake` says, or `None` after `ANSWER_TIMEOUT`.
    fn next(&self, wake: Wake) -> Result<Option<T>, ProbeError> {
        let start = monotonic_ns();
        loop {
            if let Some(s) = self.rx.receive().map_err(|e| ice("receive", e))? {
                return Ok(Some(*s.payload()));
            }
            let waited = Duration::from_nanos(monotonic_ns() - start);
            if waited >= ANSWER_TIMEOUT {
                return Ok(None);
            }
            match wake {
                Wake::Busy => core::hint::spin_loop(),
                Wake::Event => {
                    // A notification that arrived before the sample was taken is
                    // consumed here too; the receive above then finds the sample.
                    self.wait
                        .timed_wait(|_| (), ANSWER_TIMEOUT - waited)
                        .map_err(|e| ice("wait", e))?;
                }
            }
        }
    }
}

/// The peer's loop: answers every message until the initiator says bye. `ready` is called
/// once the ports exist.
pub fn run_peer(root: &str, payload: Payload, wake: Wake, ready: impl FnOnce()) -> Result<u64, ProbeError> {
    match payload {
        Payload::Ft => peer_loop::<FtMeasure>(root, wake, ready),
        Payload::State => peer_loop::<JointState>(root, wake, ready),
    }
}

fn peer_loop<T: Message>(root: &str, wake: Wake, ready: impl FnOnce()) -> Result<u64, ProbeError> {
    let node = create_node("wbc-probe-ping-peer")?;
    let p = ports::<T>(&node, root, "pong", "ping")?;
    ready();
    let mut answered = 0;
    loop {
        let Some(msg) = p.next(wake)? else {
            return Err(ProbeError::Other(format!(
                "ping peer: no message from the initiator for {} s",
                ANSWER_TIMEOUT.as_secs()
            )));
        };
        if msg.header().seq == BYE {
            return Ok(answered);
        }
        p.send(&msg, wake)?;
        answered += 1;
    }
}

fn measure<T: Message>(
    p: &Ports<T>,
    mut msg: T,
    wake: Wake,
    warmup: u64,
    count: u64,
) -> Result<Percentiles, ProbeError> {
    let mut hist = DurationHistogram::new();
    for seq in 1..=warmup + count {
        msg.header_mut().seq = seq;
        let t0 = monotonic_ns();
        msg.header_mut().stamp_ns = t0;
        p.send(&msg, wake)?;
        loop {
            match p.next(wake)? {
                Some(answer) if answer.header().seq == seq => break,
                // An answer of an earlier round cannot happen in strict ping-pong; skip it
                // rather than mis-measure.
                Some(_) => continue,
                None => {
                    return Err(ProbeError::Other(format!(
                        "ping: no answer to round trip {seq} within {} s (peer dead?)",
                        ANSWER_TIMEOUT.as_secs()
                    )))
                }
            }
        }
        let t1 = monotonic_ns();
        if seq > warmup {
            hist.record_ns(t1 - t0);
        }
    }
    Ok(hist.percentiles())
}

/// Runs the measurement for every wake mode in `opts.wakes`.
pub fn run(opts: &PingOptions) -> Result<PingReport, ProbeError> {
    let mut results = Vec::new();
    for &wake in &opts.wakes {
        let round_trip_us = match opts.payload {
            Payload::Ft => one_mode::<FtMeasure>(opts, wake, FtMeasure::zeroed())?,
            Payload::State => one_mode::<JointState>(opts, wake, JointState::zeroed())?,
        };
        results.push(PingResult { wake, round_trip_us });
    }
    Ok(PingReport {
        peer: match opts.peer {
            Peer::Thread => "thread".into(),
            Peer::Process(_) => "process".into(),
        },
        payload: opts.payload,
        payload_bytes: opts.payload.bytes(),
        count: opts.count,
        results,
    })
}

fn one_mode<T: Message>(opts: &PingOptions, wake: Wake, msg: T) -> Result<Percentiles, ProbeError> {
    let root = unique_root();
    let node = create_node("wbc-probe-ping")?;
    let p = ports::<T>(&node, &root, "ping", "pong")?;
    match &opts.peer {
        Peer::Thread => {
            let (ready_tx, ready_rx) = std::sync::mpsc::channel();
            let peer_root = root.clone();
            let payload = opts.payload;
            // Ports are !Send: the peer builds its own node and ports on its thread.
            let peer = std::thread::spawn(move || {
                run_peer(&peer_root, payload, wake, move || {
                    let _ = ready_tx.send(());
                })
            });
            if ready_rx.recv_timeout(ANSWER_TIMEOUT).is_err() {
                return Err(match peer.join() {
                    Ok(Err(e)) => e,
                    _ => ProbeError::Other("ping: the peer thread did not start".into()),
                });
            }
            let result = measure(&p, msg, wake, opts.warmup, opts.count);
            let mut bye = msg;
            bye.header_mut().seq = BYE;
            let _ = p.send(&bye, wake);
            let joined = peer
                .join()
                .map_err(|_| ProbeError::Other("ping: the peer thread panicked".into()))?;
            let pct = result?;
            joined?;
            Ok(pct)
        }
        Peer::Process(exe) => {
            let mut child = Command::new(exe)
                .args([
                    "ping-peer",
                    "--root",
                    &root,
                    "--payload",
                    opts.payload.as_str(),
                    "--wake",
                    wake.as_str(),
                ])
                .stdout(Stdio::piped())
                .stdin(Stdio::null())
                .spawn()
                .map_err(|e| ProbeError::file(exe, format!("cannot start the ping peer: {e}")))?;
            let mut line = String::new();
            let stdout = child.stdout.take();
            let ok = stdout
                .is_some_and(|s| BufReader::new(s).read_line(&mut line).is_ok() && line.trim() == "ready");
            if !ok {
                let _ = child.kill();
                let _ = child.wait();
                return Err(ProbeError::Other(
                    "ping: the peer process did not report ready".into(),
                ));
            }
            let result = measure(&p, msg, wake, opts.warmup, opts.count);
            let mut bye = msg;
            bye.header_mut().seq = BYE;
            let _ = p.send(&bye, wake);
            let status = child
                .wait()
                .map_err(|e| ProbeError::Other(format!("ping peer: {e}")))?;
            let pct = result?;
            if !status.success() {
                return Err(ProbeError::Other(format!("ping peer exited with {status}")));
            }
            Ok(pct)
        }
    }
}

/// The report as a short table.
pub fn table(r: &PingReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "iceoryx2 round trip, {} peer, {} payload ({} bytes), {} round trips per mode",
        r.peer,
        r.payload.as_str(),
        r.payload_bytes,
        r.count
    );
    let _ = writeln!(
        s,
        "{:<8}{:>10}{:>10}{:>10}{:>10}{:>10}",
        "µs", "min", "p50", "p99", "p99.9", "max"
    );
    for x in &r.results {
        let p = &x.round_trip_us;
        let _ = writeln!(
            s,
            "{:<8}{:>10.2}{:>10.2}{:>10.2}{:>10.2}{:>10.2}",
            x.wake.as_str(),
            p.min,
            p.p50,
            p.p99,
            p.p999,
            p.max
        );
    }
    s
}
