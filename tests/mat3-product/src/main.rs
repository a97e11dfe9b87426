//! nalgebra's `Matrix3 * Matrix3` against the same product written out, on the products
//! the kinematics of wbc-dynamics forms: `R_parent (R_joint R(axis, q))` down a chain of
//! 30 bodies, and `Placement::compose` of a frame on its body. Both sum
//! `a[r,0] b[0,c] + a[r,1] b[1,c] + a[r,2] b[2,c]` in this order (nalgebra's `gemm` is a
//! `gemv` per column, an `axpy` per term), so they must agree bit for bit; any difference
//! is a wrong product. Exit status 1 on the first one, with both matrices printed.
//!
//! The argument is the number of random chains (default 20 000; under Miri 2, about 40 s each).

use nalgebra::{Matrix3, Unit, Vector3};
use std::hint::black_box;
use std::process::ExitCode;

type Mat3 = Matrix3<f64>;

fn written_out(a: &Mat3, b: &Mat3) -> Mat3 {
    Mat3::from_fn(|r, c| a[(r, 0)] * b[(0, c)] + a[(r, 1)] * b[(1, c)] + a[(r, 2)] * b[(2, c)])
}

/// A rigid transform as wbc-dynamics has it (`x_parent = R x_child + p`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Placement {
    rotation: Mat3,
    translation: Vector3<f64>,
}

impl Placement {
    #[inline]
    fn compose(&self, other: &Placement) -> Placement {
        Placement {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    #[inline]
    fn compose_written_out(&self, other: &Placement) -> Placement {
        Placement {
            rotation: written_out(&self.rotation, &other.rotation),
            translation: self.rotation * other.translation + self.translation,
        }
    }
}

/// A small deterministic generator (no dependency besides nalgebra).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn rotation(&mut self) -> Mat3 {
        let axis = Vector3::new(
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
        );
        let axis = Unit::new_normalize(axis + Vector3::new(1e-3, 0.0, 0.0));
        *nalgebra::Rotation3::from_axis_angle(&axis, self.uniform(-3.1, 3.1)).matrix()
    }

    fn placement(&mut self) -> Placement {
        Placement {
            rotation: self.rotation(),
            translation: Vector3::new(
                self.uniform(-0.2, 0.2),
                self.uniform(-0.2, 0.2),
                self.uniform(-0.2, 0.2),
            ),
        }
    }
}

fn report(what: &str, chain: usize, body: usize, a: &Mat3, b: &Mat3) -> ExitCode {
    eprintln!("WRONG PRODUCT ({what}), chain {chain}, body {body}:\n nalgebra {a}\n written out {b}");
    ExitCode::FAILURE
}

fn main() -> ExitCode {
    let chains: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    const BODIES: usize = 30;
    let mut rng = Lcg(8);
    let mut products = 0usize;
    for chain in 0..chains {
        // The joint placements and a frame placement, fixed per chain, and angles.
        let joints: Vec<Placement> = (0..BODIES).map(|_| rng.placement()).collect();
        let frame = rng.placement();
        let mut world = Placement {
            rotation: rng.rotation(),
            translation: Vector3::zeros(),
        };
        let mut world_w = world;
        for (body, xj) in joints.iter().enumerate() {
            let q = rng.uniform(-2.0, 2.0);
            let axis = Unit::new_normalize(Vector3::new(0.0, rng.uniform(0.5, 1.0), rng.uniform(-0.5, 0.5)));
            let s = *nalgebra::Rotation3::from_axis_angle(&axis, q).matrix();
            // As update_body did before the workaround: parent.rotation * (xj.rotation * S(q)).
            let inner = black_box(xj.rotation) * black_box(s);
            let r = world.rotation * inner;
            let (inner_w, r_w) = {
                let i = written_out(&xj.rotation, &s);
                (i, written_out(&world_w.rotation, &i))
            };
            products += 2;
            if inner != inner_w {
                return report("joint rotation", chain, body, &inner, &inner_w);
            }
            if r != r_w {
                return report("body rotation", chain, body, &r, &r_w);
            }
            let p = world.rotation * xj.translation + world.translation;
            world = Placement {
                rotation: r,
                translation: p,
            };
            world_w = Placement {
                rotation: r_w,
                translation: p,
            };
            // As frame_placement does: omi[body].compose(frame placement).
            let f = black_box(world).compose(black_box(&frame));
            let f_w = world_w.compose_written_out(&frame);
            products += 1;
            if f != f_w {
                return report("Placement::compose", chain, body, &f.rotation, &f_w.rotation);
            }
        }
    }
    println!("{products} products of {chains} chains: nalgebra's equal the written-out ones bit for bit");
    ExitCode::SUCCESS
}
