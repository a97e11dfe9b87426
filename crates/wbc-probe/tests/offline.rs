//! `summarize` and `plot` on synthetic recordings whose figures are known from the
//! formulas that generated them.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use wbc_probe::recording::Recording;
use wbc_probe::summarize::{self, AxisChoice, PlantFacts, SummarizeOptions};

const RATE_HZ: f64 = 1000.0;
const DURATION_S: f64 = 10.0;
/// The controller takes over (state 1 → 3) here.
const TAKEOVER_S: f64 = 2.0;
/// Tracking error after the first second of control: A sin(2π f t) + C.
const ERR_A: f64 = 1.0e-3;
const ERR_F: f64 = 1.0;
const ERR_C: f64 = 5.0e-4;
const REF_AMPLITUDE: f64 = 0.02;
const REF_FREQ: f64 = 0.15;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wbc-probe-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Synthetic {
    fell_at: Option<usize>,
    slip_spike_at: usize,
    /// Rows appended after the last state: the controller gone safe on stale inputs.
    trailing_stale: usize,
    /// Adds the true CoM (`gt_com_*`, in a world shifted by [`TRUTH_OFFSET`]) and a
    /// push (`gt_ext_*`): see [`truth_error`].
    truth: bool,
}

/// A run that stands throughout: no fall, one small slip early on, no stale tail, no truth.
const STEADY: Synthetic = Synthetic {
    fell_at: None,
    slip_spike_at: 10,
    trailing_stale: 0,
    truth: false,
};

/// A fresh temporary folder `tag` holding `rec.csv`, the recording `s` describes.
fn synthetic_recording(tag: &str, s: &Synthetic) -> (PathBuf, PathBuf) {
    let dir = temp_dir(tag);
    let csv = dir.join("rec.csv");
    write_csv(&csv, s);
    (dir, csv)
}

/// `summarize` on the recording at `csv`, in memory (no file written).
fn summary_of(csv: &Path, axis: AxisChoice, mode: &str, facts: &PlantFacts) -> summarize::Summary {
    let rec = Recording::load(csv).unwrap();
    summarize::summarize(&rec, axis, 1.0, mode, None, facts).unwrap()
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn probe() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
}

/// The simulator's world origin in the controller's: any constant will do.
const TRUTH_OFFSET: [f64; 3] = [0.31, -0.12, 0.02];
/// A 60 N lateral push from row 5000 to row 5099 (t = 5.0–5.099 s).
const PUSH_ROWS: std::ops::Range<usize> = 5000..5100;
/// Rows whose ground truth the recorder lost (inside the push and after it).
const LOST_TRUTH_ROWS: std::ops::Range<usize> = 5040..5300;

/// The true CoM error at row `i` (along y, the reference's axis; `estimate` the
/// controller's error there): the estimate's in the take-over's first second (so the
/// frames' offset is found at the first controlled row), then half the estimate's plus
/// a bump the push causes, 10 mm at its start decaying linearly to 0 over 1 s — an error
/// the estimate does not see.
fn truth_error(i: usize, estimate: f64) -> f64 {
    let t = i as f64 / RATE_HZ;
    if t < TAKEOVER_S + 1.0 {
        return estimate;
    }
    let t0 = PUSH_ROWS.start as f64 / RATE_HZ;
    let bump = if t >= t0 {
        0.01 * (1.0 - (t - t0)).max(0.0)
    } else {
        0.0
    };
    0.5 * estimate + bump
}

