//! The relative errors of eqs. (13)-(16), computed from the two truth states, and the
//! paper's relative-motion model (19)-(22), kept only as a test oracle.

use super::body::{BodyState, MassProperties};
use super::quat::{attitude_error, kinematics, rot_body_to_inertial, skew};
use crate::lanes::Real;
use nalgebra::{Matrix3, Quaternion, Vector3};

/// The response errors of eqs. (13)-(16), all in chaser-body components.
#[derive(Debug, Clone, Copy)]
pub struct RelativeErrors<T = f64> {
    /// [-] `Q_e = Q_t^* (x) Q`, eq. (13) with the typo fixed; scalar-last
    pub q_e: Quaternion<T>,
    /// [-] `N = R(Q_e)^T`: target-frame components to chaser-frame components
    pub n: Matrix3<T>,
    /// [m] `r_e = r - N r_pt`, eq. (14): chaser mass centre minus docking point
    pub r_e: Vector3<T>,
    /// [rad/s] `w_e = w - N w_t`, eq. (15)
    pub w_e: Vector3<T>,
    /// [m/s] `v_e = v - N v_pt`, eq. (16)
    pub v_e: Vector3<T>,
}

impl PartialEq for RelativeErrors<f64> {
    fn eq(&self, o: &Self) -> bool {
        self.q_e == o.q_e && self.n == o.n && self.r_e == o.r_e && self.w_e == o.w_e && self.v_e == o.v_e
    }
}

/// Eqs. (9), (10), (13)-(16) from the chaser state, the target state and the docking
/// offset `p_t_t` [m] (target frame).
#[inline(always)]
pub fn relative_errors<T: Real>(chaser: &BodyState<T>, target: &BodyState<T>, p_t_t: &Vector3<T>) -> RelativeErrors<T> {
    let q_e = attitude_error(&target.q_bi, &chaser.q_bi);
    let n = rot_body_to_inertial(&q_e).transpose();
    let r_pt = p_t_t + target.r_b; // eq. (9)
    let v_pt = target.w_b.cross(p_t_t) + target.v_b; // eq. (10)
    RelativeErrors { q_e, n, r_e: chaser.r_b - n * r_pt, w_e: chaser.w_b - n * target.w_b, v_e: chaser.v_b - n * v_pt }
}

/// Time derivatives of the errors according to the paper's relative-motion model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeRates {
    /// [1/s] eq. (19)
    pub q_e_dot: Quaternion<f64>,
    /// [m/s] eq. (20)
    pub r_e_dot: Vector3<f64>,
    /// [rad/s^2] eq. (21)
    pub w_e_dot: Vector3<f64>,
    /// [m/s^2] eq. (22), corrected (NOTES typo 3)
    pub v_e_dot: Vector3<f64>,
}

/// Eqs. (19)-(22) of the paper, evaluated from the chaser's own state and the errors.
///
/// Not used as the plant: the truth model is the two rigid bodies. These equations are
/// checked against finite differences of the truth, which also checks the derivation.
/// Eq. (22) is the corrected form of NOTES typo 3:
/// `m v_e_dot = -m w^x v_e - m (w - w_e)^x (w - w_e)^x N p_t + m N p_t^x w_t_dot + f + d_f`
/// with `w_t_dot = -J_t^{-1} w_t^x J_t w_t` and `w_t = N^T (w - w_e)`.
/// `f_b`, `tau_b` are the total force [N] and torque [N m] on the chaser (control plus
/// disturbance), chaser frame.
pub fn relative_rates(
    chaser_mp: &MassProperties,
    target_mp: &MassProperties,
    chaser: &BodyState,
    e: &RelativeErrors,
    p_t_t: &Vector3<f64>,
    f_b: &Vector3<f64>,
    tau_b: &Vector3<f64>,
) -> RelativeRates {
    let w = &chaser.w_b;
    let j = chaser_mp.inertia.matrix();
    let jt = target_mp.inertia.matrix();
    let n = &e.n;
    let w_rel = w - e.w_e; // = N w_t
    let w_t = n.transpose() * w_rel;
    let w_t_dot = -(target_mp.inertia.inverse() * w_t.cross(&(jt * w_t))); // eq. (18)
    let j_w_e_dot = -w.cross(&(j * w)) - j * w.cross(&e.w_e)
        + j * n * target_mp.inertia.inverse() * (w_t.cross(&(jt * w_t)))
        + tau_b; // eq. (21)
    let m = chaser_mp.mass_kg;
    let m_v_e_dot =
        -m * w.cross(&e.v_e) - m * skew(&w_rel) * skew(&w_rel) * (n * p_t_t) + m * n * p_t_t.cross(&w_t_dot) + f_b; // eq. (22), corrected
    RelativeRates {
        q_e_dot: kinematics(&e.q_e, &e.w_e), // eq. (19)
        r_e_dot: e.v_e - w.cross(&e.r_e),    // eq. (20)
        w_e_dot: chaser_mp.inertia.inverse() * j_w_e_dot,
        v_e_dot: m_v_e_dot / m,
    }
}
