//! Lanes: the scalar type the physics is written over, so that one source flies one
//! scenario (`f64`), four scenarios in lockstep (`WideF64x4`, structure of arrays: each
//! SIMD lane is one scenario) or eight ([`WideF64x8`]: two four-lane groups interleaved,
//! see [`pair`]).
//!
//! [`Real`] is what the dynamics, the controllers and the closed loop ask of a number:
//! nalgebra's `SimdRealField` (arithmetic, sqrt, comparisons, selection), per-lane access,
//! and two exact bit-level operations (`frexp1`, `exp2i`) on which the transcendental
//! kernels of `crate::transcendental` are built. Every operation of the loop is either
//! one IEEE operation per lane in the same order on both types, or exact, so a lane of
//! the batched loop gives the bits of the scalar loop on the same scenario.

use nalgebra::SimdRealField;
use simba::simd::SimdValue;
pub use simba::simd::{WideBoolF64x4, WideF64x4};
use wide::f64x4;

pub mod pair;
pub use pair::Pair;

/// Eight scenarios: two [`WideF64x4`] groups in one instruction stream.
pub type WideF64x8 = Pair<WideF64x4>;

/// A real number on `LANES` lanes (`SimdValue::LANES`): `f64` (one scenario),
/// [`WideF64x4`] (four) or [`WideF64x8`] (eight).
pub trait Real: SimdRealField<Element = f64> + Copy {
    /// Every lane `x`.
    fn splat_f64(x: f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// The lanes `f(0), f(1), ...`.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    /// Bit `i` set where lane `i` is `== 0`.
    fn zero_lanes(self) -> u32;
    /// Lane `i` from `a` where bit `i` of `mask` is set, else from `b`.
    fn blend(mask: u32, a: Self, b: Self) -> Self;
    /// For positive normal lanes `x`: `(m, e)` with `x = m 2^e`, `1 <= m < 2` and `e` an
    /// integer. Exact (bit fields).
    fn frexp1(self) -> (Self, Self);
    /// `2^k` for integer-valued lanes `k` in `[-1022, 1023]`. Exact (bit fields).
    fn exp2i(self) -> Self;
    /// The lanes with the low 32 bits of their bit pattern cleared (fdlibm's
    /// `INSERT_WORDS(x, hi, 0)`). Exact.
    fn hi_word(self) -> Self;
    /// For integer-valued lanes `n` (`|n| < 2^51`), masks of `n mod 4`: (bit 0 set, bit 1
    /// set, bit 0 xor bit 1), the quadrant selections of `sin_cos`. Exact.
    fn quadrant(self) -> (Self::SimdBool, Self::SimdBool, Self::SimdBool);
}

/// The high 32 bits of an f64.
const HI_WORD: u64 = 0xffff_ffff_0000_0000;
/// The bits of the mantissa field of an f64.
const MANTISSA: u64 = (1 << 52) - 1;
/// The bits of 1.0.
const ONE_BITS: u64 = 0x3ff0_0000_0000_0000;
/// `2^52` as bits: `from_bits(TWO52_BITS | n) - 2^52 == n` for `n < 2^52`.
const TWO52_BITS: u64 = 0x4330_0000_0000_0000;
/// `1.5 * 2^52`: `(x + ROUNDER) - ROUNDER` rounds `|x| < 2^51` to an integer (ties to
/// even), and the low bits of `x + ROUNDER` hold that integer.
pub const ROUNDER: f64 = 6_755_399_441_055_744.0;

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
    #[inline(always)]
    fn frexp1(self) -> (Self, Self) {
        let b = self.to_bits();
        let e = f64::from_bits(TWO52_BITS | (b >> 52)) - (4_503_599_627_370_496.0 + 1023.0);
        (f64::from_bits((b & MANTISSA) | ONE_BITS), e)
    }
    #[inline(always)]
    fn exp2i(self) -> Self {
        f64::from_bits((self + (ROUNDER + 1023.0)).to_bits() << 52)
    }
    #[inline(always)]
    fn hi_word(self) -> Self {
        f64::from_bits(self.to_bits() & HI_WORD)
    }
    #[inline(always)]
    fn quadrant(self) -> (bool, bool, bool) {
        let q = (self + ROUNDER).to_bits();
        (q & 1 == 1, q & 2 == 2, (q ^ (q >> 1)) & 1 == 1)
    }
}

