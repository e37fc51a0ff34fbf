//! The adaptive finite-time (AFT) 6-DOF controller, eqs. (23)-(30).

use super::law::{Controller, GainViolation, Measurement, N_ESTIMATES, Wrench};
use crate::dynamics::quat::{l_matrix, sig, skew, tanh_vec};
use crate::integrate::RK4_REAL_AXIS_LIMIT;
use crate::lanes::{Real, c};
use nalgebra::{Matrix3x6, SVector, Vector3};

/// Gains of the AFT controller (eqs. 23-30), named as in the paper. `Default` is the
/// paper's section 4 set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AftGains {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
    pub rho1: f64,
    /// [-] finite-time exponent, `0 < alpha < 1`
    pub alpha: f64,
    /// [-] self-adjustment floor, `0 < sigma1 < 1`
    pub sigma1: f64,
    /// [1/s] self-adjustment rate
    pub sigma2: f64,
    pub b1: f64,
    pub b2: f64,
    pub delta1: f64,
    pub delta2: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub beta3: f64,
    pub beta4: f64,
    pub beta5: f64,
    pub beta6: f64,
    pub eps1: f64,
    pub eps2: f64,
    pub eps4: f64,
    pub eps5: f64,
    pub eps6: f64,
    pub eps8: f64,
}

impl Default for AftGains {
    fn default() -> Self {
        Self {
            k1: 700.0,
            k2: 300.0,
            k3: 500.0,
            k4: 500.0,
            rho1: 500.0,
            alpha: 0.6,
            sigma1: 0.03,
            sigma2: 0.1,
            b1: 1.0,
            b2: 1.0,
            delta1: 100.0,
            delta2: 10.0,
            beta1: 0.5,
            beta2: 10.0,
            beta3: 20.0,
            beta4: 0.5,
            beta5: 500.0,
            beta6: 10.0,
            eps1: 1000.0,
            eps2: 500.0,
            eps4: 0.5,
            eps5: 1000.0,
            eps6: 500.0,
            eps8: 0.5,
        }
    }
}

