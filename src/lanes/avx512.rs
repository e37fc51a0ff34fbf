//! Eight scenarios in one 512-bit register: [`Avx512F64x8`] (issue 20), in a build for
//! AVX-512 only (`RUSTFLAGS="-C target-cpu=x86-64-v4"`; README, "Build profile and CI").
//!
//! The eight lanes live in one AVX-512 `zmm` register, and every operation the flight
//! loop performs per step (the four arithmetic operations, square root, negation,
//! absolute value, sign copy, comparisons into mask registers, selections, and the bit
//! operations of `Real`) is one AVX-512 instruction on all eight: the instruction count
//! of a four-lane group for twice the scenarios. Each of those is one IEEE operation per
//! lane (or exact bit manipulation), the operation the four-lane type performs, so a lane
//! gives the bits of the scalar loop; the comparison predicates are `wide`'s (ordered,
//! except `!=`), and selections and masks behave as its blends do on comparison masks;
//! min, max and clamp are `wide`'s and simba's definitions on those instructions.
//!
//! Every other method (simba's transcendental functions, rounding, horizontal
//! reductions, ...) is not on the per-step path. It goes through the two
//! four-lane halves as [`Pair`] computes it, so it gives exactly what [`WideF64x8`] gives.
//!
//! Why only in such a build: the intrinsics are functions compiled with AVX-512 enabled,
//! and LLVM inlines them only into functions that have it too. In the shipped x86-64-v3
//! build, nalgebra's generic code (matrix products, quaternion products, ...) is compiled
//! without it even where the loop calls it from the AVX-512 copy `sim::fly_loop_v4`, so
//! every operation stayed a function call: measured 8.7 pairs/s against 96 for four lanes
//! (README, "Benchmarks, profile and step size"). The same operations written lane by lane
//! in plain Rust, which inline anywhere, left LLVM scalar code (50 pairs/s) and a 33-minute
//! build.

use std::arch::x86_64::{
    __m512d, __m512i, __mmask8, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_NEQ_UQ, _CMP_UNORD_Q,
    _mm512_add_pd, _mm512_and_si512, _mm512_andnot_si512, _mm512_castpd_si512, _mm512_castsi512_pd, _mm512_cmp_pd_mask,
    _mm512_div_pd, _mm512_mask_blend_pd, _mm512_max_pd, _mm512_min_pd, _mm512_mul_pd, _mm512_or_si512,
    _mm512_set1_epi64, _mm512_set1_pd, _mm512_setr_pd, _mm512_slli_epi64, _mm512_sqrt_pd, _mm512_srli_epi64,
    _mm512_sub_pd, _mm512_xor_si512,
};
use std::ops::{
    Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Not, Rem, RemAssign, Sub, SubAssign,
};

use num_traits::{FromPrimitive, Num, One, Zero};
use simba::scalar::{Field, SubsetOf};
use simba::simd::{
    PrimitiveSimdValue, SimdBool, SimdComplexField, SimdPartialOrd, SimdRealField, SimdSigned, SimdValue, WideF64x4,
};

use super::pair::Pair;

/// The four-lane groups' pair, as `super` names it.
type WideF64x8 = Pair<WideF64x4>;

/// Eight f64 lanes in one AVX-512 register, lane `i` in element `i`.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct Avx512F64x8(pub __m512d);

/// The lane masks of [`Avx512F64x8`]: bit `i` set where lane `i` is true (an AVX-512 mask
/// register).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub struct Avx512Mask8(pub __mmask8);

/// One AVX-512 intrinsic. SAFETY (every use): this module is compiled only where the whole
/// build enables AVX-512F (`target_feature = "avx512f"`), so every instruction of the binary
/// may be one, and the CPU it runs on must have it.
macro_rules! avx512 {
    ($e:expr) => {
        unsafe { $e }
    };
}

