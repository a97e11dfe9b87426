//! Frame Jacobians.

use nalgebra::DMatrix;

use crate::data::Data;
use crate::kinematics::base_motion_columns;
use crate::model::{FrameId, Model};

/// Jacobian of `frame` (6 × nv): rows are the linear velocity of the frame origin and the
/// angular velocity, both in world axes; columns follow the body base convention.
/// Needs [`crate::forward_kinematics`]; `out` must be 6 × nv.
pub fn frame_jacobian(model: &Model, data: &Data, frame: FrameId, out: &mut DMatrix<f64>) {
    assert_eq!(
        out.shape(),
        (6, model.nv()),
        "frame_jacobian needs a 6 × nv output"
    );
    let f = &model.frames[frame];
    let p = data.omi[f.body].transform_point(&f.placement.translation);
    // A memset: nalgebra's `fill` walks an element iterator, two thirds of this
    // function's time on the iCub.
    out.as_mut_slice().fill(0.0);
    let base = base_motion_columns(&data.omi[0]);
    for (k, c) in base.iter().enumerate() {
        write_column(out, k, &c.at_point(&p));
    }
    let mut b = f.body;
    while b != 0 {
        write_column(out, 5 + b, &data.s[b].at_point(&p));
        b = model.parents[b];
    }
}

#[inline]
fn write_column(out: &mut DMatrix<f64>, c: usize, m: &crate::spatial::Motion) {
    let mut col = out.column_mut(c);
    col[0] = m.lin.x;
    col[1] = m.lin.y;
    col[2] = m.lin.z;
    col[3] = m.ang.x;
    col[4] = m.ang.y;
    col[5] = m.ang.z;
}
