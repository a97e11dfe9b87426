//! `wbc-probe`: latency and timing inspector for the wbc channels. See docs/probe.md.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand, ValueEnum};
use wbc_ipc::ChannelNames;
use wbc_probe::jitter::JitterOptions;
use wbc_probe::latency::{LatencyOptions, Live};
use wbc_probe::ping::{Payload, Peer, PingOptions, Wake};
use wbc_probe::push::{PushOptions, Start};
use wbc_probe::record::{Format, RecordOptions};
use wbc_probe::serve::ServeOptions;
use wbc_probe::summarize::{AxisChoice, SummarizeOptions};
use wbc_probe::walk::{WalkCommand, WalkOptions};
use wbc_probe::{ProbeError, Stop};

/// Latency and timing inspector for the wbc channels.
///
/// Attaches to the running plant and controller as one more iceoryx2 subscriber. Every
/// wbc channel drops its oldest sample when a reader falls behind, so the probe never
/// slows the control loop down; it counts what it missed instead.
#[derive(Debug, Parser)]
#[command(name = "wbc-probe", version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Sensor-to-torque latency, compute time, loop period and jitter, deadline misses,
    /// rejected and stale inputs, message rates: p50/p99/p99.9/max, refreshed once a
    /// second on a terminal.
    ///
    /// "sensor -> torque published" is torque_publish_ns − state_stamp_ns from the
    /// controller's telemetry. "sensor -> probe receipt" is the probe's clock when it took
    /// the torque command − the state's stamp: a proxy of the moment the plant received it
    /// (the probe is woken by the same event as the plant). Only ticks in which the
    /// controller drives the joints (blending, balancing) count unless --all-states.
    /// Behind a robot bridge (wbc-yarp bridge), "bridge: sample -> state" and "bridge:
    /// command -> robot" are the bridge's own time on each path, from its
    /// {robot}/bridge/timing:o (empty behind a plant).
    Latency(LatencyArgs),
    /// The wbc services on this machine with their publishers and subscribers, and every
    /// iceoryx2 node, dead ones (left by a crash) marked.
    List(ListArgs),
    /// Telemetry (joined with the simulator's ground truth of the same tick) to CSV, with
    /// a fixed header and a NAME.meta.json sidecar (column units, joint names); or every
    /// channel to MCAP (--format mcap, or --mcap FILE beside the CSV).
    Record(RecordArgs),
    /// A Foxglove WebSocket server showing the run live: telemetry, joint states, F/T,
    /// ground truth, the robot's link transforms (/tf), a stick figure (/robot) and the
    /// contact forces (/contact_forces); the URDF as parameter /robot_description.
    ///
    /// Open Foxglove, "Open connection", Foxglove WebSocket, and give the URL it prints,
    /// ws://127.0.0.1:8765/?token=TOKEN: a client without the token is refused before it
    /// reads anything. One more subscriber like the other subcommands: the loops never wait
    /// for it; each topic is sent at most --rate times a second and only while a client
    /// subscribes.
    Serve(ServeArgs),
    /// PNG figures from a recording: CoM and its reference, foot normal forces, joint
    /// torques, latency histogram; for a walk also its top view and DCM tracking.
    Plot(PlotArgs),
    /// The figures of a run (the demo's summary.json) from a recording.
    Summarize(SummarizeArgs),
    /// The table and plot of a grid of pushed runs: reads RUNS/*/case.json and
    /// RUNS/*/summary.json (as `scripts/envelope` leaves them) and writes envelope.json,
    /// envelope.md and envelope.png into --out.
    Envelope(EnvelopeArgs),
    /// The table of a grid of walks: reads RUNS/*/case.json and RUNS/*/summary.json (as
    /// `scripts/walk-envelope` leaves them), checks each walk against the walking floors
    /// its goal calls for and writes walk-envelope.json and walk-envelope.md into --out.
    WalkEnvelope(EnvelopeArgs),
    /// Raw round trip of the iceoryx2 transport on this machine (busy polling and event
    /// wake-up), to tell transport cost from controller cost.
    Ping(PingArgs),
    /// Push the emulated robot: a wrench on a link, from a given simulated time.
    Push(PushArgs),
    /// Command the controller's walk: a goal pose to stand at, a velocity held until
    /// changed, or a stop (one request on {controller}/walk:i).
    ///
    /// The controller takes the newest request at its next tick, and while walking at the
    /// next touch-down; it answers nothing on the channel. Its log says what it did: taken
    /// (with the footsteps planned), clipped (each velocity component beyond what the steps
    /// can follow, with the velocity followed; a goal beyond 32 footsteps, walked as far as
    /// they go) or refused (with the reason); a controller without [control.walk] logs the
    /// request and ignores it. The probe exits once the controller has ticked after the
    /// request (its telemetry): status 0 means delivered and read, not taken. Status 1 when
    /// no controller subscribes or ticks within --wait, 2 on bad arguments (a value that is
    /// not a finite number included).
    Walk(WalkArgs),
    /// Can this machine hold a periodic loop? A cyclictest-like check of its scheduling:
    /// wake-up lateness of absolute-time sleeps at --rate, p50/p99/p99.9/max, and a verdict.
    ///
    /// A thread of its own sleeps to absolute CLOCK_MONOTONIC deadlines (as the controller's
    /// periodic loop does) and records how late each wake-up was; deadlines already passed
    /// by a late wake-up are skipped. The machine can hold the rate when the p99.9 lateness
    /// is below --max-late-us and no wake-up is one period late or more. Needs no running
    /// plant or controller. Exit status 0 whatever the verdict (it is a measurement), 5
    /// with --require-ok when the machine cannot hold the rate, 2 on bad arguments.
    Jitter(JitterArgs),
    /// The far end of `ping --process` (internal).
    #[command(hide = true)]
    PingPeer(PingPeerArgs),
}

