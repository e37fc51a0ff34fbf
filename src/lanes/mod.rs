//! Lanes: the scalar type the physics is written over, so that one source flies one
//! scenario (`f64`), four scenarios in lockstep (`WideF64x4`, structure of arrays: each
//! SIMD lane is one scenario) or eight ([`WideF64x8`]: two four-lane groups interleaved,
//! see [`pair`]; in a build for AVX-512, `Avx512F64x8`: eight lanes in one register, see
//! `avx512`).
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

/// simba's `if_else`, `if_else2` and `if_else3` of a mask type by selections (every branch
/// evaluated, as simba's own lane types do), for the mask types of `pair` and `avx512`.
macro_rules! select_if_else {
    () => {
        #[inline(always)]
        fn if_else<Res: SimdValue<SimdBool = Self>>(
            self,
            if_value: impl FnOnce() -> Res,
            else_value: impl FnOnce() -> Res,
        ) -> Res {
            let (a, b) = (if_value(), else_value());
            a.select(self, b)
        }
        #[inline(always)]
        fn if_else2<Res: SimdValue<SimdBool = Self>>(
            self,
            if_value: impl FnOnce() -> Res,
            else_if: (impl FnOnce() -> Self, impl FnOnce() -> Res),
            else_value: impl FnOnce() -> Res,
        ) -> Res {
            let (a, b, c) = (if_value(), else_if.1(), else_value());
            a.select(self, b.select(else_if.0(), c))
        }
        #[inline(always)]
        fn if_else3<Res: SimdValue<SimdBool = Self>>(
            self,
            if_value: impl FnOnce() -> Res,
            else_if: (impl FnOnce() -> Self, impl FnOnce() -> Res),
            else_else_if: (impl FnOnce() -> Self, impl FnOnce() -> Res),
            else_value: impl FnOnce() -> Res,
        ) -> Res {
            let (a, b, c, d) = (if_value(), else_if.1(), else_else_if.1(), else_value());
            a.select(self, b.select(else_if.0(), c.select(else_else_if.0(), d)))
        }
    };
}

/// simba's `SimdRealField` constants, each defined by `$constant!` (a macro of the type's
/// module that builds the constant from its halves).
macro_rules! real_field_constants {
    ($constant:ident) => {
        $constant!(
            simd_default_epsilon,
            simd_pi,
            simd_two_pi,
            simd_frac_pi_2,
            simd_frac_pi_3,
            simd_frac_pi_4,
            simd_frac_pi_6,
            simd_frac_pi_8,
            simd_frac_1_pi,
            simd_frac_2_pi,
            simd_frac_2_sqrt_pi,
            simd_e,
            simd_log2_e,
            simd_log10_e,
            simd_ln_2,
            simd_ln_10
        );
    };
}