impl AftGains {
    /// The gains by their paper names, in declaration order.
    pub fn named(&self) -> [(&'static str, f64); 24] {
        [
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
            ("k4", self.k4),
            ("rho1", self.rho1),
            ("alpha", self.alpha),
            ("sigma1", self.sigma1),
            ("sigma2", self.sigma2),
            ("b1", self.b1),
            ("b2", self.b2),
            ("delta1", self.delta1),
            ("delta2", self.delta2),
            ("beta1", self.beta1),
            ("beta2", self.beta2),
            ("beta3", self.beta3),
            ("beta4", self.beta4),
            ("beta5", self.beta5),
            ("beta6", self.beta6),
            ("eps1", self.eps1),
            ("eps2", self.eps2),
            ("eps4", self.eps4),
            ("eps5", self.eps5),
            ("eps6", self.eps6),
            ("eps8", self.eps8),
        ]
    }

    /// Set the gain named `name` (a name of [`AftGains::named`]); `false` if there is none.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        let slot = match name {
            "k1" => &mut self.k1,
            "k2" => &mut self.k2,
            "k3" => &mut self.k3,
            "k4" => &mut self.k4,
            "rho1" => &mut self.rho1,
            "alpha" => &mut self.alpha,
            "sigma1" => &mut self.sigma1,
            "sigma2" => &mut self.sigma2,
            "b1" => &mut self.b1,
            "b2" => &mut self.b2,
            "delta1" => &mut self.delta1,
            "delta2" => &mut self.delta2,
            "beta1" => &mut self.beta1,
            "beta2" => &mut self.beta2,
            "beta3" => &mut self.beta3,
            "beta4" => &mut self.beta4,
            "beta5" => &mut self.beta5,
            "beta6" => &mut self.beta6,
            "eps1" => &mut self.eps1,
            "eps2" => &mut self.eps2,
            "eps4" => &mut self.eps4,
            "eps5" => &mut self.eps5,
            "eps6" => &mut self.eps6,
            "eps8" => &mut self.eps8,
            _ => return false,
        };
        *slot = value;
        true
    }

    /// Every stated requirement of Theorem 1 (the conditions under eq. 30 and with eqs.
    /// 23-24) that these gains break: every gain finite and positive, `0 < alpha < 1`,
    /// `0 < sigma1 < 1`, `b1 b2 >= 1`, `delta1 delta2 >= 1`, `beta1 beta3 >= 1`,
    /// `beta4 beta6 >= 1`, `eps1 >= 1`, `eps5 >= 1`.
    pub fn violations(&self) -> Vec<GainViolation> {
        let mut out = Vec::new();
        let mut check = |field: &str, value: f64, ok: bool, rule: &'static str| {
            if !ok {
                out.push(GainViolation { field: field.to_string(), value, rule });
            }
        };
        for (name, v) in self.named() {
            check(name, v, v.is_finite() && v > 0.0, "finite and > 0 (Theorem 1)");
        }
        check("alpha", self.alpha, self.alpha < 1.0, "< 1 (0 < alpha < 1, Theorem 1)");
        check("sigma1", self.sigma1, self.sigma1 < 1.0, "< 1 (0 < sigma1 < 1, Remark 1)");
        for (field, a, b) in [
            ("b1*b2", self.b1, self.b2),
            ("delta1*delta2", self.delta1, self.delta2),
            ("beta1*beta3", self.beta1, self.beta3),
            ("beta4*beta6", self.beta4, self.beta6),
        ] {
            check(field, a * b, a * b >= 1.0, ">= 1 (Theorem 1)");
        }
        check("eps1", self.eps1, self.eps1 >= 1.0, ">= 1 (Theorem 1)");
        check("eps5", self.eps5, self.eps5 >= 1.0, ">= 1 (Theorem 1)");
        out
    }

    /// [1/s] The linear leakage rate of each adaptive estimate, in the order of the
    /// adaptive state: `b1 b2` (theta, 6), `delta1 delta2` (m), `beta1 beta3` (vartheta),
    /// `beta4 beta6` (eta), `eps1` (c1), `eps5` (c2); eqs. (25)-(30).
    pub fn leakage_rates(&self) -> [f64; N_ESTIMATES] {
        let theta = self.b1 * self.b2;
        [
            theta,
            theta,
            theta,
            theta,
            theta,
            theta,
            self.delta1 * self.delta2,
            self.beta1 * self.beta3,
            self.beta4 * self.beta6,
            self.eps1,
            self.eps5,
        ]
    }

    /// [s] The RK4 stability limit set by the stiffest linear leakage term of the adaptive
    /// laws (25)-(30), and a description of that law. The leakage rates are `b1 b2`,
    /// `delta1 delta2`, `beta1 beta3`, `beta4 beta6`, `eps1` and `eps5` [1/s]; with the
    /// paper's gains the `m`, `c1` and `c2` laws (all 1000/s) limit the step to 2.785 ms.
    pub fn max_stable_step(&self) -> (f64, String) {
        let laws = [
            (self.b1 * self.b2, "eq. (25) theta_hat leakage b1*b2"),
            (self.delta1 * self.delta2, "eq. (26) m_hat leakage delta1*delta2"),
            (self.beta1 * self.beta3, "eq. (27) vartheta_hat leakage beta1*beta3"),
            (self.beta4 * self.beta6, "eq. (28) eta_hat leakage beta4*beta6"),
            (self.eps1, "eq. (29) c1_hat leakage eps1"),
            (self.eps5, "eq. (30) c2_hat leakage eps5"),
        ];
        // Every law at the largest rate is named: with the paper's gains delta1 delta2,
        // eps1 and eps5 all equal 1000/s.
        let rate = laws.iter().map(|l| l.0).fold(f64::NEG_INFINITY, f64::max);
        let stiffest: Vec<&str> = laws.iter().filter(|l| l.0 == rate).map(|l| l.1).collect();
        (RK4_REAL_AXIS_LIMIT / rate, format!("{} = {rate} 1/s", stiffest.join(", ")))
    }
}

