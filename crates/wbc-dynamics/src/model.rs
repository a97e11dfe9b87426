//! The constant description of a floating-base robot: bodies, joints, frames.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use crate::error::ModelError;
use crate::spatial::{Inertia, Placement, Vec3};
use crate::urdf::{JointKind, JointLimits, MeasurementFrame, SensorKind, UrdfTree};

/// Index of a frame in [`Model::frames`].
pub type FrameId = usize;

/// What a frame stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// A URDF link (its own frame, whether it moves on its own or was merged into a body).
    Link,
    /// The child frame of a moving joint (the body frame).
    Joint,
    /// The child frame of a fixed joint, or of a joint the model locked.
    FixedJoint,
    /// A `<sensor>` element's frame.
    Sensor,
}

/// A named frame rigidly attached to a body.
#[derive(Debug, Clone)]
pub struct Frame {
    pub name: String,
    pub kind: FrameKind,
    /// Body the frame moves with (0 is the floating base).
    pub body: usize,
    /// Placement of the frame in the body frame.
    pub placement: Placement,
}

/// A sensor declared in the URDF.
#[derive(Debug, Clone)]
pub struct Sensor {
    pub name: String,
    pub kind: SensorKind,
    pub frame: FrameId,
}

/// A floating-base rigid-body model, immutable once built.
///
/// Body 0 is the floating base (the URDF root link with everything welded to it);
/// body `i ≥ 1` is moved by joint `i − 1`. A body's parent always has a smaller index.
/// Joint order: depth-first from the root link, sibling joints in byte order of their
/// names, as urdfdom (and therefore Pinocchio) orders them.
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) name: String,
    pub(crate) tree: Arc<UrdfTree>,
    pub(crate) parents: Vec<usize>,
    pub(crate) joint_placements: Vec<Placement>,
    pub(crate) joint_kinds: Vec<JointKind>,
    pub(crate) inertias: Vec<Inertia>,
    pub(crate) joint_names: Vec<String>,
    pub(crate) limits: Vec<JointLimits>,
    pub(crate) damping: Vec<f64>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) frame_index: HashMap<String, FrameId>,
    pub(crate) sensors: Vec<Sensor>,
    pub(crate) locked: Vec<(String, f64)>,
    pub(crate) total_mass: f64,
    pub(crate) gravity: Vec3,
    /// For every body, the index of its last descendant (bodies form contiguous subtrees).
    pub(crate) subtree_end: Vec<usize>,
}

/// Standard gravity in world axes, z up.
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

