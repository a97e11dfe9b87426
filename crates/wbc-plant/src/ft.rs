//! Six-axis force/torque sensors as the iCub has them.
//!
//! An iCub F/T sensor is a fixed joint of the URDF (`l_foot_ft_sensor` between
//! `l_ankle_2` and `l_foot`, `l_leg_ft_sensor` between `l_hip_2` and `l_hip_3`), with a
//! `<sensor>` element whose `measure_direction` is `child_to_parent`: it measures the
//! wrench that the child side exerts **on** the parent side, in the sensor frame (force
//! first, then torque about the sensor origin).
//!
//! That wrench follows from the Newton–Euler equations of everything on the child side of
//! the cut (links `L` below the sensor, with external wrenches `w_ext` on them):
//!
//! ```text
//! w_child→parent = Σ_L (w_ext,L + w_gravity,L) − Σ_L (I_L a_L + v_L ×* I_L v_L)
//! ```
//!
//! In a dynamics model the sensor joint is merged into a body, so the links on the child
//! side are split in two: those merged into the sensor's own body (their inertia is summed
//! here, from the URDF), and whole descendant bodies.

use wbc_dynamics::spatial::{Force, Inertia, Motion};
use wbc_dynamics::urdf::SensorKind;
use wbc_dynamics::{Data, FrameId, FrameKind, Model};
use wbc_ipc::FtSensor;

/// The four sensors the channels carry, in this order.
pub const FT_SENSOR_NAMES: [&str; 4] = [
    FtSensor::LeftFoot.port_stem(),
    FtSensor::RightFoot.port_stem(),
    FtSensor::LeftLeg.port_stem(),
    FtSensor::RightLeg.port_stem(),
];

/// Errors while setting up a sensor.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FtSetupError {
    #[error("{file}: the model has no force/torque sensor `{name}`")]
    Missing { file: String, name: String },
    #[error("{file}: sensor `{name}` is attached to link `{parent}`; the plant needs F/T sensors on a fixed joint")]
    NotOnJoint {
        file: String,
        name: String,
        parent: String,
    },
    #[error("{file}: sensor `{name}` sits on joint `{joint}`, which is not a fixed joint")]
    NotFixed {
        file: String,
        name: String,
        joint: String,
    },
}

/// One F/T sensor: where it is and what lies on its child side.
#[derive(Debug, Clone)]
pub struct FtSensorModel {
    pub name: String,
    /// The sensor frame (the `<sensor>` element's frame).
    pub frame: FrameId,
    /// Body the sensor joint was merged into.
    pub body: usize,
    /// Inertia of the child-side links merged into `body`, in `body`'s frame.
    pub partial: Inertia,
    /// Bodies entirely on the child side.
    pub bodies: Vec<usize>,
    /// For every URDF link, whether it is on the child side.
    pub child_side: Vec<bool>,
    /// Mass of everything on the child side, kg.
    pub child_mass: f64,
}

impl FtSensorModel {
    pub fn new(model: &Model, name: &str) -> Result<Self, FtSetupError> {
        let tree = model.urdf();
        let file = tree.source.display().to_string();
        let sensor = model
            .sensors()
            .iter()
            .find(|s| s.name == name && s.kind == SensorKind::ForceTorque)
            .ok_or_else(|| FtSetupError::Missing {
                file: file.clone(),
                name: name.to_string(),
            })?;
        let desc = tree
            .sensors
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| FtSetupError::Missing {
                file: file.clone(),
                name: name.to_string(),
            })?;
        if !desc.parent_is_joint {
            return Err(FtSetupError::NotOnJoint {
                file,
                name: name.to_string(),
                parent: desc.parent.clone(),
            });
        }
        let joint = tree
            .joint_index(&desc.parent)
            .ok_or_else(|| FtSetupError::Missing {
                file: file.clone(),
                name: name.to_string(),
            })?;
        if !tree.joints[joint].kind.is_fixed() {
            return Err(FtSetupError::NotFixed {
                file,
                name: name.to_string(),
                joint: desc.parent.clone(),
            });
        }
        let body = model.frame(sensor.frame).body;

        let mut child_side = vec![false; tree.links.len()];
        let mut stack = vec![tree.joints[joint].child];
        while let Some(l) = stack.pop() {
            child_side[l] = true;
            for &j in &tree.children[l] {
                stack.push(tree.joints[j].child);
            }
        }
        let mut partial = Inertia::ZERO;
        let mut bodies = Vec::new();
        for (l, link) in tree.links.iter().enumerate() {
            if !child_side[l] {
                continue;
            }
            let frame = model
                .frames()
                .iter()
                .find(|f| f.kind == FrameKind::Link && f.name == link.name)
                .expect("every URDF link has a link frame in the model");
            if frame.body == body {
                partial.add_assign(&frame.placement.act_inertia(&link.inertia));
            } else if !bodies.contains(&frame.body) {
                bodies.push(frame.body);
            }
        }
        bodies.sort_unstable();
        let child_mass = partial.mass + bodies.iter().map(|&b| model.body_inertia(b).mass).sum::<f64>();
        Ok(Self {
            name: name.to_string(),
            frame: sensor.frame,
            body,
            partial,
            bodies,
            child_side,
            child_mass,
        })
    }

    /// The measured wrench (child on parent, sensor frame, force then torque) given the
    /// body accelerations `acc` (world, spatial, about the world origin) and the sum of the
    /// external wrenches on child-side links (world, about the origin). `data` must hold
    /// body placements, world inertias and velocities of the same state.
    pub fn measure(&self, model: &Model, data: &Data, acc: &[Motion], external: &Force) -> [f64; 6] {
        let g = Motion::new(model.gravity(), wbc_dynamics::spatial::Vec3::zeros());
        let mut w = *external;
        let mut add_body = |y: &Inertia, a: &Motion, v: &Motion| {
            let inertial = y.mul_motion(a).add(&v.cross_force(&y.mul_motion(v)));
            w = w.add(&y.mul_motion(&g)).sub(&inertial);
        };
        let partial_world = data.omi[self.body].act_inertia(&self.partial);
        add_body(&partial_world, &acc[self.body], &data.ov[self.body]);
        for &b in &self.bodies {
            add_body(&data.oinertia[b], &acc[b], &data.ov[b]);
        }
        let x = data.omi[self.body].compose(&model.frame(self.frame).placement);
        let local = x.act_inv_force(&w);
        [
            local.lin.x,
            local.lin.y,
            local.lin.z,
            local.ang.x,
            local.ang.y,
            local.ang.z,
        ]
    }
}
