//! `wbc-model`: inspect a robot model and evaluate its dynamics for cross-checking.
//! Usage and formats: docs/wbc-model.md.

mod error;
mod eval;
mod info;
mod load;
mod states;

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use serde::Serialize;
use wbc_dynamics::{FrameId, Model, VelocityConvention};

use crate::error::{with_hint, CliError};
use crate::eval::{dof_names, Evaluator};
use crate::load::ModelArgs;

const EXIT_CODES: &str = "\
Exit status: 0 on success, 2 for a usage error or bad input (model file, states file, \
names, numbers), 1 for any other failure (e.g. the output cannot be written).

Formats and examples: docs/wbc-model.md.";

#[derive(Debug, Parser)]
#[command(
    name = "wbc-model",
    version,
    about = "Inspect a floating-base robot model (URDF) and evaluate its dynamics",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the degrees of freedom, the joints and their limits, the total mass, the soles,
    /// the sensors and the locked joints of a model.
    Info {
        #[command(flatten)]
        model: ModelArgs,
        /// Print JSON instead of text (every sensor listed; infinite limits are null).
        #[arg(long)]
        json: bool,
        /// List every IMU, accelerometer and gyroscope instead of a count per link.
        #[arg(long)]
        all_sensors: bool,
    },
    /// Print, as JSON, the mass matrix, bias and gravity forces, inverse dynamics, centre of
    /// mass, centroidal momentum and frame Jacobians of each state in a file.
    #[command(long_about = EVAL_ABOUT)]
    Eval {
        #[command(flatten)]
        model: ModelArgs,
        /// JSON file of states (`-` reads standard input); see docs/wbc-model.md.
        #[arg(long, value_name = "STATES.json")]
        states: String,
        /// Base velocity convention of the input base velocity and acceleration and of every
        /// output that depends on it.
        #[arg(long, value_enum, default_value_t = Convention::Body)]
        convention: Convention,
        /// Frames to report (replaces the file's "frames"). Default: the file's list, else
        /// every frame named *_sole. `--frames ''` reports none.
        #[arg(long, value_name = "F1,F2,...", value_delimiter = ',')]
        frames: Option<Vec<String>>,
        /// Scale a base quaternion whose norm is not 1 to unit length, with a warning on
        /// stderr, instead of rejecting the state.
        #[arg(long)]
        normalize_quaternions: bool,
        /// Indent the JSON output.
        #[arg(long)]
        pretty: bool,
    },
}

const EVAL_ABOUT: &str = "\
Print, as JSON, the model's quantities for each state in a file, so that they can be \
compared with another library (Pinocchio, iDynTree, …).

