//! What every controller shares: the measurement it sees, the wrench it commands, the
//! trait behind both laws, and a broken gain condition.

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
    /// The adaptive state one control period `period_s` [s] after `a`, whose derivative
    /// `a_dot` was evaluated at the control instant and is held over the period
    /// (sampled-data flight software). The default is forward Euler, exact for a static
    /// law's empty state; a law with stiff linear leakage overrides it with the exact
    /// exponential update of that part.
    fn hold_update(&self, a: &Self::Adaptive, a_dot: &Self::Adaptive, period_s: f64) -> Self::Adaptive {
        a.add_scaled(a_dot, period_s)
    }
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
