//! The robot for Foxglove's 3D panel: link transforms from the measured joint state and
//! the base pose, a stick figure of the links and the contact forces as arrows.
//!
//! Transforms follow the URDF tree as `robot_state_publisher` does: one
//! `foxglove.FrameTransform` per URDF joint, parent link → child link, the joint's origin
//! times its motion at the measured position, and `world` → root link from the simulator's
//! base pose. Frame names are the URDF link names, so a URDF loaded in Foxglove attaches to
//! them. The iCub model carries no visual meshes, so the stick figure ([`Scene::figure`])
//! draws every link as lines from its origin to its child joints' origins, static in the
//! link's own frame: Foxglove moves it with the transforms.

use std::collections::HashMap;
use std::path::Path;

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3,
};
use nalgebra::{Rotation3, UnitQuaternion, Vector3 as NVec3};
use wbc_dynamics::spatial::Placement;
use wbc_dynamics::urdf::{JointKind, UrdfTree};
use wbc_ipc::{GroundTruth, JointInfo};

use crate::ProbeError;

/// The world frame of the transforms: the simulator's world.
pub const WORLD_FRAME: &str = "world";
/// Arrow length per newton of contact force, m/N (the iCub's ~330 N weight: 0.66 m).
const ARROW_M_PER_N: f64 = 0.002;

struct JointEntry {
    parent: String,
    child: String,
    origin: Placement,
    kind: JointKind,
    /// Index in the joint state, once the joint description is known.
    state_index: Option<usize>,
    name: String,
}

/// The kinematic tree of the URDF, ready to turn joint states into transforms.
pub struct Scene {
    root: String,
    joints: Vec<JointEntry>,
    figure: SceneUpdate,
    names_checksum: Option<u64>,
}

fn quat(r: &nalgebra::Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn vec3(v: &NVec3<f64>) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn color(r: f64, g: f64, b: f64) -> Option<Color> {
    Some(Color { r, g, b, a: 1.0 })
}

/// Wall-clock time as a Foxglove timestamp (the live view's time line).
pub fn now() -> Timestamp {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Timestamp::new(d.as_secs() as u32, d.subsec_nanos())
}

impl Scene {
    /// Reads the URDF; errors name the file and line. A stick figure needs no inertia, so
    /// one that no rigid body has is drawn all the same (the controller and the plant
    /// refuse it unless told otherwise).
    pub fn from_urdf(path: &Path) -> Result<Self, ProbeError> {
        let options = wbc_dynamics::UrdfOptions {
            allow_nonphysical_inertia: true,
        };
        let tree = UrdfTree::from_file_with(path, options).map_err(|e| ProbeError::file(path, e))?;
        Ok(Self::from_tree(&tree))
    }

    /// From a parsed URDF.
    pub fn from_tree(tree: &UrdfTree) -> Self {
        let joints = tree
            .joints
            .iter()
            .map(|j| JointEntry {
                parent: tree.links[j.parent].name.clone(),
                child: tree.links[j.child].name.clone(),
                origin: j.origin,
                kind: j.kind,
                state_index: None,
                name: j.name.clone(),
            })
            .collect();
        Self {
            root: tree.links[tree.root].name.clone(),
            joints,
            figure: figure(tree),
            names_checksum: None,
        }
    }

    /// The URDF's root link (the base).
    pub fn root(&self) -> &str {
        &self.root
    }

    /// Maps the URDF joints to the joint state's order; joints the plant does not
    /// publish stay at 0.
    pub fn set_joint_info(&mut self, info: &JointInfo) {
        if self.names_checksum == Some(info.names_checksum) {
            return;
        }
        let index: HashMap<&str, usize> = info.names().enumerate().map(|(i, n)| (n, i)).collect();
        for j in &mut self.joints {
            j.state_index = index.get(j.name.as_str()).copied();
        }
        self.names_checksum = Some(info.names_checksum);
    }

    /// True once a joint description was applied.
    pub fn has_joint_info(&self) -> bool {
        self.names_checksum.is_some()
    }

    /// Every link transform for the joint positions `q` (state order) and the base pose
    /// from the ground truth (identity without one).
    pub fn transforms(&self, q: &[f64], base: Option<&GroundTruth>, stamp: Timestamp) -> FrameTransforms {
        let mut transforms = Vec::with_capacity(self.joints.len() + 1);
        let (translation, rotation) = match base {
            Some(g) => {
                let o = &g.base_orientation_xyzw;
                (
                    Vector3 {
                        x: g.base_position[0],
                        y: g.base_position[1],
                        z: g.base_position[2],
                    },
                    Quaternion {
                        x: o[0],
                        y: o[1],
                        z: o[2],
                        w: o[3],
                    },
                )
            }
            None => (
                Vector3::default(),
                Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                },
            ),
        };
        transforms.push(FrameTransform {
            timestamp: Some(stamp),
            parent_frame_id: WORLD_FRAME.into(),
            child_frame_id: self.root.clone(),
            translation: Some(translation),
            rotation: Some(rotation),
        });
        for j in &self.joints {
            let qj = j.state_index.and_then(|i| q.get(i)).copied().unwrap_or(0.0);
            let m = j.kind.motion(qj);
            // parent → child = origin · motion(q).
            let r = j.origin.rotation * m.rotation;
            let t = j.origin.translation + j.origin.rotation * m.translation;
            transforms.push(FrameTransform {
                timestamp: Some(stamp),
                parent_frame_id: j.parent.clone(),
                child_frame_id: j.child.clone(),
                translation: Some(vec3(&t)),
                rotation: Some(quat(&r)),
            });
        }
        FrameTransforms { transforms }
    }

    /// The stick figure and the sole boxes, in the link frames.
    pub fn figure(&self) -> &SceneUpdate {
        &self.figure
    }

    /// The true contact forces as arrows at the sole origins, world frame.
    pub fn contact_arrows(&self, g: &GroundTruth, stamp: Timestamp) -> SceneUpdate {
        let mut arrows = Vec::new();
        for foot in 0..2 {
            let f = NVec3::new(
                g.contact_wrench[6 * foot],
                g.contact_wrench[6 * foot + 1],
                g.contact_wrench[6 * foot + 2],
            );
            let magnitude = f.norm();
            if !(magnitude.is_finite() && magnitude > 1e-3) {
                continue;
            }
            // An arrow points along its pose's x axis.
            let q = UnitQuaternion::rotation_between(&NVec3::x(), &f)
                .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&NVec3::y_axis(), std::f64::consts::PI));
            let p = &g.sole_position[3 * foot..3 * foot + 3];
            arrows.push(ArrowPrimitive {
                pose: Some(Pose {
                    position: Some(Vector3 {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    }),
                    orientation: Some(Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    }),
                }),
                shaft_length: magnitude * ARROW_M_PER_N,
                shaft_diameter: 0.01,
                head_length: 0.03,
                head_diameter: 0.025,
                color: if foot == 0 {
                    color(0.2, 0.5, 1.0)
                } else {
                    color(1.0, 0.4, 0.2)
                },
            });
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities: vec![SceneEntity {
                timestamp: Some(stamp),
                frame_id: WORLD_FRAME.into(),
                id: "contact_forces".into(),
                arrows,
                ..Default::default()
            }],
        }
    }
}

