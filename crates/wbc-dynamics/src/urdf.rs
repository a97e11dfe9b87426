//! URDF parsing into a checked kinematic tree.
//!
//! `urdf-rs` does the structured parse. Two things it does not do are done here with
//! `roxmltree` on the same text: locating elements (so that every error names the file
//! and the line), and reading the top-level `<sensor>` elements (iDynTree style, used by
//! the iCub models for F/T sensors and IMUs), which `urdf-rs` drops.
//!
//! Ignored URDF elements: `<visual>`, `<material>`, `<transmission>`, `<gazebo>`,
//! `<calibration>`, `<mimic>`, `<safety_controller>`; mesh, cylinder and sphere
//! collision geometry (boxes are kept, the plant uses them as contact soles).
//! `package://` URIs are never resolved, so no ROS installation is needed.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::{ModelError, SourceLocation};
use crate::spatial::{Inertia, Mat3, Placement, Vec3};

/// Kind of a URDF joint, as wbc models it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Rotation about a unit axis of the joint frame; `continuous` is a revolute joint
    /// with infinite limits (one coordinate, not Pinocchio's `(cos, sin)` pair).
    Revolute {
        axis: Vec3,
    },
    /// Translation along a unit axis of the joint frame.
    Prismatic {
        axis: Vec3,
    },
    Fixed,
}

impl JointKind {
    pub fn is_fixed(&self) -> bool {
        matches!(self, JointKind::Fixed)
    }

    pub fn name(&self) -> &'static str {
        match self {
            JointKind::Revolute { .. } => "revolute",
            JointKind::Prismatic { .. } => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }

    /// Placement of the child frame in the joint's origin frame at coordinate `q`.
    #[inline]
    pub fn motion(&self, q: f64) -> Placement {
        match self {
            JointKind::Revolute { axis } => {
                Placement::new(crate::spatial::axis_angle(axis, q), Vec3::zeros())
            }
            JointKind::Prismatic { axis } => Placement::new(Mat3::identity(), axis * q),
            JointKind::Fixed => Placement::IDENTITY,
        }
    }
}

/// Position, velocity and effort limits of a joint (infinite where the URDF sets none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

#[derive(Debug, Clone)]
pub struct LinkDesc {
    pub name: String,
    /// Spatial inertia about the link frame's origin, in link axes.
    pub inertia: Inertia,
    pub line: Option<u32>,
    /// Collision boxes: placement in the link frame and full size.
    pub boxes: Vec<(Placement, [f64; 3])>,
}

#[derive(Debug, Clone)]
pub struct JointDesc {
    pub name: String,
    pub kind: JointKind,
    pub parent: usize,
    pub child: usize,
    /// Joint origin frame in the parent link frame.
    pub origin: Placement,
    pub limits: JointLimits,
    pub damping: f64,
    pub friction: f64,
    pub line: Option<u32>,
}

/// Kind of a sensor declared by a top-level `<sensor>` element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SensorKind {
    ForceTorque,
    Accelerometer,
    Gyroscope,
    Imu,
    Other(String),
}

#[derive(Debug, Clone)]
pub struct SensorDesc {
    pub name: String,
    pub kind: SensorKind,
    /// The link or fixed joint the sensor is attached to.
    pub parent: String,
    pub parent_is_joint: bool,
    /// Placement of the sensor frame in the parent's frame.
    pub origin: Placement,
    /// For F/T sensors, iDynTree's `<force_torque><frame>`: `sensor` (the default: the
    /// joint frame moved by `<origin>`), `child` or `parent` (the measurement is expressed
    /// in that link's frame and `<origin>` is ignored).
    pub measurement_frame: MeasurementFrame,
}

/// Frame in which an F/T sensor expresses its measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementFrame {
    Sensor,
    Child,
    Parent,
}

/// A parsed and checked URDF: links, joints and sensors, rooted at one link.
#[derive(Debug, Clone)]
pub struct UrdfTree {
    pub source: PathBuf,
    pub robot_name: String,
    pub links: Vec<LinkDesc>,
    pub joints: Vec<JointDesc>,
    pub sensors: Vec<SensorDesc>,
    pub root: usize,
    /// For every link, the joints whose parent it is, in file order.
    pub children: Vec<Vec<usize>>,
    /// For every link but the root, the joint whose child it is.
    pub parent_joint: Vec<Option<usize>>,
    /// Problems that do not stop the model from loading (non-physical inertias), with
    /// their file and line.
    pub warnings: Vec<String>,
}

