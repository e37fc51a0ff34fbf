//! The PD-type H-infinity baseline of section 4 (Kasiri and Fani Saberi, 2023).

use super::law::{Controller, GainViolation, Measurement, Wrench};
use crate::dynamics::quat::skew;
use crate::lanes::{Real, c};
use nalgebra::{Matrix3, SVector};

/// Gains of the PD-type H-infinity controller
/// `f = -(1/a2)(k_p1 r_e + K_d1 v_e)`, `tau = -(1/b3)(K_qe q_e + K_d2 w_e)`,
/// `K_qe = (s_e I - q_e^x) K_p2 + k_p3 (1 - s_e) I`. The paper's matrix gains are
/// multiples of the identity; the scalars are stored. `Default` is the paper's set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdHinfGains {
    pub a2: f64,
    pub b3: f64,
    /// [N/m]
    pub kp1: f64,
    /// [N s/m]
    pub kd1: f64,
    /// [N m]
    pub kp2: f64,
    /// [N m]
    pub kp3: f64,
    /// [N m s/rad]
    pub kd2: f64,
}

impl Default for PdHinfGains {
    fn default() -> Self {
        Self { a2: 1.0, b3: 1.0, kp1: 500.0, kd1: 500.0, kp2: 700.0, kp3: 50.0, kd2: 300.0 }
    }
}

impl PdHinfGains {
    pub fn named(&self) -> [(&'static str, f64); 7] {
        [
            ("a2", self.a2),
            ("b3", self.b3),
            ("kp1", self.kp1),
            ("kd1", self.kd1),
            ("kp2", self.kp2),
            ("kp3", self.kp3),
            ("kd2", self.kd2),
        ]
    }

    /// Set the gain named `name` (a name of [`PdHinfGains::named`]); `false` if there is
    /// none.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        let slot = match name {
            "a2" => &mut self.a2,
            "b3" => &mut self.b3,
            "kp1" => &mut self.kp1,
            "kd1" => &mut self.kd1,
            "kp2" => &mut self.kp2,
            "kp3" => &mut self.kp3,
            "kd2" => &mut self.kd2,
            _ => return false,
        };
        *slot = value;
        true
    }

    /// Every gain must be finite and positive (`kp3` may be zero): the PD law is only
    /// stabilising with positive stiffness and damping.
    pub fn violations(&self) -> Vec<GainViolation> {
        self.named()
            .into_iter()
            .filter_map(|(name, v)| {
                let (ok, rule) = if name == "kp3" {
                    (v.is_finite() && v >= 0.0, "finite and >= 0")
                } else {
                    (v.is_finite() && v > 0.0, "finite and > 0")
                };
                (!ok).then(|| GainViolation { field: name.to_string(), value: v, rule })
            })
            .collect()
    }
}

/// The PD-type H-infinity controller; it has no internal state.
#[derive(Debug, Clone, Copy)]
pub struct PdHinf {
    g: PdHinfGains,
}

impl PdHinf {
    pub fn new(gains: PdHinfGains) -> Self {
        Self { g: gains }
    }
}

impl<T: Real> Controller<T> for PdHinf {
    type Adaptive = SVector<T, 0>;

    fn initial(&self) -> Self::Adaptive {
        SVector::zeros()
    }

    #[inline(always)]
    fn command(&self, m: &Measurement<T>, _a: &Self::Adaptive) -> (Wrench<T>, Self::Adaptive) {
        let g = &self.g;
        let (q_e, s_e) = (m.q_e.imag(), m.q_e.w);
        let k_qe = (Matrix3::identity() * s_e - skew(&q_e)) * c::<T>(g.kp2)
            + Matrix3::identity() * (c::<T>(g.kp3) * (T::one() - s_e));
        let wrench = Wrench {
            f_b: -(m.r_e * c::<T>(g.kp1) + m.v_e * c::<T>(g.kd1)) / c::<T>(g.a2),
            tau_b: -(k_qe * q_e + m.w_e * c::<T>(g.kd2)) / c::<T>(g.b3),
        };
        (wrench, SVector::zeros())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Quaternion, Vector3};

    #[test]
    fn k_qe_reduces_to_a_scalar_gain_on_q_e() {
        // With K_p2 = kp2 I, (s_e I - q_e^x) kp2 q_e = kp2 s_e q_e, so
        // tau = -((kp2 s_e + kp3 (1 - s_e)) q_e + kd2 w_e).
        let g = PdHinfGains::default();
        let q_e = Quaternion::new(0.8, 0.3, -0.4, 0.2).normalize();
        let m = Measurement {
            t_s: 0.0,
            r_b: Vector3::zeros(),
            v_b: Vector3::zeros(),
            q_bi: Quaternion::identity(),
            w_b: Vector3::zeros(),
            q_e,
            n: crate::dynamics::quat::rot_body_to_inertial(&q_e).transpose(),
            r_e: Vector3::new(1.0, 2.0, 3.0),
            v_e: Vector3::new(-1.0, 0.0, 0.5),
            w_e: Vector3::new(0.1, 0.2, 0.3),
        };
        let (w, _) = Controller::<f64>::command(&PdHinf::new(g), &m, &SVector::zeros());
        let s = q_e.w;
        let expect_tau = -(q_e.imag() * (700.0 * s + 50.0 * (1.0 - s)) + m.w_e * 300.0);
        assert!((w.tau_b - expect_tau).norm() < 1e-12);
        assert!((w.f_b - -(m.r_e * 500.0 + m.v_e * 500.0)).norm() < 1e-12);
    }

    #[test]
    fn violations_name_the_gain() {
        assert!(PdHinfGains::default().violations().is_empty());
        let v = PdHinfGains { kd1: -5.0, kp3: 0.0, ..Default::default() }.violations();
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].field, "kd1");
    }
}