Input: {\"frames\": [..], \"states\": [{\"base_position\": [x,y,z], \"base_orientation_xyzw\": \
[x,y,z,w], \"joint_positions\": {NAME: q, ..}, \"base_velocity\": [vx,vy,vz,wx,wy,wz], \
\"joint_velocities\": {..}, \"base_acceleration\": [..], \"joint_accelerations\": {..}, \
\"label\": \"..\"}]}. joint_positions must name every free joint of the model; every other \
field is optional (base at the origin with identity orientation, rates zero; a joint left \
out of joint_velocities or joint_accelerations has rate zero). Unknown fields and names are \
errors. A base quaternion must be unit to within 1e-6 (it is then rescaled to exactly unit); \
otherwise the state is rejected, unless --normalize-quaternions. Joint limits are not \
checked.

Conventions: body (default, Pinocchio's LOCAL): base linear velocity of the base origin and \
angular velocity in base axes. mixed: the same two vectors in world axes. The base velocity \
and acceleration are read in the chosen convention, and mass_matrix, bias_forces, \
gravity_forces, inverse_dynamics (= M a + h), centroidal_momentum_matrix, com_jacobian, the \
frame Jacobians and the bias terms are given in it. Frame Jacobian rows: linear velocity of \
the frame origin, then angular velocity, world axes. Momentum: about the CoM, world axes, \
linear first. Output columns follow \"dof_names\".";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Convention {
    /// Base velocity in base axes (Pinocchio's LOCAL).
    Body,
    /// Base velocity of the base origin in world axes (iDynTree's MIXED).
    Mixed,
}

impl From<Convention> for VelocityConvention {
    fn from(c: Convention) -> Self {
        match c {
            Convention::Body => VelocityConvention::Body,
            Convention::Mixed => VelocityConvention::Mixed,
        }
    }
}

#[derive(Serialize)]
struct EvalOutput<'a> {
    generator: String,
    model: String,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    locked_joints: BTreeMap<&'a str, f64>,
    velocity_convention: &'static str,
    gravity: [f64; 3],
    dof_names: Vec<String>,
    results: Results<'a>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wbc-model: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Info {
            model,
            json,
            all_sensors,
        } => {
            let m = model.load()?;
            let info = info::Info::of(&m, &model.path().display().to_string());
            let text = if json {
                let mut t = serde_json::to_string_pretty(&info).map_err(to_output_error)?;
                t.push('\n');
                t
            } else {
                info.text(all_sensors)
            };
            write_stdout(&text)
        }
        Command::Eval {
            model,
            states,
            convention,
            frames,
            normalize_quaternions,
            pretty,
        } => {
            let m = model.load()?;
            let (file, source) = states::read(&states)?;
            let wanted: Vec<String> = match (frames, file.frames) {
                (Some(cli), _) => cli,
                (None, Some(f)) => f,
                (None, None) => default_frames(&m),
            };
            let frames = resolve_frames(&m, &wanted, &source)?;

            let mut warn = |w: String| eprintln!("wbc-model: warning: {source}: {w}");
            let resolved: Vec<states::State> = file
                .states
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    states::resolve(
                        &m,
                        s,
                        &format!("{source}: states[{i}]"),
                        normalize_quaternions,
                        &mut warn,
                    )
                })
                .collect::<Result<_, _>>()?;

            // Two passes, so that nothing but one state's result is ever held: the first
            // refuses a state whose result is not finite before anything is written, the
            // second evaluates again and streams each result to the output (20 000 states
            // took 1.1 GB when the results and their text were collected first).
            let mut evaluator = Evaluator::new(&m, convention.into(), frames);
            for (i, s) in resolved.iter().enumerate() {
                if let Some(what) = evaluator.evaluate(s).non_finite() {
                    return Err(CliError::Input(format!(
                        "{source}: states[{i}]: {what} is not finite (a number in the state or the model is \
                         beyond any physical range)"
                    )));
                }
            }
            let out = EvalOutput {
                generator: format!("wbc-model {}", env!("CARGO_PKG_VERSION")),
                model: model.path().display().to_string(),
                locked_joints: m.locked_joints().iter().map(|(n, q)| (n.as_str(), *q)).collect(),
                velocity_convention: VelocityConvention::from(convention).name(),
                gravity: [m.gravity().x, m.gravity().y, m.gravity().z],
                dof_names: dof_names(&m),
                results: Results {
                    evaluator: RefCell::new(evaluator),
                    states: &resolved,
                },
            };
            let mut w = std::io::BufWriter::new(std::io::stdout().lock());
            if pretty {
                serde_json::to_writer_pretty(&mut w, &out)
            } else {
                serde_json::to_writer(&mut w, &out)
            }
            .map_err(to_output_error)?;
            w.write_all(b"\n")
                .and_then(|()| w.flush())
                .map_err(CliError::Output)
        }
    }
}

/// The results, evaluated one at a time as they are written.
struct Results<'a> {
    evaluator: RefCell<Evaluator<'a>>,
    states: &'a [states::State],
}

impl Serialize for Results<'_> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = serializer.serialize_seq(Some(self.states.len()))?;
        let mut evaluator = self.evaluator.borrow_mut();
        for s in self.states {
            seq.serialize_element(&evaluator.evaluate(s))?;
        }
        seq.end()
    }
}

fn to_output_error(e: serde_json::Error) -> CliError {
    CliError::Output(std::io::Error::other(e))
}

fn write_stdout(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(CliError::Output)
}

/// The contact frames: every frame named `*_sole`, once each.
fn default_frames(model: &Model) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for f in model.frames() {
        if f.name.ends_with("_sole") && !names.contains(&f.name) {
            names.push(f.name.clone());
        }
    }
    names
}

/// Frame ids of `names` (empty names skipped, repeats dropped); every unknown name is
/// reported at once.
fn resolve_frames(model: &Model, names: &[String], source: &str) -> Result<Vec<(String, FrameId)>, CliError> {
    let mut out: Vec<(String, FrameId)> = Vec::new();
    let mut unknown = Vec::new();
    for name in names.iter().map(|n| n.trim()).filter(|n| !n.is_empty()) {
        if out.iter().any(|(n, _)| n == name) {
            continue;
        }
        match model.frame_id(name) {
            Ok(id) => out.push((name.to_string(), id)),
            Err(_) => unknown.push(with_hint(name, model.frames().iter().map(|f| f.name.as_str()))),
        }
    }
    if unknown.is_empty() {
        Ok(out)
    } else {
        Err(CliError::Input(format!(
            "{source}: the model has no frame named {} (frames come from --frames or the file's \"frames\")",
            unknown.join(", ")
        )))
    }
}
