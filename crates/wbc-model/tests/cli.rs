//! The `wbc-model` binary end to end: its numbers against Pinocchio's fixtures, the two
//! base velocity conventions against each other, and its error messages.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{DMatrix, Matrix3, Vector3};
use serde_json::{json, Value};

const TOL: f64 = 1e-9;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn icub() -> String {
    repo()
        .join("models/iCubGenova04/model.urdf")
        .display()
        .to_string()
}

fn fixture(name: &str) -> Value {
    let p = repo().join(format!("crates/wbc-dynamics/tests/fixtures/{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(&p).expect("fixture readable")).expect("fixture parses")
}

/// A fresh directory for one test's files.
fn scratch(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("wbc-model-cli-{test}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_wbc-model"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary starts");
    {
        let mut pipe = child.stdin.take().unwrap();
        if let Some(text) = stdin {
            // The tool may fail (and close its end) before reading anything, e.g. when the
            // model does not load.
            let _ = pipe.write_all(text.as_bytes());
        }
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "the tool panicked: {stderr}");
    out
}

/// Runs `eval` on `states` (through a file) and returns the parsed output.
fn eval(dir: &Path, extra: &[&str], states: &Value) -> Value {
    static RUNS: AtomicUsize = AtomicUsize::new(0);
    let path = dir.join(format!("states-{}.json", RUNS.fetch_add(1, Ordering::Relaxed)));
    std::fs::write(&path, serde_json::to_string(states).unwrap()).unwrap();
    let model = icub();
    let p = path.display().to_string();
    let mut args = vec!["eval", model.as_str(), "--states", p.as_str()];
    args.extend_from_slice(extra);
    let out = run(&args, None);
    assert!(
        out.status.success(),
        "eval failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("eval prints JSON")
}

/// Runs a command expected to fail with a usage/input error and returns its stderr.
fn fails(args: &[&str], stdin: Option<&str>) -> String {
    let out = run(args, stdin);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(2),
        "expected exit 2 for {args:?}, stderr: {err}"
    );
    assert!(out.stdout.is_empty(), "no output expected on failure");
    err
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn mat(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().expect("rows").iter().map(nums).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |r, c| rows[r][c])
}

fn col(v: &Value) -> DMatrix<f64> {
    let x = nums(v);
    DMatrix::from_column_slice(x.len(), 1, &x)
}

fn rel_err(got: &DMatrix<f64>, want: &DMatrix<f64>) -> f64 {
    assert_eq!(got.shape(), want.shape());
    (got - want).norm() / want.norm().max(1e-12)
}

fn close(what: &str, got: &DMatrix<f64>, want: &DMatrix<f64>) {
    let e = rel_err(got, want);
    assert!(e <= TOL, "{what}: relative error {e:e}");
}

/// The fixture's states in the CLI's input format (body convention).
fn cli_states(fix: &Value) -> Value {
    let names: Vec<String> = fix["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    let named = |x: &[f64]| -> Value {
        Value::Object(names.iter().cloned().zip(x.iter().map(|v| json!(v))).collect())
    };
    let states: Vec<Value> = fix["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let (q, v, a) = (nums(&s["q"]), nums(&s["v"]), nums(&s["a"]));
            json!({
                "base_position": &q[..3],
                "base_orientation_xyzw": &q[3..7],
                "joint_positions": named(&q[7..]),
                "base_velocity": &v[..6],
                "joint_velocities": named(&v[6..]),
                "base_acceleration": &a[..6],
                "joint_accelerations": named(&a[6..]),
            })
        })
        .collect();
    json!({ "frames": fix["frames"], "states": states })
}

/// `perm[k]` is the CLI's index of the fixture's velocity coordinate `k` (matched by name).
fn dof_permutation(fix: &Value, out: &Value) -> Vec<usize> {
    let dofs: Vec<&str> = out["dof_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(
        &dofs[..6],
        &["base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz"]
    );
    let mut perm: Vec<usize> = (0..6).collect();
    for n in fix["joint_names"].as_array().unwrap() {
        let n = n.as_str().unwrap();
        perm.push(
            dofs.iter()
                .position(|d| *d == n)
                .unwrap_or_else(|| panic!("{n} not in dof_names")),
        );
    }
    assert_eq!(perm.len(), dofs.len());
    perm
}

/// The fixture matrix `m` with its velocity columns (and, with `rows`, rows) put into the
/// CLI's order.
fn reorder(m: &DMatrix<f64>, perm: &[usize], rows: bool, cols: bool) -> DMatrix<f64> {
    let mut out = m.clone();
    for r in 0..m.nrows() {
        for c in 0..m.ncols() {
            let rr = if rows { perm[r] } else { r };
            let cc = if cols { perm[c] } else { c };
            out[(rr, cc)] = m[(r, c)];
        }
    }
    out
}

fn compare_with_pinocchio(fix: &Value, out: &Value) {
    let perm = dof_permutation(fix, out);
    let frames: Vec<&str> = fix["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    let want_states = fix["states"].as_array().unwrap();
    let got_states = out["results"].as_array().unwrap();
    assert_eq!(got_states.len(), want_states.len());
    for (i, (want, got)) in want_states.iter().zip(got_states).enumerate() {
        let check = |what: &str, g: &Value, w: &Value, rows: bool, cols: bool| {
            let (g, w) = if g.as_array().unwrap()[0].is_array() {
                (mat(g), mat(w))
            } else {
                (col(g), col(w))
            };
            close(&format!("state {i}: {what}"), &g, &reorder(&w, &perm, rows, cols));
        };
        let fw = want["total_mass"].as_f64().unwrap();
        assert!((got["total_mass"].as_f64().unwrap() - fw).abs() <= TOL * fw);
        check(
            "mass_matrix",
            &got["mass_matrix"],
            &want["mass_matrix"],
            true,
            true,
        );
        check(
            "bias_forces",
            &got["bias_forces"],
            &want["bias_forces"],
            true,
            false,
        );
        check(
            "gravity_forces",
            &got["gravity_forces"],
            &want["gravity_forces"],
            true,
            false,
        );
        check(
            "inverse_dynamics",
            &got["inverse_dynamics"],
            &want["rnea"],
            true,
            false,
        );
        check("com", &got["com"], &want["com"], false, false);
        check(
            "com_jacobian",
            &got["com_jacobian"],
            &want["com_jacobian"],
            false,
            true,
        );
        check(
            "centroidal_momentum_matrix",
            &got["centroidal_momentum_matrix"],
            &want["centroidal_momentum_matrix"],
            false,
            true,
        );
        check(
            "centroidal_momentum",
            &got["centroidal_momentum"],
            &want["centroidal_momentum"],
            false,
            false,
        );
        check(
            "centroidal_momentum_bias",
            &got["centroidal_momentum_bias"],
            &want["centroidal_momentum_bias"],
            false,
            false,
        );
        for f in &frames {
            let (g, w) = (&got["frames"][f], &want["frames"][f]);
            assert!(g.is_object(), "state {i}: frame {f} missing from the output");
            check(
                &format!("{f} position"),
                &g["position"],
                &w["translation"],
                false,
                false,
            );
            check(
                &format!("{f} rotation"),
                &g["rotation"],
                &w["rotation"],
                false,
                false,
            );
            check(
                &format!("{f} jacobian"),
                &g["jacobian"],
                &w["jacobian"],
                false,
                true,
            );
            check(
                &format!("{f} velocity"),
                &g["velocity"],
                &w["velocity"],
                false,
                false,
            );
            check(
                &format!("{f} J̇ν"),
                &g["classical_acceleration_bias"],
                &w["classical_acceleration_bias"],
                false,
                false,
            );
        }
    }
}

#[test]
fn eval_matches_pinocchio_on_the_full_model() {
    let dir = scratch("full");
    let fix = fixture("full");
    assert!(fix["states"].as_array().unwrap().len() >= 20);
    let out = eval(&dir, &[], &cli_states(&fix));
    assert_eq!(out["velocity_convention"], "body");
    assert_eq!(out["dof_names"].as_array().unwrap().len(), 38);
    compare_with_pinocchio(&fix, &out);
}

#[test]
fn eval_matches_pinocchio_build_reduced_model() {
    let dir = scratch("reduced");
    let locked = fixture("reduced_locked");
    let keep: Vec<&str> = locked["controlled"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    let lock: Vec<String> = locked["locked"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(n, q)| format!("{n}={}", q.as_f64().unwrap()))
        .collect();
    let keep = keep.join(",");
    let lock = lock.join(",");
    let fix = fixture("reduced");
    let out = eval(&dir, &["--keep", &keep, "--lock", &lock], &cli_states(&fix));
    assert_eq!(out["dof_names"].as_array().unwrap().len(), 29);
    assert_eq!(out["locked_joints"].as_object().unwrap().len(), 9);
    compare_with_pinocchio(&fix, &out);
}

/// Rotation matrix of a unit quaternion `(x, y, z, w)`.
fn rotation(q: &[f64]) -> Matrix3<f64> {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    Matrix3::new(
        w * w + x * x - y * y - z * z,
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        w * w - x * x + y * y - z * z,
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        w * w - x * x - y * y + z * z,
    )
}

fn v3(x: &[f64]) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

/// `blkdiag(R, R, I)` of size nv.
fn t_matrix(r: &Matrix3<f64>, nv: usize) -> DMatrix<f64> {
    let mut t = DMatrix::identity(nv, nv);
    t.view_mut((0, 0), (3, 3)).copy_from(r);
    t.view_mut((3, 3), (3, 3)).copy_from(r);
    t
}

#[test]
fn mixed_convention_describes_the_same_motion_as_body() {
    let dir = scratch("mixed");
    let fix = fixture("full");
    let body_in = cli_states(&fix);
    // The same physical motion in mixed coordinates: ṗ = R v_b, ω = R ω_b, and, since the
    // world-axes velocity rotates with the base, p̈ = R (v̇_b + ω_b × v_b), ω̇ = R ω̇_b.
    let mut mixed_in = body_in.clone();
    for s in mixed_in["states"].as_array_mut().unwrap() {
        let r = rotation(&nums(&s["base_orientation_xyzw"]));
        let (v, a) = (nums(&s["base_velocity"]), nums(&s["base_acceleration"]));
        let (vl, w) = (v3(&v[..3]), v3(&v[3..]));
        let (al, aw) = (v3(&a[..3]), v3(&a[3..]));
        let (vm, wm) = (r * vl, r * w);
        let (am, awm) = (r * (al + w.cross(&vl)), r * aw);
        s["base_velocity"] = json!([vm.x, vm.y, vm.z, wm.x, wm.y, wm.z]);
        s["base_acceleration"] = json!([am.x, am.y, am.z, awm.x, awm.y, awm.z]);
    }
    let body = eval(&dir, &["--frames", "l_sole,r_sole,root_link"], &body_in);
    let mixed = eval(
        &dir,
        &["--convention", "mixed", "--frames", "l_sole,r_sole,root_link"],
        &mixed_in,
    );
    assert_eq!(mixed["velocity_convention"], "mixed");
    let nv = 38;

    // Velocity and acceleration vectors of each input, in dof_names order.
    let vectors = |input: &Value, i: usize, out: &Value| -> (DMatrix<f64>, DMatrix<f64>) {
        let s = &input["states"][i];
        let dofs = out["dof_names"].as_array().unwrap();
        let mut v = DMatrix::zeros(nv, 1);
        let mut a = DMatrix::zeros(nv, 1);
        for k in 0..6 {
            v[k] = nums(&s["base_velocity"])[k];
            a[k] = nums(&s["base_acceleration"])[k];
        }
        for (k, d) in dofs.iter().enumerate().skip(6) {
            let d = d.as_str().unwrap();
            v[k] = s["joint_velocities"][d].as_f64().unwrap();
            a[k] = s["joint_accelerations"][d].as_f64().unwrap();
        }
        (v, a)
    };

    for i in 0..fix["states"].as_array().unwrap().len() {
        let (b, m) = (&body["results"][i], &mixed["results"][i]);
        let (vb, ab) = vectors(&body_in, i, &body);
        let (vm, am) = vectors(&mixed_in, i, &mixed);
        let r = rotation(&nums(&body_in["states"][i]["base_orientation_xyzw"]));
        close(
            "root_link rotation is the base rotation",
            &mat(&b["frames"]["root_link"]["rotation"]),
            &DMatrix::from_fn(3, 3, |i, j| r[(i, j)]),
        );
        let t = t_matrix(&r, nv);
        let (mb, mm) = (mat(&b["mass_matrix"]), mat(&m["mass_matrix"]));
        let (idb, idm) = (col(&b["inverse_dynamics"]), col(&m["inverse_dynamics"]));

        // Same joint torques; the base wrench rotated into world axes (T⁻ᵀ = T).
        close(
            "joint torques",
            &idm.rows(6, nv - 6).into_owned(),
            &idb.rows(6, nv - 6).into_owned(),
        );
        close("inverse dynamics, mixed = T⁻ᵀ body", &idm, &(&t * &idb));
        close(
            "gravity forces",
            &col(&m["gravity_forces"]),
            &(&t * col(&b["gravity_forces"])),
        );
        // τ = M ν̇ + h in each convention.
        for (name, res, mass, a) in [("body", b, &mb, &ab), ("mixed", m, &mm, &am)] {
            close(
                &format!("state {i}: {name} inverse dynamics = M a + h"),
                &col(&res["inverse_dynamics"]),
                &(mass * a + col(&res["bias_forces"])),
            );
        }
        // Same kinetic energy, and M_mixed = T⁻ᵀ M T⁻¹.
        let ke_b = 0.5 * (vb.transpose() * &mb * &vb)[0];
        let ke_m = 0.5 * (vm.transpose() * &mm * &vm)[0];
        assert!(
            (ke_b - ke_m).abs() <= TOL * ke_b.abs(),
            "state {i}: kinetic energy {ke_b} vs {ke_m}"
        );
        close("mass matrix", &mm, &(&t * &mb * t.transpose()));

        // Frames: same velocity, same classical acceleration J ν̇ + J̇ν.
        for f in ["l_sole", "r_sole", "root_link"] {
            let (fb, fm) = (&b["frames"][f], &m["frames"][f]);
            close(
                &format!("{f} J ν"),
                &(mat(&fm["jacobian"]) * &vm),
                &col(&fb["velocity"]),
            );
            close(
                &format!("{f} velocity"),
                &col(&fm["velocity"]),
                &col(&fb["velocity"]),
            );
            let acc_b = mat(&fb["jacobian"]) * &ab + col(&fb["classical_acceleration_bias"]);
            let acc_m = mat(&fm["jacobian"]) * &am + col(&fm["classical_acceleration_bias"]);
            close(&format!("state {i}: {f} acceleration"), &acc_m, &acc_b);
        }
        // The base origin's world acceleration is the mixed base acceleration itself.
        let acc_root = mat(&b["frames"]["root_link"]["jacobian"]) * &ab
            + col(&b["frames"]["root_link"]["classical_acceleration_bias"]);
        close("root_link acceleration", &acc_root, &am.rows(0, 6).into_owned());

        // Momentum: same h_g and ḣ_g; CoM velocity from either Jacobian.
        let hg = col(&b["centroidal_momentum"]);
        close("h_g", &col(&m["centroidal_momentum"]), &hg);
        close("A_g ν", &(mat(&m["centroidal_momentum_matrix"]) * &vm), &hg);
        let dh_b = mat(&b["centroidal_momentum_matrix"]) * &ab + col(&b["centroidal_momentum_bias"]);
        let dh_m = mat(&m["centroidal_momentum_matrix"]) * &am + col(&m["centroidal_momentum_bias"]);
        close("ḣ_g", &dh_m, &dh_b);
        close(
            "J_com ν",
            &(mat(&m["com_jacobian"]) * &vm),
            &col(&b["com_velocity"]),
        );
    }
}

#[test]
fn eval_reads_standard_input_and_keeps_labels_and_frame_order() {
    let fix = fixture("full");
    let mut states = cli_states(&fix);
    states["states"][0]["label"] = json!("first");
    let text = serde_json::to_string(&states).unwrap();
    let model = icub();
    let out = run(
        &[
            "eval",
            &model,
            "--states",
            "-",
            "--frames",
            "r_sole,l_sole,r_sole",
        ],
        Some(&text),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["results"][0]["label"], "first");
    assert!(v["results"][1].get("label").is_none());
    let first = &stdout[stdout.find("\"frames\"").unwrap()..];
    assert!(first.find("r_sole").unwrap() < first.find("l_sole").unwrap());
    assert_eq!(v["results"][0]["frames"].as_object().unwrap().len(), 2);
}

#[test]
fn default_frames_are_the_soles() {
    let dir = scratch("default-frames");
    let mut states = cli_states(&fixture("full"));
    states.as_object_mut().unwrap().remove("frames");
    let out = eval(&dir, &[], &states);
    let frames = out["results"][0]["frames"].as_object().unwrap();
    let mut names: Vec<&str> = frames.keys().map(String::as_str).collect();
    names.sort();
    assert_eq!(names, ["l_sole", "r_sole"]);
}

/// A one-state input naming every joint of the iCub except those in `skip`, plus `extra`.
fn standing(skip: &[&str], extra: &[(&str, f64)]) -> String {
    let fix = fixture("full");
    let mut joints = serde_json::Map::new();
    for n in fix["joint_names"].as_array().unwrap() {
        let n = n.as_str().unwrap();
        if !skip.contains(&n) {
            joints.insert(n.to_string(), json!(0.0));
        }
    }
    for (n, q) in extra {
        joints.insert(n.to_string(), json!(q));
    }
    json!({"states": [{"base_position": [0, 0, 0.6], "joint_positions": joints}]}).to_string()
}

#[test]
fn missing_and_unknown_joints_are_all_named() {
    let model = icub();
    let err = fails(
        &["eval", &model, "--states", "-"],
        Some(&standing(
            &["l_knee", "r_knee"],
            &[("l_kne", 0.1), ("elbow", 0.2)],
        )),
    );
    assert!(err.contains("<stdin>: states[0].joint_positions"), "{err}");
    assert!(err.contains("2 of the model's 32 joints missing"), "{err}");
    assert!(err.contains("`l_knee`") && err.contains("`r_knee`"), "{err}");
    assert!(err.contains("`l_kne` (did you mean `l_knee`?)"), "{err}");
    assert!(err.contains("`elbow`"), "{err}");

    let err = fails(
        &["eval", &model, "--states", "-"],
        Some(&standing(&[], &[("torso_yaww", 0.0)])),
    );
    assert!(
        err.contains("no joint named `torso_yaww` (did you mean `torso_yaw`?)"),
        "{err}"
    );
    assert!(!err.contains("missing"), "{err}");
}

#[test]
fn locked_joints_must_not_be_in_the_state() {
    let model = icub();
    let err = fails(
        &["eval", &model, "--states", "-", "--lock", "neck_yaw=0.1"],
        Some(&standing(&[], &[])),
    );
    assert!(err.contains("`neck_yaw` locked"), "{err}");
}

#[test]
fn bad_json_is_reported_with_file_line_and_column() {
    let dir = scratch("bad-json");
    let model = icub();
    let cases: [(&str, &str, &str); 7] = [
        ("empty.json", "", "empty.json:1:0: EOF while parsing"),
        (
            "array.json",
            "\n[1, 2]",
            "array.json:2: the states file must hold a JSON object",
        ),
        (
            "syntax.json",
            "{\"states\": [\n  {\"joint_positions\": {,}}]}",
            "syntax.json:2:",
        ),
        ("type.json", "{\"states\": {\"a\": 1}}", "type.json:1:"),
        (
            "field.json",
            "{\"states\": [{\"joint_position\": {}}]}",
            "unknown field `joint_position`",
        ),
        (
            "length.json",
            "{\"states\": [{\"joint_positions\": {},\n \"base_position\": [1, 2]}]}",
            "length.json:2:",
        ),
        (
            "string.json",
            "{\"states\": [{\"joint_positions\": {\"l_knee\": \"0.1\"}}]}",
            "invalid type: string",
        ),
    ];
    for (name, text, expected) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let err = fails(&["eval", &model, "--states", &p.display().to_string()], None);
        assert!(err.contains(expected), "{name}: {err}");
        assert!(err.contains(&p.display().to_string()), "{name} not named: {err}");
    }
    let err = fails(&["eval", &model, "--states", "/nonexistent/states.json"], None);
    assert!(
        err.contains("/nonexistent/states.json: cannot read the states"),
        "{err}"
    );
}

#[test]
fn out_of_range_numbers_are_rejected_not_printed_as_null() {
    let model = icub();
    let too_big = standing(&[], &[("l_knee", 0.125)]).replace("0.125", "1e400");
    let err = fails(&["eval", &model, "--states", "-"], Some(&too_big));
    assert!(err.contains("<stdin>:1:"), "{err}");
    let huge = standing(&[], &[]).replace("[0,0,0.6]", "[1e200,0,0.6]");
    assert!(huge.contains("1e200"));
    let err = fails(&["eval", &model, "--states", "-"], Some(&huge));
    assert!(err.contains("states[0]") && err.contains("not finite"), "{err}");
}

#[test]
fn quaternions_must_be_unit_unless_asked_to_normalise() {
    let model = icub();
    let state = standing(&[], &[]).replace(
        "\"base_position\"",
        "\"base_orientation_xyzw\":[0,0,0,2],\"base_position\"",
    );
    let err = fails(&["eval", &model, "--states", "-"], Some(&state));
    assert!(
        err.contains("base_orientation_xyzw") && err.contains("not a unit quaternion"),
        "{err}"
    );
    let out = run(
        &["eval", &model, "--states", "-", "--normalize-quaternions"],
        Some(&state),
    );
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("warning"));
}

#[test]
fn unknown_frames_are_named() {
    let model = icub();
    let err = fails(
        &[
            "eval",
            &model,
            "--states",
            "-",
            "--frames",
            "l_sole,l_sloe,nowhere",
        ],
        Some(&standing(&[], &[])),
    );
    assert!(err.contains("`l_sloe` (did you mean `l_sole`?)"), "{err}");
    assert!(err.contains("`nowhere`"), "{err}");
}

#[test]
fn model_problems_name_the_file_and_line() {
    let dir = scratch("bad-urdf");
    let states = standing(&[], &[]);

    let err = fails(
        &["eval", "/nonexistent/robot.urdf", "--states", "-"],
        Some(&states),
    );
    assert!(err.contains("/nonexistent/robot.urdf"), "{err}");
    assert!(err.contains("cannot read the model file"), "{err}");

    let inertial =
        r#"<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let cases = [
        (
            "unclosed.urdf",
            "<robot name=\"r\">\n  <link name=\"base\">\n</robot>\n".to_string(),
            "unclosed.urdf:3",
        ),
        (
            "missing_link.urdf",
            format!(
                "<robot name=\"r\">\n<link name=\"base\">{inertial}</link>\n\
                 <joint name=\"hip\" type=\"revolute\"><parent link=\"base\"/><child link=\"thigh\"/>\n\
                 <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n</robot>\n"
            ),
            "missing_link.urdf:3: joint `hip` names child link `thigh`",
        ),
        (
            "bad_inertia.urdf",
            "<robot name=\"r\">\n<link name=\"base\">\n<inertial><mass value=\"-2\"/>\
             <inertia ixx=\"1\" iyy=\"1\" izz=\"1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n</robot>\n"
                .to_string(),
            "bad_inertia.urdf:2: link `base`",
        ),
    ];
    for (name, text, expected) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let p = p.display().to_string();
        let err = fails(&["eval", &p, "--states", "-"], Some(&states));
        assert!(err.contains(expected), "{name}: {err}");
        let err = fails(&["info", &p], None);
        assert!(err.contains(expected), "info {name}: {err}");
    }
}

