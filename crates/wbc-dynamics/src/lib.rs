//! Rigid-body dynamics of floating-base robots (the iCub) from URDF.
//!
//! Organised like Pinocchio: a [`Model`] is built once and never changes; a [`Data`] holds
//! every buffer, sized once; each algorithm is a free function over `(&Model, &mut Data,
//! inputs)` in a file of its own. Nothing allocates after [`Data::new`].
//!
//! The mass matrix is factored along the kinematic tree ([`cholesky::mass_matrix_ltl`],
//! Featherstone's `M = LᵀL`, no fill-in): forward dynamics and the controller's hierarchy
//! solve with it instead of a dense factor.
//!
//! # Conventions
//!
//! * **Configuration** `q` (length `7 + n`): base position in world `(x, y, z)`, base
//!   orientation as a unit quaternion **`(x, y, z, w)`** (Pinocchio's order), then the
//!   joint positions.
//! * **Velocity** `ν` (length `6 + n`): base linear velocity of the base origin and base
//!   angular velocity, **both in base (body) axes** (Pinocchio's `LOCAL`), then joint
//!   velocities. Accelerations likewise. [`configuration`] converts to and from the
//!   **mixed** convention (world axes) used by the iCub controllers.
//! * **Joint order**: depth-first from the URDF root link, sibling joints in byte order of
//!   their names (what urdfdom, hence Pinocchio, does). Fixed joints are merged into their
//!   parent body; joints of a reduced model that are locked likewise.
//! * **Six-vectors**: linear part first. Frame Jacobians and frame velocities are in the
//!   world-aligned frame at the frame origin (Pinocchio's `LOCAL_WORLD_ALIGNED`); `J̇ν` is
//!   the classical acceleration of the frame origin.
//! * **Gravity** `[0, 0, −9.81]` m/s², world z up.
//! * **Momentum** about the centre of mass, world axes, linear first.
//! * A `continuous` joint is a revolute joint with infinite limits and **one** coordinate
//!   (Pinocchio uses `(cos θ, sin θ)`).

pub mod centroidal;
pub mod cholesky;
pub mod com;
pub mod configuration;
pub mod contact_frames;
pub mod crba;
pub mod data;
pub mod error;
pub mod forward_dynamics;
pub mod frames;
pub mod jacobian;
pub mod kinematics;
pub mod model;
pub mod rnea;
pub mod sincos;
pub mod spatial;
pub mod urdf;

pub use centroidal::{ccrba, ccrba_from_kinematics, centroidal_momentum_bias};
pub use com::{center_of_mass, com_jacobian, com_velocity};
pub use configuration::{integrate, VelocityConvention};
pub use contact_frames::{check_sole_frame, check_sole_frames};
pub use crba::{crba, crba_from_composite_inertias, crba_from_kinematics};
pub use data::Data;
pub use error::ModelError;
pub use forward_dynamics::forward_dynamics;
pub use frames::{
    frame_classical_acceleration_bias, frame_placement, frame_velocity, update_frame_placement,
};
pub use jacobian::frame_jacobian;
pub use kinematics::{
    forward_kinematics, forward_kinematics_chain, forward_kinematics_placements, forward_kinematics_velocity,
    joint_jacobians, world_inertias,
};
pub use model::{Frame, FrameId, FrameKind, Model};
pub use rnea::{generalized_gravity, nonlinear_effects, nonlinear_effects_from_kinematics, rnea};
pub use urdf::{JointKind, JointLimits, SensorKind, UrdfOptions};