impl Avx512F64x8 {
    /// The eight lanes, lane 0 first.
    #[inline(always)]
    pub fn to_array(self) -> [f64; 8] {
        // SAFETY: `__m512d` is 64 bytes holding eight f64, element 0 first.
        unsafe { std::mem::transmute::<__m512d, [f64; 8]>(self.0) }
    }
    /// The lanes of `a`, lane 0 first.
    #[inline(always)]
    pub fn from_array(a: [f64; 8]) -> Self {
        // SAFETY: as in `to_array`.
        Self(unsafe { std::mem::transmute::<[f64; 8], __m512d>(a) })
    }
    /// The same lanes as two four-lane groups (the representation of [`WideF64x8`]).
    #[inline(always)]
    pub fn to_pair(self) -> WideF64x8 {
        let a = self.to_array();
        Pair(WideF64x4::from([a[0], a[1], a[2], a[3]]), WideF64x4::from([a[4], a[5], a[6], a[7]]))
    }
    /// The lanes of `p` (low half first).
    #[inline(always)]
    pub fn from_pair(p: WideF64x8) -> Self {
        let (lo, hi): ([f64; 4], [f64; 4]) = (p.0.into(), p.1.into());
        Self::from_array([lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]])
    }
    /// Lane by lane from the pair of halves: `f` on [`WideF64x8`].
    #[inline(always)]
    fn via_pair(self, f: impl FnOnce(WideF64x8) -> WideF64x8) -> Self {
        Self::from_pair(f(self.to_pair()))
    }
    /// Lane by lane from the pair of halves: `f` on two [`WideF64x8`].
    #[inline(always)]
    fn zip_pair(self, other: Self, f: impl FnOnce(WideF64x8, WideF64x8) -> WideF64x8) -> Self {
        Self::from_pair(f(self.to_pair(), other.to_pair()))
    }
    #[inline(always)]
    fn bits(self) -> __m512i {
        avx512!(_mm512_castpd_si512(self.0))
    }
    #[inline(always)]
    fn from_bits(b: __m512i) -> Self {
        Self(avx512!(_mm512_castsi512_pd(b)))
    }
    /// Every lane the bit pattern `b`.
    #[inline(always)]
    fn splat_bits(b: u64) -> __m512i {
        avx512!(_mm512_set1_epi64(b as i64))
    }
}

impl std::fmt::Debug for Avx512F64x8 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Avx512F64x8").field(&self.to_array()).finish()
    }
}

/// Lanes equal as f64 (as `wide`'s types compare).
impl PartialEq for Avx512F64x8 {
    fn eq(&self, other: &Self) -> bool {
        self.to_array() == other.to_array()
    }
}

impl SimdValue for Avx512F64x8 {
    const LANES: usize = 8;
    type Element = f64;
    type SimdBool = Avx512Mask8;

    #[inline(always)]
    fn splat(val: f64) -> Self {
        Self(avx512!(_mm512_set1_pd(val)))
    }
    #[inline(always)]
    fn extract(&self, i: usize) -> f64 {
        self.to_array()[i]
    }
    #[inline(always)]
    unsafe fn extract_unchecked(&self, i: usize) -> f64 {
        self.extract(i)
    }
    #[inline(always)]
    fn replace(&mut self, i: usize, val: f64) {
        let mut a = self.to_array();
        a[i] = val;
        *self = Self::from_array(a);
    }
    #[inline(always)]
    unsafe fn replace_unchecked(&mut self, i: usize, val: f64) {
        self.replace(i, val)
    }
    /// Lane `i` of `self` where `cond` is set, else of `other`.
    #[inline(always)]
    fn select(self, cond: Avx512Mask8, other: Self) -> Self {
        Self(avx512!(_mm512_mask_blend_pd(cond.0, other.0, self.0)))
    }
}

impl SimdValue for Avx512Mask8 {
    const LANES: usize = 8;
    type Element = bool;
    type SimdBool = Self;

    #[inline(always)]
    fn splat(val: bool) -> Self {
        Self(if val { 0xff } else { 0 })
    }
    #[inline(always)]
    fn extract(&self, i: usize) -> bool {
        assert!(i < 8, "lane {i} of 8");
        self.0 >> i & 1 == 1
    }
    #[inline(always)]
    unsafe fn extract_unchecked(&self, i: usize) -> bool {
        self.extract(i)
    }
    #[inline(always)]
    fn replace(&mut self, i: usize, val: bool) {
        assert!(i < 8, "lane {i} of 8");
        self.0 = (self.0 & !(1 << i)) | (u8::from(val) << i);
    }
    #[inline(always)]
    unsafe fn replace_unchecked(&mut self, i: usize, val: bool) {
        self.replace(i, val)
    }
    #[inline(always)]
    fn select(self, cond: Self, other: Self) -> Self {
        Self((self.0 & cond.0) | (other.0 & !cond.0))
    }
}

impl PrimitiveSimdValue for Avx512F64x8 {}
impl PrimitiveSimdValue for Avx512Mask8 {}

