#![allow(dead_code)]
//! A fake robot over the real channels: it advertises a joint set, publishes the F/T
//! samples and the joint state of an iCub standing still on both feet, answers mode
//! requests and collects the torque commands. It never moves: the tests look at what the
//! daemon decides and sends, not at a closed loop (that is wbc-plant's job).
//!
//! The standing state is built from the dynamics library, independently of the law:
//! the ground pushes each sole with a vertical force, the two sharing the weight so that
//! the total wrench holds the robot (its resultant passes through the CoM); each foot
//! F/T sensor reads the wrench the foot exerts on the leg, i.e. the ground wrench plus the
//! foot's own weight (static equilibrium of the part below the sensor), in the sensor
//! frame; the joint torques are those of static equilibrium, `τ = g(q) − Jᵀf` (joint rows).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use nalgebra::{DMatrix, Vector3};
use wbc_controller::config::{ControllerConfig, LoadedConfig, LoopMode};
use wbc_controller::systemd::LoopHealth;
use wbc_controller::{Daemon, Wake};
use wbc_dynamics::{
    center_of_mass, forward_kinematics, frame_jacobian, frame_placement, generalized_gravity, Data, Model,
};
use wbc_ipc::{
    create_node, ft_measure, joint_info, joint_state, monotonic_ns, state_event, torque_command,
    ChannelNames, ControlMode, FtMeasure, FtSensor, Header, IpcNode, JointInfo, JointState, ModeResponse,
    ModeServer, Notify, Rx, TorqueCommand, Tx,
};

pub fn model_path() -> PathBuf {
    wbc_testkit::model::icub_path()
}

pub fn full_model() -> Model {
    wbc_testkit::model::icub()
}

/// The standing posture: hip pitch 0.3, knee −0.6, ankle pitch −0.3 rad (both soles flat
/// and parallel to the base); the robot description's.
pub fn standing_joint(name: &str) -> f64 {
    wbc_icub::standing_position(name)
}

/// A standing iCub at rest, in model joint order, with the base at the origin (upright).
pub struct Standing {
    pub names: Vec<String>,
    pub position: Vec<f64>,
    pub torque: Vec<f64>,
    /// Foot F/T readings (force, torque; sensor frame), left then right.
    pub ft: [[f64; 6]; 2],
    /// Ground force on each sole (world z), N.
    pub normal_force: [f64; 2],
    /// CoM expressed in the left sole frame (the controller's world), m.
    pub com_in_left_sole: Vector3<f64>,
    pub weight: f64,
}

pub fn standing(model: &Model) -> Standing {
    let names: Vec<String> = model.joint_names().to_vec();
    let position: Vec<f64> = names.iter().map(|n| standing_joint(n)).collect();
    let mut q = model.neutral();
    q[7..].copy_from_slice(&position);
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &q);
    let com = center_of_mass(model, &mut data);
    let weight = model.total_mass() * model.gravity().norm();
    let g = model.gravity();
    let soles = [
        frame_placement(model, &data, model.frame_id(wbc_icub::LEFT_SOLE).unwrap()),
        frame_placement(model, &data, model.frame_id(wbc_icub::RIGHT_SOLE).unwrap()),
    ];
    // Share the weight so that the resultant passes through the CoM laterally (world y);
    // each foot's centre of pressure sits at the CoM's x.
    let (yl, yr) = (soles[0].translation.y, soles[1].translation.y);
    let alpha = (com.y - yr) / (yl - yr);
    let normal_force = [alpha * weight, (1.0 - alpha) * weight];
    let mut ft = [[0.0; 6]; 2];
    let mut gen_force = vec![0.0; model.nv()];
    let mut jac = DMatrix::zeros(6, model.nv());
    for (foot, sensor) in [wbc_icub::LEFT_FOOT_FT, wbc_icub::RIGHT_FOOT_FT]
        .iter()
        .enumerate()
    {
        let sole = &soles[foot];
        let cop = Vector3::new(com.x, sole.translation.y, sole.translation.z);
        let f = Vector3::new(0.0, 0.0, normal_force[foot]);
        let x_ft = frame_placement(model, &data, model.frame_id(sensor).unwrap());
        let below = model.urdf().rigid_inertia_below(sensor).unwrap();
        let foot_com = x_ft.transform_point(&below.com());
        let w = g * below.mass;
        let o = x_ft.translation;
        let force = f + w;
        let moment = (cop - o).cross(&f) + (foot_com - o).cross(&w);
        let rt = x_ft.rotation.transpose();
        let (fs, ms) = (rt * force, rt * moment);
        ft[foot] = [fs.x, fs.y, fs.z, ms.x, ms.y, ms.z];
        // Generalised force of the ground wrench, taken at the sole origin.
        let m_sole = (cop - sole.translation).cross(&f);
        frame_jacobian(
            model,
            &data,
            model.frame_id(wbc_icub::SOLES[foot]).unwrap(),
            &mut jac,
        );
        let wrench = [f.x, f.y, f.z, m_sole.x, m_sole.y, m_sole.z];
        for c in 0..model.nv() {
            gen_force[c] += (0..6).map(|r| jac[(r, c)] * wrench[r]).sum::<f64>();
        }
    }
    let grav = generalized_gravity(model, &mut data, &q).clone();
    let torque = (0..model.njoints())
        .map(|j| grav[6 + j] - gen_force[6 + j])
        .collect();
    let l = &soles[0];
    let com_in_left_sole = l.rotation.transpose() * (com - l.translation);
    Standing {
        names,
        position,
        torque,
        ft,
        normal_force,
        com_in_left_sole,
        weight,
    }
}

