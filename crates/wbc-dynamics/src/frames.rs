//! Frame placements, velocities and classical accelerations.
//!
//! Frame twists and accelerations are given in the world-aligned frame at the frame's
//! origin (Pinocchio's `LOCAL_WORLD_ALIGNED`): linear velocity of the origin point, then
//! angular velocity, both in world axes.

use crate::data::Data;
use crate::model::{FrameId, Model};
use crate::spatial::{Motion, Placement};

/// World placement of `frame`; needs [`crate::forward_kinematics`]. Also stored in `data.omf`.
pub fn update_frame_placement(model: &Model, data: &mut Data, frame: FrameId) -> Placement {
    let f = &model.frames[frame];
    let x = data.omi[f.body].compose(&f.placement);
    data.omf[frame] = x;
    x
}

/// World placement of `frame` without storing it.
#[inline]
pub fn frame_placement(model: &Model, data: &Data, frame: FrameId) -> Placement {
    let f = &model.frames[frame];
    data.omi[f.body].compose(&f.placement)
}

/// Twist of `frame` (world-aligned, at its origin); needs [`crate::forward_kinematics_velocity`].
pub fn frame_velocity(model: &Model, data: &Data, frame: FrameId) -> Motion {
    let f = &model.frames[frame];
    let p = data.omi[f.body].transform_point(&f.placement.translation);
    data.ov[f.body].at_point(&p)
}

/// Classical acceleration of `frame` for `ν̇ = 0`: `J̇ ν` of the world-aligned frame
/// Jacobian, i.e. `(p̈, ω̇)` of the origin point. Needs [`crate::forward_kinematics_velocity`].
///
/// This is not the spatial acceleration: the linear part adds `ω × ṗ`, without which a
/// contact constraint built from it drifts.
pub fn frame_classical_acceleration_bias(model: &Model, data: &Data, frame: FrameId) -> Motion {
    let f = &model.frames[frame];
    let p = data.omi[f.body].transform_point(&f.placement.translation);
    let v = data.ov[f.body].at_point(&p);
    let a = data.oa_bias[f.body].at_point(&p);
    Motion::new(a.lin + v.ang.cross(&v.lin), a.ang)
}