/// Row i is at t = i / RATE_HZ. Columns: the ones `summarize` and `plot` read, named as in
/// docs/probe.md, in an order of our own (readers go by name).
fn write_csv(path: &Path, s: &Synthetic) {
    let joints = 3;
    let mut header = vec![
        "t_s",
        "controller_state",
        "com_x",
        "com_y",
        "com_z",
        "com_ref_x",
        "com_ref_y",
        "com_ref_z",
        "latency_us",
        "compute_us",
        "deadline_misses",
        "ticks",
        "rejected_inputs",
        "stale_ticks",
        "wrench_meas_l_fz",
        "wrench_meas_r_fz",
        "gt",
        "gt_sole_l_x",
        "gt_sole_l_y",
        "gt_sole_r_x",
        "gt_sole_r_y",
        "gt_wrench_l_fz",
        "gt_wrench_r_fz",
        "gt_fell",
        "n",
        "state_seq",
        "law_flags",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for j in 0..4 {
        header.push(format!("tau_{j}"));
    }
    if s.truth {
        for c in [
            "gt_com_x",
            "gt_com_y",
            "gt_com_z",
            "gt_ext_fx",
            "gt_ext_fy",
            "gt_ext_fz",
        ] {
            header.push(c.into());
        }
    }
    let mut text = header.join(",") + "\n";
    let rows = (DURATION_S * RATE_HZ) as usize;
    for r in 0..rows + s.trailing_stale {
        let i = r.min(rows - 1);
        let t = i as f64 / RATE_HZ;
        let controlled = t >= TAKEOVER_S;
        let state = if r >= rows {
            4
        } else if controlled {
            3
        } else {
            1
        };
        let reference = REF_AMPLITUDE * (2.0 * PI * REF_FREQ * t).sin();
        let error = if !controlled {
            0.3 // must not count: before the take-over
        } else if t < TAKEOVER_S + 1.0 {
            0.01 // must not count: the first second of control
        } else {
            ERR_A * (2.0 * PI * ERR_F * t).sin() + ERR_C
        };
        let latency = 40.0 + (i % 100) as f64;
        let (slip_rx, slip_ry) = if i == s.slip_spike_at {
            (2.0e-4, 1.0e-4)
        } else {
            (0.0, 0.0)
        };
        let fell = u8::from(s.fell_at.is_some_and(|k| i >= k));
        let mut cells: Vec<String> = vec![
            format!("{t}"),
            format!("{state}"),
            "0.01".into(),
            format!("{}", reference + error),
            "0.5".into(),
            "0.01".into(),
            format!("{reference}"),
            "0.5".into(),
            if controlled {
                format!("{latency}")
            } else {
                "999".into()
            },
            "25".into(),
            format!("{}", i / 1000),
            format!("{}", i + 1),
            "0".into(),
            "0".into(),
            format!("{}", 150.0 + 10.0 * (2.0 * PI * REF_FREQ * t).sin()),
            format!("{}", 150.0 - 10.0 * (2.0 * PI * REF_FREQ * t).sin()),
            "1".into(),
            format!("{}", 0.1 + 1.0e-4 * t / DURATION_S),
            "0.07".into(),
            format!("{}", 0.1 + slip_rx),
            format!("{}", -0.07 + slip_ry),
            format!("{}", 160.0 + 20.0 * (2.0 * PI * REF_FREQ * t).sin()),
            format!("{}", 164.0 - 20.0 * (2.0 * PI * REF_FREQ * t).sin()),
            format!("{fell}"),
            format!("{joints}"),
            format!("{}", i + 1),
            format!("{}", law_flags(i)),
            format!("{}", 10.0 * (t).sin()),
            format!("{}", -5.0 + t),
            "0".into(),
            String::new(),
        ];
        if s.truth && LOST_TRUTH_ROWS.contains(&i) {
            // A recorder that lost the ground truth of these rows, in the middle of the push.
            cells[16] = "0".into();
            cells.extend(std::iter::repeat_n(String::new(), 6));
        } else if s.truth {
            let push = if PUSH_ROWS.contains(&i) { 60.0 } else { 0.0 };
            cells.extend([
                format!("{}", 0.01 + TRUTH_OFFSET[0]),
                format!("{}", reference + truth_error(i, error) + TRUTH_OFFSET[1]),
                format!("{}", 0.5 + TRUTH_OFFSET[2]),
                "0".into(),
                format!("{push}"),
                "0".into(),
            ]);
        }
        text += &cells.join(",");
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// The synthetic run's `law_flags`: torque saturation before the take-over (must not
/// count) and in 10 controlled ticks, CoP saturation with the load on the right foot in
/// 200 more.
fn law_flags(i: usize) -> u32 {
    match i {
        100..150 => 1,
        5000..5200 => 2 | 8,
        6000..6010 => 1,
        _ => 0,
    }
}

#[test]
fn summarize_gives_the_tracking_slip_and_force_figures_of_the_formula() {
    let (dir, csv) = synthetic_recording(
        "summarize",
        &Synthetic {
            slip_spike_at: 4321,
            trailing_stale: 25,
            ..STEADY
        },
    );
    let mut opts = SummarizeOptions::new(csv.clone());
    opts.out = Some(dir.join("summary.json"));
    opts.mode = "lockstep".into();
    let s = summarize::run(&opts).unwrap();

    // From t = 3 s to 9.999 s: 7000 samples, exactly 7 periods of the 1 Hz error, so the
    // mean of sin² is 1/2 and of sin is 0: rms = sqrt(A²/2 + C²); the sine peaks at
    // t = 3.25 s, a sample, so max = A + C.
    assert_eq!(s.com_tracking.axis, "y");
    assert_eq!(s.com_tracking.samples, 7000);
    let rms = (ERR_A * ERR_A / 2.0 + ERR_C * ERR_C).sqrt();
    assert!(
        (s.com_tracking.rms_m.unwrap() - rms).abs() < 1e-12,
        "{:?} vs {rms}",
        s.com_tracking.rms_m
    );
    assert!((s.com_tracking.max_m.unwrap() - (ERR_A + ERR_C)).abs() < 1e-12);
    assert!((s.com_tracking.from_s.unwrap() - 3.0).abs() < 1e-12);
    assert!(
        (TAKEOVER_S * RATE_HZ) as usize > 150,
        "the first flags must fall before the take-over"
    );
    assert_eq!(
        s.saturation,
        Some(summarize::Saturation {
            torque_ticks: 10,
            cop_ticks: 200,
            one_foot_ticks: 200
        })
    );

    // Left sole drifts 1e-4 m over 10 s (largest at the last sample), the right one jumps
    // once by (2e-4, 1e-4).
    let left_slip = 1.0e-4 * 9.999 / DURATION_S;
    let right_slip = (2.0e-4f64).hypot(1.0e-4);
    assert!((s.feet.left.max_slip_m.unwrap() - left_slip).abs() < 1e-15);
    assert!((s.feet.right.max_slip_m.unwrap() - right_slip).abs() < 1e-15);
    assert!((s.feet.max_slip_m.unwrap() - right_slip).abs() < 1e-15);

    // The smallest true normal force under control, evaluated directly from the formula.
    let mut min_l = f64::INFINITY;
    let mut min_r = f64::INFINITY;
    for i in (TAKEOVER_S * RATE_HZ) as usize..(DURATION_S * RATE_HZ) as usize {
        let t = i as f64 / RATE_HZ;
        min_l = min_l.min(160.0 + 20.0 * (2.0 * PI * REF_FREQ * t).sin());
        min_r = min_r.min(164.0 - 20.0 * (2.0 * PI * REF_FREQ * t).sin());
    }
    assert_eq!(s.feet.force_source, "ground_truth");
    assert_eq!(s.feet.left.min_normal_force_n, Some(min_l));
    assert_eq!(s.feet.right.min_normal_force_n, Some(min_r));
    assert_eq!(s.feet.min_normal_force_n, Some(min_l.min(min_r)));

    // 8000 controlled rows of 40 + (i mod 100) µs: 80 of each value 40..=139.
    assert_eq!(s.latency_us.count, 8000);
    assert_eq!((s.latency_us.min, s.latency_us.max), (40.0, 139.0));
    assert_eq!(s.latency_us.p50, 89.0);
    assert_eq!(s.latency_us.p99, 138.0);
    assert_eq!(s.compute_us.p99, 25.0);
    assert_eq!(s.deadline_misses, 9);
    assert_eq!(s.ticks, 10_000);
    assert!(!s.fell);
    assert_eq!(s.mode, "lockstep");
    assert!((s.duration_s - 9.999).abs() < 1e-12);
    assert!((s.controlled_s - 7.999).abs() < 1e-9);
    // The 25 stale rows after the last state (safe) are not part of the run.
    assert_eq!(s.controller_states, vec!["checking", "balancing"]);
    assert_eq!((s.rows, s.rows_after_last_state), (10_000, 25));

    // The file has the fields the issue asks for, under these names.
    let v = read_json(&dir.join("summary.json"));
    for key in [
        "/duration_s",
        "/mode",
        "/fell",
        "/com_tracking/axis",
        "/com_tracking/rms_m",
        "/com_tracking/max_m",
        "/feet/max_slip_m",
        "/feet/min_normal_force_n",
        "/latency_us/p50",
        "/latency_us/p99",
        "/latency_us/p999",
        "/latency_us/max",
        "/compute_us/p50",
        "/compute_us/p99",
        "/compute_us/max",
        "/deadline_misses",
        "/ticks",
    ] {
        assert!(v.pointer(key).is_some(), "summary.json has no {key}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn summarize_reports_a_fall_and_honours_a_fixed_axis() {
    let (dir, csv) = synthetic_recording(
        "fell",
        &Synthetic {
            fell_at: Some(9000),
            ..STEADY
        },
    );
    let s = summary_of(&csv, AxisChoice::Fixed(0), "realtime", &PlantFacts::default());
    assert!(s.fell);
    // The plant's summary sees every step: its slip wins, its fall counts.
    let plant = PlantFacts {
        fell: true,
        max_foot_slip_m: Some(0.004),
    };
    let s2 = summary_of(&csv, AxisChoice::Auto, "realtime", &plant);
    assert_eq!(
        (s2.feet.max_slip_m, s2.feet.slip_source.as_str()),
        (Some(0.004), "plant_summary")
    );
    // com_x − com_ref_x is 0 in every row.
    assert_eq!(s.com_tracking.axis, "x");
    assert_eq!(s.com_tracking.max_m, Some(0.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn summarize_records_the_requested_mode_why_and_the_machine_check() {
    let (dir, csv) = synthetic_recording("mode", &STEADY);
    // Without the new options: requested = what ran, no reason, no check.
    let out = dir.join("plain.json");
    let st = probe()
        .args(["summarize", "--quiet", "--mode", "realtime", "--recording"])
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let v = read_json(&out);
    assert_eq!(
        (&v["mode"], &v["requested_mode"], &v["mode_reason"], &v["jitter"]),
        (
            &"realtime".into(),
            &"realtime".into(),
            &serde_json::Value::Null,
            &serde_json::Value::Null
        ),
        "{v}"
    );

    // The demo's fallback: a failed machine check, lockstep ran.
    let jitter = dir.join("jitter.json");
    let st = probe()
        .args(["jitter", "--duration", "0.05", "--max-late-us", "0.001", "--json"])
        .arg(&jitter)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let out = dir.join("fallback.json");
    let res = probe()
        .args([
            "summarize",
            "--mode",
            "lockstep",
            "--requested-mode",
            "realtime",
            "--mode-reason",
            "--realtime not given, machine check failed",
            "--recording",
        ])
        .arg(&csv)
        .arg("--jitter")
        .arg(&jitter)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let v = read_json(&out);
    assert_eq!(v["mode"], "lockstep", "{v}");
    assert_eq!(v["requested_mode"], "realtime", "{v}");
    assert_eq!(
        v["mode_reason"], "--realtime not given, machine check failed",
        "{v}"
    );
    assert_eq!(v.pointer("/jitter/verdict_ok"), Some(&false.into()), "{v}");
    assert_eq!(v.pointer("/jitter/max_late_us"), Some(&0.001.into()), "{v}");
    let table = String::from_utf8_lossy(&res.stdout);
    assert!(
        table.contains("realtime requested, lockstep ran: --realtime not given, machine check failed"),
        "{table}"
    );
    assert!(
        table.contains("machine check") && table.contains("cannot hold"),
        "{table}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn summarize_names_the_file_and_line_of_bad_input() {
    let dir = temp_dir("bad");
    let csv = dir.join("rec.csv");
    std::fs::write(&csv, "t_s,controller_state\n0.0,3\n0.001,three\n").unwrap();
    let e = summarize::run(&SummarizeOptions::new(csv.clone()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("rec.csv:3") && e.contains("controller_state"), "{e}");
    std::fs::write(&csv, "t_s,controller_state\n0.0,3\n").unwrap();
    let e = summarize::run(&SummarizeOptions::new(csv))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no column `com_y`") || e.contains("no column `com_ref_x`"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let be = |k: usize| u32::from_be_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
    (be(16), be(20))
}

#[test]
fn plot_writes_the_four_figures() {
    let (dir, csv) = synthetic_recording("plot", &STEADY);
    let out = dir.join("plots");
    let paths = wbc_probe::plot::run(&csv, &out, &wbc_probe::plot::SoleBox::default()).unwrap();
    assert_eq!(paths.len(), 4);
    for p in &paths {
        let (w, h) = png_size(p);
        assert!(w >= 1000 && h >= 600, "{}: {w}×{h}", p.display());
        // A blank figure of this size compresses to a few kB; curves, text and bars make
        // it much larger.
        let len = std::fs::metadata(p).unwrap().len();
        assert!(len > 20_000, "{} is only {len} bytes", p.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn docs_list_every_recording_column() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/probe.md")).unwrap();
    let begin = "<!-- columns:begin (wbc-probe record --columns) -->\n";
    let end = "<!-- columns:end -->";
    let a = doc.find(begin).expect("docs/probe.md has the columns appendix") + begin.len();
    let b = doc[a..].find(end).expect("the appendix is closed") + a;
    assert_eq!(
        &doc[a..b],
        wbc_probe::record::columns_markdown(),
        "docs/probe.md's column table is stale: replace it with `wbc-probe record --columns`"
    );
}

#[test]
fn summarize_tracks_the_true_com_and_the_push_the_estimate_does_not_see() {
    let (dir, csv) = synthetic_recording(
        "truth",
        &Synthetic {
            truth: true,
            ..STEADY
        },
    );
    let s = summary_of(&csv, AxisChoice::Auto, "lockstep", &PlantFacts::default());

    // The generating formulas evaluated directly, row by row, over the tracking rows
    // (t ≥ 3 s) and from the push's start.
    let estimate_error = |i: usize| {
        let t = i as f64 / RATE_HZ;
        ERR_A * (2.0 * PI * ERR_F * t).sin() + ERR_C
    };
    let rows = 3000..10_000;
    let kept = |i: &usize| !LOST_TRUTH_ROWS.contains(i);
    let rms = |f: &dyn Fn(usize) -> f64, all: bool| {
        let v: Vec<f64> = rows.clone().filter(|i| all || kept(i)).map(f).collect();
        (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
    };
    let truth = |i: usize| truth_error(i, estimate_error(i));
    assert_eq!(s.com_tracking.source, "ground_truth");
    assert_eq!(s.com_tracking.samples, 7000 - LOST_TRUTH_ROWS.len() as u64);
    let (rt, rtrue) = (s.com_tracking.rms_m.unwrap(), rms(&truth, false));
    assert!((rt - rtrue).abs() < 1e-9, "true rms {rt} vs {rtrue}");
    let est = s
        .com_tracking_estimate
        .as_ref()
        .expect("the estimate beside the truth");
    assert_eq!(est.source, "estimate");
    let (re, rest) = (est.rms_m.unwrap(), rms(&estimate_error, true));
    assert!((re - rest).abs() < 1e-9, "estimated rms {re} vs {rest}");

    // The estimate is off by the difference of the two errors, on y only.
    let e = s.com_estimate_error.as_ref().expect("estimate vs truth");
    let worst = (2000..10_000)
        .filter(kept)
        .map(|i| {
            let t = i as f64 / RATE_HZ;
            let est = if t < TAKEOVER_S + 1.0 {
                0.01
            } else {
                estimate_error(i)
            };
            (truth_error(i, est) - est).abs()
        })
        .fold(0.0, f64::max);
    assert!((e.max_m.unwrap() - worst).abs() < 1e-9, "{e:?} vs {worst}");
    assert_eq!(e.samples, 8000 - LOST_TRUTH_ROWS.len() as u64);

    assert_eq!(s.pushes.len(), 1);
    let p = &s.pushes[0];
    // The last row the recorder saw the push in: the rest of it was lost.
    let seen_end = (LOST_TRUTH_ROWS.start - 1) as f64 / RATE_HZ;
    assert!(
        (p.start_s - 5.0).abs() < 1e-12 && (p.end_s - seen_end).abs() < 1e-12,
        "{p:?}"
    );
    assert_eq!(p.force_n, 60.0);
    let after = PUSH_ROWS.start..10_000;
    let peak = after
        .clone()
        .filter(kept)
        .map(|i| truth(i).abs())
        .fold(0.0, f64::max);
    assert!((p.peak_error_m.unwrap() - peak).abs() < 1e-9, "{p:?} vs {peak}");
    // Back under 2 mm for good after the last row at or above it.
    let last = after
        .clone()
        .filter(kept)
        .filter(|&i| truth(i).abs() >= 2e-3)
        .max()
        .unwrap();
    let recovered = last as f64 / RATE_HZ - seen_end;
    assert!(
        (p.recovered_after_s.unwrap() - recovered).abs() < 1e-9,
        "{p:?} vs {recovered}"
    );
    // The bump is 10 mm at the push: the estimate, blind to it, stays under 1.5 mm.
    assert!(p.peak_error_m.unwrap() > 9e-3 && est.max_m.unwrap() < 1.6e-3);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The synthetic recording with a `fault` column: `code` (and the safe state) from row
/// `from` on.
fn with_fault(csv: &Path, from: usize, code: u32) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let state_col = header.split(',').position(|c| c == "controller_state").unwrap();
    let mut out = format!("{header},fault\n");
    for (i, line) in lines.enumerate() {
        let mut cells: Vec<String> = line.split(',').map(String::from).collect();
        let fault = if i >= from {
            cells[state_col] = "4".into();
            code
        } else {
            0
        };
        out += &format!("{},{fault}\n", cells.join(","));
    }
    std::fs::write(csv, out).unwrap();
}

#[test]
fn summarize_names_the_fault_that_sent_the_controller_safe() {
    let dir = temp_dir("fault");
    let csv = dir.join("rec.csv");
    let facts = PlantFacts::default();
    let summary = |csv: &Path| summary_of(csv, AxisChoice::Auto, "lockstep", &facts);
    // Code 3 of docs/controller.md's table.
    write_csv(&csv, &STEADY);
    with_fault(&csv, 9000, 3);
    let s = summary(&csv);
    assert_eq!(s.controller_fault.as_deref(), Some("joint limits"));
    assert_eq!(s.controller_states, vec!["checking", "balancing", "safe"]);
    assert!(summarize::table(&s).contains("balancing -> safe (joint limits)"));
    // Code 10, a shutdown, is an ordered stop, not a fault.
    write_csv(&csv, &STEADY);
    with_fault(&csv, 9000, 10);
    assert_eq!(summary(&csv).controller_fault, None);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A synthetic walk of two steps (the right foot to (0.1, −0.14), then the left to
/// (0.2, 0) turned 0.1 rad): the footprints are where the soles stood at take-over and
/// where each footstep was when its count dropped, and both walk figures are drawn.
#[test]
fn a_walk_gets_its_footprints_and_two_more_figures() {
    let dir = temp_dir("walk-plot");
    let csv = dir.join("walk.csv");
    let mut text = String::from(
        "t_s,controller_state,phase,step,footstep_count,footstep_feet,footstep_0_x,footstep_0_y,footstep_0_yaw,\
         sole_l_x,sole_l_y,sole_r_x,sole_r_y,com_x,com_y,dcm_x,dcm_y,dcm_ref_x,dcm_ref_y,cmp_ref_x,cmp_ref_y\n",
    );
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let (count, feet, step) = if t < 1.0 {
            (2, 1, [0.1, -0.14, 0.0])
        } else if t < 2.0 {
            (1, 0, [0.2, 0.0, 0.1])
        } else {
            (0, 0, [0.0, 0.0, 0.0])
        };
        let right_x = if t < 1.0 { 0.0 } else { 0.1 };
        let left_x = if t < 2.0 { 0.0 } else { 0.2 };
        let phase = if (0.3..0.9).contains(&(t % 1.0)) && t < 2.0 {
            4
        } else {
            2
        };
        let x = 0.1 * t / 3.0;
        let y = -0.07 + 0.05 * (std::f64::consts::PI * t).sin();
        text.push_str(&format!(
            "{t},3,{phase},{},{count},{feet},{},{},{},{left_x},0,{right_x},-0.14,{x},{y},{},{},{},{},{},{}\n",
            t as u32,
            step[0],
            step[1],
            step[2],
            x + 0.01,
            y + 0.01,
            x + 0.011,
            y + 0.009,
            x,
            y - 0.02,
        ));
    }
    std::fs::write(&csv, text).unwrap();
    let rec = Recording::load(&csv).unwrap();
    let prints = wbc_probe::plot::walk::footprints(&rec).unwrap();
    let summary: Vec<(f64, f64, f64, bool)> = prints.iter().map(|f| (f.x, f.y, f.yaw, f.right)).collect();
    assert_eq!(
        summary,
        vec![
            (0.0, 0.0, 0.0, false),
            (0.0, -0.14, 0.0, true),
            (0.1, -0.14, 0.0, true),
            (0.2, 0.0, 0.1, false),
        ]
    );
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).unwrap();
    let paths = wbc_probe::plot::walk::run(&rec, &out, &wbc_probe::plot::SoleBox::default()).unwrap();
    let names: Vec<String> = paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["walk_top.png", "walk_dcm.png"]);
    for p in &paths {
        let (w, h) = png_size(p);
        assert!(w >= 1000 && h >= 600, "{}: {w}×{h}", p.display());
        let len = std::fs::metadata(p).unwrap().len();
        assert!(len > 20_000, "{} is only {len} bytes", p.display());
    }
    // A recording without footsteps is no walk: no walk figures.
    let (dir2, standing) = synthetic_recording("walk-plot-standing", &STEADY);
    let rec = Recording::load(&standing).unwrap();
    assert!(
        wbc_probe::plot::walk::run(&rec, &out, &wbc_probe::plot::SoleBox::default())
            .unwrap()
            .is_empty()
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}