impl Real for WideF64x4 {
    #[inline(always)]
    fn splat_f64(x: f64) -> Self {
        let v = lanes_of(x, x, x, x);
        WideF64x4(v)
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
        let bit = |i: u32| if mask >> i & 1 == 1 { f64::from_bits(u64::MAX) } else { 0.0 };
        WideF64x4(lanes_of(bit(0), bit(1), bit(2), bit(3)).select(a.0, b.0))
    }
    #[inline(always)]
    fn frexp1(self) -> (Self, Self) {
        let bits = |b: u64| f64x4::splat(f64::from_bits(b));
        let m = (self.0 & bits(MANTISSA)) | bits(ONE_BITS);
        let e = (shift_bits::<true>(self.0) | bits(TWO52_BITS)) - f64x4::splat(4_503_599_627_370_496.0 + 1023.0);
        (WideF64x4(m), WideF64x4(e))
    }
    #[inline(always)]
    fn exp2i(self) -> Self {
        WideF64x4(shift_bits::<false>(self.0 + f64x4::splat(ROUNDER + 1023.0)))
    }
    #[inline(always)]
    fn hi_word(self) -> Self {
        WideF64x4(self.0 & f64x4::splat(f64::from_bits(HI_WORD)))
    }
    #[inline(always)]
    fn quadrant(self) -> (WideBoolF64x4, WideBoolF64x4, WideBoolF64x4) {
        // The low bits of n + ROUNDER hold n mod 4; as f64 bit patterns they are zero or
        // subnormal, and a comparison with zero turns each bit into a lane mask.
        let q = self.0 + f64x4::splat(ROUNDER);
        let bit = |b: u64| (q & f64x4::splat(f64::from_bits(b))).simd_ne(f64x4::ZERO);
        let (b0, b1) = (bit(1), bit(2));
        (WideBoolF64x4(b0), WideBoolF64x4(b1), WideBoolF64x4(b0 ^ b1))
    }
}

