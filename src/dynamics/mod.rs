//! Truth model: the chaser and the torque-free target as two rigid bodies (eqs. 1-8),
//! the relative errors (13)-(16), the paper's relative equations (19)-(22) as an oracle,
//! and the disturbances of the two simulation cases. Pure numerics.

pub mod body;
pub mod disturbance;
pub mod quat;
pub mod relative;

pub use body::{BodyState, Inertia, InertiaError, MassProperties};
pub use disturbance::{Disturbance, DisturbanceModel, Harmonic};
pub use relative::{RelativeErrors, relative_errors};
