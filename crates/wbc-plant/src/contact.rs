//! Foot geometry and the state of the soft contact points.
//!
//! Each sole is the rectangle of its foot's collision box, projected onto the sole plane
//! (the `l_sole`/`r_sole` frame, z up, is the contact surface the controllers use), or
//! the rectangle `contact.sole_x`/`sole_y` of the configuration (a model whose feet have
//! mesh collisions). Its four corners are contact points against the floor `z = 0`. The forces are computed by
//! the implicit step in [`crate::plant`]; this module keeps the geometry, the Jacobian
//! columns and, per point, the anchor of the tangential spring.

use nalgebra::DMatrix;
use wbc_dynamics::spatial::{Placement, Vec3};
use wbc_dynamics::{FrameId, FrameKind, Model};

use crate::config::{ContactConfig, KeyError};

/// How a contact point took part in the last step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointStatus {
    /// Above the floor.
    Free,
    /// Below the floor, normal force and sticking tangential spring.
    Stick,
    /// Below the floor, tangential force on the friction cone.
    Slide,
    /// Below the floor but separating: the spring–damper would pull, so no force.
    Released,
}

/// The state of one corner of a sole (its place on the sole is [`Foot::corners`]).
#[derive(Debug, Clone)]
pub struct ContactPoint {
    /// World position at the start of the last step.
    pub position: Vec3,
    /// Floor point the tangential spring is attached to (world x, y); set where the point
    /// touched down, moved when it slides.
    pub anchor: Option<[f64; 2]>,
    pub status: PointStatus,
    /// Force the floor applied during the last step, world axes, N.
    pub force: Vec3,
    /// Point Jacobian restricted to [`Foot::columns`] (3 × columns).
    pub(crate) jac: DMatrix<f64>,
    /// Tangential force held on the cone while sliding.
    pub(crate) slide_force: [f64; 2],
    /// Spring force at the current position (normal, tangential x, y) of the step.
    pub(crate) f0: Vec3,
}

/// A foot: its sole frame and the rectangle's corners.
#[derive(Debug, Clone)]
pub struct Foot {
    pub sole_name: String,
    pub sole_frame: FrameId,
    /// The URDF link that carries the collision box (parent link of the sole frame).
    pub link_name: String,
    /// Its URDF link index.
    pub link: usize,
    pub body: usize,
    /// Rectangle in the sole frame: x from, x to, y from, y to.
    pub rect: [f64; 4],
    /// The rectangle is the configuration's, not the collision box's.
    pub rect_from_config: bool,
    /// Height of the collision box's bottom face above the sole plane (the shipped iCub
    /// model has it 10.5 mm *below* the sole), m; informative only (0 without a box).
    pub box_bottom_offset: f64,
    /// Velocity coordinates the foot's Jacobian can be non-zero in: the base and the
    /// joints from the root to the foot.
    pub columns: Vec<usize>,
    /// The contact points: the rectangle's corners in the sole frame (z = 0).
    pub corners: [Vec3; 4],
}

/// The contact state of one sole, corner by corner ([`Foot::corners`] order).
#[derive(Debug, Clone)]
pub struct SoleContact {
    pub points: [ContactPoint; 4],
}

