//! `wbc-model info`: what a model contains, as text or JSON.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;
use wbc_dynamics::{forward_kinematics, frame_placement, Data, FrameId, JointKind, Model, SensorKind};

#[derive(Debug, Serialize)]
pub struct Info {
    pub model: String,
    pub robot: String,
    pub root_link: String,
    pub nq: usize,
    pub nv: usize,
    pub njoints: usize,
    pub nbodies: usize,
    pub nframes: usize,
    pub total_mass: f64,
    pub gravity: [f64; 3],
    pub joints: Vec<JointInfo>,
    pub soles: Vec<FrameInfo>,
    pub sensors: Vec<SensorInfo>,
    pub locked_joints: Vec<LockedJoint>,
}

#[derive(Debug, Serialize)]
pub struct JointInfo {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// Unit axis in the joint frame.
    pub axis: Option<[f64; 3]>,
    /// `null` where the URDF sets no bound (continuous joints).
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    pub velocity_limit: Option<f64>,
    pub effort_limit: Option<f64>,
    pub damping: f64,
}

#[derive(Debug, Serialize)]
pub struct FrameInfo {
    pub name: String,
    /// The joint whose motion carries the frame; `null` for the floating base.
    pub moves_with: Option<String>,
    /// Origin in root-link coordinates with every joint at 0 (clamped into its limits).
    pub neutral_position: [f64; 3],
}

#[derive(Debug, Serialize)]
pub struct SensorInfo {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: String,
    /// `joint NAME` or `link NAME`, as the URDF's `<parent>` says.
    pub attached_to: String,
    pub moves_with: Option<String>,
    pub neutral_position: [f64; 3],
}

#[derive(Debug, Serialize)]
pub struct LockedJoint {
    pub name: String,
    pub position: f64,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn sensor_kind(k: &SensorKind) -> String {
    match k {
        SensorKind::ForceTorque => "force_torque".into(),
        SensorKind::Accelerometer => "accelerometer".into(),
        SensorKind::Gyroscope => "gyroscope".into(),
        SensorKind::Imu => "imu".into(),
        SensorKind::Other(s) if s.is_empty() => "unspecified".into(),
        SensorKind::Other(s) => s.clone(),
    }
}

impl Info {
    pub fn of(model: &Model, path: &str) -> Self {
        let mut data = Data::new(model);
        let q = model.neutral();
        forward_kinematics(model, &mut data, &q);
        let moves_with = |id: FrameId| -> Option<String> {
            let body = model.frame(id).body;
            (body != 0).then(|| model.joint_names()[body - 1].clone())
        };
        let position = |id: FrameId| -> [f64; 3] {
            let t = frame_placement(model, &data, id).translation;
            [t.x, t.y, t.z]
        };

        let joints = (0..model.njoints())
            .map(|i| {
                let l = model.joint_limits(i);
                let kind = model.joint_kind(i);
                let axis = match kind {
                    JointKind::Revolute { axis } | JointKind::Prismatic { axis } => {
                        Some([axis.x, axis.y, axis.z])
                    }
                    JointKind::Fixed => None,
                };
                JointInfo {
                    name: model.joint_names()[i].clone(),
                    kind: kind.name(),
                    axis,
                    lower: finite(l.lower),
                    upper: finite(l.upper),
                    velocity_limit: finite(l.velocity),
                    effort_limit: finite(l.effort),
                    damping: model.joint_damping(i),
                }
            })
            .collect();

        // A frame name may belong to a link and to a joint; the sole is the link's.
        let mut soles: Vec<FrameInfo> = Vec::new();
        for (id, f) in model.frames().iter().enumerate() {
            if f.name.ends_with("_sole") && !soles.iter().any(|s| s.name == f.name) {
                soles.push(FrameInfo {
                    name: f.name.clone(),
                    moves_with: moves_with(id),
                    neutral_position: position(id),
                });
            }
        }

        let urdf = model.urdf();
        let sensors = model
            .sensors()
            .iter()
            .map(|s| {
                let attached_to =
                    urdf.sensors
                        .iter()
                        .find(|d| d.name == s.name)
                        .map_or_else(String::new, |d| {
                            format!(
                                "{} {}",
                                if d.parent_is_joint { "joint" } else { "link" },
                                d.parent
                            )
                        });
                SensorInfo {
                    name: s.name.clone(),
                    kind: sensor_kind(&s.kind),
                    attached_to,
                    moves_with: moves_with(s.frame),
                    neutral_position: position(s.frame),
                }
            })
            .collect();

        let g = model.gravity();
        Info {
            model: path.to_string(),
            robot: model.name().to_string(),
            root_link: urdf.links[urdf.root].name.clone(),
            nq: model.nq(),
            nv: model.nv(),
            njoints: model.njoints(),
            nbodies: model.nbodies(),
            nframes: model.frames().len(),
            total_mass: model.total_mass(),
            gravity: [g.x, g.y, g.z],
            joints,
            soles,
            sensors,
            locked_joints: model
                .locked_joints()
                .iter()
                .map(|(name, q)| LockedJoint {
                    name: name.clone(),
                    position: *q,
                })
                .collect(),
        }
    }

