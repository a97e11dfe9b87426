//! Plain timing harness of wbc-dynamics, the counterpart of
//! `scripts/bench-vs-pinocchio.d/bench.cpp`: the same algorithm names, the same states and
//! the same measurement, so that `scripts/bench-vs-pinocchio` can put the two side by side.
//! (The criterion benchmarks in `benches/algorithms.rs` are the statistics-heavy view of
//! the same functions; this program exists because the C++ side cannot use criterion.)
//!
//! Each algorithm is called `--warmup` times, then timed in `--batches` batches of
//! `--calls` calls that cycle through a fixed set of random states; the median and the
//! minimum per-call time over the batches are printed as one JSON line per algorithm,
//! with a `check` value (a plain sum over the result for state 0) that the script compares
//! with Pinocchio's to show that both sides computed the same quantity.
//!
//! Run: `cargo run --release -p wbc-dynamics --example bench_algorithms -- --help`

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wbc_dynamics::kinematics::base_motion_columns;
use wbc_dynamics::*;

#[path = "../benches/common/mod.rs"]
mod common;
use common::{random_state, State};

const USAGE: &str = "\
usage: bench_algorithms [OPTIONS]

Times the wbc-dynamics algorithms on a floating-base URDF model and prints one JSON line
per algorithm: {\"algo\", \"ns\" (median per call over the batches), \"min_ns\", \"check\"}.
The names and what they measure are listed in docs/benchmarks.md.

Options:
  --model URDF          robot description (default: the shipped iCubGenova04 model)
  --states FILE         read the states from FILE instead of generating them
  --write-states FILE   generate the states, write them to FILE (the input of the
                        Pinocchio program) and exit without timing anything
  --count N             number of generated states (default 64)
  --seed S              seed of the generated states (default 7)
  --batches K           number of timed batches (default 101)
  --calls N             calls per batch (default 200)
  --warmup N            untimed calls before the first batch (default 2000)
  --frame NAME          frame of the frame_jacobian benchmark (default l_sole)
  --only NAME[,NAME]    time only these algorithms (for profiling one of them)
  --reduced             time the 23-joint model of the balancing controllers instead
                        (neck and wrists locked at 0; the Pinocchio program has no
                        such option, so this is for wbc-only measurements)
  -h, --help            this text
";

struct Options {
    model: PathBuf,
    states: Option<PathBuf>,
    write_states: Option<PathBuf>,
    count: usize,
    seed: u64,
    batches: usize,
    calls: usize,
    warmup: usize,
    frame: String,
    reduced: bool,
    only: Option<Vec<String>>,
}

/// `Ok(None)` means `--help` was printed.
fn parse_args(args: &[String]) -> Result<Option<Options>, String> {
    let mut o = Options {
        model: common::icub_path(),
        states: None,
        write_states: None,
        count: 64,
        seed: 7,
        batches: 101,
        calls: 200,
        warmup: 2000,
        frame: "l_sole".to_string(),
        reduced: false,
        only: None,
    };
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        if flag == "-h" || flag == "--help" {
            print!("{USAGE}");
            return Ok(None);
        }
        if flag == "--reduced" {
            o.reduced = true;
            continue;
        }
        let value = it
            .next()
            .ok_or_else(|| format!("`{flag}` needs a value (see --help)"))?;
        let count = || -> Result<usize, String> {
            match value.parse::<usize>() {
                Ok(n) if n > 0 => Ok(n),
                _ => Err(format!("{flag} needs a positive integer, got `{value}`")),
            }
        };
        match flag.as_str() {
            "--model" => o.model = PathBuf::from(value),
            "--states" => o.states = Some(PathBuf::from(value)),
            "--write-states" => o.write_states = Some(PathBuf::from(value)),
            "--count" => o.count = count()?,
            "--seed" => {
                o.seed = value
                    .parse()
                    .map_err(|_| format!("--seed needs an unsigned integer, got `{value}`"))?
            }
            "--batches" => o.batches = count()?,
            "--calls" => o.calls = count()?,
            "--warmup" => o.warmup = count()?,
            "--frame" => o.frame = value.clone(),
            "--only" => {
                let names: Vec<String> = value.split(',').map(str::to_string).collect();
                if let Some(bad) = names.iter().find(|n| !ALGOS.iter().any(|a| a.name == n.as_str())) {
                    let known: Vec<&str> = ALGOS.iter().map(|a| a.name).collect();
                    return Err(format!(
                        "--only: no algorithm `{bad}`; known: {}",
                        known.join(", ")
                    ));
                }
                o.only = Some(names);
            }
            _ => return Err(format!("unknown option `{flag}` (see --help)")),
        }
    }
    Ok(Some(o))
}

