//! Bad models get clear errors naming the file, the line and the element — never panics.

mod common;

use wbc_dynamics::{Model, ModelError};

const GOOD_LINK: &str = r#"<link name="base"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#;

fn arm(axis: &str, mass: &str, inertia: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="t">
  {GOOD_LINK}
  <link name="arm"><inertial><mass value="{mass}"/>
    <inertia {inertia}/></inertial></link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="{axis}"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
</robot>"#
    )
}

const DIAG: &str = r#"ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01""#;

fn err(text: &str) -> String {
    match Model::from_urdf_str(text, "test.urdf") {
        Ok(_) => panic!("model should be rejected"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_good_model_loads_and_axes_are_normalised() {
    let m = Model::from_urdf_str(&arm("0 0 2", "1", DIAG), "test.urdf").unwrap();
    assert_eq!(m.njoints(), 1);
    match m.joint_kind(0) {
        wbc_dynamics::JointKind::Revolute { axis } => assert!((axis.norm() - 1.0).abs() < 1e-15),
        k => panic!("{k:?}"),
    }
}

#[test]
fn missing_file_names_the_path() {
    let e = Model::from_urdf_file("/nonexistent/robot.urdf").unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/robot.urdf"), "{e}");
}

#[test]
fn malformed_xml_names_file_and_line() {
    let e = err("<robot name=\"t\">\n<link name=\"a\">\n</robot>");
    assert!(e.starts_with("test.urdf:3: malformed XML"), "{e}");
}

#[test]
fn zero_axis_is_rejected_with_the_joint_and_line() {
    let e = err(&arm("0 0 0", "1", DIAG));
    assert!(
        e.contains("test.urdf:7") && e.contains("`shoulder`") && e.contains("axis"),
        "{e}"
    );
}

#[test]
fn negative_mass_and_bad_inertia_are_rejected() {
    let e = err(&arm("0 0 1", "-1", DIAG));
    assert!(
        e.contains("`arm`") && e.contains("negative mass") && e.contains("test.urdf:5"),
        "{e}"
    );
    let e = err(&arm(
        "0 0 1",
        "1",
        r#"ixx="0.01" ixy="0" ixz="0" iyy="-0.01" iyz="0" izz="0.01""#,
    ));
    assert!(
        e.contains("`arm`") && e.contains("not positive semi-definite"),
        "{e}"
    );
    // A positive inertia that no rigid body has is refused, naming the link and line; it
    // loads, with a warning naming them, only when allowed.
    let text = arm(
        "0 0 1",
        "1",
        r#"ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05""#,
    );
    let e = err(&text);
    assert!(
        e.contains("`arm`") && e.contains("triangle inequality") && e.contains("test.urdf:5"),
        "{e}"
    );
    let allow = wbc_dynamics::UrdfOptions {
        allow_nonphysical_inertia: true,
    };
    let m = Model::from_urdf_str_with(&text, "test.urdf", allow).unwrap();
    let w = &m.urdf().warnings;
    assert!(
        w.len() == 1 && w[0].contains("test.urdf:5") && w[0].contains("`arm`"),
        "{w:?}"
    );
    assert!(w[0].contains("triangle inequality"), "{w:?}");
}

#[test]
fn a_massless_moving_link_is_rejected() {
    let text = format!(
        r#"<robot name="t">{GOOD_LINK}<link name="tip"/>
        <joint name="j" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#
    );
    let e = err(&text);
    assert!(
        e.contains("`tip`") && e.contains("`j`") && e.contains("mass"),
        "{e}"
    );
}

#[test]
fn missing_link_two_parents_and_cycles_are_rejected() {
    let missing = format!(
        r#"<robot name="t">{GOOD_LINK}
        <joint name="j" type="fixed"><parent link="base"/><child link="ghost"/></joint></robot>"#
    );
    let e = err(&missing);
    assert!(e.contains("`j`") && e.contains("child link `ghost`"), "{e}");

    let two = format!(
        r#"<robot name="t">{GOOD_LINK}<link name="a"/><link name="b"/>
        <joint name="j1" type="fixed"><parent link="base"/><child link="b"/></joint>
        <joint name="j2" type="fixed"><parent link="a"/><child link="b"/></joint></robot>"#
    );
    let e = err(&two);
    assert!(
        e.contains("`b`") && e.contains("`j1`") && e.contains("`j2`"),
        "{e}"
    );

    let cycle = format!(
        r#"<robot name="t">{GOOD_LINK}<link name="a"/><link name="b"/>
        <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#
    );
    let e = err(&cycle);
    assert!(e.contains("cycle"), "{e}");

    let roots = format!(r#"<robot name="t">{GOOD_LINK}<link name="loose"/></robot>"#);
    let e = err(&roots);
    assert!(e.contains("several root links") && e.contains("`loose`"), "{e}");
}

#[test]
fn revolute_without_limit_and_unsupported_joints_are_rejected() {
    let text = format!(
        r#"<robot name="t">{GOOD_LINK}<link name="arm"><inertial><mass value="1"/><inertia {DIAG}/></inertial></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint></robot>"#
    );
    let e = err(&text);
    assert!(e.contains("`j`") && e.contains("<limit>"), "{e}");
    let text = text.replace("type=\"revolute\"", "type=\"planar\"");
    let e = err(&text);
    assert!(e.contains("`planar`"), "{e}");
}

#[test]
fn unknown_joints_and_frames_are_named() {
    let m = common::icub();
    let e = m.frame_id("l_sol").unwrap_err();
    assert_eq!(e.to_string(), "the model has no frame named `l_sol`");
    let q = vec![0.0; m.njoints()];
    let e = m.reduced(&["l_hip_pitch", "l_knees"], &q).unwrap_err();
    assert!(e.to_string().contains("`l_knees`"), "{e}");
    let e = m.reduced(&["l_hip_pitch"], &[0.0]).unwrap_err();
    assert!(e.to_string().contains("1 joint positions given"), "{e}");
}

#[test]
fn shipped_model_sensor_tags_are_read_despite_urdf_rs_dropping_them() {
    let m = common::icub();
    let ft: Vec<_> = m
        .sensors()
        .iter()
        .filter(|s| s.kind == wbc_dynamics::SensorKind::ForceTorque)
        .map(|s| s.name.as_str())
        .collect();
    for name in [
        "l_foot_ft",
        "r_foot_ft",
        "l_leg_ft",
        "r_leg_ft",
        "l_arm_ft",
        "r_arm_ft",
    ] {
        assert!(ft.contains(&name), "{name} missing from {ft:?}");
    }
    // The sensor frame coincides with its fixed joint's frame (zero origin in the URDF).
    let a = m.frame(m.frame_id("l_foot_ft").unwrap()).clone();
    let b = m.frame(m.frame_id("l_foot_ft_sensor").unwrap()).clone();
    assert_eq!(a.body, b.body);
    assert!((a.placement.translation - b.placement.translation).norm() < 1e-12);
}

#[test]
fn ft_sensors_with_child_measurement_frame_sit_on_the_child_link() {
    // iCub's arm F/T sensors say <frame>child</frame>: their <origin> must not move them.
    let m = common::icub();
    for side in ["l", "r"] {
        let s = m.frame(m.frame_id(&format!("{side}_arm_ft")).unwrap()).clone();
        let j = m
            .frame(m.frame_id(&format!("{side}_arm_ft_sensor")).unwrap())
            .clone();
        assert_eq!(s.body, j.body);
        assert!(
            (s.placement.translation - j.placement.translation).norm() < 1e-12,
            "{side}"
        );
    }
}

#[test]
fn non_finite_origins_and_empty_models_are_rejected() {
    let text = arm("0 0 1", "1", DIAG).replace(
        "<parent link=\"base\"/>",
        "<origin xyz=\"nan 0 0\"/><parent link=\"base\"/>",
    );
    let e = err(&text);
    assert!(e.contains("`shoulder`") && e.contains("non-finite"), "{e}");
    let e = err("<robot name=\"t\"/>");
    assert!(e.contains("no <link>"), "{e}");
}

#[test]
fn a_truncated_urdf_is_reported_at_its_end() {
    // Cut in the middle of the file: the root element never closes.
    let full = arm("0 0 1", "1", DIAG);
    let lines: Vec<&str> = full.lines().collect();
    assert!(lines.len() > 4, "{full}");
    let cut = lines[..lines.len() - 2].join("\n");
    let e = err(&cut);
    let last = cut.lines().count();
    assert!(e.starts_with(&format!("test.urdf:{last}: malformed XML")), "{e}");
    // Cut inside a tag.
    let cut = format!("{}\n<joint name=", lines[..2].join("\n"));
    let e = err(&cut);
    assert!(e.starts_with("test.urdf:3: malformed XML"), "{e}");
}

/// The soles of the shipped iCub are soles; a hand, the base, a link with joints below it
/// and the same foot twice are not, each refused with the rule that fails.
#[test]
fn a_sole_frame_must_be_the_end_of_a_leg() {
    let model = Model::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/iCubGenova04/model.urdf"
    ))
    .unwrap();
    let id = |n: &str| model.frame_id(n).unwrap();
    wbc_dynamics::check_sole_frames(&model, id("l_sole"), id("r_sole")).unwrap();
    wbc_dynamics::check_sole_frame(&model, id("l_foot")).unwrap();
    let e = wbc_dynamics::check_sole_frame(&model, id("l_hand")).unwrap_err();
    assert!(e.contains("not a foot") && e.contains("`l_hand`"), "{e}");
    let e = wbc_dynamics::check_sole_frame(&model, id("root_link")).unwrap_err();
    assert!(e.contains("floating base"), "{e}");
    let e = wbc_dynamics::check_sole_frame(&model, id("l_upper_leg")).unwrap_err();
    assert!(
        e.contains("not on the last link") && e.contains("moves below it"),
        "{e}"
    );
    let (which, e) = wbc_dynamics::check_sole_frames(&model, id("l_sole"), id("l_foot")).unwrap_err();
    assert_eq!(which, 1);
    assert!(e.contains("same link"), "{e}");
}