#[derive(Debug, Args)]
struct Prefixes {
    /// Robot prefix of the channel names (`{prefix}/joints/state:o`, …).
    #[arg(long, value_name = "ROBOT", default_value = wbc_ipc::DEFAULT_ROBOT_PREFIX)]
    prefix: String,
    /// Controller prefix (`{controller-prefix}/torques:o`, `…/telemetry:o`).
    #[arg(long, value_name = "CTRL", default_value = wbc_ipc::DEFAULT_CONTROLLER_PREFIX)]
    controller_prefix: String,
}

impl Prefixes {
    fn names(&self) -> Result<ChannelNames, ProbeError> {
        ChannelNames::new(&self.prefix, &self.controller_prefix).map_err(|e| ProbeError::Usage(e.to_string()))
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Display {
    /// `live` on a terminal, `final` otherwise.
    Auto,
    /// Redraw the table in place once a second.
    Live,
    /// Print the table once, at the end.
    Final,
    /// Print nothing (use --json).
    None,
}

#[derive(Debug, Args)]
struct LatencyArgs {
    /// Stop after S seconds (wall clock); without it, run until Ctrl-C / SIGTERM.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Write the summary as JSON to FILE at the end.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    #[command(flatten)]
    prefixes: Prefixes,
    /// The controller's nominal loop period, the reference of the jitter, µs.
    #[arg(long, value_name = "US", default_value_t = 1000.0)]
    nominal_period_us: f64,
    /// Count ticks in every controller state, not only blending and balancing.
    #[arg(long)]
    all_states: bool,
    /// How to show the table.
    #[arg(long, value_enum, default_value_t = Display::Auto)]
    display: Display,
}

#[derive(Debug, Args)]
struct ListArgs {
    /// Show every iceoryx2 service, not only the wbc ones.
    #[arg(long)]
    all: bool,
    /// First remove the stale resources of dead nodes.
    #[arg(long)]
    cleanup: bool,
    /// Also write the listing as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum FormatArg {
    /// Telemetry joined with ground truth, one row per tick, and FILE.meta.json.
    Csv,
    /// Every channel (states, F/T, torques, telemetry, ground truth, joint description),
    /// protobuf in zstd chunks, the URDF attached; opens in Foxglove and the mcap CLI.
    Mcap,
}

/// `summarize --axis`.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum AxisArg {
    /// The axis the CoM reference moves along most (y when it does not move).
    Auto,
    /// World x.
    X,
    /// World y.
    Y,
    /// World z.
    Z,
}

#[derive(Debug, Args)]
struct RecordArgs {
    /// The file to write: CSV (its sidecar is FILE with extension .meta.json) or MCAP.
    #[arg(long, value_name = "FILE", required_unless_present = "columns")]
    out: Option<PathBuf>,
    /// Format of --out [default: mcap when FILE ends in .mcap, else csv].
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Also write an MCAP recording of every channel to FILE.mcap, from the same
    /// subscriptions (with a CSV --out).
    #[arg(long, value_name = "FILE.mcap")]
    mcap: Option<PathBuf>,
    /// The robot's URDF, attached to the MCAP recording as model.urdf.
    #[arg(long, value_name = "FILE.urdf")]
    urdf: Option<PathBuf>,
    /// Print the fixed columns (name, unit, meaning) as a Markdown table and exit.
    #[arg(long)]
    columns: bool,
    /// Stop after S seconds (wall clock); without it, run until Ctrl-C / SIGTERM.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    #[command(flatten)]
    prefixes: Prefixes,
}

#[derive(Debug, Args)]
struct ServeArgs {
    /// Address and port to listen on; an address that is not loopback is refused unless
    /// --allow-remote (it exposes the robot's data, and with --accept-push its pushes, to
    /// that network).
    #[arg(long, value_name = "ADDR:PORT", default_value = wbc_probe::serve::DEFAULT_BIND)]
    bind: std::net::SocketAddr,
    /// The robot's URDF: link transforms, stick figure, /robot_description.
    #[arg(long, value_name = "FILE.urdf")]
    urdf: Option<PathBuf>,
    /// Messages per second per topic, at most (0.1 to 1000).
    #[arg(long, value_name = "HZ", default_value_t = 50.0, value_parser = parse_serve_rate)]
    rate: f64,
    /// Forward JSON messages that clients publish on {robot}/push:i to the plant.
    #[arg(long)]
    accept_push: bool,
    /// Stop after S seconds (wall clock); without it, run until Ctrl-C / SIGTERM.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// The token clients must present (`ws://HOST:PORT/?token=TOKEN`), read from FILE, which
    /// only its owner may read (mode 600). Without it, a random token is made and printed
    /// in the URL.
    #[arg(long, value_name = "FILE")]
    token_file: Option<PathBuf>,
    /// Clients at once, connections still in their handshake included (1 to 64).
    #[arg(long, value_name = "N", default_value_t = wbc_probe::serve::DEFAULT_MAX_CLIENTS as u16,
          value_parser = clap::value_parser!(u16).range(1..=64))]
    max_clients: u16,
    /// Allow a --bind address that is not loopback (the traffic is not encrypted).
    #[arg(long)]
    allow_remote: bool,
    /// The left sole's support box for a walk's footprints on /walk, as `plot --sole`.
    #[arg(long, value_name = "HEEL,TOE,INNER,OUTER", value_parser = parse_sole_box, allow_hyphen_values = true)]
    sole: Option<wbc_probe::plot::SoleBox>,
    #[command(flatten)]
    prefixes: Prefixes,
}

