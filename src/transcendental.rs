//! The transcendental functions of the closed loop, written once over [`Real`], so that
//! one scenario (`f64`) and four in lockstep (SIMD lanes) perform the same IEEE
//! operations and give the same bits.
//!
//! The loop needs `sig(b)^alpha = sign(b) |b|^alpha` (the finite-time terms of eqs. 23-24)
//! and `tanh` (the smoothed signs of eqs. 23, 24, 27 and 28): 12 evaluations per AFT
//! derivative, 48 per RK4 step. libm's `pow` and `tanh` cannot run on SIMD lanes, and
//! calling them lane by lane cost 44% of the lane loop's time. These kernels take
//! fdlibm's polynomial coefficients (`e_log.c`, `e_exp.c`) and its `s_tanh.c` form, with
//! simplified reductions: every path is computed and the lanes select, except that
//! `tanh` and `sin_cos` skip a path no lane takes (the selection would return the other
//! bit for bit).
//!
//! - `ln`: `x = m 2^k` with `sqrt(1/2) < m <= sqrt 2` (switching exactly at `sqrt 2`,
//!   where fdlibm tests the high word), `f = m - 1`, `s = f / (2 + f)`,
//!   `ln(1 + f) = f - (f^2/2 - s (f^2/2 + R(s^2)))` with fdlibm's degree-14 `R`: one of
//!   fdlibm's two final forms, and no separate path for `|f| < 2^-20`;
//! - `exp`: `y = k ln 2 + r`, `k` rounded to nearest (ties to even, where fdlibm
//!   truncates `y / ln2 ± 1/2`), `|r| <= ln2/2` (`k ln2_hi` exact), fdlibm's degree-10
//!   rational form `1 + r + r c / (2 - c)`, times `2^k` built from bits; `y` is clamped to
//!   `[-700, 700]`, so results below `e^-700` (about 1e-304) are not produced;
//! - `|x|^alpha = exp(alpha ln|x|)`: the rounding of `alpha ln|x|` (up to |17| in the loop)
//!   is carried into the result, so the relative error is a few ulp (below 4e-15 over the
//!   loop's range, the tests' bound, against about 1.1e-16 for libm's `pow`); inaccurate
//!   where `|x|^alpha` would be below about 1e-304 (the clamp), far from any loop value;
//! - `tanh(y) = |t| / (t + 2)` with `t = expm1(-2|y|)`, the sign of `y` copied; `expm1` by
//!   the `k = 0` form of `exp` for `|2y| <= ln2/2` and as `exp - 1` above (where
//!   `|t| > 0.29`, so the subtraction loses under two bits); `1` beyond `|y| = 22`.
//!
//! The tests bound the error of each against libm over the ranges the loop produces (and
//! `ln` over 1e-300..1e300), and check the lanes against the scalar bit for bit.

// The constants are fdlibm's, digit for digit as published (they round to the same f64).
#![allow(clippy::excessive_precision)]

use crate::lanes::{ROUNDER, Real, c};
use simba::simd::SimdBool;

const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
/// fdlibm's `invln2`, 1.44269504088896338700e+00 (the same f64 as `LOG2_E`)
const INV_LN2: f64 = std::f64::consts::LOG2_E;
// fdlibm e_log.c
const LG1: f64 = 6.666_666_666_666_735_130e-1;
const LG2: f64 = 3.999_999_999_940_941_908e-1;
const LG3: f64 = 2.857_142_874_366_239_149e-1;
const LG4: f64 = 2.222_219_843_214_978_396e-1;
const LG5: f64 = 1.818_357_216_161_805_012e-1;
const LG6: f64 = 1.531_383_769_920_937_332e-1;
const LG7: f64 = 1.479_819_860_511_658_591e-1;
// fdlibm e_exp.c
const P1: f64 = 1.666_666_666_666_660_190_37e-1;
const P2: f64 = -2.777_777_777_701_559_338_42e-3;
const P3: f64 = 6.613_756_321_437_934_361_17e-5;
const P4: f64 = -1.653_390_220_546_525_153_90e-6;
const P5: f64 = 4.138_136_797_057_238_460_39e-8;
/// Below this `|x|` the exponent field of `x` is not a normal one (or nearly): `ln`
/// rescales by `2^200` first.
const TINY: f64 = 1e-290;
const TWO_POW_200: f64 = 1.606_938_044_258_990_275_541_962_092_341_162_602_522_202_993_782_792_835_301_376e60;

