//! The contact-wrench-cone distribution on problems of the real kind (random sole poses,
//! CoM and `Ḣ*`), against clarabel on the same QPs built here from the cone rows.

mod reference;

use nalgebra::{Rotation3, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reference::{clarabel_solve, dense_problems, Case, Reference};
use wbc_control::config::Distribution;
use wbc_control::cwc;
use wbc_control::distribution::{ContactDistribution, DistributionError, REGULARISATION};
use wbc_control::law;
use wbc_dynamics::spatial::Placement;

const MASS: f64 = 33.0;

/// Feet about 14 cm apart, a little turned and tilted, the CoM 0.5 m above them, `Ḣ*`
/// around gravity compensation: `spread` scales how far (0.3 mostly feasible, 3 often not).
fn random_case(rng: &mut ChaCha8Rng, spread: f64) -> Case {
    let mut sole = |y: f64| {
        let r = Rotation3::from_euler_angles(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.3..0.3),
        );
        let p = Vector3::new(
            rng.random_range(-0.05..0.05),
            y + rng.random_range(-0.03..0.03),
            rng.random_range(-0.01..0.01),
        );
        Placement::new(*r.matrix(), p)
    };
    let soles = [sole(0.07), sole(-0.07)];
    let com = Vector3::new(
        rng.random_range(-0.03..0.05),
        rng.random_range(-0.08..0.08),
        rng.random_range(0.45..0.55),
    );
    let a = law::wrench_map(&soles[0].translation, &soles[1].translation, &com);
    let fg = law::gravity_wrench(MASS, &Vector3::new(0.0, 0.0, -9.81));
    let w = MASS * 9.81 * spread;
    let hdot = Vector6::new(
        rng.random_range(-0.3..0.3) * w,
        rng.random_range(-0.3..0.3) * w,
        rng.random_range(-0.3..0.3) * w,
        rng.random_range(-0.05..0.05) * w,
        rng.random_range(-0.05..0.05) * w,
        rng.random_range(-0.02..0.02) * w,
    );
    Case { a, soles, hdot, fg }
}

fn residual_norm(c: &Case, f: &[f64], rho: f64) -> f64 {
    let fl = Vector6::from_column_slice(&f[..6]);
    let fr = Vector6::from_column_slice(&f[6..]);
    let r = c.a[0] * fl + c.a[1] * fr + c.fg - c.hdot;
    (r.fixed_rows::<3>(0).norm_squared() + rho * r.fixed_rows::<3>(3).norm_squared()).sqrt()
}

#[test]
fn the_distribution_agrees_with_clarabel_on_problems_of_the_real_kind() {
    // The shipped angular weight of stage 2, and the earlier, better conditioned 0.1.
    agrees_with_clarabel(Distribution::default().residual_angular_weight, 11);
    agrees_with_clarabel(0.1, 12);
}