#[test]
fn usage_errors_exit_with_2() {
    let model = icub();
    fails(&["eval", &model], None);
    fails(
        &["eval", &model, "--states", "-", "--convention", "local"],
        Some("{}"),
    );
    fails(&["frobnicate"], None);
    let err = fails(&["info", &model, "--lock", "neck_yaw"], None);
    assert!(err.contains("JOINT=POSITION"), "{err}");
    let err = fails(&["info", &model, "--keep", "l_knee,neck_yw"], None);
    assert!(err.contains("`neck_yw` (did you mean `neck_yaw`?)"), "{err}");
    let err = fails(&["info", &model, "--keep", "l_knee", "--lock", "l_knee=0"], None);
    assert!(err.contains("both --keep and --lock"), "{err}");
}

#[test]
fn info_describes_the_shipped_icub() {
    let model = icub();
    let out = run(&["info", &model], None);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("32 joints"), "{text}");
    assert!(text.contains("33.06"), "{text}");
    assert!(text.contains("root_link"), "{text}");
    let fix = fixture("full");
    for n in fix["joint_names"].as_array().unwrap() {
        let n = n.as_str().unwrap();
        assert_eq!(
            text.lines()
                .filter(|l| l.split_whitespace().nth(1) == Some(n))
                .count(),
            1,
            "joint {n} is not one row of the table"
        );
    }
    for f in [
        "l_sole",
        "r_sole",
        "l_foot_ft",
        "r_foot_ft",
        "l_leg_ft",
        "r_leg_ft",
    ] {
        assert!(text.contains(f), "{f} missing: {text}");
    }

    let out = run(&["info", &model, "--json"], None);
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["njoints"], 32);
    assert_eq!(v["nv"], 38);
    assert_eq!(v["nq"], 39);
    assert_eq!(v["joints"].as_array().unwrap().len(), 32);
    assert!((v["total_mass"].as_f64().unwrap() - 33.0617).abs() < 1e-3);
    assert_eq!(v["root_link"], "root_link");
    let hip = &v["joints"][0];
    assert_eq!(hip["name"], "l_hip_pitch");
    assert_eq!(hip["effort_limit"], 55.5);
    let soles: Vec<&str> = v["soles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(soles, ["l_sole", "r_sole"]);
    assert_eq!(v["soles"][0]["moves_with"], "l_ankle_roll");
    let ft = v["sensors"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["type"] == "force_torque")
        .count();
    assert_eq!(ft, 6);
    assert!(v["locked_joints"].as_array().unwrap().is_empty());
}

