//! `wbc-probe walk`: one walking command for the controller, on `{controller}/walk:i`: a
//! goal pose to stand at, a velocity held until changed, or a stop.
//!
//! The controller answers nothing on the channel; it takes the newest request at its next
//! tick (while walking, at the next touch-down) and logs what it took, clipped or refused.
//! So the probe proves no more than delivery: a subscriber received the request, and the
//! controller ticked after it was published (its telemetry), i.e. read its inputs with the
//! request in them.

use std::time::Duration;

use wbc_ipc::{
    create_node, monotonic_ns, telemetry, validate_walk_request, walk_request, Channel, ChannelNames, Header,
    Telemetry, WalkRequest, WALK_GOAL, WALK_STOP, WALK_VELOCITY,
};

use crate::ProbeError;

/// What to ask of the walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WalkCommand {
    /// Stand at this pose: x, y (m) and yaw (rad), in the robot's frame when the command
    /// is taken (x forward, y left).
    Goal([f64; 3]),
    /// Walk at vx, vy (m/s) and ωz (rad/s), robot's frame, until told otherwise.
    Velocity([f64; 3]),
    /// Close the feet and stand.
    Stop,
}

impl WalkCommand {
    /// The message's `kind` and `values`.
    pub fn kind_and_values(&self) -> (u32, [f64; 3]) {
        match *self {
            Self::Goal(v) => (WALK_GOAL, v),
            Self::Velocity(v) => (WALK_VELOCITY, v),
            Self::Stop => (WALK_STOP, [0.0; 3]),
        }
    }

    /// How the command reads in the probe's output and errors.
    pub fn describe(&self) -> String {
        match *self {
            Self::Goal([x, y, yaw]) => format!("goal x = {x} m, y = {y} m, yaw = {yaw} rad"),
            Self::Velocity([vx, vy, wz]) => format!("velocity vx = {vx} m/s, vy = {vy} m/s, ωz = {wz} rad/s"),
            Self::Stop => "stop".into(),
        }
    }
}

/// A walking command to send.
#[derive(Debug, Clone)]
pub struct WalkOptions {
    /// Channel prefixes; the walk channel is under the controller's.
    pub names: ChannelNames,
    /// The command.
    pub command: WalkCommand,
    /// How long to wait for a subscriber and for the controller's next ticks.
    pub wait: Duration,
}

/// What was sent.
#[derive(Debug, Clone, Copy)]
pub struct WalkSent {
    /// The request as published.
    pub request: WalkRequest,
    /// Subscribers it was delivered to (the controller, and any recorder).
    pub receivers: usize,
    /// The controller's tick (its telemetry's `header.seq`) that proves it read the request.
    pub controller_tick: u64,
}

/// The request for `command` with sequence `seq`, checked as the controller will check it
/// (`validate_walk_request`, without a previous sequence: only this process's own values
/// are known here). A non-finite value is a usage error, refused before anything is sent.
pub fn request(command: WalkCommand, seq: u64) -> Result<WalkRequest, ProbeError> {
    let (kind, values) = command.kind_and_values();
    let req = WalkRequest {
        header: Header::now(seq, 0),
        kind,
        _pad: 0,
        values,
    };
    validate_walk_request(&req, None)
        .map_err(|e| ProbeError::Usage(format!("walk {}: {e}", command.describe())))?;
    Ok(req)
}

/// A sequence newer than any an earlier `wbc-probe walk` (or any other sender following
/// the same rule, such as `wbc_channels.send_walk`) has sent: the controller refuses a
/// request whose `header.seq` is not newer than the last one it took from the channel, from
/// whichever sender. A counter would start again at 1 in every invocation and be refused
/// after the first; `CLOCK_MONOTONIC` in ns increases across processes and never steps back
/// (the wall clock may, under NTP), and every sender on the channel shares it: iceoryx2 is
/// shared memory, so they all run on one machine. A controller restarted forgets the last
/// sequence, so a reboot (which restarts the clock) needs nothing either.
pub fn fresh_seq() -> u64 {
    monotonic_ns().max(1)
}

