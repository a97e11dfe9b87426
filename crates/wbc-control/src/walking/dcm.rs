//! The DCM reference over a sequence of footsteps, with continuous double support
//! (Englsberger, Ott and Albu-Schäffer, "Three-dimensional bipedal walking control based
//! on divergent component of motion", IEEE T-RO 2015), and the CoM reference it drives.
//!
//! With the CoM at constant height `z`, `ω = √(g/z)`, the DCM `ξ = x + ẋ/ω` obeys
//! `ξ̇ = ω (ξ − r)`, `r` the CMP (the ZMP when the angular momentum does not change),
//! while the CoM follows it stably, `ẋ = −ω (x − ξ)`. The plan holds `r` at the centre of
//! each stance sole during its single support, and moves it continuously from one sole to
//! the next during double support:
//!
//! * The DCM at each switch `s_k` (the middle of a double support, or its fraction
//!   `split`) comes from the end backwards: it is at the final CMP `r_F` (the robot stops
//!   over it) at the last switch, and `ξ(s_k) = r_k + e^{−ω (s_{k+1} − s_k)} (ξ(s_{k+1}) − r_k)`
//!   before.
//! * During single support `k`, `ξ(t) = r_k + e^{ω (t − s_{k+1})} (ξ(s_{k+1}) − r_k)`: the
//!   exact solution of the DCM dynamics with `r = r_k`.
//! * Each double support is a cubic whose ends match the single supports on either side in
//!   value and in slope `ω (ξ − r)`, so that `r = ξ − ξ̇/ω` is continuous everywhere; the
//!   first starts from the DCM at rest where the robot stands, and the last ends at rest
//!   over `r_F`.
//!
//! [`DcmPlan::plan`] writes into storage sized by [`MAX_FOOTSTEPS`] and [`DcmPlan::sample`]
//! is a binary search and a few flops: neither allocates.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::MAX_FOOTSTEPS;

/// A walk's timing, s.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DcmTiming {
    /// The first double support: from standing to the first lift-off.
    #[serde(rename = "initial_s")]
    pub initial: f64,
    /// One foot in the air, s.
    #[serde(rename = "single_support_s")]
    pub single_support: f64,
    /// Both feet down between two steps, s.
    #[serde(rename = "double_support_s")]
    pub double_support: f64,
    /// The last double support: from the last touch-down to standing.
    #[serde(rename = "final_s")]
    pub last: f64,
    /// Where in a double support the DCM's plan switches from one sole's CMP to the
    /// next's, as a fraction of it.
    pub split: f64,
}

impl Default for DcmTiming {
    fn default() -> Self {
        DcmTiming {
            initial: 1.0,
            single_support: 0.6,
            double_support: 0.2,
            last: 1.0,
            split: 0.5,
        }
    }
}

impl DcmTiming {
    /// A step's period: one single and one double support.
    pub fn step(&self) -> f64 {
        self.single_support + self.double_support
    }
}