/// Initial values of the adaptive estimates. `Default` is the paper's: all zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AftInitialEstimates {
    /// [kg m^2] `theta_hat(0) = [J11, J22, J33, J23, J13, J12]`
    pub theta_hat: [f64; 6],
    /// [kg] `m_hat(0)`
    pub m_hat: f64,
    /// [kg m^2] `vartheta_hat(0)`, the estimate of `|J| |J_t^-1| |J_t|`
    pub vartheta_hat: f64,
    /// [kg] `eta_hat(0)`, the estimate of `m |J_t^-1| |J_t|` (the corrected eq. 22)
    pub eta_hat: f64,
    /// [N m] `c1_hat(0)`
    pub c1_hat: f64,
    /// [N] `c2_hat(0)`
    pub c2_hat: f64,
}

/// The AFT controller. Its adaptive state is
/// `[theta_hat (6), m_hat, vartheta_hat, eta_hat, c1_hat, c2_hat]`.
#[derive(Debug, Clone, Copy)]
pub struct Aft<T = f64> {
    g: AftGains,
    initial: AftInitialEstimates,
    /// [m] docking offset `p_t`, target frame (known to the chaser), per lane
    p_t_t: Vector3<T>,
    /// [m] `|p_t|`, precomputed
    p_t_norm: T,
}

impl<T: Real> Aft<T> {
    pub fn new(gains: AftGains, initial: AftInitialEstimates, p_t_t: Vector3<T>) -> Self {
        Self { g: gains, initial, p_t_t, p_t_norm: p_t_t.norm() }
    }

    /// The self-adjustment function `chi = 1 + sigma1 - exp(-sigma2 t)`, with the sign of
    /// the exponent corrected (NOTES typo 2) so that `sigma1 <= chi <= 1 + sigma1`
    /// (Remark 1). One `exp` per evaluation, shared by every lane (same `t`, same gains).
    #[inline(always)]
    pub fn chi(&self, t_s: f64) -> f64 {
        1.0 + self.g.sigma1 - (-self.g.sigma2 * t_s).exp()
    }

    /// The regressor `Y = -w^x L(w) - L(w^x w_e)` of eq. (23).
    #[inline(always)]
    pub fn regressor(w_b: &Vector3<T>, w_e: &Vector3<T>) -> Matrix3x6<T> {
        -skew(w_b) * l_matrix(w_b) - l_matrix(&w_b.cross(w_e))
    }
}

impl<T: Real> Controller<T> for Aft<T> {
    type Adaptive = SVector<T, N_ESTIMATES>;

    fn initial(&self) -> Self::Adaptive {
        let i = &self.initial;
        let t = &i.theta_hat;
        let values = [t[0], t[1], t[2], t[3], t[4], t[5], i.m_hat, i.vartheta_hat, i.eta_hat, i.c1_hat, i.c2_hat];
        SVector::<T, N_ESTIMATES>::from_fn(|r, _| c(values[r]))
    }

