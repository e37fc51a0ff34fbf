//! The external disturbances of the paper's two simulation cases.

use crate::lanes::{self, Real};
use crate::transcendental;
use nalgebra::Vector3;

/// [N], [N m] The disturbance force and torque (or their harmonics), chaser-body frame.
pub type Wrenches<T> = (Vector3<T>, Vector3<T>);

/// How a disturbance scales with the chaser state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DisturbanceModel {
    /// Case 1: `d_f = (1 + |v|^2) h_f(t)`, `d_tau = (1 + |w|^2) h_tau(t)` (Assumption 1).
    StateDependent,
    /// Case 2: `d_f = h_f(t)`, `d_tau = h_tau(t)`, bounded by constants (Remark 3).
    Bounded,
}

/// The harmonic shape both cases share:
/// `h(t) = [a1 cos(w t + phi), a2 sin(w t + phi), a3 sin(w t + phi)]`.
/// The paper uses `w = 1 rad/s` and `phi = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonic {
    /// [N] or [N m] amplitude per chaser-body axis
    pub amplitude: Vector3<f64>,
    /// [rad/s] angular frequency
    pub frequency_rad_s: f64,
    /// [rad] phase
    pub phase_rad: f64,
}

impl Harmonic {
    #[inline(always)]
    fn at(&self, t_s: f64) -> Vector3<f64> {
        HarmonicLanes::gather(|_| *self).at(t_s)
    }
}

/// [`Harmonic`] on lanes: lane `i` is one scenario's harmonic.
#[derive(Debug, Clone, Copy)]
pub struct HarmonicLanes<T> {
    /// [N] or [N m] amplitude per chaser-body axis
    pub amplitude: Vector3<T>,
    /// [rad/s] angular frequency
    pub frequency_rad_s: T,
    /// [rad] phase
    pub phase_rad: T,
}

impl<T: Real> HarmonicLanes<T> {
    /// Lane `i` from `each(i)`.
    pub fn gather(each: impl Fn(usize) -> Harmonic) -> Self {
        Self {
            amplitude: lanes::gather(|i| each(i).amplitude),
            frequency_rad_s: T::from_lanes(|i| each(i).frequency_rad_s),
            phase_rad: T::from_lanes(|i| each(i).phase_rad),
        }
    }

    /// `[a1 cos(w t + phi), a2 sin(w t + phi), a3 sin(w t + phi)]` at `t_s` [s], by the
    /// kernel of [`crate::transcendental::sin_cos`] (the same bits on every lane type).
    #[inline(always)]
    pub fn at(&self, t_s: f64) -> Vector3<T> {
        let (s, c) = transcendental::sin_cos(self.frequency_rad_s * T::splat_f64(t_s) + self.phase_rad);
        Vector3::new(self.amplitude.x * c, self.amplitude.y * s, self.amplitude.z * s)
    }
}

/// A disturbance force and torque on the chaser, chaser-body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    pub model: DisturbanceModel,
    /// force shape, amplitudes in [N]
    pub force: Harmonic,
    /// torque shape, amplitudes in [N m]
    pub torque: Harmonic,
}

impl Disturbance {
    /// `(d_f [N], d_tau [N m])` at time `t_s` for chaser velocity `v_b` [m/s] and rate
    /// `w_b` [rad/s]. In Case 1 the factors `1 + |v|^2` and `1 + |w|^2` are taken, as in
    /// the paper, as pure numbers in SI units.
    #[inline(always)]
    pub fn at(&self, t_s: f64, v_b: &Vector3<f64>, w_b: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        self.scaled(self.harmonics(t_s), v_b, w_b)
    }

    /// [N], [N m] The time-only part of [`Disturbance::at`]: the force and torque
    /// harmonics at `t_s`.
    #[inline(always)]
    pub fn harmonics(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        (self.force.at(t_s), self.torque.at(t_s))
    }

    /// [`Disturbance::at`] from the harmonics at the same time: the state-dependent
    /// factors `1 + |v|^2` and `1 + |w|^2` of Case 1, or none for Case 2.
    #[inline(always)]
    pub fn scaled(&self, harmonics: Wrenches<f64>, v_b: &Vector3<f64>, w_b: &Vector3<f64>) -> Wrenches<f64> {
        scaled_lanes(self.state_dependent_lanes(), harmonics, v_b, w_b)
    }

    /// 1 for Case 1 (the factors depend on the state), 0 for Case 2.
    #[inline(always)]
    pub fn state_dependent_lanes(&self) -> u32 {
        (self.model == DisturbanceModel::StateDependent) as u32
    }
}

/// [`Disturbance::scaled`] on lanes: lane `i` is Case 1 where bit `i` of
/// `state_dependent` is set (factors `1 + |v|^2`, `1 + |w|^2`), Case 2 (factors 1) where not.
#[inline]
pub fn scaled_lanes<T: Real>(
    state_dependent: u32,
    (force, torque): Wrenches<T>,
    v_b: &Vector3<T>,
    w_b: &Vector3<T>,
) -> Wrenches<T> {
    let one = T::one();
    let kf = T::blend(state_dependent, one + v_b.norm_squared(), one);
    let kt = T::blend(state_dependent, one + w_b.norm_squared(), one);
    (force * kf, torque * kt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case1_matches_the_printed_formula() {
        let h = Harmonic { amplitude: Vector3::new(0.2, 0.5, 0.3), frequency_rad_s: 1.0, phase_rad: 0.0 };
        let d = Disturbance { model: DisturbanceModel::StateDependent, force: h, torque: h };
        let (v, w, t) = (Vector3::new(1.0, 2.0, -1.0), Vector3::new(0.1, 0.0, 0.2), 0.7f64);
        let (df, dt) = d.at(t, &v, &w);
        let base = Vector3::new(0.2 * t.cos(), 0.5 * t.sin(), 0.3 * t.sin());
        assert!((df - base * 7.0).norm() < 1e-15);
        assert!((dt - base * 1.05).norm() < 1e-15);
    }

    #[test]
    fn case2_ignores_the_state() {
        let hf = Harmonic { amplitude: Vector3::new(1.5, 2.5, 1.5), frequency_rad_s: 1.0, phase_rad: 0.0 };
        let ht = Harmonic { amplitude: Vector3::new(1.0, 2.5, 1.5), frequency_rad_s: 1.0, phase_rad: 0.0 };
        let d = Disturbance { model: DisturbanceModel::Bounded, force: hf, torque: ht };
        let (df, dt) = d.at(2.0, &Vector3::new(5.0, 5.0, 5.0), &Vector3::new(1.0, 1.0, 1.0));
        assert!((df - Vector3::new(1.5 * 2f64.cos(), 2.5 * 2f64.sin(), 1.5 * 2f64.sin())).norm() < 1e-15);
        assert!((dt - Vector3::new(2f64.cos(), 2.5 * 2f64.sin(), 1.5 * 2f64.sin())).norm() < 1e-15);
    }

    #[test]
    fn phase_and_frequency_shift_the_shape() {
        let h = Harmonic { amplitude: Vector3::new(1.0, 1.0, 1.0), frequency_rad_s: 2.0, phase_rad: 0.5 };
        let v = h.at(0.25);
        assert!((v.x - 1.0f64.cos()).abs() < 1e-15 && (v.y - 1.0f64.sin()).abs() < 1e-15);
    }
}
