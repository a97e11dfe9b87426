//! Every rotation product of the kinematics against the same product written out, bit for
//! bit, on the shipped iCub (full and reduced) and a small model, at random states (a
//! revolute joint's rotation as the kinematics form it: Rodrigues' formula with the joint
//! placement folded into its terms; that it is the plain product to rounding is checked
//! beside).
//!
//! nalgebra's `Matrix3 * Matrix3` sums `a[r,0] b[0,c] + a[r,1] b[1,c] + a[r,2] b[2,c]` in
//! this order (a `gemv` per column, an `axpy` per term), so a correct build gives equal
//! bits, and so does `spatial::mat3_mul`, which the kinematics use because nalgebra's
//! product written inline gives a wrong entry in the `release` profile
//! (docs/upstream-nalgebra.md). That build passes this test (another inlining context);
//! `tests/properties.rs::chain_kinematics_give_the_frames_of_full_kinematics` is the one
//! that fails there, and CI runs both in `release` (.ci/run). This one checks every
//! product, in every profile and under Miri.

mod common;

use wbc_dynamics::spatial::{axis_angle, skew, Mat3};
use wbc_dynamics::*;

fn written_out(a: &Mat3, b: &Mat3) -> Mat3 {
    Mat3::from_fn(|r, c| a[(r, 0)] * b[(0, c)] + a[(r, 1)] * b[(1, c)] + a[(r, 2)] * b[(2, c)])
}

/// A floating base, two revolute joints with turned origins, a prismatic one and a fixed
/// tool frame: every kind of product of the kinematics, small enough for Miri.
const SMALL: &str = r#"<?xml version="1.0"?>
<robot name="small">
  <link name="base"><inertial><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="upper"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="lower"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="slider"><inertial><mass value="0.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="tool"/>
  <joint name="hip" type="revolute">
    <origin xyz="0.1 0.05 -0.2" rpy="0.3 -0.2 1.1"/>
    <parent link="base"/><child link="upper"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <joint name="knee" type="revolute">
    <origin xyz="0 0 -0.3" rpy="-0.7 0.4 0.2"/>
    <parent link="upper"/><child link="lower"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <origin xyz="0 0.02 -0.1" rpy="0.1 0.9 -0.4"/>
    <parent link="lower"/><child link="slider"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.1" effort="10" velocity="1"/>
  </joint>
  <joint name="tool_fixed" type="fixed">
    <origin xyz="0.03 0 -0.05" rpy="1.2 -0.3 0.5"/>
    <parent link="slider"/><child link="tool"/>
  </joint>
</robot>"#;

/// The models and, per model, the frames to place through the chain pass (the calling
/// context of the 2026 observation: a sole). Under Miri only the small one (a test on the
/// iCub did not finish in 25 minutes there).
fn models() -> Vec<(Model, Vec<&'static str>)> {
    let mut out = vec![(
        Model::from_urdf_str(SMALL, "small.urdf").expect("small model"),
        vec!["tool"],
    )];
    if !cfg!(miri) {
        out.push((common::icub(), vec!["l_sole", "r_sole"]));
        out.push((common::icub_reduced(), vec!["l_sole", "r_sole"]));
    }
    out
}

#[test]
fn the_kinematics_rotations_are_the_written_out_products() {
    let states = if cfg!(miri) { 3 } else { 50 };
    for (model, chain_frames) in models() {
        let mut data = Data::new(&model);
        let mut chain = Data::new(&model);
        let mut rng = common::rng(21);
        for _ in 0..states {
            let (q, _, _) = common::random_state(&model, &mut rng);
            forward_kinematics(&model, &mut data, &q);
            for body in 1..model.nbodies() {
                let parent = data.omi[model.parent(body)].rotation;
                let xj = model.joint_placement(body).rotation;
                let expect = match model.joint_kind(body - 1) {
                    JointKind::Revolute { axis } => {
                        // Rodrigues' formula with the joint's rotation folded into its
                        // terms, as the model precomputes them.
                        let k = skew(&axis);
                        let c1 = written_out(&xj, &k);
                        let c2 = written_out(&c1, &k);
                        let (sn, cs) = wbc_dynamics::sincos::sin_cos(q[6 + body]);
                        let vc = 1.0 - cs;
                        let local = Mat3::from_fn(|r, c| xj[(r, c)] + sn * c1[(r, c)] + vc * c2[(r, c)]);
                        // The same rotation as the plain product, to rounding.
                        let plain = written_out(&parent, &written_out(&xj, &axis_angle(&axis, q[6 + body])));
                        let rounded = written_out(&parent, &local);
                        assert!(
                            (rounded - plain).abs().max() <= 1e-14,
                            "{}: body {body}",
                            model.name()
                        );
                        rounded
                    }
                    JointKind::Prismatic { .. } => written_out(&parent, &xj),
                    JointKind::Fixed => unreachable!("fixed joints are merged"),
                };
                assert_eq!(data.omi[body].rotation, expect, "{}: body {body}", model.name());
            }
            for (id, frame) in model.frames().iter().enumerate() {
                let expect = written_out(&data.omi[frame.body].rotation, &frame.placement.rotation);
                assert_eq!(
                    frame_placement(&model, &data, id).rotation,
                    expect,
                    "{}: frame {}",
                    model.name(),
                    frame.name
                );
            }
            for name in &chain_frames {
                let f = model.frame_id(name).expect("frame");
                forward_kinematics_chain(&model, &mut chain, &q, f);
                let body = model.frame(f).body;
                let expect = written_out(&chain.omi[body].rotation, &model.frame(f).placement.rotation);
                assert_eq!(frame_placement(&model, &chain, f).rotation, expect, "{name}");
                assert_eq!(
                    frame_placement(&model, &chain, f),
                    frame_placement(&model, &data, f),
                    "{name}"
                );
            }
        }
    }
}