impl SimdBool for Avx512Mask8 {
    #[inline(always)]
    fn bitmask(self) -> u64 {
        u64::from(self.0)
    }
    /// Every lane set (the and of the lanes, as `wide`'s masks are all-ones lanes).
    #[inline(always)]
    fn and(self) -> bool {
        self.0 == 0xff
    }
    #[inline(always)]
    fn or(self) -> bool {
        self.0 != 0
    }
    /// An odd number of lanes set (the xor of all-ones lanes).
    #[inline(always)]
    fn xor(self) -> bool {
        self.0.count_ones() % 2 == 1
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0 == 0xff
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0 != 0
    }
    #[inline(always)]
    fn none(self) -> bool {
        self.0 == 0
    }
    select_if_else!();
}

/// The four arithmetic operators, one instruction each.
macro_rules! arithmetic {
    ($(($Op:ident, $op:ident, $OpAssign:ident, $op_assign:ident, $intrinsic:ident)),*) => {$(
        impl $Op for Avx512F64x8 {
            type Output = Self;
            #[inline(always)]
            fn $op(self, rhs: Self) -> Self {
                Self(avx512!($intrinsic(self.0, rhs.0)))
            }
        }
        impl $OpAssign for Avx512F64x8 {
            #[inline(always)]
            fn $op_assign(&mut self, rhs: Self) {
                *self = $Op::$op(*self, rhs);
            }
        }
    )*};
}
arithmetic!(
    (Add, add, AddAssign, add_assign, _mm512_add_pd),
    (Sub, sub, SubAssign, sub_assign, _mm512_sub_pd),
    (Mul, mul, MulAssign, mul_assign, _mm512_mul_pd),
    (Div, div, DivAssign, div_assign, _mm512_div_pd)
);

/// Lane-wise `%` as the halves compute it (not on the loop's path).
impl Rem for Avx512F64x8 {
    type Output = Self;
    #[inline(always)]
    fn rem(self, rhs: Self) -> Self {
        self.zip_pair(rhs, |a, b| a % b)
    }
}

impl RemAssign for Avx512F64x8 {
    #[inline(always)]
    fn rem_assign(&mut self, rhs: Self) {
        *self = *self % rhs;
    }
}

/// The sign bit flipped (as `wide`: xor with -0.0).
impl Neg for Avx512F64x8 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::from_bits(avx512!(_mm512_xor_si512(self.bits(), Self::splat_bits(1 << 63))))
    }
}

/// The mask operators, on the bits.
macro_rules! mask_ops {
    ($(($Op:ident, $op:ident, $t:tt)),*) => {$(
        impl $Op for Avx512Mask8 {
            type Output = Self;
            #[inline(always)]
            fn $op(self, rhs: Self) -> Self {
                Self(self.0 $t rhs.0)
            }
        }
    )*};
}
mask_ops!((BitAnd, bitand, &), (BitOr, bitor, |), (BitXor, bitxor, ^));

impl Not for Avx512Mask8 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(!self.0)
    }
}

impl Zero for Avx512F64x8 {
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    fn is_zero(&self) -> bool {
        self.to_array().iter().all(|x| *x == 0.0)
    }
}

impl One for Avx512F64x8 {
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
}

impl Num for Avx512F64x8 {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::splat)
    }
}

impl FromPrimitive for Avx512F64x8 {
    fn from_i64(n: i64) -> Option<Self> {
        f64::from_i64(n).map(Self::splat)
    }
    fn from_u64(n: u64) -> Option<Self> {
        f64::from_u64(n).map(Self::splat)
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Self::splat(n))
    }
}

impl Field for Avx512F64x8 {}

subset_of_itself!(Avx512F64x8);

/// A scalar as every lane, as simba embeds it in its own SIMD types.
macro_rules! scalar_subset {
    ($($t:ty),*) => {$(
        impl SubsetOf<Avx512F64x8> for $t {
            #[inline(always)]
            fn to_superset(&self) -> Avx512F64x8 {
                Avx512F64x8::from_pair(self.to_superset())
            }
            #[inline(always)]
            fn from_superset_unchecked(element: &Avx512F64x8) -> $t {
                <$t as SubsetOf<WideF64x8>>::from_superset_unchecked(&element.to_pair())
            }
            #[inline(always)]
            fn is_in_subset(c: &Avx512F64x8) -> bool {
                <$t as SubsetOf<WideF64x8>>::is_in_subset(&c.to_pair())
            }
        }
    )*};
}
scalar_subset!(f32, f64);

/// One comparison into a mask register.
macro_rules! compare {
    ($(($f:ident, $pred:ident)),*) => {$(
        #[inline(always)]
        fn $f(self, other: Self) -> Avx512Mask8 {
            Avx512Mask8(avx512!(_mm512_cmp_pd_mask::<$pred>(self.0, other.0)))
        }
    )*};
}