/// Two groups of four lanes: every operation is [`WideF64x4`]'s on each half.
impl Real for WideF64x8 {
    #[inline(always)]
    fn splat_f64(x: f64) -> Self {
        Pair(WideF64x4::splat_f64(x), WideF64x4::splat_f64(x))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        let n = <WideF64x4 as SimdValue>::LANES;
        if i < n { self.0.lane(i) } else { self.1.lane(i - n) }
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        let n = <WideF64x4 as SimdValue>::LANES;
        let lo = WideF64x4::from_lanes(&mut f);
        Pair(lo, WideF64x4::from_lanes(|i| f(i + n)))
    }
    #[inline(always)]
    fn zero_lanes(self) -> u32 {
        self.0.zero_lanes() | self.1.zero_lanes() << <WideF64x4 as SimdValue>::LANES
    }
    #[inline(always)]
    fn blend(mask: u32, a: Self, b: Self) -> Self {
        let n = <WideF64x4 as SimdValue>::LANES;
        Pair(WideF64x4::blend(mask & all_lanes(n), a.0, b.0), WideF64x4::blend(mask >> n, a.1, b.1))
    }
    #[inline(always)]
    fn frexp1(self) -> (Self, Self) {
        let ((m0, e0), (m1, e1)) = (self.0.frexp1(), self.1.frexp1());
        (Pair(m0, m1), Pair(e0, e1))
    }
    #[inline(always)]
    fn exp2i(self) -> Self {
        Pair(self.0.exp2i(), self.1.exp2i())
    }
    #[inline(always)]
    fn hi_word(self) -> Self {
        Pair(self.0.hi_word(), self.1.hi_word())
    }
    #[inline(always)]
    fn quadrant(self) -> (Self::SimdBool, Self::SimdBool, Self::SimdBool) {
        let ((a0, b0, c0), (a1, b1, c1)) = (self.0.quadrant(), self.1.quadrant());
        (Pair(a0, a1), Pair(b0, b1), Pair(c0, c1))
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

/// The 64-bit lanes of `v` as integers shifted by 52 bits, right (`RIGHT`) or left, by
/// immediate-count shift instructions. (`wide`'s `u64x4` shifts by a run-time count that
/// it stores and reloads, a store-forwarding stall that made `ln` twice as slow.)
#[inline(always)]
fn shift_bits<const RIGHT: bool>(v: f64x4) -> f64x4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use std::arch::x86_64::{__m256i, _mm256_slli_epi64, _mm256_srli_epi64};
        // SAFETY: AVX2 is enabled at compile time; `f64x4` is 32 bytes of four lanes,
        // reinterpreted as four 64-bit integers and back.
        unsafe {
            let i = std::mem::transmute::<f64x4, __m256i>(v);
            let r = if RIGHT { _mm256_srli_epi64::<52>(i) } else { _mm256_slli_epi64::<52>(i) };
            std::mem::transmute::<__m256i, f64x4>(r)
        }
    }
    #[cfg(all(target_arch = "x86_64", not(target_feature = "avx2")))]
    {
        use std::arch::x86_64::{__m128i, _mm_slli_epi64, _mm_srli_epi64};
        // SAFETY: SSE2 is part of x86_64; `f64x4` is 32 bytes, reinterpreted as two
        // vectors of two 64-bit integers (low lanes first) and back.
        unsafe {
            let [a, b] = std::mem::transmute::<f64x4, [__m128i; 2]>(v);
            let r = if RIGHT {
                [_mm_srli_epi64::<52>(a), _mm_srli_epi64::<52>(b)]
            } else {
                [_mm_slli_epi64::<52>(a), _mm_slli_epi64::<52>(b)]
            };
            std::mem::transmute::<[__m128i; 2], f64x4>(r)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        f64x4::from(v.to_array().map(|x| f64::from_bits(if RIGHT { x.to_bits() >> 52 } else { x.to_bits() << 52 })))
    }
}

/// The most lanes any [`Real`] carries (fixed-size per-lane bookkeeping).
pub const MAX_LANES: usize = 8;

/// Every lane `x` (shorthand for [`Real::splat_f64`]).
#[inline(always)]
pub fn c<T: Real>(x: f64) -> T {
    T::splat_f64(x)
}

/// The matrix (or vector) whose lane `i` is `each(i)`: the constants of a lane group
/// gathered from its scenarios.
pub fn gather<T: Real, const R: usize, const C: usize>(
    each: impl Fn(usize) -> nalgebra::SMatrix<f64, R, C>,
) -> nalgebra::SMatrix<T, R, C> {
    nalgebra::SMatrix::from_fn(|r, k| T::from_lanes(|i| each(i)[(r, k)]))
}

/// Bit mask with the lowest `lanes` bits set.
#[inline(always)]
pub fn all_lanes(lanes: usize) -> u32 {
    (1u32 << lanes) - 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SimdComplexField, SimdPartialOrd, SimdValue};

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
    fn eight_lanes_are_two_groups_of_four_in_order() {
        let x = [1.5, -2.0, 0.0, 7e300, -0.0, 3.25, f64::NAN, 1e-310];
        let v = WideF64x8::from_lanes(|i| x[i]);
        assert_eq!(<WideF64x8 as SimdValue>::LANES, 8);
        for (i, xi) in x.iter().enumerate() {
            assert_eq!(v.lane(i).to_bits(), xi.to_bits(), "lane {i}");
            assert_eq!(v.extract(i).to_bits(), xi.to_bits(), "lane {i}");
        }
        assert_eq!(v.zero_lanes(), 0b0001_0100);
        let w = WideF64x8::splat_f64(9.0);
        let b = WideF64x8::blend(0b1010_0110, v, w);
        let expect = |i: usize| if 0b1010_0110u32 >> i & 1 == 1 { x[i] } else { 9.0 };
        assert!((0..8).all(|i| b.lane(i).to_bits() == expect(i).to_bits()));
        // comparisons and selections keep lane order across the halves
        let gt = v.simd_gt(WideF64x8::splat_f64(0.0));
        assert_eq!(simba::simd::SimdBool::bitmask(gt), 0b1010_1001);
        // every operation of a lane gives the bits of the scalar operation
        let y = WideF64x8::from_lanes(|i| [0.3, 7.0, -1.5, 2.0, 1e-300, -4.0, 5.0, 0.125][i]);
        let ops = [(v + y, 0), (v - y, 1), (v * y, 2), (v / y, 3)];
        for (r, op) in ops {
            for (i, xi) in x.iter().enumerate() {
                let s = [xi + y.lane(i), xi - y.lane(i), xi * y.lane(i), xi / y.lane(i)][op];
                assert_eq!(r.lane(i).to_bits(), s.to_bits(), "op {op}, lane {i}");
            }
        }
        let root = y.simd_abs().simd_sqrt();
        assert!((0..8).all(|i| root.lane(i).to_bits() == y.lane(i).abs().sqrt().to_bits()));
        let (m, e) = WideF64x8::from_lanes(|i| y.lane(i).abs()).frexp1();
        for i in 0..8 {
            let (ms, es) = y.lane(i).abs().frexp1();
            assert_eq!((m.lane(i).to_bits(), e.lane(i).to_bits()), (ms.to_bits(), es.to_bits()), "lane {i}");
        }
        let q = WideF64x8::from_lanes(|i| i as f64).quadrant();
        for i in 0..8 {
            let (a, b, c) = (i as f64).quadrant();
            let bit = |m: Pair<WideBoolF64x4>| simba::simd::SimdBool::bitmask(m) >> i & 1 == 1;
            assert_eq!((bit(q.0), bit(q.1), bit(q.2)), (a, b, c), "lane {i}");
        }
    }

