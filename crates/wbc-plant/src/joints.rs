//! Per-joint parameters: which joints the controller gets, limits, damping, gains.

use wbc_dynamics::Model;

use crate::config::{glob_match, resolve_by_joint, KeyError, PlantConfig};

/// Everything the plant needs to know about one joint, in model order.
#[derive(Debug, Clone)]
pub struct JointParams {
    pub name: String,
    /// Index in the advertised list, `None` for a held joint.
    pub advertised: Option<usize>,
    pub lower: f64,
    pub upper: f64,
    /// Saturation of commanded and position-control torques, N·m.
    pub effort: f64,
    /// Viscous friction, N·m·s/rad.
    pub damping: f64,
    /// Position-mode gains (exposed joints) or hold gains (held joints).
    pub kp: f64,
    pub kd: f64,
}

/// The joint table of the plant.
#[derive(Debug, Clone)]
pub struct JointTable {
    pub joints: Vec<JointParams>,
    /// Model joint index of each advertised joint, in advertised order.
    pub advertised: Vec<usize>,
}

impl JointTable {
    pub fn new(model: &Model, config: &PlantConfig) -> Result<Self, KeyError> {
        let names: Vec<String> = model.joint_names().to_vec();
        if names.is_empty() {
            // Before the tables that name joints: with none, each would say "matches no joint".
            return Err(KeyError::new(
                "model",
                "the model has no movable joint: the controller would get none",
            ));
        }
        for (i, pattern) in config.joints.held.iter().enumerate() {
            if !names.iter().any(|n| glob_match(pattern, n)) {
                return Err(KeyError::new(
                    format!("joints.held[{i}]"),
                    format!("`{pattern}` matches no joint of the model"),
                ));
            }
        }
        let efforts = resolve_by_joint("joints.effort_limits", &config.joints.effort_limits, &names)?;
        let gains = resolve_by_joint("position_control.gains", &config.position_control.gains, &names)?;
        let mut joints = Vec::with_capacity(names.len());
        let mut advertised = Vec::new();
        for (i, name) in names.iter().enumerate() {
            let held = config.joints.held.iter().any(|p| glob_match(p, name));
            let limits = model.joint_limits(i);
            let (kp, kd) = if held {
                (config.joints.hold_kp, config.joints.hold_kd)
            } else {
                gains[i].map_or((config.position_control.kp, config.position_control.kd), |g| {
                    (g.kp, g.kd)
                })
            };
            let adv = if held {
                None
            } else {
                advertised.push(i);
                Some(advertised.len() - 1)
            };
            joints.push(JointParams {
                name: name.clone(),
                advertised: adv,
                lower: limits.lower,
                upper: limits.upper,
                effort: efforts[i].unwrap_or(limits.effort),
                damping: model.joint_damping(i) * config.joints.damping_scale,
                kp,
                kd,
            });
        }
        if advertised.is_empty() {
            return Err(KeyError::new(
                "joints.held",
                "holds every joint: the controller would get none",
            ));
        }
        if advertised.len() > wbc_ipc::MAX_JOINTS {
            return Err(KeyError::new(
                "joints.held",
                format!(
                    "{} joints would be advertised, the channels carry at most {}",
                    advertised.len(),
                    wbc_ipc::MAX_JOINTS
                ),
            ));
        }
        Ok(Self { joints, advertised })
    }

    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn advertised_names(&self) -> Vec<String> {
        self.advertised
            .iter()
            .map(|&i| self.joints[i].name.clone())
            .collect()
    }
}
