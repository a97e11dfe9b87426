//! Standing in position mode, and what the F/T sensors read while standing.

mod common;

use wbc_dynamics::spatial::{Force, Vec3};
use wbc_dynamics::{forward_kinematics, Data, FrameKind, Model};
use wbc_plant::{Plant, FT_SENSOR_NAMES};

#[test]
fn stands_ten_seconds_in_position_mode() {
    let mut plant = common::plant_with(|_| {});
    let weight = -plant.model().total_mass() * plant.model().gravity().z;
    let base0 = plant.truth().base_position;
    let soles0 = plant.truth().sole_position;
    let mut worst_force = 0.0f64;
    let mut worst_sink = 0.0f64;
    let mut worst_slide = 0.0f64;
    let mut worst_drift = 0.0f64;
    for _ in 0..10_000 {
        plant.step().expect("standing steps");
        let t = plant.truth();
        let total = t.contact_wrench[0][2] + t.contact_wrench[1][2];
        worst_force = worst_force.max((total - weight).abs() / weight);
        worst_sink = worst_sink.max(t.max_penetration);
        for (now, start) in t.sole_position.iter().zip(&soles0) {
            worst_slide = worst_slide.max(((now[0] - start[0]).powi(2) + (now[1] - start[1]).powi(2)).sqrt());
        }
        let d: f64 = (0..3).map(|k| (t.base_position[k] - base0[k]).powi(2)).sum();
        worst_drift = worst_drift.max(d.sqrt());
        assert_eq!(
            t.contact_points_active,
            [4, 4],
            "a corner lifted at t = {}",
            plant.sim_time()
        );
    }
    assert!(
        worst_force < 0.005,
        "total normal force off m g by {:.3} %",
        100.0 * worst_force
    );
    assert!(worst_sink < 1e-3, "a sole sank {worst_sink} m");
    assert!(worst_slide < 1e-4, "a sole slid {worst_slide} m");
    assert!(worst_drift < 1e-4, "the base moved {worst_drift} m");
    assert!(!plant.truth().fell);
    assert_eq!(plant.fault(), 0);
    assert!(plant.stats().max_slip[0] < 1e-4 && plant.stats().max_slip[1] < 1e-4);
}

/// Mass and centre of mass (world) of the URDF links on the child side of the fixed joint
/// `joint`, computed from the URDF tree and forward kinematics only.
fn child_side_mass(model: &Model, data: &Data, joint: &str) -> (f64, Vec3) {
    let tree = model.urdf();
    let j = tree.joint_index(joint).expect("sensor joint");
    let mut stack = vec![tree.joints[j].child];
    let (mut mass, mut moment) = (0.0, Vec3::zeros());
    while let Some(l) = stack.pop() {
        let link = &tree.links[l];
        let frame = model
            .frames()
            .iter()
            .find(|f| f.kind == FrameKind::Link && f.name == link.name)
            .expect("link frame");
        let x = data.omi[frame.body].compose(&frame.placement);
        mass += link.inertia.mass;
        moment += link.inertia.mass * x.transform_point(&link.inertia.com());
        stack.extend(tree.children[l].iter().map(|&c| tree.joints[c].child));
    }
    (mass, moment / mass)
}

#[test]
fn ft_sensors_read_the_load_minus_the_weight_below_them() {
    let mut plant = common::plant_with(|c| c.initial_posture.settle_time = 3.0);
    for _ in 0..100 {
        plant.step().expect("standing steps");
    }
    let model = plant.model().clone();
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, plant.q());
    let g = model.gravity();
    let truth = *plant.truth();
    // Sensor joint of each channel, and the foot whose contact wrench passes through it.
    let sensors = [
        ("l_foot_ft_sensor", 0),
        ("r_foot_ft_sensor", 1),
        ("l_leg_ft_sensor", 0),
        ("r_leg_ft_sensor", 1),
    ];
    for (k, (joint, foot)) in sensors.iter().enumerate() {
        let (mass, com) = child_side_mass(&model, &data, joint);
        let sole = data.omi[model
            .frame(model.frame_id(["l_sole", "r_sole"][*foot]).unwrap())
            .body]
            .compose(
                &model
                    .frame(model.frame_id(["l_sole", "r_sole"][*foot]).unwrap())
                    .placement,
            );
        let cw = truth.contact_wrench[*foot];
        // Contact wrench about the world origin, plus the weight of the child side.
        let contact = Force::new(Vec3::new(cw[0], cw[1], cw[2]), Vec3::new(cw[3], cw[4], cw[5]))
            .about_point(&(-sole.translation));
        let weight = Force::new(mass * g, com.cross(&(mass * g)));
        let expected_world = contact.add(&weight);
        let sensor_frame = model.frame_id(FT_SENSOR_NAMES[k]).unwrap();
        let x = data.omi[model.frame(sensor_frame).body].compose(&model.frame(sensor_frame).placement);
        let expected = x.act_inv_force(&expected_world).to_vec6();
        let measured = plant.ft_readings()[k];
        let scale = expected.fixed_rows::<3>(0).norm();
        for c in 0..6 {
            assert!(
                (measured[c] - expected[c]).abs() < 1e-6 * scale,
                "{}: component {c} reads {} instead of {} (load {:.3} N, {:.3} kg below the sensor)",
                FT_SENSOR_NAMES[k],
                measured[c],
                expected[c],
                cw[2],
                mass
            );
        }
        // The vertical force is the foot's load minus the weight below the sensor.
        let up = x.rotation * Vec3::new(measured[0], measured[1], measured[2]);
        assert!(
            (up.z - (cw[2] + mass * g.z)).abs() < 1e-6 * cw[2],
            "{}",
            FT_SENSOR_NAMES[k]
        );
    }
}

#[test]
fn identical_inputs_give_identical_runs() {
    let run = || {
        let mut p: Plant = common::plant_with(|c| c.initial_posture.settle_time = 0.2);
        for k in 0..300 {
            if k == 100 {
                p.push("chest", [15.0, -5.0, 0.0], [0.0; 3], 0, 50_000_000)
                    .unwrap();
            }
            p.step().unwrap();
        }
        (p.q().to_vec(), p.v().to_vec(), *p.ft_readings())
    };
    let (a, b) = (run(), run());
    assert!(a.0.iter().zip(&b.0).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.1.iter().zip(&b.1).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(format!("{:?}", a.2), format!("{:?}", b.2));
}
