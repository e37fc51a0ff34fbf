//! Scalar-last Hamilton quaternions and the small matrix helpers the paper uses.
//!
//! Convention (paper NOTES): `Q = [q1, q2, q3, s]`, Hamilton product, and `Q` rotates
//! body-frame components into the inertial frame. nalgebra's [`Quaternion`] stores its
//! coordinates scalar-last (`coords = [i, j, k, w]`) and multiplies in Hamilton order, so
//! it is used directly; the rotation matrix is written out from the paper's formula so
//! that the tests can check it against nalgebra's own as an independent oracle.

use crate::lanes::{Real, c};
use crate::transcendental;
use nalgebra::{Matrix3, Matrix3x6, Quaternion, Vector3};

/// Skew-symmetric cross-product matrix `a^x`, so that `a^x b = a x b`.
#[inline(always)]
pub fn skew<T: Real>(a: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -a.z, a.y, a.z, z, -a.x, -a.y, a.x, z)
}

/// `R(Q) = (s^2 - q.q) I + 2 q q^T + 2 s q^x`: body-frame components to inertial.
#[inline(always)]
pub fn rot_body_to_inertial<T: Real>(q: &Quaternion<T>) -> Matrix3<T> {
    let v = q.imag();
    let s = q.w;
    let two = c::<T>(2.0);
    Matrix3::identity() * (s * s - v.dot(&v)) + v * v.transpose() * two + skew(&v) * (two * s)
}

/// Attitude kinematics, eqs. (2) and (6): `Q_dot = 1/2 Q (x) [w, 0]`, with `w` the body
/// rate in the body frame [rad/s].
#[inline(always)]
pub fn kinematics<T: Real>(q: &Quaternion<T>, w_b: &Vector3<T>) -> Quaternion<T> {
    q * Quaternion::from_parts(T::zero(), *w_b) * c::<T>(0.5)
}

/// Attitude error of eq. (13), `Q_e = Q_t^* (x) Q`, with the printed typo fixed: the vector
/// part is `s_t q - s q_t - q_t^x q` (the paper prints `s_t q - s_t q_t - ...`).
#[inline(always)]
pub fn attitude_error<T: Real>(q_ti: &Quaternion<T>, q_bi: &Quaternion<T>) -> Quaternion<T> {
    q_ti.conjugate() * q_bi
}

/// `sig^alpha(b)`: component-wise `sign(b_i) |b_i|^alpha` (paper notation section), by
/// the kernel of [`crate::transcendental::sig_alpha`] (the same bits on every lane type).
#[inline(always)]
pub fn sig<T: Real>(b: &Vector3<T>, alpha: f64) -> Vector3<T> {
    Vector3::new(
        transcendental::sig_alpha(b.x, alpha),
        transcendental::sig_alpha(b.y, alpha),
        transcendental::sig_alpha(b.z, alpha),
    )
}

/// Component-wise `tanh(beta b)`, by [`crate::transcendental::tanh`].
#[inline(always)]
pub fn tanh_vec<T: Real>(b: &Vector3<T>, beta: f64) -> Vector3<T> {
    let k = c::<T>(beta);
    Vector3::new(transcendental::tanh(k * b.x), transcendental::tanh(k * b.y), transcendental::tanh(k * b.z))
}