/// The states file, text so that the C++ side needs no parser library:
///
/// ```text
/// # comment lines first
/// states COUNT NQ NV NJOINTS
/// joints NAME_1 … NAME_NJOINTS        (wbc's order, which is Pinocchio's)
/// q …   v …   a …   tau …             (one labelled line each, repeated COUNT times)
/// ```
fn write_states(path: &Path, model: &Model, seed: u64, states: &[State]) -> Result<(), String> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# wbc-dynamics benchmark states (bench_algorithms --seed {seed}), model {}",
        model.urdf().source.display()
    );
    let _ = writeln!(
        out,
        "states {} {} {} {}",
        states.len(),
        model.nq(),
        model.nv(),
        model.njoints()
    );
    out.push_str("joints");
    for name in model.joint_names() {
        if name.is_empty() || name.contains(char::is_whitespace) {
            return Err(format!(
                "joint name `{name}` cannot be written to the whitespace-separated states file"
            ));
        }
        out.push(' ');
        out.push_str(name);
    }
    out.push('\n');
    for s in states {
        for (label, x) in [("q", &s.q), ("v", &s.v), ("a", &s.a), ("tau", &s.tau)] {
            out.push_str(label);
            for value in x {
                // `{:?}` prints the shortest text that reads back to the same f64.
                let _ = write!(out, " {value:?}");
            }
            out.push('\n');
        }
    }
    std::fs::write(path, out).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn read_states(path: &Path, model: &Model) -> Result<Vec<State>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l))
        .filter(|(_, l)| !l.starts_with('#'));
    let p = path.display();
    let (ln, header) = lines.next().ok_or_else(|| format!("{p}: no `states` line"))?;
    let h: Vec<&str> = header.split_whitespace().collect();
    let dims: Vec<usize> = h.iter().skip(1).filter_map(|x| x.parse().ok()).collect();
    if h.first() != Some(&"states") || h.len() != 5 || dims.len() != 4 || dims[0] == 0 {
        return Err(format!("{p}:{ln}: expected `states COUNT NQ NV NJOINTS`"));
    }
    let (count, nq, nv, nj) = (dims[0], dims[1], dims[2], dims[3]);
    if (nq, nv, nj) != (model.nq(), model.nv(), model.njoints()) {
        return Err(format!(
            "{p}:{ln}: states have nq {nq}, nv {nv}, {nj} joints; the model has nq {}, nv {}, {} joints",
            model.nq(),
            model.nv(),
            model.njoints()
        ));
    }
    let (ln, names) = lines.next().ok_or_else(|| format!("{p}: no `joints` line"))?;
    let names: Vec<&str> = names.split_whitespace().collect();
    if names.first() != Some(&"joints") {
        return Err(format!("{p}:{ln}: expected `joints NAME…`"));
    }
    for (i, model_name) in model.joint_names().iter().enumerate() {
        match names.get(i + 1) {
            Some(n) if n == model_name => {}
            other => {
                return Err(format!(
                    "{p}:{ln}: joint {i} is `{}` in the states but `{model_name}` in the model",
                    other.unwrap_or(&"(missing)")
                ))
            }
        }
    }
    let mut vector = |label: &str, n: usize| -> Result<Vec<f64>, String> {
        let (ln, line) = lines
            .next()
            .ok_or_else(|| format!("{p}: expected `{label}` line, file ends"))?;
        let mut words = line.split_whitespace();
        if words.next() != Some(label) {
            return Err(format!("{p}:{ln}: expected `{label}`"));
        }
        let x = words
            .map(|w| {
                w.parse::<f64>()
                    .map_err(|_| format!("{p}:{ln}: `{w}` is not a number"))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        if x.len() != n {
            return Err(format!("{p}:{ln}: `{label}` has {} numbers, needs {n}", x.len()));
        }
        Ok(x)
    };
    (0..count)
        .map(|_| {
            Ok(State {
                q: vector("q", nq)?,
                v: vector("v", nv)?,
                a: vector("a", nv)?,
                tau: vector("tau", nj)?,
            })
        })
        .collect()
}

struct Work {
    data: Data,
    frame: FrameId,
    frame_j: DMatrix<f64>,
}

struct Algo {
    name: &'static str,
    /// Run before the timing: state that the timed call takes as given.
    setup: fn(&Model, &mut Work, &State),
    run: fn(&Model, &mut Work, &State),
    check: fn(&Model, &Work) -> f64,
}

fn no_setup(_: &Model, _: &mut Work, _: &State) {}

fn sum_motion(m: &spatial::Motion) -> f64 {
    m.lin.sum() + m.ang.sum()
}

fn run_forward_dynamics(model: &Model, w: &mut Work, s: &State) {
    // A failure shows in the check, which runs the same call outside the timing.
    let _ = black_box(forward_dynamics(model, &mut w.data, &s.q, &s.v, &s.tau, None).is_ok());
}

fn check_forward_dynamics(_: &Model, w: &Work) -> f64 {
    w.data.ddq.sum()
}

/// The algorithms, in the order and with the names of the C++ program. Where the two
/// libraries split work differently, the wbc side runs what a caller needs to get the same
/// result (for example forward kinematics before `com_jacobian`); docs/benchmarks.md lists
/// the pairs.
const ALGOS: &[Algo] = &[
    Algo {
        name: "fk",
        setup: no_setup,
        run: |m, w, s| forward_kinematics_placements(m, &mut w.data, &s.q),
        check: |_, w| {
            w.data
                .omi
                .iter()
                .map(|x| x.rotation.sum() + x.translation.sum())
                .sum()
        },
    },
    // The world motion subspaces are the columns of Pinocchio's data.J after
    // computeJointJacobians.
    Algo {
        name: "jacobians_all",
        setup: no_setup,
        run: |m, w, s| joint_jacobians(m, &mut w.data, &s.q),
        check: |m, w| {
            let base: f64 = base_motion_columns(&w.data.omi[0]).iter().map(sum_motion).sum();
            base + w.data.s[1..m.nbodies()].iter().map(sum_motion).sum::<f64>()
        },
    },
    // Pinocchio keeps body velocities in body axes; compare those.
    Algo {
        name: "fk_v",
        setup: no_setup,
        run: |m, w, s| forward_kinematics_velocity(m, &mut w.data, &s.q, &s.v),
        check: |_, w| {
            w.data
                .omi
                .iter()
                .zip(&w.data.ov)
                .map(|(x, v)| sum_motion(&x.inverse().act_motion(v)))
                .sum()
        },
    },
    // Pinocchio fills the upper triangle only, wbc both: compare the upper triangle.
    Algo {
        name: "crba",
        setup: no_setup,
        run: |m, w, s| crba(m, &mut w.data, &s.q),
        check: |_, w| w.data.mass_matrix.upper_triangle().sum(),
    },
    Algo {
        name: "crba_local",
        setup: no_setup,
        run: |m, w, s| crba(m, &mut w.data, &s.q),
        check: |_, w| w.data.mass_matrix.upper_triangle().sum(),
    },
    Algo {
        name: "rnea",
        setup: no_setup,
        run: |m, w, s| {
            rnea(m, &mut w.data, &s.q, &s.v, &s.a);
        },
        check: |_, w| w.data.tau.sum(),
    },
    Algo {
        name: "nle",
        setup: no_setup,
        run: |m, w, s| {
            nonlinear_effects(m, &mut w.data, &s.q, &s.v);
        },
        check: |_, w| w.data.nle.sum(),
    },
    Algo {
        name: "gravity",
        setup: no_setup,
        run: |m, w, s| {
            generalized_gravity(m, &mut w.data, &s.q);
        },
        check: |_, w| w.data.gravity_forces.sum(),
    },
    Algo {
        name: "ccrba",
        setup: no_setup,
        // What Pinocchio's ccrba(q, v) computes: A_g, h_g and the CoM from the placements
        // (wbc's `ccrba` also leaves the body velocities and J̇ν terms the controller reads:
        // `fk_v` more).
        run: |m, w, s| {
            forward_kinematics(m, &mut w.data, &s.q);
            ccrba_from_kinematics(m, &mut w.data, &s.v);
        },
        check: |_, w| w.data.ag.sum() + w.data.hg.sum(),
    },
    Algo {
        name: "centroidal_bias",
        setup: no_setup,
        run: |m, w, s| {
            ccrba(m, &mut w.data, &s.q, &s.v);
            centroidal_momentum_bias(m, &mut w.data);
        },
        check: |_, w| w.data.dag_v.sum(),
    },
    Algo {
        name: "centroidal_bias_noag",
        setup: no_setup,
        run: |m, w, s| {
            forward_kinematics_velocity(m, &mut w.data, &s.q, &s.v);
            world_inertias(m, &mut w.data);
            centroidal_momentum_bias(m, &mut w.data);
        },
        check: |_, w| w.data.dag_v.sum(),
    },
    Algo {
        name: "com_jacobian",
        setup: no_setup,
        run: |m, w, s| {
            joint_jacobians(m, &mut w.data, &s.q);
            com_jacobian(m, &mut w.data);
        },
        check: |_, w| w.data.jcom.sum(),
    },
    // Extraction only, from the kinematics of state 0 computed in `setup`.
    Algo {
        name: "frame_jacobian",
        setup: |m, w, s| forward_kinematics(m, &mut w.data, &s.q),
        run: |m, w, _| frame_jacobian(m, &w.data, w.frame, &mut w.frame_j),
        check: |_, w| w.frame_j.sum(),
    },
    Algo {
        name: "aba",
        setup: no_setup,
        run: run_forward_dynamics,
        check: check_forward_dynamics,
    },
    Algo {
        name: "fd_cholesky",
        setup: no_setup,
        run: run_forward_dynamics,
        check: check_forward_dynamics,
    },
];

/// Median and minimum nanoseconds per call over the batches.
fn time_calls(o: &Options, model: &Model, work: &mut Work, states: &[State], algo: &Algo) -> (f64, f64) {
    for k in 0..o.warmup {
        (algo.run)(model, work, black_box(&states[k % states.len()]));
    }
    let mut per_call = Vec::with_capacity(o.batches);
    for _ in 0..o.batches {
        let t0 = Instant::now();
        for k in 0..o.calls {
            (algo.run)(model, work, black_box(&states[k % states.len()]));
            black_box(&mut *work);
        }
        per_call.push(t0.elapsed().as_secs_f64() * 1e9 / o.calls as f64);
    }
    per_call.sort_by(f64::total_cmp);
    (per_call[per_call.len() / 2], per_call[0])
}

fn run(o: &Options) -> Result<(), String> {
    let mut model = Model::from_urdf_file(&o.model).map_err(|e| e.to_string())?;
    if o.reduced {
        model = common::reduced_icub(&model).map_err(|e| format!("reducing {}: {e}", o.model.display()))?;
    }
    let states = match &o.states {
        Some(path) => read_states(path, &model)?,
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
            (0..o.count).map(|_| random_state(&model, &mut rng)).collect()
        }
    };
    if let Some(path) = &o.write_states {
        return write_states(path, &model, o.seed, &states);
    }
    let frame = model.frame_id(&o.frame).map_err(|e| e.to_string())?;
    let mut work = Work {
        data: Data::new(&model),
        frame,
        frame_j: DMatrix::zeros(6, model.nv()),
    };
    // Both are checked once here so that the timed loop can ignore them.
    forward_dynamics(
        &model,
        &mut work.data,
        &states[0].q,
        &states[0].v,
        &states[0].tau,
        None,
    )
    .map_err(|e| format!("forward_dynamics on state 0: {e}"))?;
    println!(
        "{}",
        serde_json::json!({
            "impl": "wbc",
            "version": env!("CARGO_PKG_VERSION"),
            "nq": model.nq(),
            "nv": model.nv(),
            "model": o.model.display().to_string(),
            "reduced": o.reduced,
            "states": states.len(),
            "batches": o.batches,
            "calls": o.calls,
        })
    );
    let selected = ALGOS.iter().filter(|a| {
        o.only
            .as_ref()
            .is_none_or(|names| names.iter().any(|n| n == a.name))
    });
    for algo in selected {
        (algo.setup)(&model, &mut work, &states[0]);
        let (median, min) = time_calls(o, &model, &mut work, &states, algo);
        (algo.setup)(&model, &mut work, &states[0]);
        (algo.run)(&model, &mut work, &states[0]);
        println!(
            "{}",
            serde_json::json!({
                "algo": algo.name,
                "ns": (median * 100.0).round() / 100.0,
                "min_ns": (min * 100.0).round() / 100.0,
                "check": (algo.check)(&model, &work),
            })
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = parse_args(&args).and_then(|o| match o {
        Some(o) => run(&o),
        None => Ok(()),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench_algorithms: error: {e}");
            ExitCode::from(2)
        }
    }
}
