//! `wbc-probe push`: an external wrench on a link of the emulated robot, starting at a
//! given simulated time.
//!
//! The plant schedules a push at "its simulated time when it takes the request + the
//! request's `start_delay_ns`". The probe reads the plant's current simulated time from the
//! newest joint state and sets the delay so that the push starts at the requested time.
//! The request reaches the plant within a tick or two of that joint state, so the push
//! starts that much later than asked (1–2 ms in real time; in lock step the plant does not
//! advance without the controller, so the error is the same order).

use std::time::Duration;

use wbc_ipc::{
    create_node, ground_truth, joint_state, monotonic_ns, push_request, push_status_text, ChannelNames,
    GroundTruth, Header, JointState, PushRequest, PUSH_ACCEPTED,
};

use crate::ProbeError;

/// When the push starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// At this simulated time, s.
    At(f64),
    /// This many simulated seconds from now.
    In(f64),
}

/// A push to send.
#[derive(Debug, Clone)]
pub struct PushOptions {
    /// Channel prefixes.
    pub names: ChannelNames,
    /// Link name, as in the URDF.
    pub link: String,
    /// Force, N, world axes, at the link origin.
    pub force: [f64; 3],
    /// Torque, N·m, world axes.
    pub torque: [f64; 3],
    /// Start.
    pub start: Start,
    /// Duration, s.
    pub duration_s: f64,
    /// How long to wait for the plant's first joint state and its push subscriber.
    pub wait: Duration,
}

/// What was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushSent {
    /// The plant's simulated time read from the newest state, s.
    pub sim_now_s: f64,
    /// Requested start, simulated s.
    pub start_s: f64,
    /// Delay put in the request, s.
    pub delay_s: f64,
}

fn seconds_to_ns(what: &str, s: f64) -> Result<u64, ProbeError> {
    if !(s.is_finite() && s >= 0.0) {
        return Err(ProbeError::Usage(format!(
            "{what} must be a number of seconds ≥ 0, got {s}"
        )));
    }
    Ok((s * 1e9).round() as u64)
}

/// Sends the push and waits until the plant has taken it; fails when no plant publishes a
/// state, subscribes to pushes or advances within `opts.wait`, or when the requested start
/// is already past.
pub fn run(opts: &PushOptions) -> Result<PushSent, ProbeError> {
    if opts.force.iter().chain(&opts.torque).any(|v| !v.is_finite()) {
        return Err(ProbeError::Usage("force and torque must be finite".into()));
    }
    let duration_ns = seconds_to_ns("--duration", opts.duration_s)?;
    let node = create_node("wbc-probe-push")?;
    let state_rx = joint_state(&node, &opts.names)?.subscriber()?;
    // The plant echoes the outcome of the last push it took in its ground truth.
    let truth_rx = ground_truth(&node, &opts.names)?.subscriber()?;
    let push_tx = push_request(&node, &opts.names)?.publisher()?;

    let deadline = monotonic_ns() + u64::try_from(opts.wait.as_nanos()).unwrap_or(u64::MAX);
    let mut state = JointState::zeroed();
    while state_rx.latest_into(&mut state)? == 0 {
        if monotonic_ns() >= deadline {
            return Err(ProbeError::Other(format!(
                "no joint state on {} within {:.1} s: is the plant running with robot prefix {}?",
                opts.names.service_name(wbc_ipc::Channel::JointState),
                opts.wait.as_secs_f64(),
                opts.names.robot()
            )));
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    let sim_now_ns = state.header.sim_time_ns;
    let (start_ns, delay_ns) = match opts.start {
        Start::In(s) => {
            let d = seconds_to_ns("--in", s)?;
            (sim_now_ns.saturating_add(d), d)
        }
        Start::At(s) => {
            let at = seconds_to_ns("--at", s)?;
            if at < sim_now_ns {
                return Err(ProbeError::Usage(format!(
                    "the plant's simulated time is already {:.3} s, past --at {s} s",
                    sim_now_ns as f64 * 1e-9
                )));
            }
            (at, at - sim_now_ns)
        }
    };
    let mut req = PushRequest::new(&opts.link, opts.force, opts.torque, duration_ns, delay_ns)
        .map_err(|e| ProbeError::Usage(format!("link `{}`: {e}", opts.link)))?;
    // A sequence no other sender uses, so that the acknowledgement is surely ours.
    let seq = monotonic_ns().max(1);
    req.header = Header::now(seq, sim_now_ns);
    // A publish reaches the subscribers connected at that moment; 0 receivers means no
    // plant listens on this prefix (yet), and the request went nowhere: send it again.
    while push_tx.publish(&req)? == 0 {
        if monotonic_ns() >= deadline {
            return Err(ProbeError::Other(format!(
                "no plant subscribes to {}",
                opts.names.service_name(wbc_ipc::Channel::Push)
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // iceoryx2 discards a sample still queued for a subscriber when its publisher goes
    // away, so the request must outlive this function until the plant took it. The plant
    // reads its inputs at the start of a tick and publishes the state and the ground truth
    // at the end: a ground truth two ticks newer than the state read before publishing
    // proves a read after it, and carries the plant's acknowledgement of the request.
    let published_after = state.header.seq;
    let mut truth = GroundTruth::zeroed();
    loop {
        truth_rx.latest_into(&mut truth)?;
        if truth.push_ack_seq == seq || truth.header.seq >= published_after + 2 {
            break;
        }
        if monotonic_ns() >= deadline {
            return Err(ProbeError::Other(format!(
                "the plant did not advance within {:.1} s of the push request (lock-stepped plant without a \
                 controller?): the request may be lost",
                opts.wait.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    if truth.push_ack_seq == seq && truth.push_status != PUSH_ACCEPTED {
        return Err(ProbeError::Other(format!(
            "the plant refused the push on link `{}`: {}",
            opts.link,
            push_status_text(truth.push_status)
        )));
    }
    if truth.push_ack_seq != seq {
        // Another sender's push was taken after ours within the same tick.
        eprintln!(
            "wbc-probe: warning: the plant took the push, but another push request overwrote its acknowledgement"
        );
    }
    Ok(PushSent {
        sim_now_s: sim_now_ns as f64 * 1e-9,
        start_s: start_ns as f64 * 1e-9,
        delay_s: delay_ns as f64 * 1e-9,
    })
}
