//! Another robot than the shipped one: the seed experiment (the shipped configurations,
//! the lateral CoM sway) on `iCubGenova11` of the PyPI package `icub-models`, whose feet
//! have mesh collisions, so the plant takes its soles from `contact.sole_x`/`sole_y`.
//! Skipped, with a message, where Python lacks `icub_models` (CI installs it,
//! `pip install icub-models==3.2.0`).

use std::path::PathBuf;
use std::process::Command;

use wbc_e2e::*;

/// The sole of iCubGenova11's left foot in `l_sole`, m: the bounding box of its collision
/// mesh (`sim_sea_2-5_l_sole_prt-binary.stl`) in the sole plane. Its bottom lies 10.5 mm
/// below the sole frame, as the shipped model's box does.
const GENOVA11_SOLE: &str = "sole_x = [-0.068, 0.130]\nsole_y = [-0.045, 0.053]\n";

fn icub_models_urdf(robot: &str) -> Option<PathBuf> {
    let probe = format!("import icub_models; print(icub_models.get_model_file({robot:?}))");
    match Command::new("python3").args(["-c", &probe]).output() {
        Ok(o) if o.status.success() => Some(PathBuf::from(String::from_utf8(o.stdout).ok()?.trim())),
        Ok(o) => {
            eprintln!(
                "SKIPPED: python3 has no icub_models (pip install icub-models==3.2.0): {}",
                String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("")
            );
            None
        }
        Err(e) => {
            eprintln!("SKIPPED: no python3 ({e})");
            None
        }
    }
}

#[test]
fn seed_experiment_on_icub_genova11() {
    let Some(urdf) = icub_models_urdf("iCubGenova11") else {
        return;
    };
    let run = Run::new("genova11").with_model(&urdf).with_controller_config(&[]);
    // `[contact]` is the shipped file's; the sole goes below its keys.
    let cfg = run.plant_config("");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let text = text.replacen("[contact]\n", &format!("[contact]\n{GENOVA11_SOLE}"), 1);
    std::fs::write(&cfg, text).unwrap();

    let (w, ctrl_status) = run.to_the_end(&cfg, 8.0);
    assert!(
        ctrl_status.is_some_and(|s| s.success()),
        "controller: {ctrl_status:?}\n{}",
        run.log("controller.log")
    );
    let plant_log = run.log("plant.log");
    assert!(plant_log.contains("(contact.sole_x, sole_y)"), "{plant_log}");
    let t0 = balancing_start(&w.seen);
    assert!(
        w.last_sim_time() >= t0 + 6.0,
        "run ended at {:.2} s, takeover at {t0:.2} s",
        w.last_sim_time()
    );
    check_stays_up(&w.seen, t0);
    let (rms, max, n) = tracking(&w.seen, t0 + 1.0, t0 + 6.0);
    let slip = max_slip(&w.seen, t0);
    eprintln!(
        "iCubGenova11: {n} samples, CoM lateral error rms {:.3} mm, max {:.3} mm, slip {:.4} mm",
        rms * 1e3,
        max * 1e3,
        slip * 1e3
    );
    assert!(n > 4_000, "only {n} telemetry samples while balancing");
    assert!(rms < 1e-3, "CoM lateral RMS error {:.3} mm", rms * 1e3);
    assert!(max < 3e-3, "CoM lateral max error {:.3} mm", max * 1e3);
    assert!(slip < 1e-3, "a foot slid {:.3} mm", slip * 1e3);
}
