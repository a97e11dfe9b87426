//! `wbc-plant`: the emulated iCub behind the wbc channels.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use tracing::{info, warn};
use wbc_dynamics::Model;
use wbc_ipc::ChannelNames;
use wbc_plant::config::{ConfigError, KeyError};
use wbc_plant::run::{run, RunOptions};
use wbc_plant::{LoadedConfig, Plant, PlantError, TimeMode};
use wbc_rt::Failure;

/// The emulated iCub: a floating-base simulation of the whole robot standing on a flat
/// floor, publishing encoders, joint torques and F/T sensors and taking torque commands,
/// control-mode requests and pushes over iceoryx2, like the real robot's control boards.
///
/// The robot starts in position mode holding its initial posture. See docs/plant.md.
#[derive(Debug, Parser)]
#[command(name = "wbc-plant", version)]
struct Cli {
    /// Configuration file (TOML); its `model` is relative to its directory. Without it,
    /// the built-in defaults (those of config/plant.toml) and the shipped model
    /// models/iCubGenova04/model.urdf of the current directory.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Pacing: `realtime` (1 kHz wall clock), `lockstep` (wait for the controller's answer
    /// to every state), `fast` (as fast as possible). Overrides `time.mode`.
    #[arg(long, value_name = "MODE", value_enum)]
    mode: Option<TimeMode>,
    /// Simulated seconds to run; without it, run until SIGINT/SIGTERM.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Write a JSON summary of the run to FILE at the end.
    #[arg(long, value_name = "FILE.json")]
    summary: Option<PathBuf>,
    /// Robot prefix of the channel names (`{prefix}/joints/state:o`, …); overrides
    /// `channels.robot_prefix` (default /icub).
    #[arg(long, value_name = "PREFIX")]
    prefix: Option<String>,
    /// Controller prefix (the torque commands come from `{controller-prefix}/torques:o`);
    /// overrides `channels.controller_prefix` (default /wbc).
    #[arg(long, value_name = "PREFIX")]
    controller_prefix: Option<String>,
    /// Lock-step: give up if no controller answers the first state within S seconds
    /// (default: wait forever; overrides `time.lockstep_start_timeout_s`).
    #[arg(long, value_name = "S")]
    lockstep_start_timeout: Option<f64>,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
}

fn seconds(what: &str, s: f64) -> Result<Duration, String> {
    Duration::try_from_secs_f64(s).map_err(|_| {
        format!(
            "{what} must be a non-negative number of seconds, got {}",
            wbc_plant::config::num(s)
        )
    })
}

fn main() -> ExitCode {
    wbc_rt::init_logging(false);
    let cli = Cli::parse();
    wbc_rt::exit_code!(real_main(cli).map(|()| ExitCode::SUCCESS))
}

