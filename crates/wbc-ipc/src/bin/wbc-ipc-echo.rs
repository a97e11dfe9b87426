//! `wbc-ipc-echo`: a stand-in controller over the real channels.
//!
//! Subscribes to the joint info, joint state and the four F/T channels, and answers every
//! valid state with a torque command that echoes the state's `seq` and stamp, then
//! notifies the torque event — the controller's half of the lock-step protocol, without
//! any dynamics. Used by the two-process test of wbc-ipc, and handy to exercise a plant.
//!
//! The torque is a fixed, checkable function of the inputs:
//! `tau[i] = -position[i] + left_foot.wrench[2]` (the left-foot F/T sample of the same
//! `seq`), so a test can tell that state and F/T were matched by sequence number.
//!
//! Usage: `wbc-ipc-echo [--robot /icub] [--controller /wbc] [--count N] [--idle-ms MS]`.
//! Prints `ready n=<joints> checksum=<hex>` once subscribed and the joint info is known,
//! and `done echoed=<n> rejected=<n> ft_missing=<n>` on exit (after `N` echoes, or after
//! `MS` milliseconds without a state). Exit status 0 on a normal end, 2 on bad usage,
//! 1 on an IPC error.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use wbc_ipc::{
    create_node, joint_info, joint_state, state_event, torque_command, torque_event, validate_joint_state,
    ChannelNames, FtInputs, FtSensor, Header, IpcError, JointInfo, JointState, RejectCounters, TorqueCommand,
    MAX_JOINTS,
};

struct Args {
    robot: String,
    controller: String,
    count: u64,
    idle: Duration,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        robot: wbc_ipc::DEFAULT_ROBOT_PREFIX.to_owned(),
        controller: wbc_ipc::DEFAULT_CONTROLLER_PREFIX.to_owned(),
        count: u64::MAX,
        idle: Duration::from_secs(5),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--robot" => args.robot = value()?,
            "--controller" => args.controller = value()?,
            "--count" => args.count = value()?.parse().map_err(|e| format!("--count: {e}"))?,
            "--idle-ms" => {
                let ms: u64 = value()?.parse().map_err(|e| format!("--idle-ms: {e}"))?;
                args.idle = Duration::from_millis(ms);
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(args)
}

struct Summary {
    echoed: u64,
    rejected: RejectCounters,
    ft_missing: u64,
}

fn run(args: &Args, out: &mut impl Write) -> Result<Summary, IpcError> {
    let names = ChannelNames::new(&args.robot, &args.controller)?;
    let node = create_node("wbc-ipc-echo")?;
    let info_rx = joint_info(&node, &names)?.subscriber()?;
    let state_rx = joint_state(&node, &names)?.subscriber()?;
    let state_wait = state_event(&node, &names)?.listener()?;
    let mut ft = FtInputs::new(&node, &names)?;
    let torque_tx = torque_command(&node, &names)?.publisher()?;
    let torque_notify = torque_event(&node, &names)?.notifier()?;

    let mut summary = Summary {
        echoed: 0,
        rejected: RejectCounters::default(),
        ft_missing: 0,
    };

    // The joint info has a history of one, so it is there as soon as we subscribe if
    // the plant published it; wait for it otherwise.
    let mut info = JointInfo::zeroed();
    let start = Instant::now();
    while info_rx.latest_into(&mut info)? == 0 {
        if start.elapsed() > args.idle {
            return Ok(summary);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let n = info.len();
    // A failed write to stdout means the parent went away: nothing useful to do.
    let _ = writeln!(out, "ready n={n} checksum={:#018x}", info.names_checksum);
    let _ = out.flush();

    let mut state = JointState::zeroed();
    let mut last_seq = None;
    let mut seq_out = 0u64;
    while summary.echoed < args.count {
        if !state_wait.wait_timeout(args.idle)? {
            break;
        }
        ft.poll()?;
        if state_rx.latest_into(&mut state)? == 0 {
            continue;
        }
        if summary
            .rejected
            .check(validate_joint_state(&state, n, info.names_checksum, last_seq))
            .is_err()
        {
            continue;
        }
        last_seq = Some(state.header.seq);
        // The plant publishes F/T before the state, so they must already be here.
        let Some(lf) = ft.get(FtSensor::LeftFoot, state.header.seq) else {
            summary.ft_missing += 1;
            continue;
        };
        let mut cmd = TorqueCommand {
            state_seq: state.header.seq,
            state_stamp_ns: state.header.stamp_ns,
            n: state.n,
            names_checksum: state.names_checksum,
            flags: wbc_ipc::TORQUE_VALID,
            ..TorqueCommand::zeroed()
        };
        for i in 0..n.min(MAX_JOINTS) {
            cmd.tau[i] = -state.position[i] + lf.wrench[2];
        }
        seq_out += 1;
        cmd.header = Header::now(seq_out, state.header.sim_time_ns);
        torque_tx.publish(&cmd)?;
        torque_notify.notify()?;
        summary.echoed += 1;
    }
    Ok(summary)
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("wbc-ipc-echo: {e}");
            return ExitCode::from(2);
        }
    };
    let mut out = std::io::stdout().lock();
    match run(&args, &mut out) {
        Ok(s) => {
            let _ = writeln!(
                out,
                "done echoed={} rejected={} ft_missing={}",
                s.echoed,
                s.rejected.total(),
                s.ft_missing
            );
            if s.rejected.total() > 0 {
                eprintln!("wbc-ipc-echo: {}", s.rejected);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("wbc-ipc-echo: {e}");
            ExitCode::FAILURE
        }
    }
}