#[derive(Debug, Args)]
struct PlotArgs {
    /// The recording (CSV from `record`).
    #[arg(long, value_name = "FILE.csv")]
    input: PathBuf,
    /// Directory for the PNG files (created if needed).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The left sole's support box for a walk's footprints, in its frame: heel and toe
    /// (x), inner and outer edge (y), m; the right sole's is its mirror. Default: the
    /// shipped iCub model's sole (its collision box).
    #[arg(long, value_name = "HEEL,TOE,INNER,OUTER", value_parser = parse_sole_box, allow_hyphen_values = true)]
    sole: Option<wbc_probe::plot::SoleBox>,
}

/// `--sole HEEL,TOE,INNER,OUTER`: four finite numbers, heel behind toe, inner edge inside
/// the outer.
fn parse_sole_box(text: &str) -> Result<wbc_probe::plot::SoleBox, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [heel, toe, inner, outer] if v.iter().all(|x| x.is_finite()) && heel < toe && inner < outer => {
            Ok(wbc_probe::plot::SoleBox {
                x: [heel, toe],
                y: [inner, outer],
            })
        }
        [_, _, _, _] => Err("want finite numbers with HEEL < TOE and INNER < OUTER".into()),
        _ => Err(format!("want 4 numbers, got {}", v.len())),
    }
}

