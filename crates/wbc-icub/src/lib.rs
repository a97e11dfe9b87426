//! The iCub as the wbc processes know it, in one place: which joints the balancing
//! controller drives and which it locks, the standing posture the plant starts in and the
//! tests stand in, and the names of the URDF frames the law and the plant look up (soles,
//! foot and leg F/T sensors).
//!
//! Plain names and numbers, no dependency: the law (`wbc-control`), the daemon, the
//! emulated robot, the channel contract and the tests all read them from here, so a second
//! robot changes one file. Every name is the one of the `icub-models` URDFs
//! (`models/iCubGenova04/model.urdf`); the configuration files may override each of them.

/// The 23 joints the iCub balancing controllers use: torso, shoulders and elbows, legs.
/// The neck and the wrists are locked (they carry little mass and their tiny inertias
/// only make the posture task stiff).
pub const CONTROLLED_JOINTS: [&str; 23] = [
    "torso_pitch",
    "torso_roll",
    "torso_yaw",
    "l_shoulder_pitch",
    "l_shoulder_roll",
    "l_shoulder_yaw",
    "l_elbow",
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_shoulder_yaw",
    "r_elbow",
    "l_hip_pitch",
    "l_hip_roll",
    "l_hip_yaw",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_pitch",
    "r_hip_roll",
    "r_hip_yaw",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
];

/// The joints of the iCub URDF that the balancing controller does not drive: the neck
/// and both wrists, held where the robot reports them.
pub const LOCKED_JOINTS: [&str; 9] = [
    "neck_pitch",
    "neck_roll",
    "neck_yaw",
    "l_wrist_prosup",
    "l_wrist_pitch",
    "l_wrist_yaw",
    "r_wrist_prosup",
    "r_wrist_pitch",
    "r_wrist_yaw",
];

/// True for a joint of [`CONTROLLED_JOINTS`].
pub fn is_controlled(joint: &str) -> bool {
    CONTROLLED_JOINTS.contains(&joint)
}

/// The standing posture with both soles flat and parallel to the base (left and right
/// alike), rad: knees bent, arms a little forward and away from the hips. Joints not
/// listed stand at 0.
pub const STANDING_POSTURE: [(&str, f64); 12] = [
    ("l_hip_pitch", 0.3),
    ("r_hip_pitch", 0.3),
    ("l_knee", -0.6),
    ("r_knee", -0.6),
    ("l_ankle_pitch", -0.3),
    ("r_ankle_pitch", -0.3),
    ("l_shoulder_pitch", -0.35),
    ("r_shoulder_pitch", -0.35),
    ("l_shoulder_roll", 0.52),
    ("r_shoulder_roll", 0.52),
    ("l_elbow", 0.78),
    ("r_elbow", 0.78),
];

/// The position of `joint` in [`STANDING_POSTURE`], rad (0 for a joint it does not list).
pub fn standing_position(joint: &str) -> f64 {
    STANDING_POSTURE
        .iter()
        .find(|(name, _)| *name == joint)
        .map_or(0.0, |(_, q)| *q)
}

/// The left sole frame: the contact frame of the left foot, z up through the sole.
pub const LEFT_SOLE: &str = "l_sole";
/// The right sole frame.
pub const RIGHT_SOLE: &str = "r_sole";
/// Both sole frames, left first (the order of every per-foot array in wbc).
pub const SOLES: [&str; 2] = [LEFT_SOLE, RIGHT_SOLE];

/// The fixed joint carrying the left foot's six-axis F/T sensor (between ankle roll and
/// foot).
pub const LEFT_FOOT_FT: &str = "l_foot_ft_sensor";
/// The fixed joint carrying the right foot's F/T sensor.
pub const RIGHT_FOOT_FT: &str = "r_foot_ft_sensor";
/// The fixed joint carrying the left leg's F/T sensor (between hip roll and hip yaw).
pub const LEFT_LEG_FT: &str = "l_leg_ft_sensor";
/// The fixed joint carrying the right leg's F/T sensor.
pub const RIGHT_LEG_FT: &str = "r_leg_ft_sensor";
/// The four F/T sensors the robot publishes: feet, then legs, left first.
pub const FT_SENSORS: [&str; 4] = [LEFT_FOOT_FT, RIGHT_FOOT_FT, LEFT_LEG_FT, RIGHT_LEG_FT];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_joint_is_both_controlled_and_locked() {
        for j in LOCKED_JOINTS {
            assert!(!is_controlled(j), "{j}");
        }
    }

    #[test]
    fn the_standing_posture_moves_only_controlled_joints() {
        for (j, _) in STANDING_POSTURE {
            assert!(is_controlled(j), "{j}");
        }
        assert_eq!(standing_position("l_knee"), -0.6);
        assert_eq!(standing_position("neck_pitch"), 0.0);
    }
}