/// 2000 random problems of the real kind, feasible and not, some with a foot unloaded:
/// stage 1 equals clarabel's optimum; stage 2's objective is never worse than clarabel's,
/// every row holds. Stage 2 is ill-conditioned on purpose, and clarabel sometimes stops
/// short of its optimum (seen at ρ = 0.1 and 0.001 alike, by 1–3e-6 relative): we then
/// find a lower objective at a point whose rows are all checked, which proves the
/// reference short. Such cases are counted and must stay rare (≤ 2 %).
fn agrees_with_clarabel(rho: f64, seed: u64) {
    let cfg = Distribution {
        residual_angular_weight: rho,
        ..Distribution::default()
    };
    let mut dist = ContactDistribution::new(&cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut feasible, mut infeasible, mut unloaded, mut reference_short) = (0, 0, 0, 0);
    for case in 0..2000 {
        let spread = if case % 2 == 0 { 0.3 } else { 3.0 };
        let c = random_case(&mut rng, spread);
        // Sometimes a foot being unloaded: ceiling ramping to zero, or zero.
        let mut bounds = [[cfg.min_normal_force, cfg.max_normal_force]; 2];
        if case % 7 == 0 {
            let foot = rng.random_range(0..2);
            bounds[foot] = [
                0.0,
                if rng.random_bool(0.5) {
                    0.0
                } else {
                    rng.random_range(0.0..50.0)
                },
            ];
            unloaded += 1;
        }
        for foot in 0..2 {
            dist.set_normal_force_bounds(foot, bounds[foot][0], bounds[foot][1])
                .unwrap();
        }
        let st = *dist.solve(&c.a, &c.soles, &c.hdot, &c.fg).unwrap();
        let f: Vec<f64> = st.wrenches.iter().flat_map(|w| w.iter().copied()).collect();
        let (p1, p2) = dense_problems(&c, &cfg, bounds);
        match clarabel_solve(&p1) {
            Reference::Solved { x, .. } => {
                feasible += 1;
                assert!(!st.infeasible, "case {case}: clarabel found Ḣ* feasible");
                for i in 0..12 {
                    assert!(
                        (f[i] - x[i]).abs() <= 1e-8 * 400.0,
                        "case {case}: f[{i}] {} vs {}",
                        f[i],
                        x[i]
                    );
                }
                assert!(
                    st.residual.norm() <= 1e-9,
                    "case {case}: residual {:e}",
                    st.residual.norm()
                );
            }
            Reference::PrimalInfeasible => {
                infeasible += 1;
                assert!(st.infeasible, "case {case}: clarabel found Ḣ* infeasible");
                let Reference::Solved { objective, .. } = clarabel_solve(&p2) else {
                    panic!("case {case}: stage 2 unsolved by clarabel");
                };
                // Stage 2 is ill-conditioned on purpose (ε = 1e-9 picks among the
                // least-residual f): its optimum value is well determined, the point only
                // to about a millinewton along the feet's internal forces.
                // Ours is never worse than clarabel's (its rows are checked below), and
                // clarabel, stalling on the conditioning at times, is within 1e-6.
                let ours = p2.objective(&f);
                let scale = 1.0 + objective.abs();
                assert!(
                    ours <= objective + 1e-8 * scale,
                    "case {case}: stage 2 objective {ours} vs clarabel {objective}"
                );
                if ours < objective - 1e-6 * scale {
                    reference_short += 1;
                }
                // The residual is the smallest the cones allow: against the unregularised
                // least squares (only positive semidefinite, which clarabel takes).
                let mut ls = p2.clone();
                for i in 0..12 {
                    ls.h[i * 12 + i] -= REGULARISATION * p1.h[i * 12 + i];
                }
                let Reference::Solved { x: xl, .. } = clarabel_solve(&ls) else {
                    panic!("case {case}: least squares unsolved by clarabel");
                };
                let rho = cfg.residual_angular_weight;
                let (ours, best) = (residual_norm(&c, &f, rho), residual_norm(&c, &xl, rho));
                assert!(ours <= best + 1e-3, "case {case}: residual {ours} > least {best}");
                assert!(
                    (st.residual.norm()
                        - (c.a[0] * st.wrenches[0] + c.a[1] * st.wrenches[1] + c.fg - c.hdot).norm())
                    .abs()
                        < 1e-9
                );
            }
            r => panic!("case {case}: clarabel {r:?}"),
        }
        // Every row holds.
        for foot in 0..2 {
            let rect = cfg.support_rectangle(foot);
            let rows = cwc::rows_world(&c.soles[foot], &rect, dist.pyramid_friction());
            let (v, row) = cwc::max_violation(&rows, &st.wrenches[foot]);
            assert!(v <= 1e-8, "case {case}: foot {foot} row {row} violated by {v:e}");
            let fz = c.soles[foot]
                .rotation
                .column(2)
                .dot(&st.wrenches[foot].fixed_rows::<3>(0));
            let [floor, ceiling] = bounds[foot];
            assert!(
                fz >= floor.min(ceiling) - 1e-8 && fz <= ceiling + 1e-8,
                "case {case}: f_z {fz}"
            );
            if ceiling == 0.0 {
                assert_eq!(st.wrenches[foot], Vector6::zeros(), "case {case}");
            }
        }
    }
    assert!(
        feasible > 300 && infeasible > 300 && unloaded > 200,
        "{feasible} feasible, {infeasible} infeasible"
    );
    eprintln!("rho {rho}: {feasible} feasible, {infeasible} infeasible, clarabel short of our stage-2 optimum in {reference_short}");
    assert!(
        reference_short * 50 <= infeasible,
        "rho {rho}: clarabel short of our optimum in {reference_short} of {infeasible} stage-2 cases"
    );
}