/// The fake robot.
pub struct FakeRobot {
    pub info: JointInfo,
    pub state: JointState,
    pub ft: [FtMeasure; 4],
    pub seq: u64,
    pub sim_ns: u64,
    pub mode: ControlMode,
    pub mode_requests: Vec<ControlMode>,
    /// Answer torque-mode requests with a refusal.
    pub refuse_torque: bool,
    info_tx: Tx<JointInfo>,
    state_tx: Tx<JointState>,
    ft_tx: Vec<Tx<FtMeasure>>,
    notify: Notify,
    torque_rx: Rx<TorqueCommand>,
    modes: ModeServer,
    _node: IpcNode,
}

impl FakeRobot {
    /// Advertises `advertised` (names of the model's joints, in any order; names the
    /// model does not have get position 0) with the standing state.
    pub fn new(names: &ChannelNames, advertised: &[String], model: &Model, standing: &Standing) -> Self {
        let node = create_node("fake-robot").unwrap();
        let lookup = |n: &String| model.joint_index(n);
        let limit = |n: &String, f: fn(&wbc_dynamics::JointLimits) -> f64, d: f64| {
            lookup(n).map_or(d, |j| f(model.joint_limits(j)))
        };
        let lower: Vec<f64> = advertised.iter().map(|n| limit(n, |l| l.lower, -1.0)).collect();
        let upper: Vec<f64> = advertised.iter().map(|n| limit(n, |l| l.upper, 1.0)).collect();
        let effort: Vec<f64> = advertised
            .iter()
            .map(|n| limit(n, |l| l.effort.min(60.0), 10.0))
            .collect();
        let mut info = JointInfo::new(advertised, &lower, &upper, &effort).unwrap();
        info.header = Header::now(1, 0);
        let mut state = JointState::zeroed();
        state.n = info.n;
        state.names_checksum = info.names_checksum;
        state.mode = ControlMode::Position as u32;
        for (i, n) in advertised.iter().enumerate() {
            if let Some(j) = lookup(n) {
                state.position[i] = standing.position[j];
                state.torque[i] = standing.torque[j];
            }
        }
        let mut ft = [FtMeasure::zeroed(); 4];
        ft[0].wrench = standing.ft[0];
        ft[1].wrench = standing.ft[1];
        let info_tx = joint_info(&node, names).unwrap().publisher().unwrap();
        info_tx.publish(&info).unwrap();
        let ft_tx = FtSensor::ALL
            .iter()
            .map(|&s| ft_measure(&node, names, s).unwrap().publisher().unwrap())
            .collect();
        Self {
            info,
            state,
            ft,
            seq: 0,
            sim_ns: 0,
            mode: ControlMode::Position,
            mode_requests: Vec::new(),
            refuse_torque: false,
            state_tx: joint_state(&node, names).unwrap().publisher().unwrap(),
            notify: state_event(&node, names).unwrap().notifier().unwrap(),
            torque_rx: torque_command(&node, names).unwrap().subscriber().unwrap(),
            modes: ModeServer::new(&node, names).unwrap(),
            ft_tx,
            info_tx,
            _node: node,
        }
    }

    /// Hands the joint description to new subscribers without publishing a state (a
    /// robot that advertises its joints and then hangs).
    pub fn advertise_only(&self) {
        self.info_tx.update_connections().unwrap();
    }

