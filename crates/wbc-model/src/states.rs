//! The `eval` input: robot states as JSON, checked against the model.

use std::fmt;
use std::io::Read;

use serde::de::{Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use wbc_dynamics::Model;

use crate::error::{list, with_hint, CliError};

/// A quaternion whose norm is further than this from 1 is not taken for a unit one that
/// lost digits in printing (f32 round-trips stay well inside it).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatesFile {
    /// Frames to report; the command line's --frames replaces this list.
    #[serde(default)]
    pub frames: Option<Vec<String>>,
    pub states: Vec<StateIn>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateIn {
    // First, so that a state written as an array instead of an object fails on this field,
    // whose expectation ("an object mapping joint names to numbers") says what is wrong.
    pub joint_positions: NamedValues,
    /// Echoed in the result, to tell states apart.
    #[serde(default)]
    pub label: Option<String>,
    #[serde(default)]
    pub base_position: Option<[f64; 3]>,
    #[serde(default)]
    pub base_orientation_xyzw: Option<[f64; 4]>,
    #[serde(default)]
    pub base_velocity: Option<[f64; 6]>,
    #[serde(default)]
    pub joint_velocities: Option<NamedValues>,
    #[serde(default)]
    pub base_acceleration: Option<[f64; 6]>,
    #[serde(default)]
    pub joint_accelerations: Option<NamedValues>,
}

/// A JSON object of joint name → number, kept in file order and with repeated keys, so
/// that a name given twice is reported instead of the last value silently winning.
#[derive(Debug, Default)]
pub struct NamedValues(pub Vec<(String, f64)>);

impl<'de> Deserialize<'de> for NamedValues {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = NamedValues;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object mapping joint names to numbers")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<NamedValues, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, f64>()? {
                    out.push((k, v));
                }
                Ok(NamedValues(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// A state checked against the model, in its vectors: `q` (nq), `v` and `a` (nv), the
/// base parts in the convention the user declared.
#[derive(Debug, Clone)]
pub struct State {
    pub label: Option<String>,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
}

/// Reads the states file (`-` is standard input). `source` is how messages name it.
pub fn read(path: &str) -> Result<(StatesFile, String), CliError> {
    let (text, source) = if path == "-" {
        let mut s = String::new();
        std::io::stdin()
            .read_to_string(&mut s)
            .map_err(|source| CliError::ReadStates {
                path: "<stdin>".into(),
                source,
            })?;
        (s, "<stdin>".to_string())
    } else {
        let s = std::fs::read_to_string(path).map_err(|source| CliError::ReadStates {
            path: path.to_string(),
            source,
        })?;
        (s, path.to_string())
    };
    // serde would also take a JSON array for the object (fields by position) and then
    // complain about its first element, which misleads.
    if let Some(first) = text.trim_start().chars().next().filter(|c| *c != '{') {
        let line = text[..text.len() - text.trim_start().len()].matches('\n').count() + 1;
        return Err(CliError::Input(format!(
            "{source}:{line}: the states file must hold a JSON object {{\"states\": [...]}}, not one starting with `{first}`"
        )));
    }
    let file: StatesFile = serde_json::from_str(&text).map_err(|e| CliError::json(&source, e))?;
    Ok((file, source))
}

/// Checks one state against `model` and lays it out in vectors. `normalize` accepts any
/// non-zero quaternion (scaling it to unit length) instead of rejecting one whose norm is
/// off by more than [`QUATERNION_NORM_TOLERANCE`]; `warn` receives what it changed.
pub fn resolve(
    model: &Model,
    state: &StateIn,
    at: &str,
    normalize: bool,
    warn: &mut dyn FnMut(String),
) -> Result<State, CliError> {
    let names: Vec<&str> = model.joint_names().iter().map(String::as_str).collect();
    let locked: Vec<&str> = model.locked_joints().iter().map(|(n, _)| n.as_str()).collect();

    let mut q = vec![0.0; model.nq()];
    q[..3].copy_from_slice(&state.base_position.unwrap_or([0.0; 3]));
    let quat = state.base_orientation_xyzw.unwrap_or([0.0, 0.0, 0.0, 1.0]);
    let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(CliError::Input(format!(
            "{at}.base_orientation_xyzw: {quat:?} has norm {norm}, it is no rotation"
        )));
    }
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        if !normalize {
            return Err(CliError::Input(format!(
                "{at}.base_orientation_xyzw: {quat:?} is not a unit quaternion (norm {norm}); \
                 pass --normalize-quaternions to scale it to unit length"
            )));
        }
        warn(format!(
            "{at}.base_orientation_xyzw: norm {norm}, scaled to unit length"
        ));
    }
    // Even inside the tolerance, scale: the rotation matrix of a quaternion that is not
    // exactly unit is not orthonormal.
    for k in 0..4 {
        q[3 + k] = quat[k] / norm;
    }
    fill_joints(
        &mut q[7..],
        &state.joint_positions,
        &names,
        &locked,
        true,
        &format!("{at}.joint_positions"),
    )?;

    let mut v = vec![0.0; model.nv()];
    let mut a = vec![0.0; model.nv()];
    if let Some(b) = state.base_velocity {
        v[..6].copy_from_slice(&b);
    }
    if let Some(b) = state.base_acceleration {
        a[..6].copy_from_slice(&b);
    }
    if let Some(j) = &state.joint_velocities {
        fill_joints(
            &mut v[6..],
            j,
            &names,
            &locked,
            false,
            &format!("{at}.joint_velocities"),
        )?;
    }
    if let Some(j) = &state.joint_accelerations {
        fill_joints(
            &mut a[6..],
            j,
            &names,
            &locked,
            false,
            &format!("{at}.joint_accelerations"),
        )?;
    }
    Ok(State {
        label: state.label.clone(),
        q,
        v,
        a,
    })
}

/// Writes the named values into `out` (model joint order). With `all_required` every model
/// joint must be named. All problems are collected into one message.
fn fill_joints(
    out: &mut [f64],
    given: &NamedValues,
    names: &[&str],
    locked: &[&str],
    all_required: bool,
    at: &str,
) -> Result<(), CliError> {
    let mut seen = vec![false; names.len()];
    let mut unknown = Vec::new();
    let mut locked_named = Vec::new();
    let mut repeated = Vec::new();
    for (name, value) in &given.0 {
        match names.iter().position(|n| n == name) {
            Some(i) => {
                if seen[i] {
                    repeated.push(name.as_str());
                }
                seen[i] = true;
                out[i] = *value;
            }
            None if locked.contains(&name.as_str()) => locked_named.push(name.as_str()),
            None => unknown.push(with_hint(name, names.iter().copied())),
        }
    }
    let mut problems = Vec::new();
    if all_required {
        let missing: Vec<&str> = names
            .iter()
            .zip(&seen)
            .filter(|(_, s)| !**s)
            .map(|(n, _)| *n)
            .collect();
        if !missing.is_empty() {
            problems.push(format!(
                "{} of the model's {} joints missing: {}",
                missing.len(),
                names.len(),
                list(&missing)
            ));
        }
    }
    if !unknown.is_empty() {
        problems.push(format!("the model has no joint named {}", unknown.join(", ")));
    }
    if !locked_named.is_empty() {
        problems.push(format!(
            "{} locked by --keep/--lock, so not part of the state",
            list(&locked_named)
        ));
    }
    if !repeated.is_empty() {
        problems.push(format!("{} given more than once", list(&repeated)));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(CliError::Input(format!("{at}: {}", problems.join("; "))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINKS: &str = r#"<robot name="r">
      <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="arm"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="hand"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="elbow" type="revolute"><parent link="arm"/><child link="hand"/><axis xyz="0 1 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;

    fn model() -> Model {
        Model::from_urdf_str(TWO_LINKS, "two.urdf").unwrap()
    }

    fn state(json: &str) -> StateIn {
        serde_json::from_str(json).unwrap()
    }

    fn resolve_ok(m: &Model, json: &str, normalize: bool) -> (State, Vec<String>) {
        let mut warnings = Vec::new();
        let s = resolve(m, &state(json), "states[0]", normalize, &mut |w| warnings.push(w)).unwrap();
        (s, warnings)
    }

    fn resolve_err(m: &Model, json: &str) -> String {
        resolve(m, &state(json), "states[0]", false, &mut |_| {})
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn joints_land_in_model_order_and_absent_rates_are_zero() {
        let m = model();
        let (s, w) = resolve_ok(
            &m,
            r#"{"joint_positions": {"elbow": 0.2, "shoulder": -0.1},
                "joint_velocities": {"elbow": 3.0}}"#,
            false,
        );
        assert!(w.is_empty());
        let i_sh = m.joint_index("shoulder").unwrap();
        let i_el = m.joint_index("elbow").unwrap();
        assert_eq!(s.q[7 + i_sh], -0.1);
        assert_eq!(s.q[7 + i_el], 0.2);
        assert_eq!(&s.q[..7], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(s.v[6 + i_el], 3.0);
        assert_eq!(s.v[6 + i_sh], 0.0);
        assert!(s.a.iter().all(|x| *x == 0.0));
    }

    #[test]
    fn every_naming_problem_is_reported_at_once() {
        let m = model();
        let msg = resolve_err(
            &m,
            r#"{"joint_positions": {"elbw": 0.2, "foo": 1, "elbow": 1, "elbow": 2}}"#,
        );
        assert!(msg.starts_with("states[0].joint_positions:"), "{msg}");
        assert!(msg.contains("missing: `shoulder`"), "{msg}");
        assert!(msg.contains("`elbw` (did you mean `elbow`?)"), "{msg}");
        assert!(msg.contains("`foo`"), "{msg}");
        assert!(msg.contains("`elbow` given more than once"), "{msg}");
    }

    #[test]
    fn unknown_rate_names_are_errors_but_missing_ones_are_not() {
        let m = model();
        let msg = resolve_err(
            &m,
            r#"{"joint_positions": {"elbow": 0, "shoulder": 0}, "joint_accelerations": {"wrist": 1}}"#,
        );
        assert!(msg.contains("joint_accelerations"), "{msg}");
        assert!(msg.contains("`wrist`"), "{msg}");
        assert!(!msg.contains("missing"), "{msg}");
    }

    #[test]
    fn quaternions_must_be_unit_unless_normalising_is_asked_for() {
        let m = model();
        let js = r#""joint_positions": {"elbow": 0, "shoulder": 0}"#;
        let msg = resolve_err(&m, &format!(r#"{{"base_orientation_xyzw": [0, 0, 0, 2], {js}}}"#));
        assert!(msg.contains("not a unit quaternion"), "{msg}");
        let msg = resolve_err(&m, &format!(r#"{{"base_orientation_xyzw": [0, 0, 0, 0], {js}}}"#));
        assert!(msg.contains("no rotation"), "{msg}");
        let (s, w) = resolve_ok(
            &m,
            &format!(r#"{{"base_orientation_xyzw": [0, 0, 3, 4], {js}}}"#),
            true,
        );
        assert_eq!(&s.q[3..7], &[0.0, 0.0, 0.6, 0.8]);
        assert_eq!(w.len(), 1);
        // A quaternion printed with 9 digits is unit to within the tolerance and accepted.
        let (s, w) = resolve_ok(
            &m,
            &format!(r#"{{"base_orientation_xyzw": [0.707106781, 0, 0, 0.707106781], {js}}}"#),
            false,
        );
        assert!(w.is_empty());
        let n: f64 = s.q[3..7].iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-15);
    }

    #[test]
    fn locked_joints_are_named_as_locked() {
        let full = model();
        let keep = ["shoulder"];
        let reduced = full.reduced(&keep, &[0.0, 0.3]).unwrap();
        let msg = resolve_err(&reduced, r#"{"joint_positions": {"elbow": 0, "shoulder": 0}}"#);
        assert!(msg.contains("`elbow` locked"), "{msg}");
    }

    #[test]
    fn unknown_fields_and_wrong_lengths_are_json_errors() {
        let e = serde_json::from_str::<StateIn>(r#"{"joint_position": {}}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `joint_position`"), "{e}");
        let e = serde_json::from_str::<StateIn>(r#"{"joint_positions": {}, "base_position": [1, 2]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("length"), "{e}");
        let e = serde_json::from_str::<StateIn>(r#"{"joint_positions": {"a": "1"}}"#).unwrap_err();
        assert!(e.to_string().contains("invalid type"), "{e}");
    }
}
