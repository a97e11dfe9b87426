//! The short human-readable table of a run's [`Summary`] (what `wbc-probe summarize`
//! and the demo print), section by section.

use std::fmt::Write as _;

use crate::summarize::{Summary, RECOVERED_BELOW_M};

/// The short human-readable table of a summary.
pub fn table(s: &Summary) -> String {
    let mut o = String::new();
    run_lines(&mut o, s);
    com_lines(&mut o, s);
    contact_lines(&mut o, s);
    timing_lines(&mut o, s);
    o
}

fn mm(v: Option<f64>) -> String {
    v.map_or("n/a".to_string(), |v| format!("{:.3} mm", v * 1e3))
}

fn newton(v: Option<f64>) -> String {
    v.map_or("n/a".to_string(), |v| format!("{v:.1} N"))
}

/// The run: its mode, the machine check, whether the robot fell.
fn run_lines(o: &mut String, s: &Summary) {
    let _ = writeln!(
        o,
        "run: {} mode, {:.1} s recorded, {:.1} s under control",
        s.mode, s.duration_s, s.controlled_s
    );
    if s.requested_mode != s.mode || s.mode_reason.is_some() {
        let _ = writeln!(
            o,
            "  {:<26}{}{}",
            "mode",
            if s.requested_mode != s.mode {
                format!("{} requested, {} ran", s.requested_mode, s.mode)
            } else {
                s.mode.clone()
            },
            s.mode_reason.as_ref().map_or(String::new(), |r| format!(": {r}"))
        );
    }
    if let Some(j) = &s.jitter {
        let _ = writeln!(
            o,
            "  {:<26}{} Hz: wake-ups late p99.9 {:.1}   max {:.1} µs, {} a period late or more ({})",
            "machine check",
            j.rate_hz,
            j.late_us.p999,
            j.late_us.max,
            j.late_over_period,
            if j.verdict_ok { "ok" } else { "cannot hold" }
        );
    }
    let _ = writeln!(o, "  {:<26}{}", "robot fell", if s.fell { "YES" } else { "no" });
}

/// CoM tracking, the estimate against the truth, the pushes.
fn com_lines(o: &mut String, s: &Summary) {
    for c in std::iter::once(&s.com_tracking).chain(&s.com_tracking_estimate) {
        let who = if c.source == "ground_truth" {
            "true"
        } else {
            "estimated"
        };
        let _ = writeln!(
            o,
            "  {:<26}rms {}   max {}   ({} samples from t = {})",
            format!("CoM tracking ({}, {who})", c.axis),
            mm(c.rms_m),
            mm(c.max_m),
            c.samples,
            c.from_s.map_or("n/a".into(), |t| format!("{t:.2} s"))
        );
    }
    if let Some(e) = &s.com_estimate_error {
        let _ = writeln!(
            o,
            "  {:<26}rms {}   max {}{}",
            "CoM estimate vs truth",
            mm(e.rms_m),
            mm(e.max_m),
            e.max_at_s.map_or(String::new(), |t| format!(" at {t:.2} s"))
        );
    }
    for p in &s.pushes {
        let _ = writeln!(
            o,
            "  {:<26}{:.0} N at {:.2}–{:.2} s: peak CoM error {}, back under {:.0} mm {}",
            "push",
            p.force_n,
            p.start_s,
            p.end_s,
            mm(p.peak_error_m),
            RECOVERED_BELOW_M * 1e3,
            p.recovered_after_s
                .map_or("never".to_string(), |r| format!("{r:.2} s after it"))
        );
    }
}

/// The feet: slip and forces, single support, the swing foot, touch-downs.
fn contact_lines(o: &mut String, s: &Summary) {
    let _ = writeln!(
        o,
        "  {:<26}max slip {}   min normal force {} ({})",
        "feet",
        mm(s.feet.max_slip_m),
        newton(s.feet.min_normal_force_n),
        s.feet.force_source
    );
    if let Some(ss) = s.single_support_s {
        let steps = s.phases.iter().filter(|p| p.name == "single_support").count();
        let _ = writeln!(
            o,
            "  {:<26}{ss:.2} s with one sole in contact ({}), {steps} holds, stance slip {}",
            "single support",
            s.single_support_source.as_deref().unwrap_or("?"),
            s.stance_slip_mm
                .map_or("n/a".to_string(), |v| format!("{v:.3} mm"))
        );
    }
    for w in s.swing_tracking.iter().chain(&s.swing_tracking_estimate) {
        let who = if w.source == "ground_truth" {
            "true"
        } else {
            "estimated"
        };
        let phases: Vec<String> = w
            .phases
            .iter()
            .map(|(k, v)| format!("{k} {}", mm(v.rms_m)))
            .collect();
        let _ = writeln!(
            o,
            "  {:<26}rms {}   max {}   ({})",
            format!("swing foot ({who})"),
            mm(w.all.rms_m),
            mm(w.all.max_m),
            phases.join(", ")
        );
    }
    for td in &s.touchdowns {
        let how = match (td.early, td.late) {
            (true, _) => ", early",
            (_, true) => ", late",
            _ => "",
        };
        let _ = writeln!(
            o,
            "  {:<26}{} foot at {:.2} s (step {}{how})",
            "touch-down", td.foot, td.time_s, td.step
        );
    }
}

/// Latency, compute time, saturation, the controller's counters and states.
fn timing_lines(o: &mut String, s: &Summary) {
    let _ = writeln!(
        o,
        "  {:<26}p50 {:.1}   p99 {:.1}   p99.9 {:.1}   max {:.1} µs  ({} ticks)",
        "sensor -> torque latency",
        s.latency_us.p50,
        s.latency_us.p99,
        s.latency_us.p999,
        s.latency_us.max,
        s.latency_us.count
    );
    let _ = writeln!(
        o,
        "  {:<26}p50 {:.1}   p99 {:.1}   max {:.1} µs",
        "compute", s.compute_us.p50, s.compute_us.p99, s.compute_us.max
    );
    if let Some(p) = &s.probe {
        let _ = writeln!(
            o,
            "  {:<26}p50 {:.1}   p99 {:.1}   max {:.1} µs",
            "sensor -> probe receipt",
            p.sensor_to_probe_us.p50,
            p.sensor_to_probe_us.p99,
            p.sensor_to_probe_us.max
        );
    }
    if let Some(sat) = &s.saturation {
        let _ = writeln!(
            o,
            "  {:<26}torque {} ticks, CoP {} ticks, one foot carrying all {} ticks",
            "law saturated", sat.torque_ticks, sat.cop_ticks, sat.one_foot_ticks
        );
    }
    let _ = writeln!(
        o,
        "  {:<26}{} in {} ticks (rejected inputs {}, stale ticks {})",
        "deadline misses", s.deadline_misses, s.ticks, s.rejected_inputs, s.stale_ticks
    );
    let fault = s
        .controller_fault
        .as_ref()
        .map_or(String::new(), |f| format!(" ({f})"));
    let _ = writeln!(
        o,
        "  {:<26}{}{fault}",
        "controller states",
        s.controller_states.join(" -> ")
    );
}
