//! The two rigid bodies of the truth model, eqs. (1)-(8).

use super::quat::kinematics;
use crate::lanes::{Real, c, gather};
use nalgebra::{Matrix3, Quaternion, Vector3, Vector6};

/// Why a 3x3 matrix is not the inertia tensor of a rigid body.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InertiaError {
    #[error("has a non-finite entry")]
    NonFinite,
    #[error("is not symmetric (J[{i}][{j}] = {a} but J[{j}][{i}] = {b})")]
    NotSymmetric { i: usize, j: usize, a: f64, b: f64 },
    #[error("is not positive definite (principal moments {0:?} kg m^2)")]
    NotPositiveDefinite([f64; 3]),
    #[error(
        "violates the triangle inequality of a rigid body: principal moments {0:?} kg m^2 need \
         J1 + J2 >= J3 for every ordering"
    )]
    Triangle([f64; 3]),
}

/// [kg m^2] A validated inertia tensor about the mass centre, in the body frame: symmetric,
/// positive definite, and with principal moments that satisfy the triangle inequality, so
/// that it is the inertia of a realisable rigid body. The inverse is precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    j: Matrix3<f64>,
    j_inv: Matrix3<f64>,
}

impl Inertia {
    /// Validate `j` [kg m^2]. Symmetry is checked to 1e-9 relative to the largest entry.
    pub fn new(j: Matrix3<f64>) -> Result<Self, InertiaError> {
        if j.iter().any(|x| !x.is_finite()) {
            return Err(InertiaError::NonFinite);
        }
        let scale = j.amax().max(f64::MIN_POSITIVE);
        for (i, k) in [(0, 1), (0, 2), (1, 2)] {
            if (j[(i, k)] - j[(k, i)]).abs() > 1e-9 * scale {
                return Err(InertiaError::NotSymmetric { i, j: k, a: j[(i, k)], b: j[(k, i)] });
            }
        }
        let j = (j + j.transpose()) * 0.5;
        let mut p: [f64; 3] = j.symmetric_eigenvalues().into();
        p.sort_by(f64::total_cmp);
        if p[0] <= 0.0 {
            return Err(InertiaError::NotPositiveDefinite(p));
        }
        // Sorted ascending, the only ordering that can fail is p0 + p1 < p2. A tolerance
        // keeps the limiting flat-plate case (p0 + p1 == p2) acceptable despite rounding.
        if p[0] + p[1] < p[2] * (1.0 - 1e-12) {
            return Err(InertiaError::Triangle(p));
        }
        let j_inv = j.try_inverse().ok_or(InertiaError::NotPositiveDefinite(p))?;
        Ok(Self { j, j_inv })
    }

    /// [kg m^2] The tensor.
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.j
    }

    /// [1/(kg m^2)] Its inverse.
    pub fn inverse(&self) -> &Matrix3<f64> {
        &self.j_inv
    }

    /// [kg m^2] `theta = [J11, J22, J33, J23, J13, J12]`, the parameter vector of eq. (36).
    pub fn theta(&self) -> Vector6<f64> {
        let j = &self.j;
        Vector6::new(j[(0, 0)], j[(1, 1)], j[(2, 2)], j[(1, 2)], j[(0, 2)], j[(0, 1)])
    }
}

/// The state of one rigid body, in the paper's mixed convention (NOTES): the inertial
/// position and velocity of the mass centre are written in the body's own frame. `T` is
/// `f64` for one scenario, or a lane type carrying several (`crate::lanes`).
#[derive(Debug, Clone, Copy)]
pub struct BodyState<T = f64> {
    /// [m] inertial position of the mass centre, body-frame components (`r` or `r_t`)
    pub r_b: Vector3<T>,
    /// [m/s] inertial velocity of the mass centre, body-frame components (`v` or `v_t`)
    pub v_b: Vector3<T>,
    /// [-] attitude, body to inertial, scalar-last unit quaternion (`[q, s]`)
    pub q_bi: Quaternion<T>,
    /// [rad/s] body rate relative to inertial, body frame (`w` or `w_t`)
    pub w_b: Vector3<T>,
}

impl<T: Real> BodyState<T> {
    /// `self + h d`, component-wise (used by the integrator's stages).
    #[inline(always)]
    pub fn add_scaled(&self, d: &Self, h: f64) -> Self {
        let h = c::<T>(h);
        Self {
            r_b: self.r_b + d.r_b * h,
            v_b: self.v_b + d.v_b * h,
            q_bi: self.q_bi + d.q_bi * h,
            w_b: self.w_b + d.w_b * h,
        }
    }

    /// Bit `i` set where every component of lane `i` is finite. Branch-free: `x * 0` is 0
    /// for a finite `x` and NaN for an infinite or NaN one, so the sum is 0 exactly when
    /// all are finite (a chained iterator with an early exit cost 9% of a run's
    /// instructions).
    #[inline(always)]
    pub fn finite_lanes(&self) -> u32 {
        let z = T::zero();
        ((self.r_b * z).sum() + (self.v_b * z).sum() + (self.q_bi.coords * z).sum() + (self.w_b * z).sum()).zero_lanes()
    }

    /// Lane `i` from `self` where bit `i` of `mask` is set, else from `other`.
    #[inline(always)]
    pub fn blend(&self, mask: u32, other: &Self) -> Self {
        let b = |a: T, o: T| T::blend(mask, a, o);
        Self {
            r_b: self.r_b.zip_map(&other.r_b, b),
            v_b: self.v_b.zip_map(&other.v_b, b),
            q_bi: Quaternion::from(self.q_bi.coords.zip_map(&other.q_bi.coords, b)),
            w_b: self.w_b.zip_map(&other.w_b, b),
        }
    }

