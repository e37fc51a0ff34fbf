//! Four-lane (`wide::f64x4`) versions of the transcendental functions of the closed loop:
//! the building blocks of the lane-batched integrator (four scenarios in lockstep), which
//! is not built yet (README, "Benchmarks, profile and step size").
//!
//! The scalar loop calls libm: `powf` for the finite-time terms `sig(b)^alpha`
//! (eqs. 23-24), `tanh` for the smoothed signs of eqs. (23), (24), (27) and (28), `exp`
//! for chi (Remark 1) and `sin_cos` for the disturbance harmonics. `wide` evaluates each
//! on four lanes at once with polynomial kernels; the tests bound their relative error
//! against libm over the input ranges the closed loop produces, which is what a lane
//! integrator's equivalence with the scalar one rests on.

use wide::f64x4;

/// `sign(x) |x|^alpha` per lane (the paper's `sig^alpha`), as `exp(alpha ln|x|)`; 0 at 0.
#[inline]
pub fn sig_alpha(x: f64x4, alpha: f64) -> f64x4 {
    let a = x.abs();
    let zero = a.simd_eq(f64x4::ZERO);
    let p = (f64x4::splat(alpha) * a.ln()).exp();
    zero.select(f64x4::ZERO, p.flip_signs(x))
}

/// `tanh(beta x)` per lane.
#[inline]
pub fn tanh_scaled(x: f64x4, beta: f64) -> f64x4 {
    (f64x4::splat(beta) * x).tanh()
}

/// `exp(x)` per lane.
#[inline]
pub fn exp(x: f64x4) -> f64x4 {
    x.exp()
}

/// `(sin x, cos x)` per lane.
#[inline]
pub fn sin_cos(x: f64x4) -> (f64x4, f64x4) {
    x.sin_cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest relative error of `lanes` against `scalar` over `inputs`, with the
    /// input where it occurs (relative to max(|exact|, floor), so that values near zero
    /// are held to an absolute `floor`).
    fn worst(inputs: &[f64], lanes: impl Fn(f64x4) -> f64x4, scalar: impl Fn(f64) -> f64, floor: f64) -> (f64, f64) {
        let mut out = (0.0f64, 0.0f64);
        for chunk in inputs.chunks_exact(4) {
            let v = lanes(f64x4::from([chunk[0], chunk[1], chunk[2], chunk[3]])).to_array();
            for (x, got) in chunk.iter().zip(v) {
                let want = scalar(*x);
                let e = (got - want).abs() / want.abs().max(floor);
                if e > out.0 {
                    out = (e, *x);
                }
            }
        }
        out
    }

    /// Log-spaced magnitudes from 10^lo to 10^hi, both signs, 4k values.
    fn both_signs(lo: f64, hi: f64) -> Vec<f64> {
        let n = 2000;
        (0..n).map(|i| 10f64.powf(lo + (hi - lo) * i as f64 / (n - 1) as f64)).flat_map(|m| [m, -m]).collect()
    }

    #[test]
    fn sig_alpha_matches_powf_over_the_error_range() {
        // |w_e|, |v_e| from the steady-state chatter (1e-12) to the initial errors (1e2)
        let x = both_signs(-12.0, 2.0);
        for alpha in [0.5, 0.6, 0.7, 0.9] {
            // exp(alpha ln|x|) carries the rounding of alpha ln|x| (up to 17 here) into the
            // result: a few ulp, far inside the 1e-12 a lane integrator must keep
            let (e, at) = worst(&x, |v| sig_alpha(v, alpha), |s| s.signum() * s.abs().powf(alpha), 0.0);
            eprintln!("sig_alpha, alpha {alpha}: largest relative error {e:.2e} at {at:.3e}");
            assert!(e < 1e-14, "alpha {alpha}: relative error {e:e} at {at:e}");
        }
        let zero = sig_alpha(f64x4::from([0.0, -0.0, 1.0, -1.0]), 0.6).to_array();
        assert_eq!(zero, [0.0, 0.0, 1.0, -1.0]);
    }

    #[test]
    fn tanh_matches_libm_over_the_smoothed_sign_range() {
        // beta up to 500 (eq. 24's beta5) times errors from 1e-12 to 1e2
        let x = both_signs(-12.0, 2.0);
        for beta in [0.5, 10.0, 500.0] {
            let (e, at) = worst(&x, |v| tanh_scaled(v, beta), |s| (beta * s).tanh(), 0.0);
            eprintln!("tanh, beta {beta}: largest relative error {e:.2e} at {at:.3e}");
            assert!(e < 4e-15, "beta {beta}: relative error {e:e} at {at:e}");
        }
    }

    #[test]
    fn exp_and_sin_cos_match_libm_over_the_time_range() {
        // chi: exp(-sigma2 t) for t up to a few hundred seconds
        let t: Vec<f64> = (0..4000).map(|i| -(i as f64) * 0.1).collect();
        let (e, at) = worst(&t, exp, f64::exp, 0.0);
        eprintln!("exp: largest relative error {e:.2e} at {at}");
        assert!(e < 4e-15, "exp: relative error {e:e} at {at}");
        // harmonics: omega t + phi up to 2 rad/s x 200 s + 2 pi; held to 1e-15 absolute
        let a: Vec<f64> = (0..4000).map(|i| i as f64 * 0.1013).collect();
        let (es, ats) = worst(&a, |v| sin_cos(v).0, f64::sin, 1.0);
        let (ec, atc) = worst(&a, |v| sin_cos(v).1, f64::cos, 1.0);
        eprintln!("sin: largest error {es:.2e} at {ats}; cos: {ec:.2e} at {atc}");
        assert!(es < 1e-14 && ec < 1e-14, "sin {es:e} at {ats}, cos {ec:e} at {atc}");
    }
}