    #[test]
    fn frexp1_and_exp2i_are_exact_on_both_types() {
        for x in [1.0, 1.5, 2.0, 3.0, 0.1, 1e-300, 7e300, f64::MIN_POSITIVE, 1.0 - f64::EPSILON / 2.0] {
            let (m, e) = x.frexp1();
            assert!((1.0..2.0).contains(&m) && e.fract() == 0.0, "{x}: {m} {e}");
            assert_eq!(m * 2f64.powi(e as i32), x, "{x}");
            // distinct lanes, so that swapped halves or lanes would show
            let v = WideF64x4::from_lanes(|i| [x, 1.25, x * 0.5, 3.0e-7][i]);
            let (ml, el) = v.frexp1();
            for i in 0..4 {
                let (ms, es) = v.lane(i).frexp1();
                assert_eq!((ml.lane(i).to_bits(), el.lane(i).to_bits()), (ms.to_bits(), es.to_bits()), "{x} lane {i}");
            }
            assert_eq!((ml.lane(0).to_bits(), el.lane(0).to_bits()), (m.to_bits(), e.to_bits()));
        }
        for k in [-1022, -1000, -1, 0, 1, 52, 1023] {
            let p = (k as f64).exp2i();
            assert_eq!(p, 2f64.powi(k), "{k}");
            let v = WideF64x4::from_lanes(|i| [k as f64, 0.0, -3.0, 7.0][i]).exp2i();
            assert_eq!([0, 1, 2, 3].map(|i| v.lane(i)), [p, 1.0, 0.125, 128.0], "{k}");
        }
    }
}