impl Model {
    /// Loads a URDF file with every joint free.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let tree = UrdfTree::from_file(path)?;
        Self::build(Arc::new(tree), &HashMap::new())
    }

    /// Builds the model of URDF text; `source` names it in error messages.
    pub fn from_urdf_str(text: &str, source: impl AsRef<Path>) -> Result<Self, ModelError> {
        let tree = UrdfTree::from_str(text, source)?;
        Self::build(Arc::new(tree), &HashMap::new())
    }

    /// The model with only `keep` free; every other joint is locked at its position in
    /// `joint_positions` (this model's joint order) and what it carries is merged into its
    /// parent body. Like Pinocchio's `buildReducedModel`.
    pub fn reduced<S: AsRef<str>>(&self, keep: &[S], joint_positions: &[f64]) -> Result<Self, ModelError> {
        if joint_positions.len() != self.njoints() {
            return Err(ModelError::Invalid(format!(
                "reduced(): {} joint positions given, the model has {} joints",
                joint_positions.len(),
                self.njoints()
            )));
        }
        for k in keep {
            if self.joint_index(k.as_ref()).is_none() {
                return Err(ModelError::UnknownJoint(k.as_ref().to_string()));
            }
        }
        let mut locked: HashMap<usize, f64> = HashMap::new();
        for (name, q) in &self.locked {
            locked.insert(
                self.tree.joint_index(name).expect("locked joint is in the tree"),
                *q,
            );
        }
        for (i, name) in self.joint_names.iter().enumerate() {
            if !keep.iter().any(|k| k.as_ref() == name) {
                let q = joint_positions[i];
                if !q.is_finite() {
                    return Err(ModelError::Invalid(format!(
                        "reduced(): position of `{name}` is {q}"
                    )));
                }
                locked.insert(
                    self.tree.joint_index(name).expect("model joint is in the tree"),
                    q,
                );
            }
        }
        Self::build(self.tree.clone(), &locked)
    }

    fn build(tree: Arc<UrdfTree>, locked: &HashMap<usize, f64>) -> Result<Self, ModelError> {
        let mut m = Model {
            name: tree.robot_name.clone(),
            tree: tree.clone(),
            parents: vec![usize::MAX],
            joint_placements: vec![Placement::IDENTITY],
            joint_kinds: vec![JointKind::Fixed],
            inertias: vec![Inertia::ZERO],
            joint_names: Vec::new(),
            limits: Vec::new(),
            damping: Vec::new(),
            frames: Vec::new(),
            frame_index: HashMap::new(),
            sensors: Vec::new(),
            locked: Vec::new(),
            total_mass: 0.0,
            gravity: Vec3::from(GRAVITY),
            subtree_end: Vec::new(),
        };
        // Depth-first walk with an explicit stack, so that a deep URDF cannot overflow the
        // call stack. Bodies are numbered in visiting order, which makes parents precede
        // children and every subtree a contiguous index range.
        enum Visit {
            Link {
                link: usize,
                body: usize,
                x_body_link: Placement,
            },
            MovingJoint {
                joint: usize,
                parent_body: usize,
                x_parent_origin: Placement,
            },
        }
        let mut stack = vec![Visit::Link {
            link: tree.root,
            body: 0,
            x_body_link: Placement::IDENTITY,
        }];
        while let Some(visit) = stack.pop() {
            match visit {
                Visit::Link {
                    link,
                    body,
                    x_body_link,
                } => {
                    let l = &tree.links[link];
                    m.inertias[body].add_assign(&x_body_link.act_inertia(&l.inertia));
                    m.frames.push(Frame {
                        name: l.name.clone(),
                        kind: FrameKind::Link,
                        body,
                        placement: x_body_link,
                    });
                    let mut kids: Vec<usize> = tree.children[link].clone();
                    kids.sort_by(|a, b| tree.joints[*a].name.cmp(&tree.joints[*b].name));
                    for &j in kids.iter().rev() {
                        let jd = &tree.joints[j];
                        let x_body_origin = x_body_link.compose(&jd.origin);
                        let lock = locked.get(&j).copied();
                        if jd.kind.is_fixed() || lock.is_some() {
                            let x_body_child = x_body_origin.compose(&jd.kind.motion(lock.unwrap_or(0.0)));
                            stack.push(Visit::Link {
                                link: jd.child,
                                body,
                                x_body_link: x_body_child,
                            });
                        } else {
                            stack.push(Visit::MovingJoint {
                                joint: j,
                                parent_body: body,
                                x_parent_origin: x_body_origin,
                            });
                        }
                    }
                    // The frame of a fixed or locked joint is its child link's frame.
                    if let Some(j) = tree.parent_joint[link] {
                        let jd = &tree.joints[j];
                        if let Some(q) = locked.get(&j) {
                            m.locked.push((jd.name.clone(), *q));
                        }
                        if jd.kind.is_fixed() || locked.contains_key(&j) {
                            m.frames.push(Frame {
                                name: jd.name.clone(),
                                kind: FrameKind::FixedJoint,
                                body,
                                placement: x_body_link,
                            });
                        }
                    }
                }
                Visit::MovingJoint {
                    joint,
                    parent_body,
                    x_parent_origin,
                } => {
                    let jd = &tree.joints[joint];
                    let nb = m.parents.len();
                    m.parents.push(parent_body);
                    m.joint_placements.push(x_parent_origin);
                    m.joint_kinds.push(jd.kind);
                    m.inertias.push(Inertia::ZERO);
                    m.joint_names.push(jd.name.clone());
                    m.limits.push(jd.limits);
                    m.damping.push(jd.damping);
                    m.frames.push(Frame {
                        name: jd.name.clone(),
                        kind: FrameKind::Joint,
                        body: nb,
                        placement: Placement::IDENTITY,
                    });
                    stack.push(Visit::Link {
                        link: jd.child,
                        body: nb,
                        x_body_link: Placement::IDENTITY,
                    });
                }
            }
        }

        // Sensors become frames of their own.
        for s in &tree.sensors {
            let parent_frame = m
                .frames
                .iter()
                .position(|f| {
                    f.name == s.parent
                        && if s.parent_is_joint {
                            f.kind != FrameKind::Link
                        } else {
                            f.kind == FrameKind::Link
                        }
                })
                .ok_or_else(|| ModelError::UnknownFrame(s.parent.clone()))?;
            let pf = m.frames[parent_frame].clone();
            // iDynTree's <frame>child</frame> / <frame>parent</frame>: the measurement is
            // expressed in that link's frame and <origin> does not apply.
            let placement = match (s.measurement_frame, s.parent_is_joint) {
                (MeasurementFrame::Child, true) => pf.placement,
                (MeasurementFrame::Parent, true) => {
                    let j = &tree.joints[tree.joint_index(&s.parent).expect("sensor joint in tree")];
                    let parent_link = &tree.links[j.parent].name;
                    m.frames
                        .iter()
                        .find(|f| f.kind == FrameKind::Link && &f.name == parent_link)
                        .map_or(pf.placement, |f| f.placement)
                }
                _ => pf.placement.compose(&s.origin),
            };
            let id = m.frames.len();
            m.frames.push(Frame {
                name: s.name.clone(),
                kind: FrameKind::Sensor,
                body: pf.body,
                placement,
            });
            m.sensors.push(Sensor {
                name: s.name.clone(),
                kind: s.kind.clone(),
                frame: id,
            });
        }
        // Lookup by name prefers links, then joints, then sensors (names may repeat across kinds).
        for pass in [
            FrameKind::Link,
            FrameKind::Joint,
            FrameKind::FixedJoint,
            FrameKind::Sensor,
        ] {
            for (i, f) in m.frames.iter().enumerate() {
                if f.kind == pass {
                    m.frame_index.entry(f.name.clone()).or_insert(i);
                }
            }
        }

        let nb = m.parents.len();
        m.subtree_end = (0..nb).collect();
        for i in (1..nb).rev() {
            let p = m.parents[i];
            m.subtree_end[p] = m.subtree_end[p].max(m.subtree_end[i]);
        }
        m.total_mass = m.inertias.iter().map(|y| y.mass).sum();
        if m.total_mass <= 0.0 {
            return Err(ModelError::BadInertia {
                at: tree.location(tree.links[tree.root].line),
                link: tree.links[tree.root].name.clone(),
                message: "the model has no mass at all".into(),
            });
        }
        // A moving body with no mass in its whole subtree makes the mass matrix singular.
        for i in 1..nb {
            let sub_mass: f64 = (i..=m.subtree_end[i]).map(|k| m.inertias[k].mass).sum();
            if sub_mass <= 0.0 {
                let jd = &tree.joints[tree.joint_index(&m.joint_names[i - 1]).expect("joint in tree")];
                let link = &tree.links[jd.child];
                return Err(ModelError::BadInertia {
                    at: tree.location(link.line),
                    link: link.name.clone(),
                    message: format!(
                        "moves with joint `{}` but neither it nor anything it carries has mass",
                        jd.name
                    ),
                });
            }
        }
        Ok(m)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The parsed URDF the model was built from (collision boxes, source file, …).
    pub fn urdf(&self) -> &UrdfTree {
        &self.tree
    }

    /// Number of actuated (free) joints `n`.
    pub fn njoints(&self) -> usize {
        self.joint_names.len()
    }

    /// Configuration size `7 + n`: base position, base quaternion `(x, y, z, w)`, joints.
    pub fn nq(&self) -> usize {
        7 + self.njoints()
    }

    /// Velocity size `6 + n`: base linear and angular velocity (body frame), joints.
    pub fn nv(&self) -> usize {
        6 + self.njoints()
    }

    /// Number of bodies including the floating base.
    pub fn nbodies(&self) -> usize {
        self.parents.len()
    }

    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }

    pub fn joint_kind(&self, joint: usize) -> JointKind {
        self.joint_kinds[joint + 1]
    }

    pub fn joint_limits(&self, joint: usize) -> &JointLimits {
        &self.limits[joint]
    }

    pub fn joint_damping(&self, joint: usize) -> f64 {
        self.damping[joint]
    }

    /// Joints locked by [`Model::reduced`], with the positions they are locked at.
    pub fn locked_joints(&self) -> &[(String, f64)] {
        &self.locked
    }

    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    pub fn frame(&self, id: FrameId) -> &Frame {
        &self.frames[id]
    }

    pub fn frame_id(&self, name: &str) -> Result<FrameId, ModelError> {
        self.frame_index
            .get(name)
            .copied()
            .ok_or_else(|| ModelError::UnknownFrame(name.to_string()))
    }

    pub fn sensors(&self) -> &[Sensor] {
        &self.sensors
    }

    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    /// Parent body of body `i` (`usize::MAX` for the base).
    pub fn parent(&self, body: usize) -> usize {
        self.parents[body]
    }

    /// Spatial inertia of body `i` in its own frame.
    pub fn body_inertia(&self, body: usize) -> &Inertia {
        &self.inertias[body]
    }

    /// Placement of the joint origin of body `i` in its parent body frame.
    pub fn joint_placement(&self, body: usize) -> &Placement {
        &self.joint_placements[body]
    }

    /// Whether `ancestor` is `body` or one of its ancestors.
    pub fn supports(&self, ancestor: usize, body: usize) -> bool {
        ancestor <= body && body <= self.subtree_end[ancestor]
    }

    /// Base at the origin, identity orientation, every joint at 0 (clamped into its limits).
    pub fn neutral(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.nq()];
        q[6] = 1.0;
        for (i, l) in self.limits.iter().enumerate() {
            q[7 + i] = 0.0f64.clamp(l.lower, l.upper);
        }
        q
    }
}