/// What the structured parse does not keep about an element: its line, and which
/// children it has (urdf-rs fills in defaults for missing ones).
struct ElementInfo {
    line: u32,
    has_inertial: bool,
    has_limit: bool,
    has_mass: bool,
}

/// The index stage's result: every link and joint element by name, and the sensors.
struct ElementIndex {
    links: HashMap<String, ElementInfo>,
    joints: HashMap<String, ElementInfo>,
    sensors: Vec<SensorDesc>,
}

/// Locates an error: the source and a line.
type Locate<'a> = &'a dyn Fn(Option<u32>) -> SourceLocation;

/// The convert stage's links: descriptions, index by name, warnings.
type Links = (Vec<LinkDesc>, HashMap<String, usize>, Vec<String>);

/// The convert stage's joints: descriptions, each link's parent joint, each link's child
/// joints.
type Joints = (Vec<JointDesc>, Vec<Option<usize>>, Vec<Vec<usize>>);

/// What the URDF check accepts beyond a physical model. The default accepts nothing
/// more.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UrdfOptions {
    /// Load links whose principal moments of inertia violate the triangle inequality (no
    /// rigid body has them), with a warning in [`UrdfTree::warnings`] instead of an error.
    /// Some official models have such links (iCubNancy01's ankles, by rounding) and
    /// Pinocchio loads them; a model that needs this should be fixed.
    pub allow_nonphysical_inertia: bool,
}

impl UrdfTree {
    /// Loads a URDF file with the default (strict) checks.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::from_file_with(path, UrdfOptions::default())
    }

    /// Loads a URDF file with `options`.
    pub fn from_file_with(path: impl AsRef<Path>, options: UrdfOptions) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str_with(&text, path, options)
    }

    /// Parses URDF text with the default (strict) checks; `source` names it in errors.
    pub fn from_str(text: &str, source: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::from_str_with(text, source, UrdfOptions::default())
    }

    /// Parses URDF text; `source` names it in error messages.
    ///
    /// In four stages: *index* the elements (lines, duplicates, sensors) with roxmltree,
    /// *strip* what wbc ignores and let urdf-rs parse the rest, *convert* links and joints
    /// into wbc's descriptions, *check* the tree (one root, no cycle, sensors attached).
    pub fn from_str_with(
        text: &str,
        source: impl AsRef<Path>,
        options: UrdfOptions,
    ) -> Result<Self, ModelError> {
        let source = source.as_ref().to_path_buf();
        let at = |line: Option<u32>| SourceLocation {
            source: source.clone(),
            line,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| ModelError::Xml {
            at: at(Some(xml_error_line(text, &e))),
            message: e.to_string(),
        })?;
        let index = index_elements(&doc, &at)?;
        let robot = urdf_rs::read_from_string(&strip_ignored(text, &doc)).map_err(|e| ModelError::Urdf {
            at: at(None),
            message: e.to_string(),
        })?;
        let (links, link_index, warnings) = convert_links(&robot, &index.links, &at, options)?;
        let (joints, parent_joint, children) = convert_joints(&robot, &index.joints, &link_index, &at)?;
        let tree = UrdfTree {
            root: 0,
            source: source.clone(),
            robot_name: robot.name,
            links,
            joints,
            sensors: index.sensors,
            children,
            parent_joint,
            warnings,
        };
        tree.checked(&link_index, &at)
    }

    /// The check stage: the tree has links, exactly one root from which every link is
    /// reached, and every sensor's parent exists. Sets the root.
    fn checked(mut self, link_index: &HashMap<String, usize>, at: Locate) -> Result<Self, ModelError> {
        let links = &self.links;
        if links.is_empty() {
            return Err(ModelError::Urdf {
                at: at(None),
                message: "the model has no <link>".into(),
            });
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| self.parent_joint[l].is_none())
            .collect();
        let root = match roots.as_slice() {
            [] => {
                return Err(ModelError::Cycle {
                    at: at(links.first().and_then(|l| l.line)),
                    link: links.first().map_or(String::new(), |l| l.name.clone()),
                })
            }
            [r] => *r,
            many => {
                return Err(ModelError::SeveralRoots {
                    at: at(None),
                    roots: many
                        .iter()
                        .map(|&r| format!("`{}`", links[r].name))
                        .collect::<Vec<_>>()
                        .join(", "),
                })
            }
        };

        // Every link must be reached from the root; a link that is not sits on a cycle
        // (each link has at most one parent, so an unreachable one loops back on itself).
        let mut reached = vec![false; links.len()];
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            reached[l] = true;
            stack.extend(self.children[l].iter().map(|&j| self.joints[j].child));
        }
        if let Some(l) = (0..links.len()).find(|&l| !reached[l]) {
            return Err(ModelError::Cycle {
                at: at(links[l].line),
                link: links[l].name.clone(),
            });
        }

        for s in &self.sensors {
            let known = if s.parent_is_joint {
                self.joints.iter().any(|j| j.name == s.parent)
            } else {
                link_index.contains_key(&s.parent)
            };
            if !known {
                return Err(ModelError::Urdf {
                    at: at(None),
                    message: format!(
                        "sensor `{}` is attached to `{}`, which the model does not have",
                        s.name, s.parent
                    ),
                });
            }
        }
        self.root = root;
        Ok(self)
    }

    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Inertia of everything on the child side of the fixed joint `joint`, in that joint's
    /// child-link frame: what a force/torque sensor mounted on the joint carries. Errors if
    /// `joint` is not a fixed joint or a moving joint lies below it (the carried inertia
    /// would then depend on the configuration).
    pub fn rigid_inertia_below(&self, joint: &str) -> Result<Inertia, ModelError> {
        let j = self
            .joint_index(joint)
            .ok_or_else(|| ModelError::UnknownJoint(joint.to_string()))?;
        if !self.joints[j].kind.is_fixed() {
            return Err(ModelError::Invalid(format!("`{joint}` is not a fixed joint")));
        }
        let mut total = Inertia::ZERO;
        let mut stack = vec![(self.joints[j].child, Placement::IDENTITY)];
        while let Some((link, x)) = stack.pop() {
            total.add_assign(&x.act_inertia(&self.links[link].inertia));
            for &k in &self.children[link] {
                let jd = &self.joints[k];
                if !jd.kind.is_fixed() {
                    return Err(ModelError::Invalid(format!(
                        "joint `{}` moves below `{joint}`: the inertia it carries is not rigid",
                        jd.name
                    )));
                }
                stack.push((jd.child, x.compose(&jd.origin)));
            }
        }
        Ok(total)
    }

    pub(crate) fn location(&self, line: Option<u32>) -> SourceLocation {
        SourceLocation {
            source: self.source.clone(),
            line,
        }
    }
}

