//! The truth model against conservation laws and the paper's relative equations.

use super::common::campaign;
use nalgebra::{Matrix3, Quaternion, Vector3};
use prox_mc::control::{Aft, PdHinf};
use prox_mc::dynamics::body::{angular_momentum_inertial, rotational_energy};
use prox_mc::dynamics::quat::skew;
use prox_mc::dynamics::relative::{RelativeErrors, relative_rates};
use prox_mc::dynamics::relative_errors;
use prox_mc::integrate::{Ode, rk4_step};
use prox_mc::sim::ClosedLoop;

#[test]
fn torque_free_target_conserves_momentum_and_energy() {
    // 100 s of the tumbling target at the 1 ms step of the paper cases.
    let c = campaign("paper_case1.yaml");
    let sys = ClosedLoop::new(&c.scenario, PdHinf::new(Default::default()));
    let mut x = sys.initial_state();
    let mp = &c.scenario.target;
    let h0 = angular_momentum_inertial(mp, &x.target);
    let e0 = rotational_energy(mp, &x.target);
    let (mut worst_h, mut worst_e) = (0.0f64, 0.0f64);
    let h = 1e-3;
    for k in 0..100_000 {
        let t = k as f64 * h;
        let (k1, _) = sys.deriv(t, &x);
        x = rk4_step(&sys, t, &x, &k1, h);
        if k % 100 == 99 {
            worst_h = worst_h.max((angular_momentum_inertial(mp, &x.target) - h0).norm() / h0.norm());
            worst_e = worst_e.max((rotational_energy(mp, &x.target) - e0).abs() / e0);
        }
    }
    assert!(worst_h < 1e-9, "angular momentum drift {worst_h:e}");
    assert!(worst_e < 1e-9, "kinetic energy drift {worst_e:e}");
    // and the tumble is real: the body rate direction moves (J_t is not spherical).
    assert!((x.target.w_b - c.scenario.target0.w_b).norm() > 0.05);
}

/// Errors along the true trajectory at `t ± delta`, by integrating the closed loop from
/// `x` with ten RK4 substeps in each direction.
fn errors_at<C: prox_mc::control::Controller>(
    sys: &ClosedLoop<C>,
    t: f64,
    x: &prox_mc::sim::LoopState<C::Adaptive>,
    delta: f64,
) -> RelativeErrors {
    let mut y = *x;
    let n = 10;
    let h = delta / n as f64;
    for k in 0..n {
        let tk = t + k as f64 * h;
        let (k1, _) = sys.deriv(tk, &y);
        y = rk4_step(sys, tk, &y, &k1, h);
    }
    relative_errors(&y.chaser, &y.target, sys.docking_offset())
}

fn rel(a: f64, b: f64) -> f64 {
    a / b.max(1e-6)
}

#[test]
fn relative_equations_19_to_22_match_finite_differences_of_the_truth() {
    for file in ["paper_case1.yaml", "paper_case2.yaml"] {
        let c = campaign(file);
        let sc = &c.scenario;
        let aft = Aft::new(Default::default(), Default::default(), sc.docking_offset_t_m);
        let sys = ClosedLoop::new(sc, aft);
        let mut x = sys.initial_state();
        let h = 1e-3;
        let checkpoints = [0, 500, 3000, 10_000, 25_000];
        let mut printed_22_worst = 0.0f64;
        for k in 0..=25_000usize {
            let t = k as f64 * h;
            let (k1, aux) = sys.deriv(t, &x);
            if checkpoints.contains(&k) {
                let delta = 1e-4;
                let ep = errors_at(&sys, t, &x, delta);
                let em = errors_at(&sys, t, &x, -delta);
                let fd_q = (ep.q_e.coords - em.q_e.coords) / (2.0 * delta);
                let fd_r = (ep.r_e - em.r_e) / (2.0 * delta);
                let fd_w = (ep.w_e - em.w_e) / (2.0 * delta);
                let fd_v = (ep.v_e - em.v_e) / (2.0 * delta);
                let (d_f, d_tau) = sc.disturbance.at(t, &x.chaser.v_b, &x.chaser.w_b);
                let f = aux.wrench.f_b + d_f;
                let tau = aux.wrench.tau_b + d_tau;
                let r =
                    relative_rates(&sc.chaser, &sc.target, &x.chaser, &aux.errors, &sc.docking_offset_t_m, &f, &tau);
                let checks = [
                    ("eq. (19)", (fd_q - r.q_e_dot.coords).norm(), r.q_e_dot.coords.norm()),
                    ("eq. (20)", (fd_r - r.r_e_dot).norm(), r.r_e_dot.norm()),
                    ("eq. (21)", (fd_w - r.w_e_dot).norm(), r.w_e_dot.norm()),
                    ("eq. (22) corrected", (fd_v - r.v_e_dot).norm(), r.v_e_dot.norm()),
                ];
                for (eq, err, scale) in checks {
                    assert!(
                        rel(err, scale) < 1e-6,
                        "{file} t = {t}: {eq} disagrees with the truth by {err:e} (scale {scale:e})"
                    );
                }
                // The printed eq. (22) coupling term -m N p_t^x (w - w_e)^x J_t N^T (w - w_e)
                // does not match the truth (NOTES typo 3).
                let e = &aux.errors;
                let m = sc.chaser.mass_kg;
                let w = x.chaser.w_b;
                let w_rel = w - e.w_e;
                let n = e.n;
                let printed = (-m * w.cross(&e.v_e)
                    - m * skew(&w_rel) * skew(&w_rel) * (n * sc.docking_offset_t_m)
                    - m * n
                        * skew(&sc.docking_offset_t_m)
                        * skew(&w_rel)
                        * sc.target.inertia.matrix()
                        * n.transpose()
                        * w_rel
                    + f)
                    / m;
                printed_22_worst = printed_22_worst.max((fd_v - printed).norm());
            }
            x = rk4_step(&sys, t, &x, &k1, h);
        }
        assert!(printed_22_worst > 1e-2, "{file}: printed eq. (22) unexpectedly matches ({printed_22_worst:e})");
    }
}

#[test]
fn table_1_quaternions_are_normalised_on_load() {
    let c = campaign("paper_case1.yaml");
    for q in [c.scenario.chaser0.q_bi, c.scenario.target0.q_bi] {
        assert!((q.norm() - 1.0).abs() < 1e-15);
    }
    let raw = Quaternion::new(-0.72, 0.06, 0.69, 0.06);
    assert!((c.scenario.chaser0.q_bi.coords - raw.coords / raw.norm()).norm() < 1e-15);
    assert!((raw.norm() - 1.0008).abs() < 1e-4);
}

#[test]
fn errors_vanish_when_the_chaser_sits_on_the_docking_point() {
    // Place the chaser exactly at the docking point, aligned with and co-rotating with the
    // target: every error is zero (eqs. 13-16).
    let c = campaign("paper_case1.yaml");
    let t = c.scenario.target0;
    let p_t = c.scenario.docking_offset_t_m;
    let mut chaser = t;
    chaser.r_b = p_t + t.r_b; // same frame, so N = I
    chaser.v_b = t.w_b.cross(&p_t) + t.v_b;
    let e = relative_errors(&chaser, &t, &p_t);
    assert!((e.n - Matrix3::identity()).norm() < 1e-15);
    assert!(e.q_e.imag().norm() < 1e-15 && (e.q_e.w - 1.0).abs() < 1e-15);
    assert!(e.r_e.norm() < 1e-14 && e.v_e.norm() < 1e-14 && e.w_e.norm() < 1e-15);
    let _: Vector3<f64> = e.r_e;
}