impl SimdPartialOrd for Avx512F64x8 {
    // wide's predicates: ordered, except `!=` (true where either lane is NaN)
    compare!(
        (simd_gt, _CMP_GT_OQ),
        (simd_lt, _CMP_LT_OQ),
        (simd_ge, _CMP_GE_OQ),
        (simd_le, _CMP_LE_OQ),
        (simd_eq, _CMP_EQ_OQ),
        (simd_ne, _CMP_NEQ_UQ)
    );
    /// `wide`'s `max`: the instruction's (`other` where either lane is NaN or they are
    /// equal), and `self` where `other` is NaN.
    #[inline(always)]
    fn simd_max(self, other: Self) -> Self {
        let m = Self(avx512!(_mm512_max_pd(self.0, other.0)));
        self.select(Avx512Mask8(avx512!(_mm512_cmp_pd_mask::<_CMP_UNORD_Q>(other.0, other.0))), m)
    }
    /// `wide`'s `min`, as [`Self::simd_max`].
    #[inline(always)]
    fn simd_min(self, other: Self) -> Self {
        let m = Self(avx512!(_mm512_min_pd(self.0, other.0)));
        self.select(Avx512Mask8(avx512!(_mm512_cmp_pd_mask::<_CMP_UNORD_Q>(other.0, other.0))), m)
    }
    #[inline(always)]
    /// simba's definition, `min` then `max` (the sampled-data loop's saturation).
    fn simd_clamp(self, min: Self, max: Self) -> Self {
        self.simd_min(max).simd_max(min)
    }
    #[inline(always)]
    fn simd_horizontal_min(self) -> f64 {
        self.to_pair().simd_horizontal_min()
    }
    #[inline(always)]
    fn simd_horizontal_max(self) -> f64 {
        self.to_pair().simd_horizontal_max()
    }
}

impl SimdSigned for Avx512F64x8 {
    /// The sign bit cleared (as `wide`).
    #[inline(always)]
    fn simd_abs(&self) -> Self {
        Self::from_bits(avx512!(_mm512_and_si512(self.bits(), Self::splat_bits(!(1 << 63)))))
    }
    #[inline(always)]
    fn simd_abs_sub(&self, other: &Self) -> Self {
        self.zip_pair(*other, |a, b| a.simd_abs_sub(&b))
    }
    #[inline(always)]
    fn simd_signum(&self) -> Self {
        self.via_pair(|p| SimdSigned::simd_signum(&p))
    }
    #[inline(always)]
    fn is_simd_positive(&self) -> Avx512Mask8 {
        self.simd_gt(Self::zero())
    }
    #[inline(always)]
    fn is_simd_negative(&self) -> Avx512Mask8 {
        self.simd_lt(Self::zero())
    }
}

/// Lane-wise methods of `SimdComplexField` off the loop's path, through the halves.
macro_rules! via_pair {
    ($($f:ident),*) => {$(
        #[inline(always)]
        fn $f(self) -> Self {
            self.via_pair(WideF64x8::$f)
        }
    )*};
}
/// Constants of `SimdRealField`.
macro_rules! constant {
    ($($f:ident),*) => {$(
        #[inline(always)]
        fn $f() -> Self {
            Self::from_pair(WideF64x8::$f())
        }
    )*};
}

impl SimdComplexField for Avx512F64x8 {
    type SimdRealField = Self;

    via_pair!(
        simd_argument,
        simd_floor,
        simd_ceil,
        simd_round,
        simd_trunc,
        simd_fract,
        simd_sin,
        simd_cos,
        simd_tan,
        simd_asin,
        simd_acos,
        simd_atan,
        simd_sinh,
        simd_cosh,
        simd_tanh,
        simd_asinh,
        simd_acosh,
        simd_atanh,
        simd_log2,
        simd_log10,
        simd_ln,
        simd_ln_1p,
        simd_exp,
        simd_exp2,
        simd_exp_m1,
        simd_cbrt
    );