    /// Eqs. (23)-(30).
    #[inline(always)]
    fn command(&self, m: &Measurement<T>, a: &Self::Adaptive) -> (Wrench<T>, Self::Adaptive) {
        let g = &self.g;
        let k = c::<T>;
        let one = T::one();
        let (w, w_e, v_e) = (&m.w_b, &m.w_e, &m.v_e);
        let (q_e, s_e) = (m.q_e.imag(), m.q_e.w);
        let theta_hat = a.fixed_rows::<6>(0);
        let (m_hat, vartheta_hat, eta_hat, c1_hat, c2_hat) = (a[6], a[7], a[8], a[9], a[10]);

        // N comes from the measured attitude error; w - w_e = N w_t is the target rate seen
        // from the chaser, obtained without measuring the target.
        let n = &m.n;
        let w_rel = w - w_e;
        let w_rel_sq = w_rel.norm_squared();
        // (w - w_e)^x (w - w_e)^x N p_t
        let centripetal = w_rel.cross(&w_rel.cross(&(n * self.p_t_t)));
        let y = Self::regressor(w, w_e);
        let psi1 = one + w.norm_squared();
        let psi2 = one + m.v_b.norm_squared();
        let eps3 = k(g.eps4) / (one + psi1);
        let eps7 = k(g.eps8) / (one + psi2);
        let (w_e_norm, v_e_norm) = (w_e.norm(), v_e.norm());
        let tanh_w = tanh_vec(w_e, g.beta2);
        let tanh_v = tanh_vec(v_e, g.beta5);

        // eq. (23); (q_e^x + s_e I)^T q_e = s_e q_e.
        let tau_b = -q_e * (k(g.k1) * s_e)
            - sig(w_e, g.alpha) * k(self.chi(m.t_s) * g.k2)
            - y * theta_hat
            - tanh_w * (vartheta_hat * w_rel_sq)
            - w_e * (c1_hat * psi1 / (w_e_norm + eps3));
        // eq. (24)
        let f_b = -m.r_e * k(g.rho1) - sig(v_e, g.alpha) * k(g.k3) - v_e * k(g.k4) + centripetal * m_hat
            - tanh_v * (eta_hat * self.p_t_norm * w_rel_sq)
            - v_e * (c2_hat * psi2 / (v_e_norm + eps7));

        // eqs. (25)-(30)
        let theta_dot = (y.transpose() * w_e - theta_hat * k(g.b2)) * k(g.b1);
        let mut a_dot = SVector::<T, N_ESTIMATES>::zeros();
        a_dot.fixed_rows_mut::<6>(0).copy_from(&theta_dot);
        a_dot[6] = k(-g.delta1) * v_e.dot(&centripetal) - k(g.delta1 * g.delta2) * m_hat;
        a_dot[7] = k(g.beta1) * (w_rel_sq * w_e.dot(&tanh_w) - k(g.beta3) * vartheta_hat);
        a_dot[8] = k(g.beta4) * (self.p_t_norm * w_rel_sq * v_e.dot(&tanh_v) - k(g.beta6) * eta_hat);
        a_dot[9] = k(-g.eps1) * c1_hat + k(g.eps2) * w_e_norm * w_e_norm * psi1 / (w_e_norm + eps3);
        a_dot[10] = k(-g.eps5) * c2_hat + k(g.eps6) * v_e_norm * v_e_norm * psi2 / (v_e_norm + eps7);
        (Wrench { f_b, tau_b }, a_dot)
    }

    /// Each adaptive law (25)-(30) is `a_i' = g_i - lambda_i a_i` with the leakage rate
    /// `lambda_i` of [`AftGains::leakage_rates`]. With `g_i` held over the period `P` (the
    /// measurement is), the exact solution is
    /// `a_i(t + P) = a_i + P phi(lambda_i P) a_i'(t)`, `phi(z) = (1 - e^-z) / z`: stable at
    /// any period, where forward Euler explodes for `lambda P > 2` (1000/s at 20 Hz is 50).
    fn hold_update(&self, a: &Self::Adaptive, a_dot: &Self::Adaptive, period_s: f64) -> Self::Adaptive {
        let rates = self.g.leakage_rates();
        let weight = |r: usize| {
            let z = rates[r] * period_s;
            if z == 0.0 { period_s } else { -(-z).exp_m1() / rates[r] }
        };
        let w = SVector::<T, N_ESTIMATES>::from_fn(|r, _| c(weight(r)));
        a + a_dot.component_mul(&w)
    }