    /// At rest at the origin, attitude the identity (on every lane).
    pub fn rest() -> Self {
        Self { r_b: Vector3::zeros(), v_b: Vector3::zeros(), q_bi: Quaternion::identity(), w_b: Vector3::zeros() }
    }

    /// The states of `T::LANES` bodies, lane `i` from `each(i)`.
    pub fn gather(each: impl Fn(usize) -> BodyState<f64>) -> Self {
        Self {
            r_b: gather(|i| each(i).r_b),
            v_b: gather(|i| each(i).v_b),
            q_bi: Quaternion::from(gather(|i| each(i).q_bi.coords)),
            w_b: gather(|i| each(i).w_b),
        }
    }
}

impl PartialEq for BodyState<f64> {
    fn eq(&self, o: &Self) -> bool {
        self.r_b == o.r_b && self.v_b == o.v_b && self.q_bi == o.q_bi && self.w_b == o.w_b
    }
}

impl BodyState<f64> {
    /// True when every component is finite.
    #[inline(always)]
    pub fn is_finite(&self) -> bool {
        self.finite_lanes() == 1
    }
}

/// Mass properties of one rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// [kg] mass
    pub mass_kg: f64,
    /// [kg m^2] inertia about the mass centre, body frame
    pub inertia: Inertia,
}

/// What the equations of motion of one body use of its mass properties, on lanes: the
/// mass, the inertia and its inverse (precomputed once per run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyParams<T = f64> {
    /// [kg] mass
    pub mass_kg: T,
    /// [kg m^2] inertia about the mass centre, body frame
    pub j: Matrix3<T>,
    /// [1/(kg m^2)] its inverse
    pub j_inv: Matrix3<T>,
}

impl<T: Real> BodyParams<T> {
    /// The parameters of `T::LANES` bodies, lane `i` from `each(i)`.
    pub fn gather(each: impl Fn(usize) -> MassProperties) -> Self {
        Self {
            mass_kg: T::from_lanes(|i| each(i).mass_kg),
            j: gather(|i| *each(i).inertia.matrix()),
            j_inv: gather(|i| *each(i).inertia.inverse()),
        }
    }
}

/// Rigid-body equations of motion, eqs. (1)-(4) (and, with zero force and torque, the
/// target's eqs. (5)-(8)). `f_b` [N] and `tau_b` [N m] are the total applied force and
/// torque in the body frame (control plus disturbance).
#[inline(always)]
pub fn body_derivative<T: Real>(
    p: &BodyParams<T>,
    x: &BodyState<T>,
    f_b: &Vector3<T>,
    tau_b: &Vector3<T>,
) -> BodyState<T> {
    let w = &x.w_b;
    BodyState {
        r_b: x.v_b - w.cross(&x.r_b),                  // eq. (1)
        q_bi: kinematics(&x.q_bi, w),                  // eq. (2)
        v_b: -w.cross(&x.v_b) + f_b / p.mass_kg,       // eq. (3)
        w_b: p.j_inv * (-w.cross(&(p.j * w)) + tau_b), // eq. (4)
    }
}

/// [kg m^2/s] Angular momentum of a body in inertial components, `R(Q) J w`.
pub fn angular_momentum_inertial(mp: &MassProperties, x: &BodyState) -> Vector3<f64> {
    super::quat::rot_body_to_inertial(&x.q_bi) * (mp.inertia.matrix() * x.w_b)
}

/// [J] Rotational kinetic energy `1/2 w^T J w`.
pub fn rotational_energy(mp: &MassProperties, x: &BodyState) -> f64 {
    0.5 * x.w_b.dot(&(mp.inertia.matrix() * x.w_b))
}

/// Renormalise the attitude quaternion after a step (the integrator does not preserve
/// the unit norm exactly).
#[inline(always)]
pub fn renormalise<T: Real>(x: &mut BodyState<T>) {
    x.q_bi = x.q_bi.normalize();
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn paper_j() -> Matrix3<f64> {
        Matrix3::new(75.0, -28.1, -28.1, -28.1, 75.0, -28.1, -28.1, -28.1, 75.0)
    }

    #[test]
    fn paper_inertias_are_valid() {
        let j = Inertia::new(paper_j()).unwrap();
        assert!((j.matrix() * j.inverse() - Matrix3::identity()).norm() < 1e-13);
        Inertia::new(Matrix3::from_diagonal(&Vector3::new(50.0, 275.0, 275.0))).unwrap();
    }

    #[test]
    fn invalid_inertias_are_rejected_with_the_reason() {
        let mut asym = paper_j();
        asym[(0, 1)] = -20.0;
        assert!(matches!(Inertia::new(asym), Err(InertiaError::NotSymmetric { .. })));
        let not_pd = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(Inertia::new(not_pd), Err(InertiaError::NotPositiveDefinite(_))));
        let rod = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0));
        assert!(matches!(Inertia::new(rod), Err(InertiaError::Triangle(_))));
        let plate = Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0));
        assert!(Inertia::new(plate).is_ok());
        let mut nan = paper_j();
        nan[(2, 2)] = f64::NAN;
        assert_eq!(Inertia::new(nan), Err(InertiaError::NonFinite));
    }

    #[test]
    fn l_of_b_theta_is_j_b() {
        let j = Inertia::new(paper_j()).unwrap();
        for b in [Vector3::new(0.3, -1.2, 2.0), Vector3::new(1.0, 0.0, 0.0), Vector3::new(-0.7, 0.4, 0.1)] {
            let lhs = super::super::quat::l_matrix(&b) * j.theta();
            assert!((lhs - j.matrix() * b).norm() < 1e-12);
        }
    }
}