/// `ln x` for positive `x` (finite; `x > 0`). fdlibm's `e_log.c` reduction and
/// polynomial.
#[inline(always)]
pub fn ln<T: Real>(x: T) -> T {
    let tiny = x.simd_lt(c(TINY));
    let x = x.select(!tiny, x * c(TWO_POW_200));
    let (m, e) = x.frexp1();
    let e = e.select(!tiny, e - c(200.0));
    let big = m.simd_gt(c(std::f64::consts::SQRT_2));
    let m = (m * c(0.5)).select(big, m);
    let k = (e + T::one()).select(big, e);
    let f = m - T::one();
    let hfsq = c::<T>(0.5) * f * f;
    let s = f / (c::<T>(2.0) + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (c::<T>(LG2) + w * (c::<T>(LG4) + w * c::<T>(LG6)));
    let t2 = z * (c::<T>(LG1) + w * (c::<T>(LG3) + w * (c::<T>(LG5) + w * c::<T>(LG7))));
    let r = t2 + t1;
    k * c(LN2_HI) - ((hfsq - (s * (hfsq + r) + k * c(LN2_LO))) - f)
}

/// `exp(y)`, `y` clamped to `[-700, 700]` (the loop stays far inside). fdlibm's `e_exp.c`
/// reduction and rational form.
#[inline(always)]
pub fn exp<T: Real>(y: T) -> T {
    let y = c::<T>(-700.0).select(y.simd_lt(c(-700.0)), y);
    let y = c::<T>(700.0).select(y.simd_gt(c(700.0)), y);
    let k = (y * c(INV_LN2) + c(ROUNDER)) - c(ROUNDER);
    let hi = y - k * c(LN2_HI);
    let lo = k * c(LN2_LO);
    let r = hi - lo;
    let cc = exp_c(r);
    let e = T::one() - ((lo - (r * cc) / (c::<T>(2.0) - cc)) - hi);
    e * k.exp2i()
}

/// fdlibm's `c = r - r^2 (P1 + r^2 (P2 + ...))`, with `exp(r) = 1 + r + r c / (2 - c)`.
#[inline(always)]
fn exp_c<T: Real>(r: T) -> T {
    let t = r * r;
    r - t * (c::<T>(P1) + t * (c::<T>(P2) + t * (c::<T>(P3) + t * (c::<T>(P4) + t * c::<T>(P5)))))
}

/// `sign(x) |x|^alpha` (the paper's `sig^alpha`), `0` at `0`, `±inf` at `±inf`, NaN at NaN.
#[inline(always)]
pub fn sig_alpha<T: Real>(x: T, alpha: f64) -> T {
    let a = x.simd_abs();
    let p = exp(c::<T>(alpha) * ln(a));
    let p = T::zero().select(a.simd_eq(T::zero()), p);
    // inf and NaN: |x| itself (ln above saw their exponent field as a number)
    let p = p.select(a.simd_lt(c(f64::INFINITY)), a);
    (-p).select(x.simd_lt(T::zero()), p)
}

/// `expm1(u)` for `|u| <= ln2/2`: the `k = 0` form of [`exp`], `u + u c / (2 - c)`.
#[inline(always)]
fn expm1_near_zero<T: Real>(u: T) -> T {
    let cc = exp_c(u);
    u + (u * cc) / (c::<T>(2.0) - cc)
}

/// `tanh(y)`, fdlibm's `s_tanh.c` form `-t / (t + 2)` with `t = expm1(-2|y|)`.
#[inline(always)]
pub fn tanh<T: Real>(y: T) -> T {
    let a = y.simd_abs();
    let u = a * c(-2.0);
    // expm1(u): for |u| <= ln2/2 the k = 0 form of exp, exact in relative terms; else exp - 1.
    // Where every lane takes the same form, only that one is computed (the selection would
    // return it bit for bit); the loop's rate and velocity errors do, except while they
    // cross the threshold.
    let near = a.simd_lt(c(0.5 * 0.346_573_590_279_972_65));
    let t = if near.all() {
        expm1_near_zero(u)
    } else if near.none() {
        exp(u) - T::one()
    } else {
        expm1_near_zero(u).select(near, exp(u) - T::one())
    };
    // t <= 0, so |t| = -t; |t| keeps tanh(+0) = +0 (and the sign of y is copied)
    let r = t.simd_abs() / (t + c(2.0));
    let r = T::one().select(a.simd_gt(c(22.0)), r);
    r.simd_copysign(y)
}

// fdlibm e_rem_pio2.c (the medium case) and k_sin.c / k_cos.c
/// fdlibm's `invpio2`, 6.36619772367581382433e-01 (the same f64 as `FRAC_2_PI`)
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
const PIO2_1: f64 = 1.570_796_326_734_125_614_17;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;
/// Below this `|x|` the reduction by multiples of `pi/2` with 33-bit parts is exact in its
/// first product (`n < 2^20`); beyond it, [`sin_cos`] falls back to libm lane by lane.
pub const SIN_COS_REDUCED_UP_TO: f64 = 1.0e6;

/// `(sin x, cos x)`: fdlibm's medium-range reduction `x = n pi/2 + (y0 + y1)` (always
/// with its second, 118-bit step, where fdlibm decides by the exponents), its `k_sin`
/// and `k_cos` polynomials on `|y| <= pi/4` (the choice of `k_cos`'s `qx` by selection),
/// and the quadrant from the low bits of `n`. Beyond `|x| = 1e6` (never in a closed loop
/// of ordinary length: the argument is `omega t + phi`) libm's `sin_cos`, lane by lane.
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    let k = c::<T>;
    let n = (x * k(INV_PIO2) + k(ROUNDER)) - k(ROUNDER);
    // 2nd step of e_rem_pio2: r = x - n pio2_1 - n pio2_2, with the tail y1
    let t = x - n * k(PIO2_1);
    let w = n * k(PIO2_2);
    let r = t - w;
    let w = n * k(PIO2_2T) - ((t - r) - w);
    let y0 = r - w;
    let y1 = (r - y0) - w;
    // k_sin(y0, y1, iy = 1)
    let z = y0 * y0;
    let v = z * y0;
    let rs = k(S2) + z * (k(S3) + z * (k(S4) + z * (k(S5) + z * k(S6))));
    let sin_r = y0 - ((z * (k(0.5) * y1 - v * rs) - y1) - v * k(S1));
    // k_cos(y0, y1)
    let rc = z * (k(C1) + z * (k(C2) + z * (k(C3) + z * (k(C4) + z * (k(C5) + z * k(C6))))));
    let a = y0.simd_abs();
    let qx = T::zero().select(a.simd_lt(k(0.3)), (y0.simd_abs() * k(0.25)).hi_word());
    let qx = k(0.28125).select(a.simd_gt(k(0.78125)), qx);
    let hz = k(0.5) * z - qx;
    let cos_r = (T::one() - qx) - (hz - (z * rc - y0 * y1));
    // quadrant n mod 4
    let (swap, negate_sin, negate_cos) = n.quadrant();
    let (s, c_) = (cos_r.select(swap, sin_r), sin_r.select(swap, cos_r));
    let (s, c_) = ((-s).select(negate_sin, s), (-c_).select(negate_cos, c_));
    let far = x.simd_abs().simd_lt(k(SIN_COS_REDUCED_UP_TO));
    if far.all() {
        (s, c_)
    } else {
        let libm = |f: fn(f64) -> f64| T::from_lanes(|i| f(x.lane(i)));
        (s.select(far, libm(f64::sin)), c_.select(far, libm(f64::cos)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::WideF64x4;

    /// The largest relative error of the scalar kernel against libm over `inputs`
    /// (relative to `max(|exact|, floor)`), and the lanes' bits against the scalar's.
    fn check(
        inputs: &[f64],
        kernel: impl Fn(f64) -> f64,
        lanes: impl Fn(WideF64x4) -> WideF64x4,
        libm: impl Fn(f64) -> f64,
    ) -> (f64, f64) {
        let mut out = (0.0f64, 0.0f64);
        for chunk in inputs.chunks(4) {
            let v = lanes(WideF64x4::from_lanes(|i| chunk[i % chunk.len()]));
            for (i, &x) in chunk.iter().enumerate() {
                let got = kernel(x);
                assert_eq!(v.lane(i).to_bits(), got.to_bits(), "lane {i} differs from the scalar at {x:e}");
                let want = libm(x);
                let e = if got == want { 0.0 } else { (got - want).abs() / want.abs() };
                if e > out.0 {
                    out = (e, x);
                }
            }
        }
        out
    }

    /// Log-spaced magnitudes from 10^lo to 10^hi, both signs.
    fn both_signs(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        (0..n).map(|i| 10f64.powf(lo + (hi - lo) * i as f64 / (n - 1) as f64)).flat_map(|m| [m, -m]).collect()
    }

    #[test]
    fn ln_is_within_two_ulp_of_libm() {
        let x: Vec<f64> = both_signs(-300.0, 300.0, 20_000).into_iter().map(f64::abs).collect();
        let near_one: Vec<f64> = (0..4000).map(|i| 1.0 + (i as f64 - 2000.0) * 1e-4).collect();
        for set in [x, near_one] {
            let (e, at) = check(&set, ln, ln, f64::ln);
            eprintln!("ln: largest relative error {e:.2e} at {at:e}");
            assert!(e < 2.3e-16, "ln: relative error {e:e} at {at:e}");
        }
    }

    #[test]
    fn exp_is_within_two_ulp_of_libm() {
        let y: Vec<f64> = (0..40_000).map(|i| -700.0 + i as f64 * 0.035).collect();
        let (e, at) = check(&y, exp, exp, f64::exp);
        eprintln!("exp: largest relative error {e:.2e} at {at}");
        assert!(e < 2.3e-16, "exp: relative error {e:e} at {at}");
    }

    #[test]
    fn sig_alpha_matches_powf_over_the_error_range() {
        // |w_e|, |v_e| from the steady-state chatter (1e-12) to the initial errors (1e2),
        // and far beyond on both sides
        for (lo, hi, bound) in [(-12.0, 2.0, 4e-15), (-300.0, 300.0, 1.5e-13)] {
            let x = both_signs(lo, hi, 10_000);
            for alpha in [0.5, 0.6, 0.7, 0.9] {
                let powf = |s: f64| s.signum() * s.abs().powf(alpha);
                let (e, at) = check(&x, |s| sig_alpha(s, alpha), |v| sig_alpha(v, alpha), powf);
                eprintln!("sig_alpha, 1e{lo}..1e{hi}, alpha {alpha}: largest relative error {e:.2e} at {at:e}");
                assert!(e < bound, "alpha {alpha}: relative error {e:e} at {at:e}");
            }
        }
    }

    #[test]
    fn tanh_matches_libm_over_the_smoothed_sign_range() {
        // beta up to 500 (eq. 24's beta5) times errors from 1e-12 to 1e2, and the switch
        // points of the kernel (|2y| = ln2/2, |y| = 22) densely
        let mut y = both_signs(-12.0, 4.7, 20_000);
        y.extend((0..4000).map(|i| 0.15 + i as f64 * 1e-5));
        y.extend((0..4000).map(|i| 21.9 + i as f64 * 5e-5));
        let (e, at) = check(&y, tanh, tanh, f64::tanh);
        eprintln!("tanh: largest relative error {e:.2e} at {at:e}");
        assert!(e < 1e-15, "tanh: relative error {e:e} at {at:e}");
    }

    /// `tanh` on four lanes that take both `expm1` forms, one, or the other (or neither:
    /// NaN, infinities, beyond 22), and at the switch between the forms, gives each lane
    /// the scalar's bits (NaN where the scalar gives NaN).
    #[test]
    fn tanh_lanes_take_the_scalar_form_whichever_forms_they_mix() {
        let switch: f64 = 0.5 * 0.346_573_590_279_972_65;
        let below = f64::from_bits(switch.to_bits() - 1);
        let cases: [[f64; 4]; 8] = [
            [f64::NAN, 0.1, f64::INFINITY, 0.2],
            [f64::NAN; 4],
            [f64::INFINITY, f64::NEG_INFINITY, 30.0, f64::NAN],
            [switch, below, -0.0, 0.0],
            [-switch, -below, 1e-300, -1e-12],
            [0.01, -0.02, 0.03, 0.17],
            [0.5, -3.0, 21.9, 22.5],
            [0.1, -0.5, 1e-8, -30.0],
        ];
        for x in cases {
            let lanes = tanh(WideF64x4::from_lanes(|i| x[i]));
            for (i, &v) in x.iter().enumerate() {
                let (l, s) = (lanes.lane(i), tanh(v));
                assert!(
                    l.to_bits() == s.to_bits() || (l.is_nan() && s.is_nan()),
                    "tanh({v:e}) lane {i} of {x:?}: {l:e} vs {s:e}"
                );
            }
        }
    }

    #[test]
    fn sin_cos_is_within_an_ulp_of_libm_in_absolute_terms() {
        // omega t + phi: up to 2 rad/s x a few thousand s, both signs, near multiples of
        // pi/2 and across the k_cos switch points, and the libm fallback beyond 1e6
        let mut x: Vec<f64> = (0..40_000).map(|i| (i as f64 - 20_000.0) * 0.1013).collect();
        for k in -2000..2000 {
            let m = k as f64 * std::f64::consts::FRAC_PI_2;
            x.extend([m, m + 1e-9, m - 1e-12, m + 0.3, m - 0.78125, m + std::f64::consts::FRAC_PI_4 * 0.999_999]);
        }
        x.extend([1e6, -1e6 - 3.0, 2.5e7, 1e15]);
        for (name, pick, libm) in [("sin", 0usize, f64::sin as fn(f64) -> f64), ("cos", 1, f64::cos)] {
            let kernel = |v: f64| if pick == 0 { sin_cos(v).0 } else { sin_cos(v).1 };
            let lanes = |v: WideF64x4| if pick == 0 { sin_cos(v).0 } else { sin_cos(v).1 };
            // absolute error: the harmonics are forcing terms, not divided by anything
            let (e, at) = check(&x, kernel, lanes, libm);
            let abs = x.iter().map(|&v| (kernel(v) - libm(v)).abs()).fold(0.0f64, f64::max);
            eprintln!("{name}: largest absolute error {abs:.2e}; relative {e:.2e} at {at:e}");
            assert!(abs < 2.3e-16, "{name}: absolute error {abs:e}");
        }
    }

    #[test]
    fn constants_are_fdlibms_bits() {
        assert_eq!(LN2_HI.to_bits(), 0x3fe6_2e42_fee0_0000);
        assert_eq!(LN2_LO.to_bits(), 0x3dea_39ef_3579_3c76);
        assert_eq!(INV_LN2.to_bits(), 0x3ff7_1547_652b_82fe);
        assert_eq!(PIO2_1.to_bits(), 0x3ff9_21fb_5440_0000);
        assert_eq!(PIO2_2.to_bits(), 0x3dd0_b461_1a60_0000);
        assert_eq!(INV_PIO2.to_bits(), 0x3fe4_5f30_6dc9_c883);
        assert_eq!(PIO2_2T.to_bits(), 0x3ba3_198a_2e03_7073);
        let published: [(f64, u64); 24] = [
            (LG1, 0x3fe5_5555_5555_5593),
            (LG2, 0x3fd9_9999_9997_fa04),
            (LG3, 0x3fd2_4924_9422_9359),
            (LG4, 0x3fcc_71c5_1d8e_78af),
            (LG5, 0x3fc7_4664_96cb_03de),
            (LG6, 0x3fc3_9a09_d078_c69f),
            (LG7, 0x3fc2_f112_df3e_5244),
            (P1, 0x3fc5_5555_5555_553e),
            (P2, 0xbf66_c16c_16be_bd93),
            (P3, 0x3f11_566a_af25_de2c),
            (P4, 0xbebb_bd41_c5d2_6bf1),
            (P5, 0x3e66_3769_72be_a4d0),
            (S1, 0xbfc5_5555_5555_5549),
            (S2, 0x3f81_1111_1110_f8a6),
            (S3, 0xbf2a_01a0_19c1_61d5),
            (S4, 0x3ec7_1de3_57b1_fe7d),
            (S5, 0xbe5a_e5e6_8a2b_9ceb),
            (S6, 0x3de5_d93a_5acf_d57c),
            (C1, 0x3fa5_5555_5555_554c),
            (C2, 0xbf56_c16c_16c1_5177),
            (C3, 0x3efa_01a0_19cb_1590),
            (C4, 0xbe92_7e4f_809c_52ad),
            (C5, 0x3e21_ee9e_bdb4_b1c4),
            (C6, 0xbda8_fae9_be88_38d4),
        ];
        for (k, (v, bits)) in published.iter().enumerate() {
            assert_eq!(v.to_bits(), *bits, "constant {k}: {v:e}");
        }
    }

    #[test]
    fn special_values() {
        for (x, want) in
            [(0.0, 0.0), (-0.0, 0.0), (f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY)]
        {
            assert_eq!(sig_alpha(x, 0.6), want, "sig({x})");
        }
        assert!(sig_alpha(f64::NAN, 0.6).is_nan());
        assert_eq!(sig_alpha(1.0, 0.6), 1.0);
        assert_eq!(sig_alpha(-1.0, 0.6), -1.0);
        for (y, want) in [
            (0.0f64, 0.0f64),
            (-0.0, -0.0),
            (f64::INFINITY, 1.0),
            (f64::NEG_INFINITY, -1.0),
            (30.0, 1.0),
            (-30.0, -1.0),
        ] {
            assert_eq!(tanh(y).to_bits(), want.to_bits(), "tanh({y})");
            assert_eq!(tanh(y).to_bits(), y.tanh().to_bits(), "tanh({y}) against libm");
        }
        assert!(tanh(f64::NAN).is_nan());
        let v = sig_alpha(WideF64x4::from_lanes(|i| [0.0, f64::NAN, f64::NEG_INFINITY, -8.0][i]), 1.0 / 3.0);
        assert_eq!((v.lane(0), v.lane(2)), (0.0, f64::NEG_INFINITY));
        assert!(v.lane(1).is_nan());
        assert!((v.lane(3) + 2.0).abs() < 1e-15);
    }
}
