//! Lanes: the scalar type the physics is written over, so that one source flies one
//! scenario (`f64`) or four scenarios in lockstep (`WideF64x4`, structure of arrays: each
//! SIMD lane is one scenario).
//!
//! [`Real`] is what the dynamics, the controllers and the closed loop ask of a number:
//! nalgebra's `SimdRealField` (arithmetic, sqrt, comparisons) plus the transcendentals of
//! the loop and per-lane access. The arithmetic runs on all lanes at once; the
//! transcendentals (`powf` of the finite-time terms `sig(b)^alpha`, eqs. 23-24, and the
//! `tanh` of eqs. 23, 24, 27 and 28) run lane by lane through libm, so that a lane of the
//! batched loop performs exactly the operations of the scalar loop and gives the same bits.
//!
//! Why libm per lane and not the vectorised kernels below: on the baseline x86-64 target
//! (no AVX2) `wide` emulates `f64x4` with two SSE2 halves and its polynomial kernels are
//! about twice as slow as libm; with AVX2 + FMA they only draw level (README, "Benchmarks,
//! profile and step size"). The kernels `sig_alpha`, `tanh_scaled`, `exp`, `sin_cos` are
//! kept, with their accuracy tests against libm, for a build where they pay.

use nalgebra::SimdRealField;
use simba::simd::SimdValue;
pub use simba::simd::WideF64x4;
use wide::f64x4;

/// A real number on `LANES` lanes (`SimdValue::LANES`): `f64` (one scenario) or [`WideF64x4`] (four).
pub trait Real: SimdRealField<Element = f64> + Copy {
    /// Every lane `x`.
    fn splat_f64(x: f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// The lanes `f(0), f(1), ...`.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    /// `f` applied to every lane (libm, lane by lane).
    #[inline]
    fn per_lane(self, mut f: impl FnMut(f64) -> f64) -> Self {
        Self::from_lanes(|i| f(self.lane(i)))
    }
    /// Bit `i` set where lane `i` is `== 0`.
    fn zero_lanes(self) -> u32;
    /// Lane `i` from `a` where bit `i` of `mask` is set, else from `b`.
    fn blend(mask: u32, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn zero_lanes(self) -> u32 {
        (self == 0.0) as u32
    }
    #[inline(always)]
    fn blend(mask: u32, a: Self, b: Self) -> Self {
        if mask & 1 == 1 { a } else { b }
    }
}

impl Real for WideF64x4 {
    #[inline(always)]
    fn splat_f64(x: f64) -> Self {
        <Self as SimdValue>::splat(x)
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0.to_array()[i]
    }
    /// Built in registers (`unpcklpd` / `vinsertf128`): going through a `[f64; 4]` in
    /// memory makes the CPU load 32 bytes that four 8-byte stores just wrote, a
    /// store-forwarding stall of about a dozen cycles per vector, which the profile of the
    /// lane loop showed as its hottest instructions.
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        let (a, b, c, d) = (f(0), f(1), f(2), f(3));
        WideF64x4(lanes_of(a, b, c, d))
    }
    #[inline(always)]
    fn zero_lanes(self) -> u32 {
        self.0.simd_eq(f64x4::ZERO).to_bitmask()
    }
    #[inline(always)]
    fn blend(mask: u32, a: Self, b: Self) -> Self {
        let m = f64x4::from([0, 1, 2, 3].map(|i| if mask >> i & 1 == 1 { f64::from_bits(u64::MAX) } else { 0.0 }));
        WideF64x4(m.select(a.0, b.0))
    }
}

/// `[a, b, c, d]` as an `f64x4`, assembled in registers.
#[inline(always)]
fn lanes_of(a: f64, b: f64, c: f64, d: f64) -> f64x4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    {
        use std::arch::x86_64::_mm256_setr_pd;
        // SAFETY: `f64x4` is a plain 32-byte vector of four f64 (wide's `__m256d`
        // representation when AVX is enabled); the transmute reinterprets the lanes.
        unsafe { std::mem::transmute::<std::arch::x86_64::__m256d, f64x4>(_mm256_setr_pd(a, b, c, d)) }
    }
    #[cfg(all(target_arch = "x86_64", not(target_feature = "avx")))]
    {
        use std::arch::x86_64::{__m128d, _mm_setr_pd};
        // SAFETY: without AVX, wide stores `f64x4` as two `__m128d` halves, low lanes
        // first; the transmute reinterprets the same 32 bytes.
        unsafe { std::mem::transmute::<[__m128d; 2], f64x4>([_mm_setr_pd(a, b), _mm_setr_pd(c, d)]) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        f64x4::from([a, b, c, d])
    }
}

/// The most lanes any [`Real`] carries (fixed-size per-lane bookkeeping).
pub const MAX_LANES: usize = 4;

/// Every lane `x` (shorthand for [`Real::splat_f64`]).
#[inline(always)]
pub fn c<T: Real>(x: f64) -> T {
    T::splat_f64(x)
}

/// Bit mask with the lowest `lanes` bits set.
#[inline]
pub fn all_lanes(lanes: usize) -> u32 {
    (1u32 << lanes) - 1
}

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
    fn lanes_are_assembled_in_order_and_read_back() {
        let v = WideF64x4::from_lanes(|i| [1.5, -2.0, f64::MIN_POSITIVE, 7e300][i]);
        assert_eq!(v.0.to_array(), [1.5, -2.0, f64::MIN_POSITIVE, 7e300]);
        assert_eq!([0, 1, 2, 3].map(|i| v.lane(i)), [1.5, -2.0, f64::MIN_POSITIVE, 7e300]);
        let z = WideF64x4::from_lanes(|i| [0.0, 1.0, -0.0, f64::NAN][i]);
        assert_eq!(z.zero_lanes(), 0b0101);
        let b = WideF64x4::blend(0b0110, v, z).0.to_array();
        assert_eq!(b[..3], [0.0, -2.0, f64::MIN_POSITIVE]);
        assert!(b[3].is_nan());
        assert_eq!(f64::blend(1, 2.0, 3.0), 2.0);
        assert_eq!(f64::blend(0, 2.0, 3.0), 3.0);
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