impl Foot {
    /// Builds foot `foot` (0 left, 1 right) of `contact`: its sole frame, and its
    /// rectangle from `contact.sole_x`/`sole_y` or else its foot's collision box.
    pub fn new(model: &Model, contact: &ContactConfig, foot: usize) -> Result<Self, KeyError> {
        let (sole, key) = if foot == 0 {
            (contact.left_sole.as_str(), "contact.left_sole")
        } else {
            (contact.right_sole.as_str(), "contact.right_sole")
        };
        let rect = contact.sole_rectangle(foot);
        let tree = model.urdf();
        let sole_frame = model
            .frame_id(sole)
            .map_err(|_| KeyError::new(key, format!("the model has no frame `{sole}`")))?;
        if contact.sole_frame_reason.trim().is_empty() {
            wbc_dynamics::check_sole_frame(model, sole_frame).map_err(|e| {
                KeyError::new(
                    key,
                    format!("{e} (contact.sole_frame_reason says why, if it must be so)"),
                )
            })?;
        }
        let sole_link = tree.link_index(sole).ok_or_else(|| {
            KeyError::new(
                key,
                format!("`{sole}` is not a link of the URDF (the sole must be a link frame)"),
            )
        })?;
        let parent_joint = tree.parent_joint[sole_link]
            .ok_or_else(|| KeyError::new(key, format!("`{sole}` is the root link, not a sole")))?;
        let foot_link = tree.joints[parent_joint].parent;
        let link = &tree.links[foot_link];
        let foot_frame = model
            .frames()
            .iter()
            .position(|f| f.name == link.name && f.kind == FrameKind::Link)
            .ok_or_else(|| KeyError::new(key, format!("the model has no link frame `{}`", link.name)))?;
        let body = model.frame(sole_frame).body;
        if model.frame(foot_frame).body != body {
            return Err(KeyError::new(
                key,
                format!(
                    "`{sole}` does not move rigidly with its parent link `{}`",
                    link.name
                ),
            ));
        }
        let rect_from_config = rect.is_some();
        let (rect, bottom) = match rect {
            Some(r) => (r, 0.0),
            None => box_rectangle(model, sole_frame, foot_frame, link, sole, key)?,
        };
        let mut columns: Vec<usize> = (0..6).collect();
        let mut b = body;
        let mut chain = Vec::new();
        while b != 0 {
            chain.push(5 + b);
            b = model.parent(b);
        }
        chain.reverse();
        columns.extend(chain);
        let corners = [
            Vec3::new(rect[0], rect[2], 0.0),
            Vec3::new(rect[1], rect[2], 0.0),
            Vec3::new(rect[1], rect[3], 0.0),
            Vec3::new(rect[0], rect[3], 0.0),
        ];
        Ok(Self {
            sole_name: sole.to_string(),
            sole_frame,
            link_name: link.name.clone(),
            link: foot_link,
            body,
            rect,
            rect_from_config,
            box_bottom_offset: bottom,
            columns,
            corners,
        })
    }
}

impl SoleContact {
    /// Every corner of `foot` above the floor, without anchor.
    pub fn new(foot: &Foot) -> Self {
        let nc = foot.columns.len();
        let point = || ContactPoint {
            position: Vec3::zeros(),
            anchor: None,
            status: PointStatus::Free,
            force: Vec3::zeros(),
            jac: DMatrix::zeros(3, nc),
            slide_force: [0.0; 2],
            f0: Vec3::zeros(),
        };
        Self {
            points: [point(), point(), point(), point()],
        }
    }

    /// Number of points currently pressing on the floor.
    pub fn active_points(&self) -> u32 {
        self.points
            .iter()
            .filter(|p| matches!(p.status, PointStatus::Stick | PointStatus::Slide))
            .count() as u32
    }
}

/// The rectangle of `link`'s one collision box projected onto the plane of `sole` (x
/// from, x to, y from, y to) and the height of the box's bottom face above that plane.
fn box_rectangle(
    model: &Model,
    sole_frame: FrameId,
    foot_frame: usize,
    link: &wbc_dynamics::urdf::LinkDesc,
    sole: &str,
    key: &str,
) -> Result<([f64; 4], f64), KeyError> {
    let (box_placement, size) = match link.boxes.as_slice() {
        [b] => *b,
        [] => {
            return Err(KeyError::new(
                key,
                format!(
                    "link `{}` (parent of `{sole}`) has no collision box to take the sole size from \
                 (give it as contact.sole_x and contact.sole_y)",
                    link.name
                ),
            ))
        }
        _ => {
            return Err(KeyError::new(
                key,
                format!(
                    "link `{}` (parent of `{sole}`) has {} collision boxes; the sole needs exactly one",
                    link.name,
                    link.boxes.len()
                ),
            ))
        }
    };
    // Box vertices → sole frame; the rectangle is their bounding box in the sole plane.
    let x_sole_foot: Placement = model
        .frame(sole_frame)
        .placement
        .inverse()
        .compose(&model.frame(foot_frame).placement);
    let x_sole_box = x_sole_foot.compose(&box_placement);
    let mut rect = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    let mut bottom = f64::INFINITY;
    for sx in [-0.5, 0.5] {
        for sy in [-0.5, 0.5] {
            for sz in [-0.5, 0.5] {
                let p = x_sole_box.transform_point(&Vec3::new(sx * size[0], sy * size[1], sz * size[2]));
                rect[0] = rect[0].min(p.x);
                rect[1] = rect[1].max(p.x);
                rect[2] = rect[2].min(p.y);
                rect[3] = rect[3].max(p.y);
                bottom = bottom.min(p.z);
            }
        }
    }
    if !(rect[1] - rect[0] > 1e-3 && rect[3] - rect[2] > 1e-3) {
        return Err(KeyError::new(
            key,
            format!(
                "the collision box of `{}` projects onto the plane of `{sole}` as a degenerate rectangle",
                link.name
            ),
        ));
    }
    Ok((rect, bottom))
}