/// The index stage: the root element is `<robot>`; every link and joint element by name
/// (defined once), with its line and the children urdf-rs would default; the top-level
/// sensors, parsed.
fn index_elements(doc: &roxmltree::Document, at: Locate) -> Result<ElementIndex, ModelError> {
    let robot_el = doc.root_element();
    if robot_el.tag_name().name() != "robot" {
        return Err(ModelError::Urdf {
            at: at(Some(doc.text_pos_at(robot_el.range().start).row)),
            message: format!(
                "the root element is <{}>, not <robot>",
                robot_el.tag_name().name()
            ),
        });
    }
    let mut index = ElementIndex {
        links: HashMap::new(),
        joints: HashMap::new(),
        sensors: Vec::new(),
    };
    for el in robot_el.children().filter(|n| n.is_element()) {
        let line = doc.text_pos_at(el.range().start).row;
        let name = el.attribute("name").unwrap_or("").to_string();
        let has = |tag: &str| el.children().any(|c| c.has_tag_name(tag));
        match el.tag_name().name() {
            "link" => {
                let has_mass = el
                    .children()
                    .find(|c| c.has_tag_name("inertial"))
                    .is_some_and(|i| i.children().any(|c| c.has_tag_name("mass")));
                if index.links.contains_key(&name) {
                    return Err(ModelError::Urdf {
                        at: at(Some(line)),
                        message: format!("link `{name}` is defined twice"),
                    });
                }
                index.links.insert(
                    name,
                    ElementInfo {
                        line,
                        has_inertial: has("inertial"),
                        has_limit: false,
                        has_mass,
                    },
                );
            }
            "joint" => {
                if index.joints.contains_key(&name) {
                    return Err(ModelError::Urdf {
                        at: at(Some(line)),
                        message: format!("joint `{name}` is defined twice"),
                    });
                }
                index.joints.insert(
                    name,
                    ElementInfo {
                        line,
                        has_inertial: false,
                        has_limit: has("limit"),
                        has_mass: false,
                    },
                );
            }
            "sensor" => index.sensors.push(parse_sensor(&el, line, at)?),
            _ => {}
        }
    }
    Ok(index)
}

