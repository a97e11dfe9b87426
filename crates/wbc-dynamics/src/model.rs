//! The constant description of a floating-base robot: bodies, joints, frames.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use crate::error::ModelError;
use crate::spatial::{mat3_mul, skew, Inertia, Mat3, Placement, Vec3};
use crate::urdf::{JointKind, JointLimits, MeasurementFrame, SensorKind, UrdfOptions, UrdfTree};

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
    /// Per body, the joint's rotation relative to its parent body as `C₀ + sin q C₁ +
    /// (1 − cos q) C₂` (Rodrigues' formula with the joint placement's rotation `R` folded
    /// in: `C₀ = R`, `C₁ = R [a]×`, `C₂ = R [a]×²`); `C₀ = R`, `C₁ = C₂ = 0` for a
    /// prismatic joint. Constant, so the kinematics' tick does 27 multiply-adds for it.
    pub(crate) joint_rotation_terms: Vec<[Mat3; 3]>,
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
    /// For every body, the mass of its subtree (itself and what it carries), kg.
    pub(crate) subtree_mass: Vec<f64>,
}

/// Standard gravity in world axes, z up.
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// One step of the depth-first walk that numbers the bodies (see `Model::add_bodies`).
enum Visit {
    /// A link, welded onto `body` at `x_body_link`.
    Link {
        link: usize,
        body: usize,
        x_body_link: Placement,
    },
    /// A moving joint, the start of a new body whose parent is `parent_body`.
    MovingJoint {
        joint: usize,
        parent_body: usize,
        x_parent_origin: Placement,
    },
}