#[derive(Debug, Args)]
struct EnvelopeArgs {
    /// The folder holding one sub-folder per run.
    #[arg(long, value_name = "DIR")]
    runs: PathBuf,
    /// Where to write the tables (envelope: envelope.json, .md, .png; walk-envelope:
    /// walk-envelope.json, .md), created if needed.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct SummarizeArgs {
    /// The recording (CSV from `record`).
    #[arg(long, value_name = "FILE.csv")]
    recording: PathBuf,
    /// The JSON of `latency --json`, adds the probe-side figures.
    #[arg(long, value_name = "FILE.json")]
    latency: Option<PathBuf>,
    /// The plant's `--summary` JSON, for its fall flag.
    #[arg(long, value_name = "FILE.json")]
    plant_summary: Option<PathBuf>,
    /// Write summary.json here.
    #[arg(long, value_name = "FILE.json")]
    out: Option<PathBuf>,
    /// CoM axis of the tracking figures.
    #[arg(long, value_enum, default_value_t = AxisArg::Auto)]
    axis: AxisArg,
    /// Seconds of control left out of the tracking figures (the take-over transient).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    skip: f64,
    /// Time mode of the run (what actually ran), copied into the summary.
    #[arg(long, default_value = "unknown")]
    mode: String,
    /// The mode that was asked for, when the run used another one [default: --mode].
    #[arg(long, value_name = "MODE")]
    requested_mode: Option<String>,
    /// Why the run used --mode, copied into the summary.
    #[arg(long, value_name = "TEXT", allow_hyphen_values = true)]
    mode_reason: Option<String>,
    /// The JSON of `jitter --json` (the machine check before the run), copied into the
    /// summary.
    #[arg(long, value_name = "FILE.json")]
    jitter: Option<PathBuf>,
    /// Do not print the table.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum WakeArg {
    Busy,
    Event,
    Both,
}

#[derive(Debug, Args)]
struct PingArgs {
    /// Measured round trips per wake mode.
    #[arg(long, value_name = "N", default_value_t = 10_000)]
    count: u64,
    /// Unmeasured round trips before.
    #[arg(long, value_name = "N", default_value_t = 1_000)]
    warmup: u64,
    /// Message: ft (the 72-byte F/T sample) or state (the 1008-byte joint state).
    #[arg(long, default_value = "state")]
    payload: String,
    /// How the sides wait: busy polling, event wake-up, or both one after the other.
    #[arg(long, value_enum, default_value_t = WakeArg::Both)]
    wake: WakeArg,
    /// Run the peer in a second process instead of a second thread.
    #[arg(long)]
    process: bool,
    /// Also write the result as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct JitterArgs {
    /// Wake-ups per second to check, Hz (the controller's `loop.rate_hz`).
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 1000.0,
        allow_negative_numbers = true
    )]
    rate: f64,
    /// How long to measure, s (wall clock).
    #[arg(long, value_name = "S", default_value_t = 2.0, allow_negative_numbers = true)]
    duration: f64,
    /// Measure on SCHED_FIFO at priority N (1–99); when that is not permitted, warn and
    /// measure at normal priority.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=99))]
    priority: Option<u32>,
    /// Pin the measuring thread to CPU N (when that fails: warn, measure unpinned).
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// Verdict threshold: the p99.9 lateness must be below US µs [default: 20 % of the
    /// period].
    #[arg(long, value_name = "US", allow_negative_numbers = true)]
    max_late_us: Option<f64>,
    /// Exit with status 5 when the machine cannot hold the rate.
    #[arg(long)]
    require_ok: bool,
    /// Also write the result as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct PingPeerArgs {
    #[arg(long)]
    root: String,
    #[arg(long)]
    payload: String,
    #[arg(long)]
    wake: String,
}

#[derive(Debug, Args)]
struct PushArgs {
    /// Link to push, as named in the URDF (e.g. chest, root_link, l_upper_arm).
    #[arg(long)]
    link: String,
    /// Force FX,FY,FZ, N, world axes, applied at the link origin.
    #[arg(long, value_name = "FX,FY,FZ", value_parser = parse_vec3, allow_hyphen_values = true)]
    force: [f64; 3],
    /// Torque TX,TY,TZ, N·m, world axes.
    #[arg(long, value_name = "TX,TY,TZ", value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,0,0")]
    torque: [f64; 3],
    /// Start at this simulated time, s.
    #[arg(
        long,
        value_name = "SIM_S",
        conflicts_with = "in",
        required_unless_present = "in"
    )]
    at: Option<f64>,
    /// Start this many simulated seconds from now.
    #[arg(long = "in", value_name = "S")]
    r#in: Option<f64>,
    /// How long the push lasts, s.
    #[arg(long, value_name = "S")]
    duration: f64,
    /// Give up when no plant state or push subscriber appears within S seconds.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    wait: f64,
    #[command(flatten)]
    prefixes: Prefixes,
}