fn real_main(cli: Cli) -> Result<(), Failure> {
    let loaded = match &cli.config {
        Some(p) => LoadedConfig::from_file(p).map_err(|e| Failure::Usage(e.to_string()))?,
        None => LoadedConfig::defaults(),
    };
    if cli.print_config {
        return print_config(&loaded);
    }
    let config = &loaded.config;
    let mode = cli.mode.unwrap_or(config.time.mode);
    if let Some(d) = cli.duration {
        if !(d.is_finite() && d >= 0.0) {
            return Err(Failure::Usage(format!(
                "--duration must be a number of seconds ≥ 0, got {d}"
            )));
        }
    }
    if let Some(t) = cli.lockstep_start_timeout {
        // The same range as time.lockstep_start_timeout_s in the file: -1 or NaN would
        // otherwise mean "wait forever" without a word.
        if !(t.is_finite() && (0.0..=wbc_plant::config::MAX_WAIT_S).contains(&t)) {
            return Err(Failure::Usage(format!(
                "--lockstep-start-timeout must be a number of seconds in [0, {}] (0: wait forever), got {}",
                wbc_plant::config::MAX_WAIT_S,
                wbc_plant::config::num(t)
            )));
        }
    }
    let start_timeout = cli
        .lockstep_start_timeout
        .unwrap_or(config.time.lockstep_start_timeout);
    let lockstep_start_timeout = if start_timeout > 0.0 {
        Some(seconds("--lockstep-start-timeout", start_timeout).map_err(Failure::Usage)?)
    } else {
        None
    };
    let robot = cli.prefix.as_deref().unwrap_or(&config.channels.robot_prefix);
    let controller = cli
        .controller_prefix
        .as_deref()
        .unwrap_or(&config.channels.controller_prefix);
    let names = ChannelNames::new(robot, controller).map_err(|e| Failure::Usage(e.to_string()))?;

    let model_path = loaded.model_path().map_err(|e| Failure::Usage(e.to_string()))?;
    let t0 = Instant::now();
    let options = wbc_dynamics::UrdfOptions {
        allow_nonphysical_inertia: config.allow_nonphysical_inertia,
    };
    let model =
        Model::from_urdf_file_with(&model_path, options).map_err(|e| Failure::Usage(e.to_string()))?;
    for w in &model.urdf().warnings {
        warn!("{w}");
    }
    let reason = config.contact.sole_frame_reason.trim();
    if !reason.is_empty() {
        warn!("contact.sole_frame_reason: the soles are not checked to be feet: {reason}");
    }
    let mut plant = Plant::new(model, config).map_err(|e| match e {
        PlantError::Config(k) => Failure::Usage(located(&loaded, &k).to_string()),
        other => Failure::Usage(other.to_string()),
    })?;
    log_setup(&plant, &model_path, t0.elapsed());

    let stop = wbc_rt::stop_on_signals().map_err(|e| Failure::Runtime(e.to_string()))?;
    let opts = RunOptions {
        mode,
        duration: cli.duration,
        names,
        lockstep_timeout: seconds("time.lockstep_timeout_s", config.time.lockstep_timeout)
            .map_err(Failure::Usage)?,
        lockstep_start_timeout,
        joint_info_period: config.time.joint_info_period,
        real_time_factor: config.time.real_time_factor,
        stop,
        node_name: "wbc-plant".into(),
    };
    let summary = run(&mut plant, &opts).map_err(|e| Failure::Runtime(e.to_string()))?;
    info!(
        "ran {:.3} s of robot time in {:.3} s ({:.2}× real time); watchdog events {}, rejected messages {}",
        summary.sim_time_s,
        summary.wall_time_s,
        summary.real_time_factor,
        summary.watchdog_events,
        summary.rejected_messages.total
    );
    if summary.final_state.fell {
        warn!("the robot fell");
    }
    if let Some(path) = &cli.summary {
        let text = serde_json::to_string_pretty(&summary)
            .map_err(|e| Failure::Runtime(format!("cannot encode the summary: {e}")))?;
        std::fs::write(path, text + "\n")
            .map_err(|e| Failure::Runtime(format!("{}: cannot write the summary: {e}", path.display())))?;
    }
    if let Some(why) = &summary.diverged {
        return Err(Failure::Runtime(format!(
            "{why}; the last good state went out with the robot held and fallen{}",
            if cli.summary.is_some() {
                ", and the summary was written"
            } else {
                ""
            }
        )));
    }
    Ok(())
}

fn located(loaded: &LoadedConfig, e: &KeyError) -> ConfigError {
    loaded.error(e)
}

fn log_setup(plant: &Plant, model_path: &std::path::Path, took: Duration) {
    let m = plant.model();
    info!(
        "model {} ({} joints, {:.3} kg) ready in {:.0} ms",
        model_path.display(),
        m.njoints(),
        m.total_mass(),
        took.as_secs_f64() * 1e3
    );
    let held: Vec<&str> = plant
        .joints()
        .joints
        .iter()
        .filter(|j| j.advertised.is_none())
        .map(|j| j.name.as_str())
        .collect();
    info!("advertised joints: {}", plant.advertised_joints().join(", "));
    if !held.is_empty() {
        info!(
            "held at their initial position (not advertised): {}",
            held.join(", ")
        );
    }
    for (name, old, new) in &plant.initial_posture().adjusted {
        info!("leveling the soles moved {name} from {old:.4} to {new:.4} rad");
    }
    for f in plant.feet() {
        let from = if f.rect_from_config {
            "contact.sole_x, sole_y".to_string()
        } else {
            format!("collision box of {}", f.link_name)
        };
        info!(
            "sole {}: x ∈ [{:.4}, {:.4}] m, y ∈ [{:.4}, {:.4}] m ({from})",
            f.sole_name, f.rect[0], f.rect[1], f.rect[2], f.rect[3]
        );
    }
    let t = plant.truth();
    info!(
        "standing: base at ({:.4}, {:.4}, {:.4}) m, normal forces {:.1} N / {:.1} N",
        t.base_position[0],
        t.base_position[1],
        t.base_position[2],
        t.contact_wrench[0][2],
        t.contact_wrench[1][2]
    );
}

fn print_config(loaded: &LoadedConfig) -> Result<(), Failure> {
    let text = toml::to_string(&loaded.config)
        .map_err(|e| Failure::Runtime(format!("cannot encode the configuration: {e}")))?;
    let model = match loaded.model_path() {
        Ok(p) => p.display().to_string(),
        Err(e) => format!("none ({e})"),
    };
    println!("# effective configuration; model: {model}\n{text}");
    Ok(())
}
