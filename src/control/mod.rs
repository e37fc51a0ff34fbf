//! The two controllers of the paper, behind one trait, and their gain validation.
//!
//! A controller sees only a [`Measurement`]: what Assumption 2 lets the chaser measure,
//! plus the known docking offset `p_t` it was built with. It never sees the truth model's
//! mass, inertias or the target's own states.

pub mod aft;
pub mod pd_hinf;

pub use aft::{Aft, AftGains, AftInitialEstimates};
pub use pd_hinf::{PdHinf, PdHinfGains};

use crate::integrate::OdeState;
use crate::lanes::Real;
use nalgebra::{Matrix3, Quaternion, Vector3};

/// What the chaser measures (Assumption 2): its own state and the relative errors (on
/// lanes: `crate::lanes`).
#[derive(Debug, Clone, Copy)]
pub struct Measurement<T = f64> {
    /// [s] time since the start of the manoeuvre (the same on every lane)
    pub t_s: f64,
    /// [m] chaser position, chaser frame (`r`)
    pub r_b: Vector3<T>,
    /// [m/s] chaser velocity, chaser frame (`v`)
    pub v_b: Vector3<T>,
    /// [-] chaser attitude, scalar-last (`[q, s]`)
    pub q_bi: Quaternion<T>,
    /// [rad/s] chaser body rate, chaser frame (`w`)
    pub w_b: Vector3<T>,
    /// [-] attitude error `[q_e, s_e]`, eq. (13)
    pub q_e: Quaternion<T>,
    /// [-] `N = R(Q_e)^T`, a function of the measured `Q_e` (computed once per evaluation)
    pub n: Matrix3<T>,
    /// [m] position error, eq. (14), chaser frame
    pub r_e: Vector3<T>,
    /// [m/s] velocity error, eq. (16), chaser frame
    pub v_e: Vector3<T>,
    /// [rad/s] rate error, eq. (15), chaser frame
    pub w_e: Vector3<T>,
}

/// A commanded force and torque, chaser-body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench<T: nalgebra::Scalar = f64> {
    /// [N] control force, chaser body frame
    pub f_b: Vector3<T>,
    /// [N m] control torque, chaser body frame
    pub tau_b: Vector3<T>,
}

/// Number of adaptive estimates of the AFT controller: theta (6), m, vartheta, eta, c1, c2.
pub const N_ESTIMATES: usize = 11;

/// A controller: a command law plus the derivative of its own adaptive state, which the
/// integrator carries together with the plant. `T` is the lane type (`f64` for one
/// scenario); the gains are plain `f64`, the same on every lane.
pub trait Controller<T: Real = f64> {
    /// The controller's internal state (empty for a static law).
    type Adaptive: OdeState;
    /// The adaptive state at `t = 0`.
    fn initial(&self) -> Self::Adaptive;
    /// The command for measurement `m` and adaptive state `a`, with `a`'s time derivative.
    fn command(&self, m: &Measurement<T>, a: &Self::Adaptive) -> (Wrench<T>, Self::Adaptive);
    /// `chi(t)` and the adaptive estimates of lane `lane`, for traces; `None` where not
    /// defined.
    fn diagnostics(&self, _t_s: f64, _a: &Self::Adaptive, _lane: usize) -> Option<(f64, [f64; N_ESTIMATES])> {
        None
    }
}

/// One condition that a set of gains violates.
#[derive(Debug, Clone, PartialEq)]
pub struct GainViolation {
    /// the gain (or product of gains) at fault, e.g. `b1*b2`
    pub field: String,
    /// its value
    pub value: f64,
    /// the condition it must meet, e.g. `>= 1 (Theorem 1)`
    pub rule: &'static str,
}

impl std::fmt::Display for GainViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {} must be {}", self.field, self.value, self.rule)
    }
}

/// Which controller, with its gains: the controller-side input of one run.
// Plain gain sets copied into each run; boxing the larger one would allocate per run.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerSpec {
    Aft { gains: AftGains, initial: AftInitialEstimates },
    PdHinf { gains: PdHinfGains },
}

/// The two controller kinds, as named in files and in runs.parquet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControllerKind {
    Aft,
    PdHinf,
}

impl ControllerKind {
    /// The name used in campaign files and in the `controller` column.
    pub fn name(self) -> &'static str {
        match self {
            Self::Aft => "aft",
            Self::PdHinf => "pd_hinf",
        }
    }
    /// The name used in tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Aft => "AFT",
            Self::PdHinf => "PD-H∞",
        }
    }
}

impl ControllerSpec {
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::Aft { .. } => ControllerKind::Aft,
            Self::PdHinf { .. } => ControllerKind::PdHinf,
        }
    }

    /// The gains by name, in declaration order.
    pub fn named_gains(&self) -> Vec<(&'static str, f64)> {
        match self {
            Self::Aft { gains, .. } => gains.named().to_vec(),
            Self::PdHinf { gains } => gains.named().to_vec(),
        }
    }

    /// Set gain `name`; `false` if this controller has no such gain.
    pub fn set_gain(&mut self, name: &str, value: f64) -> bool {
        match self {
            Self::Aft { gains, .. } => gains.set(name, value),
            Self::PdHinf { gains } => gains.set(name, value),
        }
    }

    /// Every condition of Theorem 1 (AFT) or of positivity (PD-H∞) that the gains break.
    pub fn violations(&self) -> Vec<GainViolation> {
        match self {
            Self::Aft { gains, .. } => gains.violations(),
            Self::PdHinf { gains } => gains.violations(),
        }
    }

    /// [s] The largest RK4 step that is stable for the stiffest linear leakage term of
    /// the adaptive laws, with the law it comes from; `None` for a static controller.
    pub fn max_stable_step(&self) -> Option<(f64, String)> {
        match self {
            Self::Aft { gains, .. } => Some(gains.max_stable_step()),
            Self::PdHinf { .. } => None,
        }
    }
}