/// The regressor `L(b)` of the notation section, with `L(b) theta = J b` for
/// `theta = [J11, J22, J33, J23, J13, J12]`.
#[inline(always)]
pub fn l_matrix<T: Real>(b: &Vector3<T>) -> Matrix3x6<T> {
    let z = T::zero();
    Matrix3x6::new(
        b.x, z, z, z, b.z, b.y, //
        z, b.y, z, b.z, z, b.x, //
        z, z, b.z, b.y, b.x, z,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector4};

    fn sample_quats() -> Vec<Quaternion<f64>> {
        [
            [0.06, 0.69, 0.06, -0.72],
            [0.2, 0.1, 0.3, -0.93],
            [0.0, 0.0, 0.0, 1.0],
            [-0.5, 0.5, -0.5, 0.5],
            [0.9, -0.1, 0.3, 0.2],
        ]
        .iter()
        .map(|c| Quaternion::from(Vector4::from_column_slice(c)).normalize())
        .collect()
    }

    #[test]
    fn rotation_matrix_matches_nalgebra_and_is_orthonormal() {
        for q in sample_quats() {
            let r = rot_body_to_inertial(&q);
            let reference = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
            assert!((r - reference.matrix()).norm() < 1e-14);
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn hamilton_product_composes_rotations() {
        let qs = sample_quats();
        for a in &qs {
            for b in &qs {
                let lhs = rot_body_to_inertial(&(a * b));
                let rhs = rot_body_to_inertial(a) * rot_body_to_inertial(b);
                assert!((lhs - rhs).norm() < 1e-13);
            }
        }
    }

    #[test]
    fn error_quaternion_matches_eq13_corrected_and_n_is_rt_rt() {
        let qs = sample_quats();
        for q_t in &qs {
            for q in &qs {
                let q_e = attitude_error(q_t, q);
                // Corrected eq. (13), written out component-wise.
                let (qv, s) = (q.imag(), q.w);
                let (qtv, st) = (q_t.imag(), q_t.w);
                let vec = qv * st - qtv * s - skew(&qtv) * qv;
                let scal = st * s + qtv.dot(&qv);
                assert!((q_e.imag() - vec).norm() < 1e-15);
                assert!((q_e.w - scal).abs() < 1e-15);
                // N = R(Q_e)^T, written with the paper's formula, equals R(Q)^T R(Q_t).
                let (qe, se) = (q_e.imag(), q_e.w);
                let n =
                    Matrix3::identity() * (se * se - qe.dot(&qe)) + qe * qe.transpose() * 2.0 - skew(&qe) * (2.0 * se);
                let reference = rot_body_to_inertial(q).transpose() * rot_body_to_inertial(q_t);
                assert!((n - reference).norm() < 1e-14);
                assert!((n - rot_body_to_inertial(&q_e).transpose()).norm() < 1e-14);
            }
        }
    }

    #[test]
    fn printed_eq13_differs_from_the_product() {
        // The typo is real: with s != s_t the printed vector part is not Q_t^* (x) Q.
        let qs = sample_quats();
        let (q, q_t) = (qs[0], qs[1]);
        let printed = q.imag() * q_t.w - q_t.imag() * q_t.w - skew(&q_t.imag()) * q.imag();
        assert!((printed - attitude_error(&q_t, &q).imag()).norm() > 1e-3);
    }

    #[test]
    fn kinematics_matches_eq2_component_form() {
        let w = Vector3::new(0.3, -0.2, 0.5);
        for q in sample_quats() {
            let d = kinematics(&q, &w);
            let (v, s) = (q.imag(), q.w);
            let dv = (skew(&v) + Matrix3::identity() * s) * w * 0.5;
            let ds = -0.5 * v.dot(&w);
            assert!((d.imag() - dv).norm() < 1e-15);
            assert!((d.w - ds).abs() < 1e-15);
            // The derivative is tangent to the unit sphere.
            assert!(q.coords.dot(&d.coords).abs() < 1e-15);
        }
    }

    #[test]
    fn skew_identities() {
        let a = Vector3::new(1.0, -2.0, 0.5);
        let b = Vector3::new(0.3, 0.7, -1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
        assert!((skew(&a) * a).norm() < 1e-15);
        assert!((skew(&a) * b + skew(&b) * a).norm() < 1e-15);
        // N sigma^x = (N sigma)^x N for a rotation N (used to derive eq. 17).
        let n = rot_body_to_inertial(&sample_quats()[3]);
        assert!((n * skew(&a) - skew(&(n * a)) * n).norm() < 1e-14);
    }

    #[test]
    fn attitude_term_of_eq23_simplifies() {
        // (q_e^x + s_e I)^T q_e = s_e q_e (NOTES).
        for q in sample_quats() {
            let (v, s) = (q.imag(), q.w);
            let lhs = (skew(&v) + Matrix3::identity() * s).transpose() * v;
            assert!((lhs - v * s).norm() < 1e-15);
        }
    }

    #[test]
    fn sig_is_odd_and_matches_powf() {
        let b = Vector3::new(-0.25, 0.0, 4.0);
        let s = sig(&b, 0.6);
        assert_eq!(s.y, 0.0);
        assert!((s.x + 0.25f64.powf(0.6)).abs() < 1e-15);
        assert!((s.z - 4.0f64.powf(0.6)).abs() < 1e-15);
        assert!((sig(&-b, 0.6) + s).norm() < 1e-15);
    }
}
