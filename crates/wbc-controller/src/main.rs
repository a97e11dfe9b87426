//! `wbc-controller`: the whole-body balancing daemon.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use clap::Parser;
use tracing::{info, warn};
use wbc_controller::run::run;
use wbc_controller::systemd::{self, LoopHealth};
use wbc_controller::{check_controller, Daemon, LoadedConfig, LoopMode, SafeReason};
use wbc_ipc::ChannelNames;
use wbc_rt::Failure;

/// Whole-body balancing controller for the iCub: waits for the robot, checks it, asks for
/// torque mode, blends in and balances at the loop rate; goes safe (asks for position
/// hold, stops commanding torques) on stale or bad inputs, joint limits, an infeasible
/// wrench distribution, robot faults or missed deadlines. SIGTERM/SIGINT: go safe, then
/// exit 0. See docs/controller.md.
///
/// Exit status: 0 after a stop by signal or the end of --duration, 1 on a runtime error
/// (channels, a robot whose joints do not match), 2 on a bad command line or
/// configuration, 3 when --duration ended after the controller had gone safe for a fault.
#[derive(Debug, Parser)]
#[command(name = "wbc-controller", version)]
struct Cli {
    /// Configuration file (TOML), e.g. config/controller.toml.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Loop: `periodic` (absolute-time sleeps at loop.rate_hz), `event` (a tick per robot
    /// state), `lockstep` (answer every state; deterministic with `wbc-plant --mode
    /// lockstep`). Overrides loop.mode.
    #[arg(long, value_name = "MODE", value_enum)]
    mode: Option<LoopMode>,
    /// Stop after S seconds (robot time in lockstep, wall-clock time otherwise): go safe,
    /// ask for position hold, exit.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Robot prefix of the channel names (overrides channels.robot_prefix).
    #[arg(long, value_name = "ROBOT")]
    prefix: Option<String>,
    /// Controller prefix of the channel names (overrides channels.controller_prefix).
    #[arg(long, value_name = "CTRL")]
    controller_prefix: Option<String>,
    /// Check the configuration and the model (joints, frames, the law can be built), print
    /// a summary and exit; touches no channel.
    #[arg(long)]
    check_config: bool,
}

fn main() -> ExitCode {
    // The journal adds its own time stamps and does not render colours.
    wbc_rt::init_logging(systemd::enabled());
    let cli = Cli::parse();
    wbc_rt::exit_code!(real_main(cli))
}

