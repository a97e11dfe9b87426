//! Every robot of the PyPI package `icub-models` loads, with Pinocchio's total mass and
//! joint count. Skipped, with a message, where Python lacks `icub_models` or `pinocchio`
//! (CI installs both from scripts/requirements.txt).

use std::process::Command;

const PROBE: &str = r#"
import glob, os, icub_models, pinocchio as pin
root = os.path.dirname(os.path.dirname(icub_models.get_model_file("iCubGenova04")))
for path in sorted(glob.glob(os.path.join(root, "*", "model.urdf"))):
    m = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    print(path, repr(pin.computeTotalMass(m)), m.nv - 6)
"#;

#[test]
fn every_icub_models_variant_matches_pinocchio() {
    let out = match Command::new("python3").arg("-c").arg(PROBE).output() {
        Ok(o) if o.status.success() => o,
        Ok(o) => {
            eprintln!(
                "SKIPPED: python3 cannot read icub-models with Pinocchio (pip install -r scripts/requirements.txt): {}",
                String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("")
            );
            return;
        }
        Err(e) => {
            eprintln!("SKIPPED: no python3 ({e})");
            return;
        }
    };
    let text = String::from_utf8(out.stdout).unwrap();
    let mut n = 0;
    for line in text.lines() {
        let parts: Vec<&str> = line.split_whitespace().collect();
        let (path, mass, joints): (&str, f64, usize) =
            (parts[0], parts[1].parse().unwrap(), parts[2].parse().unwrap());
        // A model whose inertias are not physical is refused by default, naming the link,
        // and loads (as Pinocchio loads it) only when the caller allows it.
        let model = match wbc_dynamics::Model::from_urdf_file(path) {
            Ok(m) => m,
            Err(e) => {
                let e = e.to_string();
                assert!(
                    e.contains("triangle inequality") && e.contains("link `"),
                    "{path}: {e}"
                );
                let allow = wbc_dynamics::UrdfOptions {
                    allow_nonphysical_inertia: true,
                };
                let m =
                    wbc_dynamics::Model::from_urdf_file_with(path, allow).unwrap_or_else(|e| panic!("{e}"));
                assert!(!m.urdf().warnings.is_empty(), "{path}");
                eprintln!("{path}: non-physical inertias, loaded only when allowed: {e}");
                m
            }
        };
        assert_eq!(model.njoints(), joints, "{path}");
        assert!(
            (model.total_mass() - mass).abs() <= 1e-9 * mass,
            "{path}: {} vs {mass}",
            model.total_mass()
        );
        n += 1;
    }
    assert!(n >= 14, "only {n} variants found");
    eprintln!("{n} icub-models variants checked");
}