#[derive(Debug, Args)]
struct WalkArgs {
    #[command(flatten)]
    command: WalkCommandArgs,
    /// Give up when no controller subscribes to the walk channel, or none ticks after the
    /// request, within S seconds.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    wait: f64,
    #[command(flatten)]
    prefixes: Prefixes,
}

/// Exactly one of the three (clap refuses none, or two, with a usage error).
#[derive(Debug, Args)]
#[group(required = true, multiple = false)]
struct WalkCommandArgs {
    /// Walk to and stand at the pose X,Y (m) and YAW (rad), in the robot's frame when the
    /// controller takes the request (x forward, y left; the pose is midway between the soles).
    #[arg(long, value_name = "X,Y,YAW", value_parser = parse_vec3, allow_hyphen_values = true)]
    goal: Option<[f64; 3]>,
    /// Walk at VX,VY (m/s) and WZ (rad/s), robot's frame, held until changed (by another
    /// velocity, a goal or a stop).
    #[arg(long, value_name = "VX,VY,WZ", value_parser = parse_vec3, allow_hyphen_values = true)]
    velocity: Option<[f64; 3]>,
    /// Close the feet and stand.
    #[arg(long)]
    stop: bool,
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("`{s}` is not three comma-separated numbers"));
    }
    let mut v = [0.0f64; 3];
    for (k, p) in parts.iter().enumerate() {
        v[k] = p.parse().map_err(|_| format!("`{p}` in `{s}` is not a number"))?;
        if !v[k].is_finite() {
            return Err(format!("`{p}` in `{s}` is not finite"));
        }
    }
    Ok(v)
}

fn seconds(flag: &str, s: f64) -> Result<Duration, ProbeError> {
    Duration::try_from_secs_f64(s).map_err(|_| {
        ProbeError::Usage(format!(
            "{flag} must be a non-negative number of seconds, got {s}"
        ))
    })
}

