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
//!
//! A walk ([`walk_markers`]) is drawn in the controller's world, frame `wbc_world`, which
//! [`controller_world`] places in `world` by matching the controller's estimated base pose
//! to the one `world` → root link uses.

use std::collections::HashMap;
use std::path::Path;

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use nalgebra::{Rotation3, UnitQuaternion, Vector3 as NVec3};
use wbc_dynamics::spatial::{quaternion_xyzw_to_rotation, Placement};
use wbc_dynamics::urdf::{JointKind, UrdfTree};
use wbc_ipc::{GroundTruth, JointInfo, Telemetry, TELEMETRY_FOOTSTEPS};

use crate::analysis::walk::SoleBox;
use crate::ProbeError;

/// The world frame of the transforms: the simulator's world.
pub const WORLD_FRAME: &str = "world";
/// The controller's world: where its estimate, footsteps and DCM are.
pub const CONTROLLER_WORLD_FRAME: &str = "wbc_world";
/// The footprints' thickness, m, and the DCM markers' diameter.
const FOOTPRINT_M: f64 = 0.004;
const DCM_MARKER_M: f64 = 0.025;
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

/// The base pose `world` → root link the transforms use: the simulator's truth, or the
/// identity without one.
fn base_pose(base: Option<&GroundTruth>) -> Placement {
    match base {
        Some(g) => Placement::new(
            quaternion_xyzw_to_rotation(g.base_orientation_xyzw),
            NVec3::from(g.base_position),
        ),
        None => Placement::IDENTITY,
    }
}

/// `world` → `wbc_world`: the base as `world` has it ([`Scene::transforms`]) times the
/// inverse of the controller's estimate of it, so the base lands on itself and whatever
/// the controller places in its world appears where the robot is.
pub fn controller_world(t: &Telemetry, base: Option<&GroundTruth>, stamp: Timestamp) -> FrameTransform {
    let estimate = Placement::new(
        quaternion_xyzw_to_rotation(t.base_orientation_xyzw),
        NVec3::from(t.base_position),
    );
    let m = base_pose(base).compose(&estimate.inverse());
    FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: WORLD_FRAME.into(),
        child_frame_id: CONTROLLER_WORLD_FRAME.into(),
        translation: Some(vec3(&m.translation)),
        rotation: Some(quat(&m.rotation)),
    }
}