/// The strip stage: the text without the elements wbc ignores, for urdf-rs (some official
/// iCub models have `<texture/>` without a filename in their visuals, which urdf-rs
/// rejects).
fn strip_ignored(text: &str, doc: &roxmltree::Document) -> String {
    let robot_el = doc.root_element();
    let mut cut: Vec<std::ops::Range<usize>> = doc
        .descendants()
        .filter(|n| {
            n.has_tag_name("visual")
                || (n.parent() == Some(robot_el)
                    && (n.has_tag_name("gazebo")
                        || n.has_tag_name("transmission")
                        || n.has_tag_name("sensor")))
        })
        .map(|n| n.range())
        .collect();
    cut.sort_by_key(|r| r.start);
    let mut stripped = String::with_capacity(text.len());
    let mut pos = 0;
    for r in cut {
        if r.start >= pos {
            stripped.push_str(&text[pos..r.start]);
            pos = r.end;
        }
    }
    stripped.push_str(&text[pos..]);
    stripped
}

/// The convert stage for links: inertias (checked; non-physical ones refused, or warned
/// about when `options` allow them) and collision boxes.
fn convert_links(
    robot: &urdf_rs::Robot,
    link_info: &HashMap<String, ElementInfo>,
    at: Locate,
    options: UrdfOptions,
) -> Result<Links, ModelError> {
    let mut links = Vec::with_capacity(robot.links.len());
    let mut warnings = Vec::new();
    let mut link_index: HashMap<String, usize> = HashMap::new();
    for l in &robot.links {
        let info = link_info.get(&l.name);
        let line = info.map(|i| i.line);
        let bad = |message: String| ModelError::BadInertia {
            at: at(line),
            link: l.name.clone(),
            message,
        };
        let inertia = if info.is_some_and(|i| i.has_inertial) {
            if !info.is_some_and(|i| i.has_mass) {
                return Err(bad("<inertial> without <mass>".into()));
            }
            let (inertia, warning) = link_inertia(&l.inertial).map_err(bad)?;
            if let Some(w) = warning {
                if !options.allow_nonphysical_inertia {
                    return Err(bad(format!(
                        "{w}; fix the model, or load it allowing non-physical inertias \
                         (`allow_nonphysical_inertia = true`)"
                    )));
                }
                warnings.push(format!("{}: link `{}`: {w}", at(line), l.name));
            }
            inertia
        } else {
            Inertia::ZERO
        };
        let boxes = l
            .collision
            .iter()
            .filter_map(|c| match &c.geometry {
                urdf_rs::Geometry::Box { size } => Some((pose(&c.origin), size.0)),
                _ => None,
            })
            .collect();
        link_index.insert(l.name.clone(), links.len());
        links.push(LinkDesc {
            name: l.name.clone(),
            inertia,
            line,
            boxes,
        });
    }
    Ok((links, link_index, warnings))
}

/// The convert stage for joints: parent and child links found, origin, kind and axis,
/// limits, dynamics; a link with two parent joints is refused here.
fn convert_joints(
    robot: &urdf_rs::Robot,
    joint_info: &HashMap<String, ElementInfo>,
    link_index: &HashMap<String, usize>,
    at: Locate,
) -> Result<Joints, ModelError> {
    let nlinks = link_index.len();
    let mut joints: Vec<JointDesc> = Vec::with_capacity(robot.joints.len());
    let mut parent_joint: Vec<Option<usize>> = vec![None; nlinks];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); nlinks];
    for j in &robot.joints {
        let info = joint_info.get(&j.name);
        let line = info.map(|i| i.line);
        let find = |role: &'static str, name: &str| {
            link_index
                .get(name)
                .copied()
                .ok_or_else(|| ModelError::MissingLink {
                    at: at(line),
                    joint: j.name.clone(),
                    role,
                    link: name.to_string(),
                })
        };
        if !finite_pose(&j.origin) {
            return Err(ModelError::BadJoint {
                at: at(line),
                joint: j.name.clone(),
                message: "non-finite <origin>".into(),
            });
        }
        let parent = find("parent", &j.parent.link)?;
        let child = find("child", &j.child.link)?;
        if parent == child {
            return Err(ModelError::Cycle {
                at: at(line),
                link: j.child.link.clone(),
            });
        }
        let kind = joint_kind(j, &|| at(line))?;
        let limits = joint_limits(j, kind, info.is_some_and(|i| i.has_limit), &|| at(line))?;
        let idx = joints.len();
        if let Some(first) = parent_joint[child] {
            return Err(ModelError::TwoParents {
                at: at(line),
                link: j.child.link.clone(),
                first: joints[first].name.clone(),
                second: j.name.clone(),
            });
        }
        parent_joint[child] = Some(idx);
        children[parent].push(idx);
        let (damping, friction) = j
            .dynamics
            .as_ref()
            .map_or((0.0, 0.0), |d| (d.damping, d.friction));
        joints.push(JointDesc {
            name: j.name.clone(),
            kind,
            parent,
            child,
            origin: pose(&j.origin),
            limits,
            damping,
            friction,
            line,
        });
    }
    Ok((joints, parent_joint, children))
}

