//! The two controllers of the paper, behind one trait, and their gain validation.
//!
//! A controller sees only a [`Measurement`]: what Assumption 2 lets the chaser measure,
//! plus the known docking offset `p_t` it was built with. It never sees the truth model's
//! mass, inertias or the target's own states.

pub mod aft;
mod law;
pub mod pd_hinf;
mod spec;

pub use aft::{Aft, AftGains, AftInitialEstimates};
pub use law::{Controller, GainViolation, Measurement, N_ESTIMATES, Wrench};
pub use pd_hinf::{PdHinf, PdHinfGains};
pub use spec::{ControllerKind, ControllerSpec};
