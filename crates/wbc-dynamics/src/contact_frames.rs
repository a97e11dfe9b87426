//! Which frames can be a sole: the check a configuration's `left_sole`/`right_sole` go
//! through, so that a typo naming a hand (`l_hand`) is refused when the file is read, not
//! met as a robot standing on its wrist.

use crate::{forward_kinematics, frame_placement, Data, FrameId, Model};

/// How far above the lowest frame of the robot standing straight (every joint at 0) a
/// sole may lie, m: a foot's frames are all within a few centimetres of the ground, a
/// hand of a standing humanoid is at its hips.
pub const SOLE_HEIGHT_TOLERANCE: f64 = 0.05;

/// `frame` can be a sole: it moves with the last link of a limb (no joint of the model
/// moves below it) and, with every joint at 0 (the URDF's straight posture), it is within
/// [`SOLE_HEIGHT_TOLERANCE`] of the robot's lowest frame. The error says which rule fails
/// and by how much.
pub fn check_sole_frame(model: &Model, frame: FrameId) -> Result<(), String> {
    check_against(model, &Straight::new(model), frame)
}

/// The robot with every joint at 0, and the height of its lowest frame: computed once for
/// both soles.
struct Straight {
    data: Data,
    lowest: f64,
}

impl Straight {
    fn new(model: &Model) -> Self {
        let mut data = Data::new(model);
        forward_kinematics(model, &mut data, &model.neutral());
        let lowest = (0..model.frames().len())
            .map(|id| frame_placement(model, &data, id).translation.z)
            .fold(f64::INFINITY, f64::min);
        Self { data, lowest }
    }
}

fn check_against(model: &Model, straight: &Straight, frame: FrameId) -> Result<(), String> {
    let f = model.frame(frame);
    let body = f.body;
    if body == 0 {
        return Err(format!(
            "`{}` moves with the floating base, not with a foot",
            f.name
        ));
    }
    let below = (body + 1..model.nbodies()).find(|&b| model.supports(body, b));
    if let Some(b) = below {
        let joint = &model.joint_names()[b - 1];
        return Err(format!(
            "`{}` is not on the last link of a limb: joint `{joint}` moves below it",
            f.name
        ));
    }
    let height = frame_placement(model, &straight.data, frame).translation.z - straight.lowest;
    if height > SOLE_HEIGHT_TOLERANCE {
        return Err(format!(
            "`{}` is {:.3} m above the robot's lowest frame with every joint at 0 (a sole is within {SOLE_HEIGHT_TOLERANCE} m): it is not a foot",
            f.name, height
        ));
    }
    Ok(())
}

/// [`check_sole_frame`] on both soles, and they are on different limbs.
pub fn check_sole_frames(model: &Model, left: FrameId, right: FrameId) -> Result<(), (usize, String)> {
    let straight = Straight::new(model);
    check_against(model, &straight, left).map_err(|e| (0, e))?;
    check_against(model, &straight, right).map_err(|e| (1, e))?;
    let (l, r) = (model.frame(left), model.frame(right));
    if l.body == r.body {
        return Err((
            1,
            format!(
                "`{}` moves with the same link as the left sole `{}`",
                r.name, l.name
            ),
        ));
    }
    Ok(())
}
