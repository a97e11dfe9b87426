//! Loading the model named on the command line, optionally with some joints locked.

use std::path::{Path, PathBuf};

use clap::Args;
use wbc_dynamics::Model;

use crate::error::{list, with_hint, CliError};

/// The model and which of its joints stay free.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// URDF file of the robot (e.g. models/iCubGenova04/model.urdf).
    #[arg(value_name = "MODEL")]
    pub model: PathBuf,

    /// Keep only these joints free and lock every other one (a reduced model, like
    /// Pinocchio's buildReducedModel). Locked joints sit at their --lock position, or at 0
    /// clamped into their limits.
    #[arg(long, value_name = "J1,J2,...", value_delimiter = ',')]
    pub keep: Option<Vec<String>>,

    /// Lock these joints at these positions (rad or m). Without --keep, every joint not
    /// named here stays free.
    #[arg(long, value_name = "J=POS,...", value_delimiter = ',', value_parser = parse_lock)]
    pub lock: Vec<(String, f64)>,

    /// Load links whose principal moments of inertia violate the triangle inequality (no
    /// rigid body has them; some official models do, by rounding), with a warning, instead
    /// of refusing the model.
    #[arg(long)]
    pub allow_nonphysical_inertia: bool,
}

fn parse_lock(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}` is not JOINT=POSITION"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("`{s}` names no joint"));
    }
    let q: f64 = value
        .trim()
        .parse()
        .map_err(|_| format!("`{value}` (position of `{name}`) is not a number"))?;
    if !q.is_finite() {
        return Err(format!("the position of `{name}` is {q}"));
    }
    Ok((name.to_string(), q))
}

impl ModelArgs {
    /// The full model, or the reduced one when --keep or --lock is given.
    pub fn load(&self) -> Result<Model, CliError> {
        let options = wbc_dynamics::UrdfOptions {
            allow_nonphysical_inertia: self.allow_nonphysical_inertia,
        };
        let full = Model::from_urdf_file_with(&self.model, options)?;
        for w in &full.urdf().warnings {
            eprintln!("warning: {w}");
        }
        if self.keep.is_none() && self.lock.is_empty() {
            return Ok(full);
        }
        let names: Vec<&str> = full.joint_names().iter().map(String::as_str).collect();
        let keep: Vec<&str> = match &self.keep {
            Some(k) => k.iter().map(|s| s.trim()).filter(|s| !s.is_empty()).collect(),
            None => names.clone(),
        };
        let unknown: Vec<String> = keep
            .iter()
            .copied()
            .chain(self.lock.iter().map(|(n, _)| n.as_str()))
            .filter(|n| full.joint_index(n).is_none())
            .map(|n| with_hint(n, names.iter().copied()))
            .collect();
        if !unknown.is_empty() {
            return Err(CliError::Input(format!(
                "{}: no joint named {} (--keep/--lock)",
                self.model.display(),
                unknown.join(", ")
            )));
        }
        let mut positions: Vec<f64> = full.neutral()[7..].to_vec();
        let mut kept: Vec<&str> = keep.clone();
        let mut both = Vec::new();
        for (name, q) in &self.lock {
            if self.keep.is_some() && keep.contains(&name.as_str()) {
                both.push(name.as_str());
            }
            kept.retain(|k| k != name);
            let i = full.joint_index(name).expect("checked above");
            positions[i] = *q;
        }
        if !both.is_empty() {
            return Err(CliError::Input(format!(
                "{} named in both --keep and --lock",
                list(&both)
            )));
        }
        Ok(full.reduced(&kept, &positions)?)
    }

    pub fn path(&self) -> &Path {
        &self.model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lock_values_parse_and_reject_garbage() {
        assert_eq!(parse_lock("neck_yaw=0.5"), Ok(("neck_yaw".into(), 0.5)));
        assert_eq!(parse_lock(" neck_yaw = -1e-3 "), Ok(("neck_yaw".into(), -1e-3)));
        assert!(parse_lock("neck_yaw").is_err());
        assert!(parse_lock("=1").is_err());
        assert!(parse_lock("neck_yaw=abc").is_err());
        assert!(parse_lock("neck_yaw=inf").is_err());
        assert!(parse_lock("neck_yaw=NaN").is_err());
    }
}