    #[inline(always)]
    fn simd_real(self) -> Self {
        self
    }
    #[inline(always)]
    fn simd_conjugate(self) -> Self {
        self
    }
    #[inline(always)]
    fn simd_modulus(self) -> Self {
        SimdSigned::simd_abs(&self)
    }
    #[inline(always)]
    fn simd_norm1(self) -> Self {
        SimdSigned::simd_abs(&self)
    }
    #[inline(always)]
    fn simd_modulus_squared(self) -> Self {
        self * self
    }
    #[inline(always)]
    fn simd_recip(self) -> Self {
        Self::one() / self
    }
    #[inline(always)]
    fn simd_sqrt(self) -> Self {
        Self(avx512!(_mm512_sqrt_pd(self.0)))
    }
    #[inline(always)]
    fn from_simd_real(re: Self) -> Self {
        re
    }
    #[inline(always)]
    fn simd_imaginary(self) -> Self {
        Self::zero()
    }
    #[inline(always)]
    fn simd_scale(self, factor: Self) -> Self {
        self * factor
    }
    #[inline(always)]
    fn simd_unscale(self, factor: Self) -> Self {
        self / factor
    }
    #[inline(always)]
    fn simd_to_exp(self) -> (Self, Self) {
        let (a, e) = self.to_pair().simd_to_exp();
        (Self::from_pair(a), Self::from_pair(e))
    }
    #[inline(always)]
    fn simd_signum(self) -> Self {
        self.via_pair(<WideF64x8 as SimdComplexField>::simd_signum)
    }
    #[inline(always)]
    fn simd_abs(self) -> Self {
        SimdSigned::simd_abs(&self)
    }
    /// As the halves compute it (`wide`'s `mul_add`; not on the loop's path).
    #[inline(always)]
    fn simd_mul_add(self, a: Self, b: Self) -> Self {
        Self::from_pair(self.to_pair().simd_mul_add(a.to_pair(), b.to_pair()))
    }
    #[inline(always)]
    fn simd_hypot(self, other: Self) -> Self {
        self.zip_pair(other, WideF64x8::simd_hypot)
    }
    #[inline(always)]
    fn simd_sin_cos(self) -> (Self, Self) {
        let (s, c) = self.to_pair().simd_sin_cos();
        (Self::from_pair(s), Self::from_pair(c))
    }
    #[inline(always)]
    fn simd_log(self, base: Self) -> Self {
        self.zip_pair(base, WideF64x8::simd_log)
    }
    #[inline(always)]
    fn simd_powi(self, n: i32) -> Self {
        self.via_pair(|p| p.simd_powi(n))
    }
    #[inline(always)]
    fn simd_powf(self, n: Self) -> Self {
        self.zip_pair(n, WideF64x8::simd_powf)
    }
    #[inline(always)]
    fn simd_powc(self, n: Self) -> Self {
        self.zip_pair(n, WideF64x8::simd_powc)
    }
    /// As [`WideF64x8`] adds: each half's sum, low half first.
    #[inline(always)]
    fn simd_horizontal_sum(self) -> f64 {
        self.to_pair().simd_horizontal_sum()
    }
    #[inline(always)]
    fn simd_horizontal_product(self) -> f64 {
        self.to_pair().simd_horizontal_product()
    }
}

impl SimdRealField for Avx512F64x8 {
    real_field_constants!(constant);

    /// The sign bit of `sign`, the other bits of `self` (as simba's four-lane type).
    #[inline(always)]
    fn simd_copysign(self, sign: Self) -> Self {
        let sign_bit = Self::splat_bits(1 << 63);
        let s = avx512!(_mm512_and_si512(sign_bit, sign.bits()));
        Self::from_bits(avx512!(_mm512_or_si512(s, _mm512_andnot_si512(sign_bit, self.bits()))))
    }
    #[inline(always)]
    fn simd_atan2(self, other: Self) -> Self {
        self.zip_pair(other, WideF64x8::simd_atan2)
    }
}

/// The bit-level helpers of the `Real` implementation (in `super`).
impl Avx512F64x8 {
    /// The lanes `a, b, ..., h`, assembled in registers.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn from_eight(a: f64, b: f64, c: f64, d: f64, e: f64, f: f64, g: f64, h: f64) -> Self {
        Self(avx512!(_mm512_setr_pd(a, b, c, d, e, f, g, h)))
    }
    /// Each lane's bits and `mask`.
    #[inline(always)]
    pub fn and_bits(self, mask: u64) -> Self {
        Self::from_bits(avx512!(_mm512_and_si512(self.bits(), Self::splat_bits(mask))))
    }
    /// Each lane's bits or `bits`.
    #[inline(always)]
    pub fn or_bits(self, bits: u64) -> Self {
        Self::from_bits(avx512!(_mm512_or_si512(self.bits(), Self::splat_bits(bits))))
    }
    /// Each lane's bits as an integer shifted by 52 bits, right (`RIGHT`) or left.
    #[inline(always)]
    pub fn shift_bits_52<const RIGHT: bool>(self) -> Self {
        let x = self.bits();
        Self::from_bits(if RIGHT { avx512!(_mm512_srli_epi64::<52>(x)) } else { avx512!(_mm512_slli_epi64::<52>(x)) })
    }
}