/// Sends the command and waits until the controller has read it. Fails on a non-finite
/// value (usage), when no one subscribes to the walk channel within `opts.wait`, or when
/// the controller does not tick after the request within `opts.wait` (a lock-stepped
/// controller without a plant, or a subscriber that is not a controller).
pub fn run(opts: &WalkOptions) -> Result<WalkSent, ProbeError> {
    // Checked before any channel is opened: a bad value exits without touching the system.
    let mut req = request(opts.command, fresh_seq())?;
    let service = opts.names.service_name(Channel::Walk);
    let node = create_node("wbc-probe-walk")?;
    // Subscribed before publishing, so that the ticks after the request are all seen.
    let tele_rx = telemetry(&node, &opts.names)?.subscriber()?;
    let walk_tx = walk_request(&node, &opts.names)?.publisher()?;

    let deadline = monotonic_ns() + u64::try_from(opts.wait.as_nanos()).unwrap_or(u64::MAX);
    // A publish reaches the subscribers connected at that moment; 0 receivers means no
    // controller listens on this prefix (yet) and the request went nowhere, so sending the
    // same request (same sequence) again cannot make the controller take it twice.
    let receivers = loop {
        let n = walk_tx.publish(&req)?;
        if n > 0 {
            break n;
        }
        if monotonic_ns() >= deadline {
            return Err(ProbeError::Other(format!(
                "no controller subscribes to {service} within {:.1} s: is the controller running with controller \
                 prefix {}?",
                opts.wait.as_secs_f64(),
                opts.names.controller()
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
        // The stamp says when the request left, not when the probe started waiting.
        req.header = Header::now(req.header.seq, 0);
    };

    // iceoryx2 discards a sample still queued for a subscriber when its publisher goes
    // away, so the probe must not exit before the controller read the request. The
    // controller reads its inputs at the start of a tick and publishes its telemetry (seq =
    // its tick count) at the end. The newest telemetry after the publish is of a tick L;
    // tick L + 1 may have read its inputs before the publish, but tick L + 2 began after
    // L + 1 ended, which was after that read: its telemetry proves a read with the request
    // queued. Without any telemetry yet, the first one seen, F, may be of a tick that began
    // before the publish, and F + 1 is the proof.
    let mut tele = Telemetry::zeroed();
    let mut target = (tele_rx.latest_into(&mut tele)? > 0).then(|| tele.header.seq + 2);
    loop {
        if tele_rx.latest_into(&mut tele)? > 0 {
            let t = *target.get_or_insert(tele.header.seq + 1);
            if tele.header.seq >= t {
                break;
            }
        }
        if monotonic_ns() >= deadline {
            return Err(ProbeError::Other(format!(
                "the request on {service} was delivered to {receivers} subscriber(s), but no controller ticked on {} \
                 within {:.1} s (a lock-stepped controller without a plant, or no controller on this prefix?): the \
                 request may be lost",
                opts.names.service_name(Channel::Telemetry),
                opts.wait.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    Ok(WalkSent {
        request: req,
        receivers,
        controller_tick: tele.header.seq,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_carry_the_kind_and_values_of_their_command() {
        let r = request(WalkCommand::Goal([1.0, -0.5, 1.5]), 7).unwrap();
        assert_eq!(
            (r.header.seq, r.kind, r._pad, r.values),
            (7, WALK_GOAL, 0, [1.0, -0.5, 1.5])
        );
        let r = request(WalkCommand::Velocity([0.1, 0.0, -0.2]), 8).unwrap();
        assert_eq!((r.kind, r.values), (WALK_VELOCITY, [0.1, 0.0, -0.2]));
        let r = request(WalkCommand::Stop, 9).unwrap();
        assert_eq!((r.kind, r.values), (WALK_STOP, [0.0; 3]));
        assert!(r.header.stamp_ns > 0);
    }

    /// The command line refuses a non-finite value already; the library, which tests and
    /// other tools call directly, refuses it too, as a usage error naming the component.
    #[test]
    fn non_finite_values_are_usage_errors() {
        for (i, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
            .into_iter()
            .enumerate()
        {
            let mut v = [0.1, 0.0, 0.0];
            v[i] = bad;
            for cmd in [WalkCommand::Goal(v), WalkCommand::Velocity(v)] {
                let e = request(cmd, 1).unwrap_err();
                assert!(e.is_usage(), "{e}");
                let text = e.to_string();
                assert!(text.contains(&format!("values[{i}] is not finite")), "{text}");
            }
        }
        // The run refuses it before opening any channel (no such prefix is ever created).
        let opts = WalkOptions {
            names: ChannelNames::unique_for_test("walk-nan"),
            command: WalkCommand::Velocity([f64::NAN, 0.0, 0.0]),
            wait: Duration::from_millis(10),
        };
        assert!(run(&opts).unwrap_err().is_usage());
    }

    #[test]
    fn fresh_sequences_increase() {
        let a = fresh_seq();
        std::thread::sleep(Duration::from_millis(1));
        assert!(fresh_seq() > a && a > 0);
    }
}
