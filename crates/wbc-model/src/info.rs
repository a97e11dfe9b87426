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
        self.write_overview(&mut s);
        let w = self.joint_name_width();
        self.write_joints(&mut s, w);
        self.write_locked_joints(&mut s, w);
        self.write_soles(&mut s);
        let (ft, inertial): (Vec<&SensorInfo>, Vec<&SensorInfo>) =
            self.sensors.iter().partition(|x| x.kind == "force_torque");
        Self::write_ft_sensors(&mut s, &ft);
        Self::write_other_sensors(&mut s, &inertial, all_sensors);
        s
    }

    /// The model's identity and sizes: file, robot, root link, DoF, mass, gravity, bodies.
    fn write_overview(&self, s: &mut String) {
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
    }

    /// Width of the joint-name column, shared by the free and the locked joints so that
    /// both tables line up (at least the width of the "joint" heading).
    fn joint_name_width(&self) -> usize {
        self.joints
            .iter()
            .map(|j| j.name.len())
            .chain(self.locked_joints.iter().map(|l| l.name.len()))
            .max()
            .unwrap_or(0)
            .max(5)
    }

    /// The free joints in model order with their limits ("none" where the URDF sets no
    /// bound) and the units those limits are in.
    fn write_joints(&self, s: &mut String, w: usize) {
        let _ = writeln!(
            s,
            "\nJoints, in model order (depth-first from the root, siblings by name):"
        );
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
    }

    /// The joints the model locked, with the position each is held at.
    fn write_locked_joints(&self, s: &mut String, w: usize) {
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
    }

    /// The sole frames, where the contact rectangles are placed.
    fn write_soles(&self, s: &mut String) {
        let _ = writeln!(s, "\nSoles (positions in the root link frame, joints at 0):");
        if self.soles.is_empty() {
            let _ = writeln!(s, "  none (no frame is named *_sole)");
        }
        for f in &self.soles {
            let _ = writeln!(
                s,
                "  {:<16} at {} m, moves with {}",
                f.name,
                position_text(&f.neutral_position),
                moves_with_text(&f.moves_with)
            );
        }
    }

    /// The force/torque sensors, each with where it sits: the controller measures the
    /// contact wrenches with them.
    fn write_ft_sensors(s: &mut String, ft: &[&SensorInfo]) {
        let _ = writeln!(s, "\nForce/torque sensors:");
        if ft.is_empty() {
            let _ = writeln!(s, "  none");
        }
        for x in ft {
            let _ = writeln!(
                s,
                "  {:<16} on {:<24} at {} m, moves with {}",
                x.name,
                x.attached_to,
                position_text(&x.neutral_position),
                moves_with_text(&x.moves_with)
            );
        }
    }

    /// The inertial sensors: each one with `all_sensors`, otherwise a count per link and
    /// kind (a humanoid's skin and IMU boards would fill pages).
    fn write_other_sensors(s: &mut String, inertial: &[&SensorInfo], all_sensors: bool) {
        let _ = writeln!(
            s,
            "\nOther sensors (IMUs, accelerometers, gyroscopes, …): {}",
            inertial.len()
        );
        if all_sensors {
            for x in inertial {
                let _ = writeln!(s, "  {:<28} {:<14} on {}", x.name, x.kind, x.attached_to);
            }
        } else if !inertial.is_empty() {
            let mut per_parent: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
            for x in inertial {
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
    }
}

/// "floating base" for a frame that no joint moves, else the joint that carries it.
fn moves_with_text(m: &Option<String>) -> String {
    m.clone().unwrap_or_else(|| "floating base".into())
}

/// A position in metres with its signs, four decimals (0.1 mm).
fn position_text(p: &[f64; 3]) -> String {
    format!("[{:+.4}, {:+.4}, {:+.4}]", p[0], p[1], p[2])
}