    /// Publishes the next tick: F/T samples, state, event (the plant's order).
    pub fn publish(&mut self) {
        self.seq += 1;
        self.sim_ns += 1_000_000;
        let header = Header::now(self.seq, self.sim_ns);
        self.info_tx.update_connections().unwrap();
        for (tx, m) in self.ft_tx.iter().zip(self.ft.iter_mut()) {
            m.header = header;
            tx.publish(m).unwrap();
        }
        self.state.header = header;
        self.state.mode = self.mode as u32;
        self.state_tx.publish(&self.state).unwrap();
        self.notify.notify().unwrap();
    }

    /// Answers pending mode requests (accepting everything but refused torque).
    pub fn serve_modes(&mut self) {
        let requests = &mut self.mode_requests;
        let mode = &mut self.mode;
        let refuse = self.refuse_torque;
        self.modes
            .poll(|req| {
                let m = ControlMode::try_from(req.mode).unwrap();
                requests.push(m);
                if refuse && m == ControlMode::Torque {
                    return ModeResponse::reject(*mode, wbc_ipc::ModeRejectReason::NotAllowed, 0);
                }
                *mode = m;
                ModeResponse::accept(m, 0)
            })
            .unwrap();
    }

    /// Every torque command received since the last call.
    pub fn commands(&mut self) -> Vec<TorqueCommand> {
        let mut out = Vec::new();
        while let Some(c) = self.torque_rx.receive().unwrap() {
            out.push(c);
        }
        out
    }
}

/// The shipped configuration (`config/controller.toml`) as it is, in loop mode `mode`: what
/// the closed loop runs.
pub fn shipped_config(mode: LoopMode) -> ControllerConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/controller.toml");
    let mut cfg = LoadedConfig::from_file(path).unwrap().config;
    cfg.loop_.mode = mode;
    cfg
}

/// The shipped configuration with the changes a test asks for (a few TOML lines replacing
/// the keys they name are simpler to read than struct surgery).
pub fn test_config(mode: LoopMode) -> ControllerConfig {
    let mut cfg = shipped_config(mode);
    cfg.model.path = model_path();
    cfg.loop_.checking_s = 0.02;
    cfg.control.blend_s = 0.05;
    cfg.control.com_reference = wbc_control::config::ComReference::Hold;
    cfg
}

/// The lock-step test configuration with a CoM reference heading 30 cm to the side of a
/// robot that does not move: the momentum task soon asks one foot to pull and the other to
/// push beyond its sole's edge, wrenches outside the contact cones that the law saturates,
/// but not for longer than `max_saturation_s` (0.5 s): a law that fails, on purpose.
pub fn infeasible_com_config() -> ControllerConfig {
    let mut cfg = test_config(LoopMode::Lockstep);
    cfg.control.com_reference = wbc_control::config::ComReference::Sinusoid {
        amplitude: 0.3,
        frequency: 0.25,
        axis: [0.0, 1.0, 0.0],
        ramp_s: 0.05,
        start_s: 0.0,
    };
    cfg
}

pub fn daemon(cfg: ControllerConfig, names: &ChannelNames) -> Daemon {
    let mode = cfg.loop_.mode;
    Daemon::new(
        cfg,
        full_model(),
        mode,
        names.clone(),
        Arc::new(LoopHealth::default()),
    )
    .unwrap()
}

/// The `wbc-controller` binary of this build in lock step on `names`' prefixes, configured
/// by the file `config`: the command line every test of the real process starts it with;
/// the caller adds the standard streams and the environment.
pub fn lockstep_controller(config: &Path, names: &ChannelNames) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_wbc-controller"));
    command.args([
        "--config",
        config.to_str().unwrap(),
        "--mode",
        "lockstep",
        "--prefix",
        names.robot(),
        "--controller-prefix",
        names.controller(),
    ]);
    command
}

/// One lock-step exchange: the robot publishes, the daemon ticks, the robot serves mode
/// requests and collects the answers.
pub fn exchange(robot: &mut FakeRobot, d: &mut Daemon) -> Vec<TorqueCommand> {
    robot.publish();
    d.tick(Wake::event(monotonic_ns())).unwrap();
    robot.serve_modes();
    robot.commands()
}

/// Exchanges until the daemon reaches `state` (at most `max` ticks); returns every
/// command received on the way.
pub fn run_until(
    robot: &mut FakeRobot,
    d: &mut Daemon,
    state: wbc_ipc::ControllerState,
    max: usize,
) -> Vec<TorqueCommand> {
    let mut all = Vec::new();
    for _ in 0..max {
        all.extend(exchange(robot, d));
        if d.state() == state {
            return all;
        }
    }
    panic!(
        "the daemon did not reach {state:?} in {max} ticks (it is {:?})",
        d.state()
    );
}