    /// The human-readable report. Inertial sensors are summarised per link unless
    /// `all_sensors` (a humanoid with skin and IMU boards has dozens of them).
    pub fn text(&self, all_sensors: bool) -> String {
        let mut s = String::new();
        let base = |m: &Option<String>| m.clone().unwrap_or_else(|| "floating base".into());
        let _ = writeln!(s, "Model       {} (robot `{}`)", self.model, self.robot);
        let _ = writeln!(s, "Root link   {} (the floating base)", self.root_link);
        let _ = writeln!(
            s,
            "DoF         nv = {} = 6 (floating base) + {} joints; nq = {} = 3 + 4 (base quaternion) + {}",
            self.nv, self.njoints, self.nq, self.njoints
        );
        let _ = writeln!(s, "Total mass  {:.3} kg", self.total_mass);
        let _ = writeln!(
            s,
            "Gravity     [{}, {}, {}] m/s²",
            self.gravity[0], self.gravity[1], self.gravity[2]
        );
        let _ = writeln!(
            s,
            "Bodies      {} (after merging fixed joints), {} frames",
            self.nbodies, self.nframes
        );

        let _ = writeln!(
            s,
            "\nJoints, in model order (depth-first from the root, siblings by name):"
        );
        let w = self
            .joints
            .iter()
            .map(|j| j.name.len())
            .chain(self.locked_joints.iter().map(|l| l.name.len()))
            .max()
            .unwrap_or(0)
            .max(5);
        let _ = writeln!(
            s,
            "  {:>3}  {:<w$}  {:<9}  {:>9}  {:>9}  {:>10}  {:>10}  units",
            "#", "joint", "type", "lower", "upper", "velocity", "effort"
        );
        let num = |x: Option<f64>| x.map_or_else(|| "none".to_string(), |v| format!("{v:.4}"));
        for (i, j) in self.joints.iter().enumerate() {
            let units = if j.kind == "prismatic" {
                "m, m/s, N"
            } else {
                "rad, rad/s, N·m"
            };
            let _ = writeln!(
                s,
                "  {:>3}  {:<w$}  {:<9}  {:>9}  {:>9}  {:>10}  {:>10}  {}",
                i,
                j.name,
                j.kind,
                num(j.lower),
                num(j.upper),
                num(j.velocity_limit),
                num(j.effort_limit),
                units
            );
        }

        if self.locked_joints.is_empty() {
            let _ = writeln!(s, "\nLocked joints: none");
        } else {
            let _ = writeln!(
                s,
                "\nLocked joints ({}), merged into their parent bodies:",
                self.locked_joints.len()
            );
            for l in &self.locked_joints {
                let _ = writeln!(s, "  {:<w$}  at {:.6}", l.name, l.position);
            }
        }

        let pos = |p: &[f64; 3]| format!("[{:+.4}, {:+.4}, {:+.4}]", p[0], p[1], p[2]);
        let _ = writeln!(s, "\nSoles (positions in the root link frame, joints at 0):");
        if self.soles.is_empty() {
            let _ = writeln!(s, "  none (no frame is named *_sole)");
        }
        for f in &self.soles {
            let _ = writeln!(
                s,
                "  {:<16} at {} m, moves with {}",
                f.name,
                pos(&f.neutral_position),
                base(&f.moves_with)
            );
        }

        let (ft, inertial): (Vec<&SensorInfo>, Vec<&SensorInfo>) =
            self.sensors.iter().partition(|x| x.kind == "force_torque");
        let _ = writeln!(s, "\nForce/torque sensors:");
        if ft.is_empty() {
            let _ = writeln!(s, "  none");
        }
        for x in &ft {
            let _ = writeln!(
                s,
                "  {:<16} on {:<24} at {} m, moves with {}",
                x.name,
                x.attached_to,
                pos(&x.neutral_position),
                base(&x.moves_with)
            );
        }
        let _ = writeln!(
            s,
            "\nOther sensors (IMUs, accelerometers, gyroscopes, …): {}",
            inertial.len()
        );
        if all_sensors {
            for x in &inertial {
                let _ = writeln!(s, "  {:<28} {:<14} on {}", x.name, x.kind, x.attached_to);
            }
        } else if !inertial.is_empty() {
            let mut per_parent: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
            for x in &inertial {
                *per_parent
                    .entry(x.attached_to.as_str())
                    .or_default()
                    .entry(x.kind.as_str())
                    .or_default() += 1;
            }
            for (parent, kinds) in per_parent {
                let counts: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
                let _ = writeln!(s, "  on {:<28} {}", parent, counts.join(", "));
            }
            let _ = writeln!(s, "  (--all-sensors lists each one)");
        }
        s
    }
}