fn opt_seconds(flag: &str, s: Option<f64>) -> Result<Option<Duration>, ProbeError> {
    s.map(|s| seconds(flag, s)).transpose()
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("wbc-probe: {e}");
            if e.is_usage() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode, ProbeError> {
    match cli.command {
        Cmd::Latency(a) => latency(a),
        Cmd::List(a) => list(a),
        Cmd::Record(a) => record(a),
        Cmd::Serve(a) => serve(a),
        Cmd::Plot(a) => plot(a),
        Cmd::Envelope(a) => envelope(a),
        Cmd::WalkEnvelope(a) => walk_envelope(a),
        Cmd::Summarize(a) => summarize(a),
        Cmd::Ping(a) => ping(a),
        Cmd::Jitter(a) => jitter(a),
        Cmd::PingPeer(a) => ping_peer(a),
        Cmd::Push(a) => push(a),
        Cmd::Walk(a) => walk(a),
    }
}

/// `latency`: the options from the flags (the display follows the terminal for `auto`), then
/// the measurement until the duration or a signal.
fn latency(a: LatencyArgs) -> Result<ExitCode, ProbeError> {
    let mut opts = LatencyOptions::new(a.prefixes.names()?);
    opts.duration = opt_seconds("--duration", a.duration)?;
    opts.json = a.json;
    opts.all_states = a.all_states;
    if !(a.nominal_period_us.is_finite() && a.nominal_period_us > 0.0) {
        return Err(ProbeError::Usage(format!(
            "--nominal-period-us must be positive, got {}",
            a.nominal_period_us
        )));
    }
    opts.nominal_period = Duration::from_secs_f64(a.nominal_period_us * 1e-6);
    let tty = std::io::stdout().is_terminal();
    opts.live = match a.display {
        Display::Auto if tty => Live::Redraw,
        Display::Auto | Display::Final => Live::Final,
        Display::Live => Live::Redraw,
        Display::None => Live::Quiet,
    };
    let stop = Stop::on_signals()?;
    wbc_probe::latency::run(&opts, &stop, &mut std::io::stdout())?;
    Ok(ExitCode::SUCCESS)
}

/// `list`: the services and nodes as a table, and as JSON with --json.
fn list(a: ListArgs) -> Result<ExitCode, ProbeError> {
    let report = wbc_probe::list::run(a.all, a.cleanup)?;
    print!("{}", wbc_probe::list::table(&report));
    if let Some(p) = &a.json {
        wbc_probe::latency::write_json(p, &report)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Whether two paths name one file: equal after resolving their directories (the files
/// need not exist yet), or the same inode when both exist (a hard or symbolic link).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
        if (x.dev(), x.ino()) == (y.dev(), y.ino()) {
            return true;
        }
    }
    let resolved = |p: &std::path::Path| {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => std::path::PathBuf::from("."),
        };
        std::fs::canonicalize(&dir)
            .ok()
            .map(|d| d.join(p.file_name().unwrap_or_default()))
    };
    match (resolved(a), resolved(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// `record`: checks the flags that only make sense together (an MCAP --out has no --mcap
/// beside it, --urdf needs an MCAP recording and an existing file) before subscribing, then
/// records and tells how much was written where.
fn record(a: RecordArgs) -> Result<ExitCode, ProbeError> {
    if a.columns {
        print!("{}", wbc_probe::record::columns_markdown());
        return Ok(ExitCode::SUCCESS);
    }
    let Some(out) = a.out else {
        return Err(ProbeError::Usage("record needs --out FILE".into()));
    };
    let format = match a.format {
        Some(FormatArg::Csv) => Format::Csv,
        Some(FormatArg::Mcap) => Format::Mcap,
        None => Format::from_path(&out),
    };
    if format == Format::Mcap && a.mcap.is_some() {
        return Err(ProbeError::Usage(
            "--mcap FILE goes with a CSV --out; an MCAP --out is the MCAP recording".into(),
        ));
    }
    if let Some(m) = &a.mcap {
        if same_file(&out, m) {
            return Err(ProbeError::Usage(format!(
                "--out {} and --mcap {} are the same file: the CSV and the MCAP recording need a path each",
                out.display(),
                m.display()
            )));
        }
    }
    let opts = RecordOptions {
        names: a.prefixes.names()?,
        out,
        duration: opt_seconds("--duration", a.duration)?,
        format,
        mcap: a.mcap,
        urdf: a.urdf,
    };
    if opts.mcap_path().is_none() && opts.urdf.is_some() {
        return Err(ProbeError::Usage(
            "--urdf is attached to an MCAP recording only".into(),
        ));
    }
    if let Some(u) = &opts.urdf {
        if !u.is_file() {
            return Err(ProbeError::Usage(format!("--urdf {}: no such file", u.display())));
        }
    }
    let stop = Stop::on_signals()?;
    let r = wbc_probe::record::run(&opts, &stop)?;
    if format == Format::Csv {
        println!(
            "recorded {} rows ({} with ground truth, {} telemetry samples missed) to {}",
            r.rows,
            r.rows_with_ground_truth,
            r.telemetry_lost,
            opts.out.display()
        );
    }
    if let (Some(path), Some(counts)) = (opts.mcap_path(), &r.mcap) {
        let total: u64 = counts.messages.values().sum();
        let lost: u64 = r.mcap_lost.values().sum();
        println!(
            "recorded {total} messages on {} channels ({lost} samples missed) to {}",
            counts.messages.len(),
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `serve --rate`: a rate that is a rate limit (1e-300 Hz made the period overflow into
/// none, 1e300 Hz is no limit).
fn parse_serve_rate(text: &str) -> Result<f64, String> {
    let hz: f64 = text.parse().map_err(|_| format!("`{text}` is not a number"))?;
    if (0.1..=1000.0).contains(&hz) {
        Ok(hz)
    } else {
        Err(format!("{text} Hz is outside 0.1 to 1000 Hz"))
    }
}

/// `serve`: the Foxglove server; its address is printed (and flushed, for scripts waiting on
/// it) once the port is bound.
fn serve(a: ServeArgs) -> Result<ExitCode, ProbeError> {
    let (token, printed) = match &a.token_file {
        Some(f) => (read_token_file(f)?, false),
        None => (
            wbc_probe::serve::ws::random_token()
                .map_err(|e| ProbeError::Other(format!("cannot make a token from /dev/urandom: {e}")))?,
            true,
        ),
    };
    let opts = ServeOptions {
        names: a.prefixes.names()?,
        bind: a.bind,
        urdf: a.urdf,
        rate_hz: a.rate,
        accept_push: a.accept_push,
        duration: opt_seconds("--duration", a.duration)?,
        token,
        max_clients: usize::from(a.max_clients),
        allow_remote: a.allow_remote,
        sole: a.sole.unwrap_or_default(),
    };
    let stop = Stop::on_signals()?;
    let r = wbc_probe::serve::run(&opts, &stop, |port| {
        use std::io::Write;
        let shown = if printed { opts.token.as_str() } else { "TOKEN" };
        println!(
            "serving on ws://{}:{port}/?token={shown} (Foxglove: Open connection, Foxglove WebSocket)",
            opts.bind.ip()
        );
        let _ = std::io::stdout().flush();
    })?;
    let c = r.connections;
    println!(
        "sent {} messages, forwarded {} pushes; {} connections, {} refused without the token, {} over --max-clients, \
         {} accept errors, {} messages dropped for slow clients",
        r.messages, r.pushes, c.accepted, c.refused, c.over_limit, c.accept_errors, c.dropped
    );
    Ok(ExitCode::SUCCESS)
}

/// `serve --token-file`: the first line, from a file no one else can read. A bad file is a
/// usage error (exit status 2), like a bad option.
fn read_token_file(path: &std::path::Path) -> Result<String, ProbeError> {
    use std::os::unix::fs::PermissionsExt;
    let bad = |why: String| ProbeError::Usage(format!("--token-file {}: {why}", path.display()));
    let meta = std::fs::metadata(path).map_err(|e| bad(format!("cannot read the token: {e}")))?;
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(bad(format!(
            "the token file is readable by other users (mode {mode:o}): chmod 600 it"
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read the token: {e}")))?;
    let token = text.lines().next().unwrap_or("").trim().to_string();
    if token.len() < 16
        || !token
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(bad(
            "the token must be at least 16 characters of letters, digits, `-` and `_` (it goes in a URL)"
                .into(),
        ));
    }
    Ok(token)
}

/// `plot`: the PNG figures of a recording, one line per file written.
fn plot(a: PlotArgs) -> Result<ExitCode, ProbeError> {
    for p in wbc_probe::plot::run(&a.input, &a.out, &a.sole.unwrap_or_default())? {
        println!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `envelope`: the table and plot of a grid of pushed runs, the table printed.
fn envelope(a: EnvelopeArgs) -> Result<ExitCode, ProbeError> {
    let env = wbc_probe::analysis::envelope::run(&a.runs, &a.out)?;
    print!("{}", wbc_probe::analysis::envelope::markdown(&env));
    Ok(ExitCode::SUCCESS)
}

/// `walk-envelope`: the table of a grid of walks, printed (a missed floor is in the table,
/// not the exit status: the grid ran).
fn walk_envelope(a: EnvelopeArgs) -> Result<ExitCode, ProbeError> {
    let env = wbc_probe::analysis::walk_envelope::run(&a.runs, &a.out)?;
    print!("{}", wbc_probe::analysis::walk_envelope::markdown(&env));
    Ok(ExitCode::SUCCESS)
}

/// `summarize`: the CoM axis and the skipped transient checked, then the run's figures.
fn summarize(a: SummarizeArgs) -> Result<ExitCode, ProbeError> {
    let axis = match a.axis {
        AxisArg::Auto => AxisChoice::Auto,
        AxisArg::X => AxisChoice::Fixed(0),
        AxisArg::Y => AxisChoice::Fixed(1),
        AxisArg::Z => AxisChoice::Fixed(2),
    };
    if !(a.skip.is_finite() && a.skip >= 0.0) {
        return Err(ProbeError::Usage(format!(
            "--skip must be ≥ 0 seconds, got {}",
            a.skip
        )));
    }
    let opts = SummarizeOptions {
        recording: a.recording,
        latency: a.latency,
        plant_summary: a.plant_summary,
        out: a.out,
        axis,
        skip_s: a.skip,
        mode: a.mode,
        requested_mode: a.requested_mode,
        mode_reason: a.mode_reason,
        jitter: a.jitter,
    };
    let s = wbc_probe::summarize::run(&opts)?;
    if !a.quiet {
        print!("{}", wbc_probe::summarize::table(&s));
    }
    Ok(ExitCode::SUCCESS)
}

/// `ping`: the transport round trip, in a peer thread or a peer process of this executable.
fn ping(a: PingArgs) -> Result<ExitCode, ProbeError> {
    let wakes = match a.wake {
        WakeArg::Busy => vec![Wake::Busy],
        WakeArg::Event => vec![Wake::Event],
        WakeArg::Both => vec![Wake::Busy, Wake::Event],
    };
    if a.count == 0 {
        return Err(ProbeError::Usage("--count must be at least 1".into()));
    }
    let peer = if a.process {
        Peer::Process(
            std::env::current_exe()
                .map_err(|e| ProbeError::Other(format!("cannot find my own executable: {e}")))?,
        )
    } else {
        Peer::Thread
    };
    let opts = PingOptions {
        count: a.count,
        warmup: a.warmup,
        payload: Payload::parse(&a.payload)?,
        wakes,
        peer,
    };
    let report = wbc_probe::ping::run(&opts)?;
    print!("{}", wbc_probe::ping::table(&report));
    if let Some(p) = &a.json {
        wbc_probe::latency::write_json(p, &report)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `jitter`: the scheduling check; its verdict is the exit status only with --require-ok
/// (status 5 when the machine cannot hold the rate).
fn jitter(a: JitterArgs) -> Result<ExitCode, ProbeError> {
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Err(ProbeError::Usage(format!(
            "--duration must be a positive number of seconds, got {}",
            a.duration
        )));
    }
    let opts = JitterOptions {
        priority: a.priority,
        cpu: a.cpu,
        max_late_us: a.max_late_us,
        ..JitterOptions::new(a.rate, seconds("--duration", a.duration)?)
    };
    let report = wbc_probe::jitter::run(&opts, &mut |w| eprintln!("wbc-probe: warning: {w}"))?;
    print!("{}", wbc_probe::jitter::table(&report));
    if let Some(p) = &a.json {
        wbc_probe::latency::write_json(p, &report)?;
    }
    if a.require_ok && !report.verdict_ok {
        return Ok(ExitCode::from(5));
    }
    Ok(ExitCode::SUCCESS)
}

/// `ping-peer`: the far end of `ping --process`; "ready" on stdout tells the parent it may
/// start.
fn ping_peer(a: PingPeerArgs) -> Result<ExitCode, ProbeError> {
    let payload = Payload::parse(&a.payload)?;
    let wake = Wake::parse(&a.wake)?;
    wbc_probe::ping::run_peer(&a.root, payload, wake, || {
        use std::io::Write;
        println!("ready");
        let _ = std::io::stdout().flush();
    })?;
    Ok(ExitCode::SUCCESS)
}

/// `push`: one wrench on a link, from an absolute or a relative simulated time.
fn push(a: PushArgs) -> Result<ExitCode, ProbeError> {
    let start = match (a.at, a.r#in) {
        (Some(at), _) => Start::At(at),
        (None, Some(d)) => Start::In(d),
        (None, None) => return Err(ProbeError::Usage("give --at SIM_S or --in S".into())),
    };
    let opts = PushOptions {
        names: a.prefixes.names()?,
        link: a.link,
        force: a.force,
        torque: a.torque,
        start,
        duration_s: a.duration,
        wait: seconds("--wait", a.wait)?,
    };
    let sent = wbc_probe::push::run(&opts)?;
    println!(
        "push on {}: force {:?} N, torque {:?} N·m, from simulated t = {:.3} s for {} s (plant at t = {:.3} s)",
        opts.link, opts.force, opts.torque, sent.start_s, opts.duration_s, sent.sim_now_s
    );
    Ok(ExitCode::SUCCESS)
}

/// `walk`: one request to the controller's walk; what it does with it is in its log.
fn walk(a: WalkArgs) -> Result<ExitCode, ProbeError> {
    let c = a.command;
    let command = match (c.goal, c.velocity, c.stop) {
        (Some(g), None, false) => WalkCommand::Goal(g),
        (None, Some(v), false) => WalkCommand::Velocity(v),
        (None, None, true) => WalkCommand::Stop,
        // clap's group makes these unreachable; refused all the same rather than guessed.
        _ => {
            return Err(ProbeError::Usage(
                "give exactly one of --goal X,Y,YAW, --velocity VX,VY,WZ and --stop".into(),
            ))
        }
    };
    let opts = WalkOptions {
        names: a.prefixes.names()?,
        command,
        wait: seconds("--wait", a.wait)?,
    };
    let sent = wbc_probe::walk::run(&opts)?;
    println!(
        "walk {} sent on {} (seq {}) to {} subscriber(s); the controller read it at its tick {} (its log says \
         whether it took, clipped or refused it)",
        opts.command.describe(),
        opts.names.service_name(wbc_ipc::Channel::Walk),
        sent.request.header.seq,
        sent.receivers,
        sent.controller_tick
    );
    Ok(ExitCode::SUCCESS)
}