/// Why a plan was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DcmPlanError {
    #[error("a DCM plan needs the final CMP and at most {max} stance CMPs before it, got {got} points")]
    Length { got: usize, max: usize },
    #[error("the walk's timing must be positive and finite with 0 ≤ split ≤ 1: {0:?}")]
    Timing(DcmTiming),
    #[error(
        "a step plan's times (hold, unload, single support, last: {0:?} s) must be finite, the hold ≥ 0 and the others > 0"
    )]
    StepTiming([f64; 4]),
    #[error("a CMP of the plan is not finite")]
    NonFinite,
}

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcmSample {
    /// The DCM, m.
    pub xi: Vector2<f64>,
    /// Its rate, m/s.
    pub xi_dot: Vector2<f64>,
    /// The CMP it implies, `ξ − ξ̇/ω`, m.
    pub cmp: Vector2<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Piece {
    /// `ξ(t) = r + e^{ω (t − t_ref)} (ξ_ref − r)`.
    Exponential {
        r: Vector2<f64>,
        xi_ref: Vector2<f64>,
        t_ref: f64,
    },
    /// The CMP moving at a constant rate, `r(t) = r_0 + ṙ (t − t_0)` from the segment's
    /// start: `ξ(t) = r(t) + ṙ/ω + e^{ω (t − t_0)} (ξ_0 − r_0 − ṙ/ω)`, the exact solution.
    Ramp {
        r0: Vector2<f64>,
        r_dot: Vector2<f64>,
        xi0: Vector2<f64>,
    },
    /// The cubic with these end values and slopes over the segment.
    Cubic {
        p0: Vector2<f64>,
        v0: Vector2<f64>,
        p1: Vector2<f64>,
        v1: Vector2<f64>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    t0: f64,
    t1: f64,
    piece: Piece,
}

/// Segments of a plan of [`MAX_FOOTSTEPS`] single supports: one each, a double support
/// between each two, the first and the last double support.
const MAX_SEGMENTS: usize = 2 * MAX_FOOTSTEPS + 1;

/// A DCM reference over footsteps, planned into storage sized once.
#[derive(Debug, Clone)]
pub struct DcmPlan {
    omega: f64,
    segments: [Segment; MAX_SEGMENTS],
    len: usize,
    /// Single support `k` (from 0) spans `single[k]`.
    single: [(f64, f64); MAX_FOOTSTEPS],
    singles: usize,
    start: f64,
    /// Where the DCM rests before the plan and after it.
    xi_start: Vector2<f64>,
    xi_end: Vector2<f64>,
}

impl DcmPlan {
    /// Empties the plan, the DCM at rest at `xi` (where a robot that has not walked yet
    /// stands).
    pub fn rest_at(&mut self, xi: Vector2<f64>) {
        self.len = 0;
        self.singles = 0;
        self.xi_start = xi;
        self.xi_end = xi;
    }

    /// An empty plan (the DCM rests at the origin) for a CoM whose `ω` is `omega`, s⁻¹.
    pub fn new(omega: f64) -> DcmPlan {
        let zero = Segment {
            t0: 0.0,
            t1: 0.0,
            piece: Piece::Cubic {
                p0: Vector2::zeros(),
                v0: Vector2::zeros(),
                p1: Vector2::zeros(),
                v1: Vector2::zeros(),
            },
        };
        DcmPlan {
            omega,
            segments: [zero; MAX_SEGMENTS],
            len: 0,
            single: [(0.0, 0.0); MAX_FOOTSTEPS],
            singles: 0,
            start: 0.0,
            xi_start: Vector2::zeros(),
            xi_end: Vector2::zeros(),
        }
    }

    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Plans from the DCM `xi0` moving at `xi0_dot` (zero standing; the reference's own
    /// when a walk is planned again on the way, so that it goes on without a jump of the
    /// DCM or the CMP) at time `t0`: `cmps` are the stance soles' CMPs of the single
    /// supports in order, then the final CMP the robot stops over (so one point, no step,
    /// is a shift of the DCM to it over the first and last double supports).
    pub fn plan(
        &mut self,
        t0: f64,
        xi0: Vector2<f64>,
        xi0_dot: Vector2<f64>,
        cmps: &[Vector2<f64>],
        timing: &DcmTiming,
    ) -> Result<(), DcmPlanError> {
        if cmps.is_empty() || cmps.len() > MAX_FOOTSTEPS + 1 {
            return Err(DcmPlanError::Length {
                got: cmps.len(),
                max: MAX_FOOTSTEPS,
            });
        }
        let valid = finite_positive(timing.initial)
            && finite_positive(timing.single_support)
            && finite_positive(timing.double_support)
            && finite_positive(timing.last)
            && (0.0..=1.0).contains(&timing.split);
        if !valid || !t0.is_finite() {
            return Err(DcmPlanError::Timing(*timing));
        }
        if cmps
            .iter()
            .chain([&xi0, &xi0_dot])
            .any(|p| !p.iter().all(|x| x.is_finite()))
        {
            return Err(DcmPlanError::NonFinite);
        }
        let w = self.omega;
        let n = cmps.len() - 1;
        let r_final = cmps[n];
        let (ss, ds) = (timing.single_support, timing.double_support);
        let period = ss + ds;
        // Single support k (0-based) spans [a_k, a_k + ss]; the switch after it, to the
        // next CMP, is split·ds into the double support that follows.
        let a = |k: usize| t0 + timing.initial + k as f64 * period;
        self.start = t0;
        self.xi_start = xi0;
        self.xi_end = r_final;
        self.len = 0;
        self.singles = n;
        // The DCM at the switch after single support k, backwards from the last.
        // xi_switch(n - 1) = r_final: the robot comes to rest over it.
        let mut next_switch = r_final;
        // Filled last to first: the segments' order is restored below.
        let mut pieces: [(Segment, Segment); MAX_FOOTSTEPS] =
            [(self.segments[0], self.segments[0]); MAX_FOOTSTEPS];
        let mut after_start = xi0; // the DCM at the start of the single support after the one planned
        let mut after_r = r_final;
        let mut after_t0 = 0.0;
        for k in (0..n).rev() {
            let r = cmps[k];
            let (t_a, t_b) = (a(k), a(k) + ss);
            let t_switch = t_b + timing.split * ds;
            let xi_ref = next_switch;
            let xi_at = |t: f64| r + (xi_ref - r) * (w * (t - t_switch)).exp();
            let single = Segment {
                t0: t_a,
                t1: t_b,
                piece: Piece::Exponential {
                    r,
                    xi_ref,
                    t_ref: t_switch,
                },
            };
            // The double support after it: to the next single support, or to rest.
            let (p1, v1, t1) = if k + 1 < n {
                (after_start, w * (after_start - after_r), after_t0)
            } else {
                (r_final, Vector2::zeros(), t_b + timing.last)
            };
            let p0 = xi_at(t_b);
            let double = Segment {
                t0: t_b,
                t1,
                piece: Piece::Cubic {
                    p0,
                    v0: w * (p0 - r),
                    p1,
                    v1,
                },
            };
            self.single[k] = (t_a, t_b);
            pieces[k] = (single, double);
            // The switch before this single support, a period earlier.
            next_switch = r + (xi_ref - r) * (-w * period).exp();
            after_start = xi_at(t_a);
            after_r = r;
            after_t0 = t_a;
        }
        // The first double support: from xi0 (at rest, or moving) to the first single
        // support (or to rest over the final CMP when there is no step).
        let (p1, v1, t1) = if n > 0 {
            (after_start, w * (after_start - after_r), after_t0)
        } else {
            (r_final, Vector2::zeros(), t0 + timing.initial + timing.last)
        };
        self.push(Segment {
            t0,
            t1,
            piece: Piece::Cubic {
                p0: xi0,
                v0: xi0_dot,
                p1,
                v1,
            },
        });
        for (single, double) in pieces.iter().take(n) {
            self.push(*single);
            self.push(*double);
        }
        Ok(())
    }

    /// Plans one step forward from the DCM `xi0` at time `t0`, every CMP inside the
    /// support it is in (a push-recovery step, [`super::recovery`]): `step.hold` held
    /// while both feet carry the robot, then moved at a constant rate to the stance
    /// sole's `step.stance` while the swing foot unloads, held there through the single
    /// support; from the planned touch-down the DCM comes to rest over `step.rest` in
    /// `step.last` (a cubic, as a walk's last double support). Unlike [`DcmPlan::plan`],
    /// nothing is fitted backwards from the end: the DCM at the lift-off is where these
    /// CMPs take it, so a landing clipped to the leg's reach leaves the CMPs feasible and
    /// only the rest short.
    pub fn plan_step(&mut self, t0: f64, xi0: Vector2<f64>, step: &StepPlan) -> Result<(), DcmPlanError> {
        let valid = step.hold_s.is_finite()
            && step.hold_s >= 0.0
            && finite_positive(step.unload_s)
            && finite_positive(step.single_support_s)
            && finite_positive(step.last_s);
        if !valid || !t0.is_finite() {
            return Err(DcmPlanError::StepTiming([
                step.hold_s,
                step.unload_s,
                step.single_support_s,
                step.last_s,
            ]));
        }
        if [xi0, step.hold, step.stance, step.rest]
            .iter()
            .any(|p| !p.iter().all(|x| x.is_finite()))
        {
            return Err(DcmPlanError::NonFinite);
        }
        let w = self.omega;
        let t_unload = t0 + step.hold_s;
        let t_lift = t_unload + step.unload_s;
        let t_land = t_lift + step.single_support_s;
        let xi_unload = step.hold + (xi0 - step.hold) * (w * step.hold_s).exp();
        let r_dot = (step.stance - step.hold) / step.unload_s;
        let xi_lift = step_ramp(w, step.hold, r_dot, xi_unload, step.unload_s);
        let xi_land = step.stance + (xi_lift - step.stance) * (w * step.single_support_s).exp();
        self.start = t0;
        self.xi_start = xi0;
        self.xi_end = step.rest;
        self.len = 0;
        self.singles = 1;
        self.single[0] = (t_lift, t_land);
        if step.hold_s > 0.0 {
            self.push(Segment {
                t0,
                t1: t_unload,
                piece: Piece::Exponential {
                    r: step.hold,
                    xi_ref: xi0,
                    t_ref: t0,
                },
            });
        }
        self.push(Segment {
            t0: t_unload,
            t1: t_lift,
            piece: Piece::Ramp {
                r0: step.hold,
                r_dot,
                xi0: xi_unload,
            },
        });
        self.push(Segment {
            t0: t_lift,
            t1: t_land,
            piece: Piece::Exponential {
                r: step.stance,
                xi_ref: xi_lift,
                t_ref: t_lift,
            },
        });
        self.push(Segment {
            t0: t_land,
            t1: t_land + step.last_s,
            piece: Piece::Cubic {
                p0: xi_land,
                v0: w * (xi_land - step.stance),
                p1: step.rest,
                v1: Vector2::zeros(),
            },
        });
        Ok(())
    }

    fn push(&mut self, s: Segment) {
        self.segments[self.len] = s;
        self.len += 1;
    }

    /// When the plan starts and ends (the DCM at rest over the final CMP from then on), s.
    pub fn span(&self) -> (f64, f64) {
        (
            self.start,
            self.segments[..self.len].last().map_or(self.start, |s| s.t1),
        )
    }

    /// The single supports' time spans (lift-off to planned touch-down), in order.
    pub fn single_supports(&self) -> &[(f64, f64)] {
        &self.single[..self.singles]
    }

    /// The reference at time `t`: at rest where it starts before the plan, at rest over the
    /// final CMP after it.
    pub fn sample(&self, t: f64) -> DcmSample {
        let rest = |xi: Vector2<f64>| DcmSample {
            xi,
            xi_dot: Vector2::zeros(),
            cmp: xi,
        };
        let segments = &self.segments[..self.len];
        if segments.is_empty() || t < self.start {
            return rest(self.xi_start);
        }
        let i = segments.partition_point(|s| s.t1 <= t);
        let Some(seg) = segments.get(i) else {
            return rest(self.xi_end);
        };
        let w = self.omega;
        match seg.piece {
            Piece::Exponential { r, xi_ref, t_ref } => {
                let xi = r + (xi_ref - r) * (w * (t - t_ref)).exp();
                DcmSample {
                    xi,
                    xi_dot: w * (xi - r),
                    cmp: r,
                }
            }
            Piece::Ramp { r0, r_dot, xi0 } => {
                let xi = step_ramp(w, r0, r_dot, xi0, t - seg.t0);
                let cmp = r0 + r_dot * (t - seg.t0);
                DcmSample {
                    xi,
                    xi_dot: w * (xi - cmp),
                    cmp,
                }
            }
            Piece::Cubic { p0, v0, p1, v1 } => {
                let h = seg.t1 - seg.t0;
                let s = ((t - seg.t0) / h).clamp(0.0, 1.0);
                let (s2, s3) = (s * s, s * s * s);
                let xi = p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
                    + v0 * (h * (s3 - 2.0 * s2 + s))
                    + p1 * (3.0 * s2 - 2.0 * s3)
                    + v1 * (h * (s3 - s2));
                let xi_dot = p0 * ((6.0 * s2 - 6.0 * s) / h)
                    + v0 * (3.0 * s2 - 4.0 * s + 1.0)
                    + p1 * ((6.0 * s - 6.0 * s2) / h)
                    + v1 * (3.0 * s2 - 2.0 * s);
                DcmSample {
                    xi,
                    xi_dot,
                    cmp: xi - xi_dot / w,
                }
            }
        }
    }
}

/// A one-step plan's CMPs and timing ([`DcmPlan::plan_step`]), world, m and s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepPlan {
    /// The CMP while both feet carry the robot, held for `hold_s` (≥ 0).
    pub hold: Vector2<f64>,
    pub hold_s: f64,
    /// The CMP moves from `hold` to `stance` over `unload_s` (> 0), as the swing foot
    /// unloads.
    pub unload_s: f64,
    /// The stance sole's CMP through the single support of `single_support_s`.
    pub stance: Vector2<f64>,
    pub single_support_s: f64,
    /// Where the DCM comes to rest, `last_s` after the planned touch-down.
    pub rest: Vector2<f64>,
    pub last_s: f64,
}

/// A duration a plan can use: finite and positive.
fn finite_positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// The DCM `t` after it was at `xi0` with the CMP at `r0` moving at `r_dot`:
/// `ξ = r(t) + ṙ/ω + e^{ω t} (ξ₀ − r₀ − ṙ/ω)`.
fn step_ramp(w: f64, r0: Vector2<f64>, r_dot: Vector2<f64>, xi0: Vector2<f64>, t: f64) -> Vector2<f64> {
    let lead = r_dot / w;
    r0 + r_dot * t + lead + (xi0 - r0 - lead) * (w * t).exp()
}

/// The CoM reference the DCM drives, `ẋ = ω (ξ − x)`, integrated tick by tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComReference {
    pub position: Vector2<f64>,
}

impl ComReference {
    pub fn new(position: Vector2<f64>) -> ComReference {
        ComReference { position }
    }

    /// Advances `dt` towards `s.xi` (taken as constant over the step: the exact solution
    /// then), and returns the reference's position, velocity and acceleration,
    /// `ẍ = ω² (x − r)`.
    pub fn advance(&mut self, s: &DcmSample, omega: f64, dt: f64) -> [Vector2<f64>; 3] {
        self.position = s.xi + (self.position - s.xi) * (-omega * dt).exp();
        let x = self.position;
        [x, omega * (s.xi - x), omega * omega * (x - s.cmp)]
    }
}