#[test]
fn info_of_a_reduced_model_lists_the_locked_joints() {
    let model = icub();
    let out = run(
        &[
            "info",
            &model,
            "--json",
            "--lock",
            "neck_pitch=0.1,neck_roll=0,neck_yaw=-0.2",
        ],
        None,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["njoints"], 29);
    let locked = v["locked_joints"].as_array().unwrap();
    assert_eq!(locked.len(), 3);
    let pitch = locked.iter().find(|l| l["name"] == "neck_pitch").unwrap();
    assert_eq!(pitch["position"], 0.1);
    // Locking moves no mass out of the model.
    assert!((v["total_mass"].as_f64().unwrap() - 33.0617).abs() < 1e-3);
}

/// `eval` streams its results: the peak memory over 5000 states stays near what reading
/// the input takes, where collecting the results and their text first took about 60 kB
/// per state (1.1 GB for 20 000).
#[test]
fn eval_streams_its_results() {
    let dir = scratch("stream");
    let fix = fixture("full");
    let names = fix["joint_names"].as_array().unwrap();
    let states: Vec<Value> = (0..5000)
        .map(|i| {
            let q: serde_json::Map<String, Value> = names
                .iter()
                .map(|n| (n.as_str().unwrap().to_string(), json!(0.001 * (i % 100) as f64)))
                .collect();
            json!({"base_position": [0, 0, 0.6], "joint_positions": q})
        })
        .collect();
    let input = dir.join("states.json");
    std::fs::write(&input, json!({ "states": states }).to_string()).unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_wbc-model"))
        .args(["eval", &icub(), "--states", input.to_str().unwrap()])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    // SAFETY: getrusage writes the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) }, 0);
    let peak_mb = usage.ru_maxrss as f64 / 1024.0;
    assert!(peak_mb < 120.0, "peak {peak_mb:.0} MB for 5000 states");
}