impl Model {
    /// Loads a URDF file with every joint free (a physical model: [`UrdfOptions`]'s
    /// defaults).
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::from_urdf_file_with(path, UrdfOptions::default())
    }

    /// Loads a URDF file with every joint free, checked as `options` say.
    pub fn from_urdf_file_with(path: impl AsRef<Path>, options: UrdfOptions) -> Result<Self, ModelError> {
        let tree = UrdfTree::from_file_with(path, options)?;
        Self::build(Arc::new(tree), &HashMap::new())
    }

    /// Builds the model of URDF text; `source` names it in error messages.
    pub fn from_urdf_str(text: &str, source: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::from_urdf_str_with(text, source, UrdfOptions::default())
    }

    /// Builds the model of URDF text, checked as `options` say.
    pub fn from_urdf_str_with(
        text: &str,
        source: impl AsRef<Path>,
        options: UrdfOptions,
    ) -> Result<Self, ModelError> {
        let tree = UrdfTree::from_str_with(text, source, options)?;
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
            joint_rotation_terms: vec![[Mat3::identity(), Mat3::zeros(), Mat3::zeros()]],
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
            subtree_mass: Vec::new(),
        };
        m.add_bodies(&tree, locked);
        m.add_sensor_frames(&tree)?;
        m.index_frames();
        m.fill_subtree_ends();
        m.check_masses(&tree)?;
        Ok(m)
    }

    /// Bodies, joints and link/joint frames, from a depth-first walk of the URDF.
    ///
    /// The walk uses an explicit stack, so that a deep URDF cannot overflow the call
    /// stack. Bodies are numbered in visiting order, which makes parents precede children
    /// and every subtree a contiguous index range.
    fn add_bodies(&mut self, tree: &UrdfTree, locked: &HashMap<usize, f64>) {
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
                } => self.visit_link(tree, locked, link, body, x_body_link, &mut stack),
                Visit::MovingJoint {
                    joint,
                    parent_body,
                    x_parent_origin,
                } => self.visit_moving_joint(tree, joint, parent_body, x_parent_origin, &mut stack),
            }
        }
    }

    /// A link welds onto `body`: its inertia and frame join the body, its child joints are
    /// queued (fixed and locked ones carry their child link onto the same body, moving ones
    /// start a new body), and the frame of the fixed or locked joint above it is recorded.
    ///
    /// Children are pushed in reverse byte order of their names so that they pop in byte
    /// order, as urdfdom orders sibling joints.
    fn visit_link(
        &mut self,
        tree: &UrdfTree,
        locked: &HashMap<usize, f64>,
        link: usize,
        body: usize,
        x_body_link: Placement,
        stack: &mut Vec<Visit>,
    ) {
        let l = &tree.links[link];
        self.inertias[body].add_assign(&x_body_link.act_inertia(&l.inertia));
        self.frames.push(Frame {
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
                self.locked.push((jd.name.clone(), *q));
            }
            if jd.kind.is_fixed() || locked.contains_key(&j) {
                self.frames.push(Frame {
                    name: jd.name.clone(),
                    kind: FrameKind::FixedJoint,
                    body,
                    placement: x_body_link,
                });
            }
        }
    }

    /// A moving joint starts a new body, child of `parent_body`, placed at the joint's
    /// origin; its child link is queued as that body's own frame.
    fn visit_moving_joint(
        &mut self,
        tree: &UrdfTree,
        joint: usize,
        parent_body: usize,
        x_parent_origin: Placement,
        stack: &mut Vec<Visit>,
    ) {
        let jd = &tree.joints[joint];
        let nb = self.parents.len();
        self.parents.push(parent_body);
        self.joint_placements.push(x_parent_origin);
        self.joint_kinds.push(jd.kind);
        let r = x_parent_origin.rotation;
        self.joint_rotation_terms.push(match jd.kind {
            JointKind::Revolute { axis } => {
                let k = skew(&axis);
                let rk = mat3_mul(&r, &k);
                [r, rk, mat3_mul(&rk, &k)]
            }
            _ => [r, Mat3::zeros(), Mat3::zeros()],
        });
        self.inertias.push(Inertia::ZERO);
        self.joint_names.push(jd.name.clone());
        self.limits.push(jd.limits);
        self.damping.push(jd.damping);
        self.frames.push(Frame {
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

    /// Sensors become frames of their own, on the body of the link or joint they are
    /// declared on.
    fn add_sensor_frames(&mut self, tree: &UrdfTree) -> Result<(), ModelError> {
        for s in &tree.sensors {
            let parent_frame = self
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
            let pf = self.frames[parent_frame].clone();
            // iDynTree's <frame>child</frame> / <frame>parent</frame>: the measurement is
            // expressed in that link's frame and <origin> does not apply.
            let placement = match (s.measurement_frame, s.parent_is_joint) {
                (MeasurementFrame::Child, true) => pf.placement,
                (MeasurementFrame::Parent, true) => {
                    let j = &tree.joints[tree.joint_index(&s.parent).expect("sensor joint in tree")];
                    let parent_link = &tree.links[j.parent].name;
                    self.frames
                        .iter()
                        .find(|f| f.kind == FrameKind::Link && &f.name == parent_link)
                        .map_or(pf.placement, |f| f.placement)
                }
                _ => pf.placement.compose(&s.origin),
            };
            let id = self.frames.len();
            self.frames.push(Frame {
                name: s.name.clone(),
                kind: FrameKind::Sensor,
                body: pf.body,
                placement,
            });
            self.sensors.push(Sensor {
                name: s.name.clone(),
                kind: s.kind.clone(),
                frame: id,
            });
        }
        Ok(())
    }

    /// The name → frame lookup. It prefers links, then joints, then sensors (names may
    /// repeat across kinds), so each kind is indexed in its own pass.
    fn index_frames(&mut self) {
        for pass in [
            FrameKind::Link,
            FrameKind::Joint,
            FrameKind::FixedJoint,
            FrameKind::Sensor,
        ] {
            for (i, f) in self.frames.iter().enumerate() {
                if f.kind == pass {
                    self.frame_index.entry(f.name.clone()).or_insert(i);
                }
            }
        }
    }

    /// The last descendant of every body. Children have larger indices than their
    /// parents, so one backward sweep carries each subtree's end up to its root.
    fn fill_subtree_ends(&mut self) {
        let nb = self.parents.len();
        self.subtree_end = (0..nb).collect();
        for i in (1..nb).rev() {
            let p = self.parents[i];
            self.subtree_end[p] = self.subtree_end[p].max(self.subtree_end[i]);
        }
    }

    /// The total mass, and the refusal of models whose mass matrix would be singular:
    /// no mass at all, or a moving body with no mass in its whole subtree.
    fn check_masses(&mut self, tree: &UrdfTree) -> Result<(), ModelError> {
        let nb = self.parents.len();
        self.total_mass = self.inertias.iter().map(|y| y.mass).sum();
        if self.total_mass <= 0.0 {
            return Err(ModelError::BadInertia {
                at: tree.location(tree.links[tree.root].line),
                link: tree.links[tree.root].name.clone(),
                message: "the model has no mass at all".into(),
            });
        }
        self.subtree_mass = (0..nb)
            .map(|i| (i..=self.subtree_end[i]).map(|k| self.inertias[k].mass).sum())
            .collect();
        for i in 1..nb {
            if self.subtree_mass[i] <= 0.0 {
                let jd = &tree.joints[tree.joint_index(&self.joint_names[i - 1]).expect("joint in tree")];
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
        Ok(())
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
