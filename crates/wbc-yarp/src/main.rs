//! `wbc-yarp`: wbc's robot side for a YARP robot.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use wbc_rt::Failure;
use wbc_yarp::config::Loaded;

/// wbc's robot side for a YARP robot (the iCub). See docs/real-robot.md.
#[derive(Debug, Parser)]
#[command(name = "wbc-yarp", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Bridge the robot's YARP control boards and sensors to the wbc channels: publishes
    /// joint states, F/T and IMU samples, applies torque commands and mode requests. Runs
    /// until SIGINT/SIGTERM, which leave the joints in position mode.
    Bridge {
        /// Configuration file (TOML), e.g. config/yarp.toml.
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
        /// Check the configuration and exit (needs no YARP).
        #[arg(long)]
        check_config: bool,
    },
    /// Serve wbc's plant (wbc-plant, running in real time on the wbc channels) on YARP as
    /// an iCub: its control boards (controlBoard_nws_yarp), F/T and IMU servers
    /// (multipleanalogsensorsserver). Runs until SIGINT/SIGTERM.
    Robot {
        /// Configuration file (TOML), e.g. config/yarp-robot.toml.
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
        /// Check the configuration and exit (needs no YARP).
        #[arg(long)]
        check_config: bool,
    },
}

fn main() -> ExitCode {
    wbc_rt::init_logging(false);
    let cli = Cli::parse();
    wbc_rt::exit_code!(real_main(cli).map(|()| ExitCode::SUCCESS))
}

fn real_main(cli: Cli) -> Result<(), Failure> {
    let (config, check_config) = match cli.command {
        Command::Bridge { config, check_config } => (config, check_config),
        Command::Robot { config, check_config } => return robot_main(&config, check_config),
    };
    let loaded = Loaded::from_file(&config).map_err(|e| Failure::Usage(e.to_string()))?;
    if check_config {
        println!(
            "{}: {} joints on {} board(s), {} F/T sensor(s), {}",
            config.display(),
            loaded.config.joint_names().len(),
            loaded.config.boards.len(),
            loaded.config.ft.len(),
            if loaded.config.imu.is_some() {
                "IMU"
            } else {
                "no IMU"
            }
        );
        return Ok(());
    }
    bridge(&loaded)
}

fn robot_main(config: &std::path::Path, check_config: bool) -> Result<(), Failure> {
    let loaded = wbc_yarp::emulated_config::LoadedRobot::from_file(config)
        .map_err(|e| Failure::Usage(e.to_string()))?;
    if check_config {
        let c = &loaded.config;
        println!(
            "{}: YARP robot {}, {} part(s) with {} joints, {} F/T server(s), {}",
            config.display(),
            c.yarp.robot,
            c.parts.len(),
            c.parts.iter().map(|p| p.joints.len()).sum::<usize>(),
            c.ft_servers.len(),
            if c.imu.is_some() { "IMU" } else { "no IMU" }
        );
        return Ok(());
    }
    robot(&loaded)
}

#[cfg(not(wbc_yarp))]
fn robot(_loaded: &wbc_yarp::emulated_config::LoadedRobot) -> Result<(), Failure> {
    Err(Failure::Usage(wbc_yarp::BUILD_WITH_YARP.into()))
}

#[cfg(wbc_yarp)]
fn robot(loaded: &wbc_yarp::emulated_config::LoadedRobot) -> Result<(), Failure> {
    use wbc_ipc::ChannelNames;
    let c = &loaded.config.channels;
    let names = ChannelNames::new(&c.robot_prefix, &c.controller_prefix)
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let stop = wbc_rt::stop_on_signals().map_err(|e| Failure::Runtime(e.to_string()))?;
    let s = wbc_yarp::emulated::run(loaded, &names, stop)?;
    tracing::info!(
        "{} plant states served, {} torque commands sent, {} replaced an earlier one, {} repeated, {} mode requests ({} refused), {} torque timeouts, {} passes after a stall of this process; in torque mode the longest time between torque references {:.1} ms of robot time, {} gaps over half the timeout",
        s.states,
        s.commands,
        s.replacements,
        s.keep_alives,
        s.mode_requests,
        s.refused_modes,
        s.torque_timeouts,
        s.stalls,
        s.longest_gap_ns as f64 * 1e-6,
        s.long_gaps
    );
    Ok(())
}

#[cfg(not(wbc_yarp))]
fn bridge(_loaded: &Loaded) -> Result<(), Failure> {
    Err(Failure::Usage(wbc_yarp::BUILD_WITH_YARP.into()))
}

#[cfg(wbc_yarp)]
fn bridge(loaded: &Loaded) -> Result<(), Failure> {
    use tracing::info;
    use wbc_ipc::ChannelNames;
    use wbc_yarp::bridge::{run, BridgeOptions};
    use wbc_yarp::yarp::{OpenError, YarpRobot};

    let cfg = &loaded.config;
    let names = ChannelNames::new(&cfg.channels.robot_prefix, &cfg.channels.controller_prefix)
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let stop = wbc_rt::stop_on_signals().map_err(|e| Failure::Runtime(e.to_string()))?;
    // Before YARP is opened: its reader threads (the boards' state callbacks, which wake
    // the loop) inherit the policy.
    let r = &cfg.realtime;
    let (warnings, applied) = wbc_rt::thread::apply_realtime(r.priority, r.cpu, r.mlockall);
    for w in &warnings {
        tracing::warn!("{w}");
    }
    for a in &applied {
        info!("{a}");
    }
    let mut robot = YarpRobot::open(cfg).map_err(|e| match e {
        OpenError::Config(k) => Failure::Usage(loaded.error(&k).to_string()),
        OpenError::Robot(m) => Failure::Runtime(m),
    })?;
    let (lower, upper) = {
        let (l, u) = robot.limits();
        (l.to_vec(), u.to_vec())
    };
    let opts = BridgeOptions {
        names,
        stop,
        node_name: "wbc-yarp".into(),
    };
    let s = match run(&mut robot, &lower, &upper, cfg, &opts) {
        Ok(s) => s,
        Err(e) => {
            // Not closed: closing the YARP devices of a board that died can block, and
            // the process ends anyway (the OS closes its sockets).
            std::mem::forget(robot);
            return Err(Failure::Runtime(e.to_string()));
        }
    };
    info!(
        "{} states published, {} commands applied, {} \"no torque\" answers, {} rejected, {} watchdog events, {} torque modes lost by the boards, {} bad commands, {} refused mode requests; joints left in position mode",
        s.states, s.commands_applied, s.no_torque_answers, s.rejected_commands, s.watchdog_events, s.torque_mode_lost, s.bad_commands, s.refused_modes
    );
    info!("{}", s.overhead.text());
    Ok(())
}