fn point(v: &NVec3<f64>) -> Point3 {
    Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// One entity per link with a child joint or a collision box: lines from the link origin
/// to each child joint's origin, and the boxes.
fn figure(tree: &UrdfTree) -> SceneUpdate {
    let mut entities = Vec::new();
    for (l, link) in tree.links.iter().enumerate() {
        let mut points = Vec::new();
        for &j in &tree.children[l] {
            let t = tree.joints[j].origin.translation;
            if t.norm() > 1e-6 {
                points.push(point(&NVec3::zeros()));
                points.push(point(&t));
            }
        }
        let cubes: Vec<CubePrimitive> = link
            .boxes
            .iter()
            .map(|(p, size)| CubePrimitive {
                pose: Some(Pose {
                    position: Some(vec3(&p.translation)),
                    orientation: Some(quat(&p.rotation)),
                }),
                size: Some(Vector3 {
                    x: size[0],
                    y: size[1],
                    z: size[2].max(0.005),
                }),
                color: color(0.3, 0.3, 0.3),
            })
            .collect();
        if points.is_empty() && cubes.is_empty() {
            continue;
        }
        let lines = if points.is_empty() {
            Vec::new()
        } else {
            vec![LinePrimitive {
                r#type: foxglove::messages::line_primitive::Type::LineList as i32,
                thickness: 0.015,
                points,
                color: color(0.9, 0.75, 0.2),
                ..Default::default()
            }]
        };
        entities.push(SceneEntity {
            frame_id: link.name.clone(),
            id: format!("link/{}", link.name),
            frame_locked: true,
            lines,
            cubes,
            ..Default::default()
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const URDF: &str = r#"<robot name="arm">
  <link name="base"/><link name="upper"/><link name="lower"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
</robot>"#;

    #[test]
    fn transforms_follow_the_joint_positions_by_name() {
        let tree = UrdfTree::from_str(URDF, "arm.urdf").unwrap();
        let mut scene = Scene::from_tree(&tree);
        // The state lists the elbow first.
        let info = JointInfo::new(&["elbow", "shoulder"], &[-3.0; 2], &[3.0; 2], &[10.0; 2]).unwrap();
        scene.set_joint_info(&info);
        let half_pi = std::f64::consts::FRAC_PI_2;
        let tf = scene.transforms(&[0.0, half_pi], None, Timestamp::new(0, 0));
        assert_eq!(tf.transforms.len(), 3);
        assert_eq!(tf.transforms[0].child_frame_id, "base");
        let shoulder = tf
            .transforms
            .iter()
            .find(|t| t.child_frame_id == "upper")
            .unwrap();
        assert_eq!(shoulder.parent_frame_id, "base");
        assert_eq!(shoulder.translation.as_ref().unwrap().z, 0.5);
        // A quarter turn about z: (0, 0, sin 45°, cos 45°).
        let r = shoulder.rotation.as_ref().unwrap();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!((r.z - s).abs() < 1e-12 && (r.w - s).abs() < 1e-12, "{r:?}");
        let elbow = tf
            .transforms
            .iter()
            .find(|t| t.child_frame_id == "lower")
            .unwrap();
        assert_eq!(elbow.rotation.as_ref().unwrap().w, 1.0);
        // The stick figure draws base → shoulder and upper → elbow.
        assert_eq!(scene.figure().entities.len(), 2);
    }
}