/// The kind of joint `j`, with its axis normalised; `here` locates `j`.
fn joint_kind(j: &urdf_rs::Joint, here: &dyn Fn() -> SourceLocation) -> Result<JointKind, ModelError> {
    let axis = || -> Result<Vec3, ModelError> {
        let a = Vec3::from(j.axis.xyz.0);
        let n = a.norm();
        if !n.is_finite() || n < 1e-9 {
            return Err(ModelError::BadAxis {
                at: here(),
                joint: j.name.clone(),
                axis: j.axis.xyz.0,
            });
        }
        Ok(a / n)
    };
    Ok(match j.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
            JointKind::Revolute { axis: axis()? }
        }
        urdf_rs::JointType::Prismatic => JointKind::Prismatic { axis: axis()? },
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(ModelError::UnsupportedJoint {
                at: here(),
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            })
        }
    })
}

/// The limits of joint `j` of kind `kind`: revolute and prismatic joints need a `<limit>`
/// (`has_limit`), checked; the others are unbounded in position. Velocity and effort are
/// infinite without a `<limit>`.
fn joint_limits(
    j: &urdf_rs::Joint,
    kind: JointKind,
    has_limit: bool,
    here: &dyn Fn() -> SourceLocation,
) -> Result<JointLimits, ModelError> {
    let bounded = matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
    );
    if bounded && !has_limit {
        return Err(ModelError::BadJoint {
            at: here(),
            joint: j.name.clone(),
            message: format!("a {} joint needs a <limit> element", kind.name()),
        });
    }
    let l = &j.limit;
    if !bounded {
        return Ok(JointLimits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: if has_limit { l.velocity } else { f64::INFINITY },
            effort: if has_limit { l.effort } else { f64::INFINITY },
        });
    }
    if l.lower.is_nan() || l.upper.is_nan() || l.lower > l.upper || l.effort < 0.0 || l.velocity < 0.0 {
        return Err(ModelError::BadJoint {
            at: here(),
            joint: j.name.clone(),
            message: format!(
                "bad <limit>: lower {} upper {} effort {} velocity {}",
                l.lower, l.upper, l.effort, l.velocity
            ),
        });
    }
    Ok(JointLimits {
        lower: l.lower,
        upper: l.upper,
        velocity: l.velocity,
        effort: l.effort,
    })
}

/// The line of an XML error. roxmltree reports errors found at the end of the text (a
/// truncated file: the root element never closed, the stream ended inside a tag) at 1:1;
/// they are at the last line.
fn xml_error_line(text: &str, e: &roxmltree::Error) -> u32 {
    use roxmltree::Error as E;
    match e {
        E::UnclosedRootNode | E::UnexpectedEndOfStream => {
            let lines = text.lines().count().max(1);
            u32::try_from(lines).unwrap_or(u32::MAX)
        }
        _ => e.pos().row,
    }
}