/// simba's `SubsetOf<Self>` of a lane type: every value is its own superset.
macro_rules! subset_of_itself {
    ($T:ty) => {
        impl SubsetOf<$T> for $T {
            #[inline(always)]
            fn to_superset(&self) -> Self {
                *self
            }
            #[inline(always)]
            fn from_superset_unchecked(element: &Self) -> Self {
                *element
            }
            #[inline(always)]
            fn is_in_subset(_: &Self) -> bool {
                true
            }
        }
    };
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
pub mod avx512;
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
pub use avx512::Avx512F64x8;
pub mod pair;
pub use pair::Pair;

/// Eight scenarios: two [`WideF64x4`] groups in one instruction stream.
pub type WideF64x8 = Pair<WideF64x4>;

/// A real number on `LANES` lanes (`SimdValue::LANES`): `f64` (one scenario),
/// [`WideF64x4`] (four), [`WideF64x8`] (eight) or, in a build for AVX-512,
/// `Avx512F64x8` (eight in one register).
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

/// Eight lanes in one AVX-512 register (a build for AVX-512 only): every lane as the
/// scalar `f64` implementation computes it, with the bit operations of [`WideF64x4`].
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
impl Real for Avx512F64x8 {
    #[inline(always)]
    fn splat_f64(x: f64) -> Self {
        Self::splat(x)
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.to_array()[i]
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        let (a, b, c, d) = (f(0), f(1), f(2), f(3));
        let (e, g, h, k) = (f(4), f(5), f(6), f(7));
        Self::from_eight(a, b, c, d, e, g, h, k)
    }
    #[inline(always)]
    fn zero_lanes(self) -> u32 {
        simba::simd::SimdBool::bitmask(nalgebra::SimdPartialOrd::simd_eq(self, Self::splat(0.0))) as u32
    }
    #[inline(always)]
    fn blend(mask: u32, a: Self, b: Self) -> Self {
        a.select(avx512::Avx512Mask8(mask as u8), b)
    }
    #[inline(always)]
    fn frexp1(self) -> (Self, Self) {
        let m = self.and_bits(MANTISSA).or_bits(ONE_BITS);
        let e = self.shift_bits_52::<true>().or_bits(TWO52_BITS) - Self::splat(4_503_599_627_370_496.0 + 1023.0);
        (m, e)
    }
    #[inline(always)]
    fn exp2i(self) -> Self {
        (self + Self::splat(ROUNDER + 1023.0)).shift_bits_52::<false>()
    }
    #[inline(always)]
    fn hi_word(self) -> Self {
        self.and_bits(HI_WORD)
    }
    #[inline(always)]
    fn quadrant(self) -> (Self::SimdBool, Self::SimdBool, Self::SimdBool) {
        // as the four-lane type: the low bits of n + ROUNDER, compared with zero as f64
        let q = self + Self::splat(ROUNDER);
        let bit = |b: u64| nalgebra::SimdPartialOrd::simd_ne(q.and_bits(b), Self::splat(0.0));
        let (b0, b1) = (bit(1), bit(2));
        (b0, b1, b0 ^ b1)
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

    /// The eight-lane AVX-512 type (a build for AVX-512 only).
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    mod avx512_lanes {
        use super::*;
        use nalgebra::{SimdComplexField, SimdPartialOrd};
        use num_traits::One;
        use simba::simd::{SimdBool, SimdSigned};

        /// Lanes that exercise signs, zeros, NaN, infinities, subnormals and large values.
        const X: [f64; 8] = [1.5, -2.0, 0.0, 7e300, -0.0, 3.25, f64::NAN, 1e-310];
        const Y: [f64; 8] = [0.3, 7.0, -1.5, f64::INFINITY, 1e-300, -4.0, 5.0, -0.0];

        fn same(a: Avx512F64x8, b: WideF64x8, what: &str) {
            let b = Avx512F64x8::from_pair(b);
            for i in 0..8 {
                assert_eq!(a.lane(i).to_bits(), b.lane(i).to_bits(), "{what}, lane {i}");
            }
        }

        /// Every native operation against the two-halves type (whose lanes the tests of
        /// `super` hold to the scalar's), bit for bit, and the masks bit for bit.
        #[test]
        fn every_native_operation_gives_the_bits_of_two_four_lane_groups() {
            let (x, y) = (Avx512F64x8::from_array(X), Avx512F64x8::from_array(Y));
            let (px, py) = (x.to_pair(), y.to_pair());
            assert_eq!(x.to_array().map(f64::to_bits), X.map(f64::to_bits));
            assert_eq!(Avx512F64x8::from_pair(px).to_array().map(f64::to_bits), X.map(f64::to_bits));
            same(x + y, px + py, "+");
            same(x - y, px - py, "-");
            same(x * y, px * py, "*");
            same(x / y, px / py, "/");
            same(-x, -px, "neg");
            same(SimdSigned::simd_abs(&x), SimdSigned::simd_abs(&px), "abs");
            same(x.simd_abs().simd_sqrt(), px.simd_abs().simd_sqrt(), "sqrt");
            same(x.simd_copysign(y), px.simd_copysign(py), "copysign");
            same(x.hi_word(), px.hi_word(), "hi_word");
            let pos = Avx512F64x8::from_array(X.map(|v| if v.is_finite() && v != 0.0 { v.abs() } else { 2.5 }));
            let ((m, e), (pm, pe)) = (pos.frexp1(), pos.to_pair().frexp1());
            same(m, pm, "frexp1 m");
            same(e, pe, "frexp1 e");
            let k = Avx512F64x8::from_array([-1022.0, -3.0, 0.0, 1.0, 52.0, 1023.0, 7.0, -1.0]);
            same(k.exp2i(), k.to_pair().exp2i(), "exp2i");
            let n = Avx512F64x8::from_array([0.0, 1.0, 2.0, 3.0, 4.0, -1.0, -2.0, 1e9 + 3.0]);
            let (q, pq) = (n.quadrant(), n.to_pair().quadrant());
            assert_eq!([q.0.bitmask(), q.1.bitmask(), q.2.bitmask()], [pq.0.bitmask(), pq.1.bitmask(), pq.2.bitmask()]);
            let masks = [
                (x.simd_gt(y), px.simd_gt(py)),
                (x.simd_lt(y), px.simd_lt(py)),
                (x.simd_ge(y), px.simd_ge(py)),
                (x.simd_le(y), px.simd_le(py)),
                (x.simd_eq(x), px.simd_eq(px)),
                (x.simd_ne(x), px.simd_ne(px)),
            ];
            for (i, (a, b)) in masks.iter().enumerate() {
                assert_eq!(a.bitmask(), b.bitmask(), "comparison {i}");
                assert_eq!((a.all(), a.any(), a.none()), (b.all(), b.any(), b.none()), "comparison {i}");
                assert_eq!((a.and(), a.or(), a.xor()), (b.and(), b.or(), b.xor()), "comparison {i}");
                same(x.select(*a, y), px.select(*b, py), "select");
                same(x.select(!*a, y), px.select(!*b, py), "select !");
                let (c, pc) = (masks[(i + 1) % 6], masks[(i + 1) % 6]);
                assert_eq!((*a & c.0).bitmask(), (*b & pc.1).bitmask());
                assert_eq!((*a | c.0).bitmask(), (*b | pc.1).bitmask());
                assert_eq!((*a ^ c.0).bitmask(), (*b ^ pc.1).bitmask());
            }
            assert_eq!(x.zero_lanes(), 0b0001_0100);
            same(Avx512F64x8::blend(0b1010_0110, x, y), WideF64x8::blend(0b1010_0110, px, py), "blend");
            same(Avx512F64x8::from_lanes(|i| X[i]), px, "from_lanes");
            same(c_splat(-0.0), WideF64x8::splat_f64(-0.0), "splat");
            assert!((0..8).all(|i| x.lane(i).to_bits() == X[i].to_bits() && x.extract(i).to_bits() == X[i].to_bits()));
            let mut r = x;
            r.replace(5, 9.0);
            assert_eq!(r.lane(5), 9.0);
            let mut mask = avx512::Avx512Mask8::splat(false);
            mask.replace(3, true);
            assert_eq!(mask.bitmask(), 0b1000);
            assert!(mask.extract(3) && !mask.extract(2));
            // min, max, clamp and the methods through the halves give the pair's
            for (a, b) in [(x, y), (y, x), (x, x), (-x, x), (x, F64x8NaN())] {
                let (pa, pb) = (a.to_pair(), b.to_pair());
                same(a.simd_min(b), pa.simd_min(pb), "min");
                same(a.simd_max(b), pa.simd_max(pb), "max");
            }
            same(x.simd_clamp(y, y + Avx512F64x8::one()), px.simd_clamp(py, py + WideF64x8::one()), "clamp");
            assert_eq!(x.simd_horizontal_sum().to_bits(), px.simd_horizontal_sum().to_bits());
        }

        /// The six comparisons, min, max, clamp, the masks' reductions and selections on
        /// every pairing of special values (each lane against each other one, equal
        /// lanes, both zeros, both infinities, NaN on either side), against the two-halves
        /// type and against the scalar comparisons.
        #[test]
        fn comparisons_and_masks_on_every_pairing_of_special_values() {
            let v = [0.0, -0.0, 1.0, -1.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1e-310];
            let a = Avx512F64x8::from_array(v);
            let pa = a.to_pair();
            for shift in 0..8 {
                let w: [f64; 8] = std::array::from_fn(|i| v[(i + shift) % 8]);
                let b = Avx512F64x8::from_array(w);
                let pb = b.to_pair();
                let scalar = |f: fn(f64, f64) -> bool| (0..8).fold(0u64, |m, i| m | u64::from(f(v[i], w[i])) << i);
                let masks = [
                    (a.simd_gt(b), pa.simd_gt(pb), scalar(|x, y| x > y)),
                    (a.simd_lt(b), pa.simd_lt(pb), scalar(|x, y| x < y)),
                    (a.simd_ge(b), pa.simd_ge(pb), scalar(|x, y| x >= y)),
                    (a.simd_le(b), pa.simd_le(pb), scalar(|x, y| x <= y)),
                    (a.simd_eq(b), pa.simd_eq(pb), scalar(|x, y| x == y)),
                    (a.simd_ne(b), pa.simd_ne(pb), scalar(|x, y| x != y)),
                ];
                for (k, (m, pm, s)) in masks.iter().enumerate() {
                    assert_eq!((m.bitmask(), pm.bitmask()), (*s, *s), "shift {shift}, comparison {k}");
                    assert_eq!((m.all(), m.any(), m.none()), (pm.all(), pm.any(), pm.none()), "shift {shift}, {k}");
                    assert_eq!((m.and(), m.or(), m.xor()), (pm.and(), pm.or(), pm.xor()), "shift {shift}, {k}");
                    same(a.select(*m, b), pa.select(*pm, pb), "select");
                    let other = masks[(k + 1) % masks.len()];
                    assert_eq!(m.select(other.0, !*m).bitmask(), pm.select(other.1, !*pm).bitmask());
                    assert_eq!(
                        m.if_else(|| a, || b).to_array().map(f64::to_bits),
                        a.select(*m, b).to_array().map(f64::to_bits)
                    );
                }
                same(a.simd_min(b), pa.simd_min(pb), "min");
                same(a.simd_max(b), pa.simd_max(pb), "max");
                same(a.simd_clamp(b, b), pa.simd_clamp(pb, pb), "clamp");
                same(
                    a.simd_clamp(a.simd_min(b), a.simd_max(b)),
                    pa.simd_clamp(pa.simd_min(pb), pa.simd_max(pb)),
                    "clamp",
                );
            }
            // a mask with every lane set
            let finite = Avx512F64x8::from_array([1.0, -2.0, 0.0, -0.0, 1e300, -1e-300, 5.0, 7.0]);
            let all = finite.simd_lt(Avx512F64x8::splat(f64::INFINITY));
            assert!(all.all() && all.and() && all.any() && !all.none() && !all.xor());
            assert_eq!(all.bitmask(), 0xff);
            assert!(avx512::Avx512Mask8::splat(true).all() && avx512::Avx512Mask8::splat(false).none());
            // square roots of negatives, zeros of both signs and infinities
            same(a.simd_sqrt(), pa.simd_sqrt(), "sqrt");
        }

        /// NaN in every lane but the first two (-0.0 and +0.0).
        #[allow(non_snake_case)]
        fn F64x8NaN() -> Avx512F64x8 {
            Avx512F64x8::from_array([-0.0, 0.0, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN])
        }

        fn c_splat(v: f64) -> Avx512F64x8 {
            Avx512F64x8::splat_f64(v)
        }
    }
}