/// The walk in `wbc_world`, on its floor (z = 0: the world is put at a sole at take-over):
/// the footsteps still to land as flat boxes of `sole` (left blue, right orange, the next
/// one stronger), and the DCM (green), its reference (red) and the reference's CMP
/// (yellow) as small spheres. Standing, an empty entity: the last walk's markers go.
pub fn walk_markers(t: &Telemetry, sole: &SoleBox, stamp: Timestamp) -> SceneUpdate {
    let mut cubes = Vec::new();
    let mut spheres = Vec::new();
    let n = (t.footstep_count as usize).min(TELEMETRY_FOOTSTEPS);
    for k in 0..n {
        let right = t.footstep_feet & (1 << k) != 0;
        let (x, y, yaw) = (t.footsteps[3 * k], t.footsteps[3 * k + 1], t.footsteps[3 * k + 2]);
        let (ex, ey) = sole.edges(right);
        let centre = NVec3::new(0.5 * (ex[0] + ex[1]), 0.5 * (ey[0] + ey[1]), 0.0);
        let r = Rotation3::from_axis_angle(&NVec3::z_axis(), yaw);
        let p = NVec3::new(x, y, 0.5 * FOOTPRINT_M) + r * centre;
        let alpha = if k == 0 { 0.8 } else { 0.35 };
        let (cr, cg, cb) = if right { (1.0, 0.55, 0.2) } else { (0.2, 0.5, 1.0) };
        cubes.push(CubePrimitive {
            pose: Some(Pose {
                position: Some(vec3(&p)),
                orientation: Some(quat(r.matrix())),
            }),
            size: Some(Vector3 {
                x: ex[1] - ex[0],
                y: ey[1] - ey[0],
                z: FOOTPRINT_M,
            }),
            color: Some(Color {
                r: cr,
                g: cg,
                b: cb,
                a: alpha,
            }),
        });
    }
    if n > 0 {
        for (xy, (r, g, b)) in [
            (t.dcm, (0.1, 0.8, 0.2)),
            (t.dcm_ref, (0.9, 0.1, 0.1)),
            (t.cmp_ref, (0.95, 0.8, 0.1)),
        ] {
            spheres.push(SpherePrimitive {
                pose: Some(Pose {
                    position: Some(Vector3 {
                        x: xy[0],
                        y: xy[1],
                        z: FOOTPRINT_M + 0.5 * DCM_MARKER_M,
                    }),
                    orientation: Some(Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    }),
                }),
                size: Some(Vector3 {
                    x: DCM_MARKER_M,
                    y: DCM_MARKER_M,
                    z: DCM_MARKER_M,
                }),
                color: color(r, g, b),
            });
        }
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(stamp),
            frame_id: CONTROLLER_WORLD_FRAME.into(),
            id: "walk".into(),
            cubes,
            spheres,
            ..Default::default()
        }],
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

    fn placement_of(t: &FrameTransform) -> Placement {
        let (p, q) = (t.translation.unwrap(), t.rotation.unwrap());
        Placement::new(
            quaternion_xyzw_to_rotation([q.x, q.y, q.z, q.w]),
            NVec3::new(p.x, p.y, p.z),
        )
    }

    /// `world` → `wbc_world` times the estimated base is the true base; without a
    /// simulator it puts the estimated base at the world's origin, as `/tf` does.
    #[test]
    fn the_controllers_world_puts_its_base_estimate_on_the_true_base() {
        let mut t: Telemetry = bytemuck::Zeroable::zeroed();
        t.base_position = [0.1, -0.07, 0.6];
        let h = 0.3f64;
        t.base_orientation_xyzw = [0.0, 0.0, (h / 2.0).sin(), (h / 2.0).cos()];
        let mut g: GroundTruth = bytemuck::Zeroable::zeroed();
        g.base_position = [2.0, 3.0, 0.61];
        g.base_orientation_xyzw = [0.0, 0.0, 1.0, 0.0]; // 180° about z
        let estimate = Placement::new(
            quaternion_xyzw_to_rotation(t.base_orientation_xyzw),
            NVec3::from(t.base_position),
        );
        for (truth, expected) in [(Some(&g), base_pose(Some(&g))), (None, Placement::IDENTITY)] {
            let m = &controller_world(&t, truth, Timestamp::new(0, 0));
            assert_eq!(
                (m.parent_frame_id.as_str(), m.child_frame_id.as_str()),
                (WORLD_FRAME, CONTROLLER_WORLD_FRAME)
            );
            let base = placement_of(m).compose(&estimate);
            assert!(
                (base.translation - expected.translation).norm() < 1e-12,
                "{base:?}"
            );
            assert!((base.rotation - expected.rotation).norm() < 1e-12, "{base:?}");
        }
        // The true base turned 180°: 1 m ahead of the estimated base (its x) lies 1 m
        // behind the true base in `world`'s x.
        let m = placement_of(&controller_world(&t, Some(&g), Timestamp::new(0, 0)));
        let ahead = m.transform_point(&(estimate.translation + estimate.rotation * NVec3::x()));
        assert!((ahead - NVec3::new(1.0, 3.0, 0.61)).norm() < 1e-12, "{ahead:?}");
    }

    /// The footsteps still to land are sole boxes at their places and headings, the next
    /// one stronger; the DCM, its reference and the CMP three spheres; standing, nothing.
    #[test]
    fn walk_markers_place_the_sole_boxes_and_the_dcm() {
        let sole = SoleBox {
            x: [-0.05, 0.1],
            y: [-0.03, 0.04],
        };
        let mut t: Telemetry = bytemuck::Zeroable::zeroed();
        t.footstep_count = 7;
        t.footstep_feet = 0b0101; // footsteps 0 and 2 right
        for k in 0..TELEMETRY_FOOTSTEPS {
            t.footsteps[3 * k..3 * k + 3].copy_from_slice(&[0.1 * k as f64, 0.0, 0.0]);
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        t.footsteps[0..3].copy_from_slice(&[0.2, -0.07, half_pi]);
        t.dcm = [0.01, -0.02];
        let u = walk_markers(&t, &sole, Timestamp::new(0, 0));
        let e = &u.entities[0];
        assert_eq!(e.frame_id, CONTROLLER_WORLD_FRAME);
        assert_eq!(
            e.cubes.len(),
            TELEMETRY_FOOTSTEPS,
            "at most the telemetry's footsteps"
        );
        assert_eq!(e.spheres.len(), 3);
        // The right sole's box centre is (0.025, −0.005) in its frame; turned 90°, (0.005, 0.025).
        let c = e.cubes[0].pose.unwrap().position.unwrap();
        assert!(
            (c.x - 0.205).abs() < 1e-12 && (c.y + 0.045).abs() < 1e-12,
            "{c:?}"
        );
        let size = e.cubes[0].size.unwrap();
        assert!((size.x - 0.15).abs() < 1e-12 && (size.y - 0.07).abs() < 1e-12);
        assert!(e.cubes[0].color.unwrap().a > e.cubes[1].color.unwrap().a);
        assert_ne!(
            e.cubes[0].color.unwrap().r,
            e.cubes[1].color.unwrap().r,
            "left and right differ"
        );
        let d = e.spheres[0].pose.unwrap().position.unwrap();
        assert_eq!((d.x, d.y), (0.01, -0.02));
        t.footstep_count = 0;
        let e = &walk_markers(&t, &sole, Timestamp::new(0, 0)).entities[0];
        assert!(e.cubes.is_empty() && e.spheres.is_empty());
    }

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
