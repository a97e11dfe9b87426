//! The robot map: which advertised joint is which controlled joint, where the joints the
//! law does not control are locked, and the law built on the reduced model.
//!
//! The robot and the controller agree on joints by name only (`JointInfo`), never by
//! index: the robot may advertise its joints in any order and more of them than the law
//! controls (those are commanded 0 N·m).

use tracing::{info, warn};
use wbc_control::Controller;
use wbc_dynamics::Model;
use wbc_ipc::{JointInfo, JointState, MAX_JOINTS};

use crate::config::ControllerConfig;
use crate::error::DaemonError;

/// What the controller was built for at checking: the mapping and the joint limits, in
/// the law's joint order (the reduced model's).
#[derive(Debug, Clone)]
pub struct RobotMap {
    /// Advertised index of each controlled joint.
    pub adv_index: Vec<usize>,
    /// Lower position limit of each controlled joint, rad.
    pub lower: Vec<f64>,
    /// Upper position limit of each controlled joint, rad.
    pub upper: Vec<f64>,
    /// m·g of the reduced model, N.
    pub weight: f64,
}

/// Builds the reduced model locked at `full_positions` and the law on it.
fn build_controller(
    cfg: &ControllerConfig,
    full: &Model,
    full_positions: &[f64],
) -> Result<Controller, DaemonError> {
    let reduced = full
        .reduced(&cfg.model.controlled_joints, full_positions)
        .map_err(|e| DaemonError::Setup(e.to_string()))?;
    let mut law =
        Controller::new(reduced, cfg.control.clone()).map_err(|e| DaemonError::Setup(e.to_string()))?;
    law.set_command_delay(cfg.loop_.expected_command_delay_s);
    Ok(law)
}

/// Lock position of a model joint that is neither controlled nor reported by the robot.
fn default_lock(cfg: &ControllerConfig, full: &Model, joint: usize) -> f64 {
    let name = &full.joint_names()[joint];
    let l = full.joint_limits(joint);
    cfg.model
        .locked_positions
        .get(name)
        .copied()
        .unwrap_or_else(|| 0.0f64.clamp(l.lower, l.upper))
}

/// Checks that the law can be built on `model` for `cfg` (frames, joint count, limits),
/// with the uncontrolled joints at their default lock positions. Used before touching the
/// robot and by `--check-config`.
pub fn check_controller(cfg: &ControllerConfig, model: &Model) -> Result<Controller, DaemonError> {
    let q: Vec<f64> = (0..model.njoints())
        .map(|j| default_lock(cfg, model, j))
        .collect();
    build_controller(cfg, model, &q)
}

impl RobotMap {
    /// Maps the joints of `info` by name, locks the reduced model where `state` stands
    /// and builds the law. A controlled joint the robot does not advertise is fatal.
    /// Allocates (checking, never in the control ticks).
    pub fn build(
        cfg: &ControllerConfig,
        full: &Model,
        info: &JointInfo,
        state: &JointState,
    ) -> Result<(RobotMap, Controller), DaemonError> {
        let advertised: Vec<String> = (0..info.len())
            .map(|i| match info.try_name(i) {
                Some(name) => name.to_string(),
                None => format!("<non-UTF-8 name at {i}>"),
            })
            .collect();
        let missing: Vec<String> = cfg
            .model
            .controlled_joints
            .iter()
            .filter(|name| !advertised.contains(name))
            .cloned()
            .collect();
        if !missing.is_empty() {
            return Err(DaemonError::JointMismatch { missing, advertised });
        }
        let mut q = Vec::with_capacity(full.njoints());
        let mut locked = Vec::new();
        for (j, name) in full.joint_names().iter().enumerate() {
            if cfg.model.controlled_joints.contains(name) {
                q.push(0.0);
                continue;
            }
            let (value, source) = match advertised.iter().position(|a| a == name) {
                Some(i) => (state.position[i], "reported"),
                None => (default_lock(cfg, full, j), "not advertised"),
            };
            q.push(value);
            locked.push(format!("{name} {value:.4} ({source})"));
        }
        let extra: Vec<&str> = advertised
            .iter()
            .filter(|a| !cfg.model.controlled_joints.contains(a))
            .map(|s| s.as_str())
            .collect();
        let ctrl = build_controller(cfg, full, &q)?;
        let model = ctrl.model();
        let lower = (0..model.njoints())
            .map(|i| model.joint_limits(i).lower)
            .collect();
        let upper = (0..model.njoints())
            .map(|i| model.joint_limits(i).upper)
            .collect();
        let weight = model.total_mass() * model.gravity().norm();
        // The law's joint order is the reduced model's; map it, not the configuration's.
        let adv_index = model
            .joint_names()
            .iter()
            .map(|name| advertised.iter().position(|a| a == name).unwrap_or(0))
            .collect();
        info!(
            "controlling {} joints; locked: [{}]; advertised but not controlled (commanded 0 N·m): [{}]",
            model.njoints(),
            locked.join(", "),
            extra.join(", ")
        );
        warn_lower_robot_limits(info, &ctrl);
        let map = RobotMap {
            adv_index,
            lower,
            upper,
            weight,
        };
        Ok((map, ctrl))
    }

    /// The controlled joints' readings of `state`, in the law's order.
    pub fn gather(&self, state: &JointState, s: &mut [f64], ds: &mut [f64], tau: &mut [f64]) {
        for (k, &a) in self.adv_index.iter().enumerate() {
            s[k] = state.position[a];
            ds[k] = state.velocity[a];
            tau[k] = state.torque[a];
        }
    }

    /// The law's torques `tau_law` in the robot's advertised order (`n` advertised
    /// joints): 0 N·m on the joints the law does not control.
    pub fn scatter(&self, tau_law: &[f64], n: usize, out: &mut [f64; MAX_JOINTS]) {
        out[..n].fill(0.0);
        for (k, &a) in self.adv_index.iter().enumerate() {
            out[a] = tau_law[k];
        }
    }
}

/// A robot that clips torques below the law's own limit is worth a warning at take-over:
/// the law's saturation handling would not see the clipping.
fn warn_lower_robot_limits(info: &JointInfo, ctrl: &Controller) {
    for (i, name) in ctrl.model().joint_names().iter().enumerate() {
        let a: usize = info.len().min(MAX_JOINTS);
        if let Some(k) = (0..a).find(|&k| info.name(k) == name) {
            let robot_limit = info.effort_limit[k];
            let ours = ctrl.torque_limits()[i];
            if robot_limit > 0.0 && robot_limit < ours {
                warn!("{name}: the robot saturates at {robot_limit} N·m, below the controller's limit {ours} N·m");
            }
        }
    }
}