fn real_main(cli: Cli) -> Result<ExitCode, Failure> {
    let loaded = LoadedConfig::from_file(&cli.config).map_err(|e| Failure::Usage(e.to_string()))?;
    let mut cfg = loaded.config.clone();
    if let Some(d) = cli.duration {
        if !(d.is_finite() && d >= 0.0) {
            return Err(Failure::Usage(format!("--duration must be seconds ≥ 0, got {d}")));
        }
    }
    if let Some(m) = cli.mode {
        cfg.loop_.mode = m;
    }
    if let Some(p) = &cli.prefix {
        cfg.channels.robot_prefix = p.clone();
    }
    if let Some(p) = &cli.controller_prefix {
        cfg.channels.controller_prefix = p.clone();
    }
    let names = ChannelNames::new(&cfg.channels.robot_prefix, &cfg.channels.controller_prefix)
        .map_err(|e| Failure::Usage(format!("channel prefixes: {e}")))?;
    let model = loaded.load_model().map_err(|e| Failure::Usage(e.to_string()))?;
    for w in &model.urdf().warnings {
        warn!("{w}");
    }
    let reason = cfg.control.sole_frame_reason.trim();
    if !reason.is_empty() {
        warn!("control.sole_frame_reason: the soles are not checked to be feet: {reason}");
    }

    if cli.check_config {
        print_check(&cli, &loaded, &cfg, &model, &names)?;
        return Ok(ExitCode::SUCCESS);
    }

    let stop = wbc_rt::stop_on_signals().map_err(|e| Failure::Runtime(e.to_string()))?;
    let health = Arc::new(LoopHealth::default());
    let mode = cfg.loop_.mode;
    let realtime = cfg.realtime.clone();
    let mut daemon = Daemon::new(cfg, model, mode, names.clone(), health.clone())
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    // Started before the real-time settings, so that it does not inherit SCHED_FIFO.
    let notifier = systemd::spawn(health.clone());
    let (warnings, applied) =
        wbc_rt::thread::apply_realtime(realtime.priority, realtime.cpu, realtime.mlockall);
    for w in &warnings {
        warn!("{w}");
    }
    for a in &applied {
        info!("{a}");
    }
    info!(
        "{} loop at {} Hz; robot {}, controller {}; waiting for the robot",
        mode.name(),
        daemon.config().loop_.rate_hz,
        names.robot(),
        names.controller()
    );
    systemd::ready("waiting for the robot");

    let result = run(&mut daemon, &stop, cli.duration);
    systemd::stopping();
    health.done.store(true, Ordering::Relaxed);
    if let Some(h) = notifier {
        let _ = h.join();
    }
    let summary = format!(
        "{} ticks, {} deadline misses, {}, {} F/T missing",
        daemon.ticks(),
        daemon.deadline_misses(),
        daemon.rejects(),
        daemon.ft_missing()
    );
    match result {
        Ok(end) => {
            info!("stopped: {summary}");
            match (end.stopped_by, end.fault) {
                (SafeReason::DurationElapsed, Some(fault)) => {
                    warn!(
                        "the run ended after the controller had gone safe ({})",
                        SafeReason::describe_code(fault as u32)
                    );
                    Ok(ExitCode::from(3))
                }
                _ => Ok(ExitCode::SUCCESS),
            }
        }
        Err(e) => {
            daemon.emergency_position_hold();
            Err(Failure::Runtime(format!("{e} ({summary})")))
        }
    }
}

/// `--check-config`: builds the law from the configuration and the model and prints what
/// it would run; touches no channel.
fn print_check(
    cli: &Cli,
    loaded: &LoadedConfig,
    cfg: &wbc_controller::config::ControllerConfig,
    model: &wbc_dynamics::Model,
    names: &ChannelNames,
) -> Result<(), Failure> {
    let ctrl =
        check_controller(cfg, model).map_err(|e| Failure::Usage(format!("{}: {e}", cli.config.display())))?;
    let locked: Vec<&str> = model
        .joint_names()
        .iter()
        .filter(|n| !cfg.model.controlled_joints.contains(n))
        .map(|s| s.as_str())
        .collect();
    println!("{}: OK", cli.config.display());
    println!(
        "model: {} ({} joints, {:.3} kg)",
        loaded
            .model_path()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        model.njoints(),
        model.total_mass()
    );
    println!(
        "controlled: {} joints; locked: {}",
        ctrl.model().njoints(),
        locked.join(", ")
    );
    let limits: Vec<String> = ctrl
        .model()
        .joint_names()
        .iter()
        .zip(ctrl.torque_limits())
        .map(|(n, l)| format!("{n} {l}"))
        .collect();
    println!("torque limits (N·m): {}", limits.join(", "));
    println!(
        "loop: {} at {} Hz; channels {} / {}",
        cfg.loop_.mode.name(),
        cfg.loop_.rate_hz,
        names.robot(),
        names.controller()
    );
    let plan = &cfg.control.sequence;
    let stances: Vec<&str> = plan
        .steps
        .iter()
        .map(|s| match s.stance {
            wbc_control::config::Support::Left => "left",
            wbc_control::config::Support::Right => "right",
        })
        .collect();
    // The last line is for scripts (scripts/demo sizes its run with it).
    println!(
        "contact plan: {} step(s) on {}",
        stances.len(),
        if stances.is_empty() {
            "-".to_string()
        } else {
            stances.join(", ")
        }
    );
    println!("plan_s {:.3}", plan.planned_duration());
    Ok(())
}