/// Slowly changing problems, as from tick to tick, crossing in and out of feasibility and
/// unloading a foot: the warm-started distribution (stage 1's warm set kept even after it
/// proved `Ḣ*` infeasible) gives what a cold one gives on every tick.
#[test]
fn warm_started_distributions_equal_cold_ones_over_a_sequence() {
    let cfg = Distribution::default();
    let mut warm = ContactDistribution::new(&cfg);
    let mut cold = ContactDistribution::new(&cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut infeasible, mut switches, mut last) = (0, 0, false);
    for run in 0..40 {
        let mut c = random_case(&mut rng, 1.0);
        let unload = run % 5 == 4;
        let step = Vector6::new(0.4, 0.4, 0.4, 0.05, 0.05, 0.01) * if run % 2 == 0 { 1.0 } else { -1.0 };
        for tick in 0..50 {
            c.hdot += step * rng.random_range(0.0..2.0);
            let ceiling = if unload {
                (200.0 - 5.0 * tick as f64).max(0.0)
            } else {
                cfg.max_normal_force
            };
            for d in [&mut warm, &mut cold] {
                d.set_normal_force_bounds(1, cfg.min_normal_force, ceiling)
                    .unwrap();
            }
            cold.reset();
            let w = *warm.solve(&c.a, &c.soles, &c.hdot, &c.fg).unwrap();
            let k = *cold.solve(&c.a, &c.soles, &c.hdot, &c.fg).unwrap();
            assert_eq!(w.infeasible, k.infeasible, "run {run} tick {tick}");
            // Both runs find the same active set; the points differ by the rounding of
            // different factor updates, amplified by stage 2's conditioning (ε = 1e-9):
            // seen up to 3e-13 N in stage 1 and 5e-10 N in stage 2.
            let tol = if w.infeasible { 1e-7 } else { 1e-10 };
            for foot in 0..2 {
                let e = (w.wrenches[foot] - k.wrenches[foot]).amax();
                assert!(
                    e <= tol,
                    "run {run} tick {tick} foot {foot}: warm and cold differ by {e:e}"
                );
            }
            infeasible += usize::from(w.infeasible);
            switches += usize::from(w.infeasible != last);
            last = w.infeasible;
        }
    }
    assert!(
        infeasible > 100 && switches > 20,
        "{infeasible} infeasible ticks, {switches} switches"
    );
}

#[test]
fn a_wrench_map_not_at_the_sole_origins_is_refused() {
    let cfg = Distribution::default();
    let mut dist = ContactDistribution::new(&cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut c = random_case(&mut rng, 0.3);
    assert!(dist.solve(&c.a, &c.soles, &c.hdot, &c.fg).is_ok());
    // A force that would produce a force: not the map of wrenches at the soles.
    c.a[1][(0, 4)] = 0.1;
    assert_eq!(
        dist.solve(&c.a, &c.soles, &c.hdot, &c.fg).err(),
        Some(DistributionError::WrenchMap { foot: 1 })
    );
    c.a[1][(0, 4)] = 0.0;
    c.a[0][(4, 0)] = f64::NAN;
    assert_eq!(
        dist.solve(&c.a, &c.soles, &c.hdot, &c.fg).err(),
        Some(DistributionError::WrenchMap { foot: 0 })
    );
}