    fn diagnostics(&self, t_s: f64, a: &Self::Adaptive, lane: usize) -> Option<(f64, [f64; N_ESTIMATES])> {
        Some((self.chi(t_s), std::array::from_fn(|r| a[r].lane(lane))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Inertia;
    use nalgebra::Matrix3;

    #[test]
    fn paper_gains_meet_theorem_1() {
        assert!(AftGains::default().violations().is_empty());
    }

    #[test]
    fn each_theorem_1_condition_is_named() {
        let g = AftGains { alpha: 1.2, ..Default::default() };
        let v = g.violations();
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].field, "alpha");
        let g = AftGains { b1: 0.5, b2: 1.5, ..Default::default() };
        assert_eq!(g.violations().iter().map(|v| v.field.as_str()).collect::<Vec<_>>(), ["b1*b2"]);
        let g = AftGains { sigma1: 1.0, eps5: 0.5, k2: -1.0, ..Default::default() };
        let fields: Vec<_> = g.violations().into_iter().map(|v| v.field).collect();
        assert_eq!(fields, ["k2", "sigma1", "eps5"]);
        let g = AftGains { beta4: 0.05, ..Default::default() };
        assert_eq!(g.violations()[0].field, "beta4*beta6");
        let g = AftGains { delta1: f64::NAN, ..Default::default() };
        assert!(g.violations().iter().any(|v| v.field == "delta1"));
    }

    #[test]
    fn stability_limit_comes_from_the_stiffest_leakage() {
        let (h, law) = AftGains::default().max_stable_step();
        assert!((h - 2.785293563405282e-3).abs() < 1e-12);
        for name in ["delta1*delta2", "eps1", "eps5"] {
            assert!(law.contains(name), "{law}");
        }
        let (h, law) = AftGains { eps5: 4000.0, ..Default::default() }.max_stable_step();
        assert!((h - RK4_REAL_AXIS_LIMIT / 4000.0).abs() < 1e-15);
        assert!(law.contains("eps5"));
    }

    #[test]
    fn chi_obeys_remark_1() {
        let aft = Aft::<f64>::new(AftGains::default(), Default::default(), Vector3::zeros());
        assert!((aft.chi(0.0) - 0.03).abs() < 1e-15);
        let mut prev = aft.chi(0.0);
        for k in 1..1000 {
            let c = aft.chi(k as f64 * 0.1);
            assert!((0.03..=1.03).contains(&c) && c >= prev);
            prev = c;
        }
        assert!((aft.chi(1e4) - 1.03).abs() < 1e-12);
    }

    #[test]
    fn regressor_identity() {
        // Y theta = -w^x J w - J w^x w_e (eqs. 36-37).
        let j = Inertia::new(Matrix3::new(75.0, -28.1, -28.1, -28.1, 75.0, -28.1, -28.1, -28.1, 75.0)).unwrap();
        for (w, w_e) in [
            (Vector3::new(0.2, -0.1, 0.4), Vector3::new(0.05, 0.3, -0.2)),
            (Vector3::new(-1.0, 2.0, 0.5), Vector3::new(0.0, -0.7, 1.1)),
        ] {
            let lhs = Aft::<f64>::regressor(&w, &w_e) * j.theta();
            let rhs = -w.cross(&(j.matrix() * w)) - j.matrix() * w.cross(&w_e);
            assert!((lhs - rhs).norm() < 1e-12);
        }
    }

    #[test]
    fn lemma_2_constant() {
        // phi = e^{-(phi + 1)} has the root 0.2785, and 0 <= |x| - x tanh(beta x) <= phi/beta.
        let mut phi = 0.3f64;
        for _ in 0..100 {
            phi = (-(phi + 1.0)).exp();
        }
        assert!((phi - 0.2785).abs() < 5e-5, "{phi}");
        for beta in [0.5, 10.0, 500.0] {
            let worst = (0..=20_000)
                .map(|i| (i as f64 - 10_000.0) * 1e-3 / beta)
                .map(|x| x.abs() - x * (beta * x).tanh())
                .fold(0.0f64, f64::max);
            assert!(worst >= 0.0 && worst <= phi / beta * (1.0 + 1e-9), "beta {beta}: {worst}");
            assert!(worst > 0.99 * phi / beta);
        }
    }
}