fn pose(p: &urdf_rs::Pose) -> Placement {
    Placement::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn finite_pose(p: &urdf_rs::Pose) -> bool {
    p.xyz.0.iter().chain(p.rpy.0.iter()).all(|x| x.is_finite())
}

fn link_inertia(i: &urdf_rs::Inertial) -> Result<(Inertia, Option<String>), String> {
    let m = i.mass.value;
    let t = &i.inertia;
    let vals = [m, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if vals.iter().any(|v| !v.is_finite()) || !finite_pose(&i.origin) {
        return Err("non-finite mass, inertia or <origin>".into());
    }
    if m < 0.0 {
        return Err(format!("negative mass {m}"));
    }
    let rot = Mat3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    // Zero mass with a rotational inertia is kept as it is (the limit of a dumbbell):
    // official iCub models have such links (iCubGenova03's torso_1) and Pinocchio keeps them.
    // A physical inertia is positive semi-definite and its principal moments satisfy the
    // triangle inequality. A point mass (all moments zero) is accepted: official iCub
    // models have one (iCubGenova03's head). Negative moments, beyond rounding, are not.
    let eig = rot.symmetric_eigen().eigenvalues;
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    let tol = 1e-12 + 1e-9 * (a.abs() + b.abs() + c.abs());
    if eig.min() < -tol {
        return Err(format!(
            "rotational inertia is not positive semi-definite (principal moments {a:.3e}, {b:.3e}, {c:.3e})"
        ));
    }
    // Official models violate the triangle inequality (iCubNancy01's ankles) and Pinocchio
    // loads them: the caller decides ([`UrdfOptions::allow_nonphysical_inertia`]).
    let warning = (a + b < c - tol || a + c < b - tol || b + c < a - tol).then(|| {
        format!("principal moments {a:.3e}, {b:.3e}, {c:.3e} violate the triangle inequality (not a physical body)")
    });
    let frame = pose(&i.origin);
    let com = frame.translation;
    let at_com = frame.rotation * rot * frame.rotation.transpose();
    Ok((Inertia::from_com(m, com, at_com), warning))
}

fn parse_sensor(el: &roxmltree::Node, line: u32, at: Locate) -> Result<SensorDesc, ModelError> {
    let name = el.attribute("name").unwrap_or("").to_string();
    let kind = match el.attribute("type").unwrap_or("") {
        "force_torque" => SensorKind::ForceTorque,
        "accelerometer" => SensorKind::Accelerometer,
        "gyroscope" => SensorKind::Gyroscope,
        "imu" => SensorKind::Imu,
        other => SensorKind::Other(other.to_string()),
    };
    let parent_el = el
        .children()
        .find(|c| c.has_tag_name("parent"))
        .ok_or_else(|| ModelError::Urdf {
            at: at(Some(line)),
            message: format!("sensor `{name}` has no <parent>"),
        })?;
    let (parent, parent_is_joint) = match (parent_el.attribute("joint"), parent_el.attribute("link")) {
        (Some(j), _) => (j.to_string(), true),
        (None, Some(l)) => (l.to_string(), false),
        _ => {
            return Err(ModelError::Urdf {
                at: at(Some(line)),
                message: format!("sensor `{name}`: <parent> names neither a joint nor a link"),
            })
        }
    };
    let frame_text = el
        .children()
        .find(|c| c.has_tag_name("force_torque"))
        .and_then(|ft| ft.children().find(|c| c.has_tag_name("frame")))
        .and_then(|f| f.text())
        .map(str::trim);
    let measurement_frame = match frame_text {
        None | Some("sensor") => MeasurementFrame::Sensor,
        Some("child") => MeasurementFrame::Child,
        Some("parent") => MeasurementFrame::Parent,
        Some(other) => {
            return Err(ModelError::Urdf {
                at: at(Some(line)),
                message: format!("sensor `{name}`: <frame>{other}</frame> is not sensor, child or parent"),
            })
        }
    };
    let mut origin = Placement::IDENTITY;
    if let Some(o) = el.children().find(|c| c.has_tag_name("origin")) {
        let read = |attr: &str| -> Result<[f64; 3], ModelError> {
            let Some(s) = o.attribute(attr) else {
                return Ok([0.0; 3]);
            };
            let v: Vec<f64> = s
                .split_whitespace()
                .filter_map(|t| t.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .collect();
            <[f64; 3]>::try_from(v).map_err(|_| ModelError::Urdf {
                at: at(Some(line)),
                message: format!("sensor `{name}`: bad <origin {attr}=\"{s}\">"),
            })
        };
        origin = Placement::from_xyz_rpy(read("xyz")?, read("rpy")?);
    }
    Ok(SensorDesc {
        name,
        kind,
        parent,
        parent_is_joint,
        origin,
        measurement_frame,
    })
}
