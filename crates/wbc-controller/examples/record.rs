//! Records the controller's telemetry and the robot's joint states as CSV, for tuning:
//! `cargo run --release -p wbc-controller --example record -- ROBOT_PREFIX CTRL_PREFIX OUT.csv SECONDS`.

use std::io::Write;
use std::time::{Duration, Instant};

use wbc_ipc::{create_node, joint_state, telemetry, ChannelNames, JointState};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 5 {
        return Err("usage: record ROBOT_PREFIX CTRL_PREFIX OUT.csv SECONDS".into());
    }
    let names = ChannelNames::new(&args[1], &args[2])?;
    let seconds: f64 = args[4].parse()?;
    let node = create_node("wbc-record")?;
    let tele_rx = telemetry(&node, &names)?.subscriber()?;
    let state_rx = joint_state(&node, &names)?.subscriber()?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(&args[3])?);
    writeln!(
        out,
        "seq,sim_s,ctrl_state,fault,blend,com_x,com_y,com_z,ref_x,ref_y,ref_z,fl_z,fr_z,fl_ref_z,fr_ref_z,compute_us,tau..."
    )?;
    let mut last_state = JointState::zeroed();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        while let Some(s) = state_rx.receive()? {
            last_state = s;
        }
        while let Some(t) = tele_rx.receive()? {
            write!(
                out,
                "{},{:.4},{},{},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.2},{:.2},{:.2},{:.2},{}",
                t.state_seq,
                t.state_sim_time_ns as f64 * 1e-9,
                t.controller_state,
                t.fault,
                t.blend,
                t.com[0],
                t.com[1],
                t.com[2],
                t.com_ref[0],
                t.com_ref[1],
                t.com_ref[2],
                t.wrench_meas[2],
                t.wrench_meas[8],
                t.wrench_ref[2],
                t.wrench_ref[8],
                (t.compute_end_ns - t.compute_start_ns) / 1000
            )?;
            for v in &t.tau[..t.n as usize] {
                write!(out, ",{v:.3}")?;
            }
            for v in &last_state.velocity[..last_state.n as usize] {
                write!(out, ",{v:.3}")?;
            }
            for v in &last_state.torque[..last_state.n as usize] {
                write!(out, ",{v:.3}")?;
            }
            writeln!(out)?;
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    Ok(())
}
