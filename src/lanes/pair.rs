//! Two lane groups in one number: [`Pair<T>`] carries `2 T::LANES` lanes as two values of
//! `T`, the low lanes in `.0` and the high lanes in `.1`, and performs every operation on
//! both halves with `T`'s own implementation.
//!
//! It exists for the out-of-order core (issue 20). One four-lane group is one long
//! dependency chain per derivative (the `ln`-then-`exp` kernels, the divisions, the square
//! roots), and the core waits on it; two groups interleaved in one instruction stream are
//! two independent chains, which the core overlaps. Every lane of a `Pair<WideF64x4>` is
//! computed by the very instructions a lane of a [`WideF64x4`](super::WideF64x4) group is,
//! so it gives the same bits, and hence the bits of the scalar loop (tests in
//! `super::tests` and `sim`).
//!
//! nalgebra asks its scalars for simba's `SimdRealField`; the implementations below
//! delegate each method to the two halves (lane-wise functions such as `simd_sin` too, so
//! that they give exactly what `T` gives lane by lane), and combine the horizontal ones
//! (sums, masks) low half first.

use std::ops::{
    Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Not, Rem, RemAssign, Sub, SubAssign,
};

use num_traits::{FromPrimitive, Num, One, Zero};
use simba::scalar::{Field, SubsetOf};
use simba::simd::{
    PrimitiveSimdValue, SimdBool, SimdComplexField, SimdPartialOrd, SimdRealField, SimdSigned, SimdValue,
    WideBoolF64x4, WideF64x4,
};

/// The half of a [`super::WideF64x8`].
type T4 = WideF64x4;
/// The half of its masks.
type M4 = WideBoolF64x4;

/// Two values of `T`: lanes `0..T::LANES` in `.0`, lanes `T::LANES..2 T::LANES` in `.1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair<T>(pub T, pub T);

impl<T: Copy> Pair<T> {
    /// Both halves from one function of the half.
    #[inline(always)]
    fn both(self, f: impl Fn(T) -> T) -> Self {
        Pair(f(self.0), f(self.1))
    }
    /// Both halves from one function of the halves of `self` and `rhs`.
    #[inline(always)]
    fn zip(self, rhs: Self, f: impl Fn(T, T) -> T) -> Self {
        Pair(f(self.0, rhs.0), f(self.1, rhs.1))
    }
}

/// `SimdValue` for the pair of `$T` (numbers or masks), half by half.
macro_rules! simd_value {
    ($($T:ty),*) => {$(
impl SimdValue for Pair<$T> {
    const LANES: usize = 2 * <$T as SimdValue>::LANES;
    type Element = <$T as SimdValue>::Element;
    type SimdBool = Pair<<$T as SimdValue>::SimdBool>;

    #[inline(always)]
    fn splat(val: Self::Element) -> Self {
        Pair(<$T as SimdValue>::splat(val), <$T as SimdValue>::splat(val))
    }
    #[inline(always)]
    fn extract(&self, i: usize) -> Self::Element {
        if i < <$T as SimdValue>::LANES { self.0.extract(i) } else { self.1.extract(i - <$T as SimdValue>::LANES) }
    }
    #[inline(always)]
    unsafe fn extract_unchecked(&self, i: usize) -> Self::Element {
        self.extract(i)
    }
    #[inline(always)]
    fn replace(&mut self, i: usize, val: Self::Element) {
        if i < <$T as SimdValue>::LANES { self.0.replace(i, val) } else { self.1.replace(i - <$T as SimdValue>::LANES, val) }
    }
    #[inline(always)]
    unsafe fn replace_unchecked(&mut self, i: usize, val: Self::Element) {
        self.replace(i, val)
    }
    #[inline(always)]
    fn select(self, cond: Self::SimdBool, other: Self) -> Self {
        Pair(self.0.select(cond.0, other.0), self.1.select(cond.1, other.1))
    }
}
    )*};
}
simd_value!(T4, M4);

impl PrimitiveSimdValue for Pair<T4> {}
impl PrimitiveSimdValue for Pair<M4> {}

impl SimdBool for Pair<M4> {
    #[inline(always)]
    fn bitmask(self) -> u64 {
        self.0.bitmask() | self.1.bitmask() << <M4 as SimdValue>::LANES
    }
    #[inline(always)]
    fn and(self) -> bool {
        self.0.and() && self.1.and()
    }
    #[inline(always)]
    fn or(self) -> bool {
        self.0.or() || self.1.or()
    }
    #[inline(always)]
    fn xor(self) -> bool {
        self.0.xor() != self.1.xor()
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.all() && self.1.all()
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.any() || self.1.any()
    }
    #[inline(always)]
    fn none(self) -> bool {
        self.0.none() && self.1.none()
    }
    select_if_else!();
}

/// The operators, half by half.
macro_rules! binary_ops {
    ($(($Op:ident, $op:ident, $OpAssign:ident, $op_assign:ident)),*) => {$(
        impl<T: $Op<Output = T> + Copy> $Op for Pair<T> {
            type Output = Self;
            #[inline(always)]
            fn $op(self, rhs: Self) -> Self {
                self.zip(rhs, T::$op)
            }
        }
        impl<T: $OpAssign + Copy> $OpAssign for Pair<T> {
            #[inline(always)]
            fn $op_assign(&mut self, rhs: Self) {
                self.0.$op_assign(rhs.0);
                self.1.$op_assign(rhs.1);
            }
        }
    )*};
}
binary_ops!(
    (Add, add, AddAssign, add_assign),
    (Sub, sub, SubAssign, sub_assign),
    (Mul, mul, MulAssign, mul_assign),
    (Div, div, DivAssign, div_assign),
    (Rem, rem, RemAssign, rem_assign)
);

impl<T: Neg<Output = T> + Copy> Neg for Pair<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.both(T::neg)
    }
}

/// The mask operators, half by half.
macro_rules! mask_ops {
    ($(($Op:ident, $op:ident)),*) => {$(
        impl<B: $Op<Output = B> + Copy> $Op for Pair<B> {
            type Output = Self;
            #[inline(always)]
            fn $op(self, rhs: Self) -> Self {
                self.zip(rhs, B::$op)
            }
        }
    )*};
}
mask_ops!((BitAnd, bitand), (BitOr, bitor), (BitXor, bitxor));

impl<B: Not<Output = B> + Copy> Not for Pair<B> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        self.both(B::not)
    }
}

impl<T: Zero + Copy + PartialEq> Zero for Pair<T> {
    #[inline(always)]
    fn zero() -> Self {
        Pair(T::zero(), T::zero())
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.0.is_zero() && self.1.is_zero()
    }
}

impl<T: One + Copy + PartialEq> One for Pair<T> {
    #[inline(always)]
    fn one() -> Self {
        Pair(T::one(), T::one())
    }
}

impl<T: Num + Copy> Num for Pair<T> {
    type FromStrRadixErr = T::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        T::from_str_radix(s, radix).map(|x| Pair(x, x))
    }
}

impl<T: FromPrimitive + Copy> FromPrimitive for Pair<T> {
    fn from_i64(n: i64) -> Option<Self> {
        T::from_i64(n).map(|x| Pair(x, x))
    }
    fn from_u64(n: u64) -> Option<Self> {
        T::from_u64(n).map(|x| Pair(x, x))
    }
    fn from_f64(n: f64) -> Option<Self> {
        T::from_f64(n).map(|x| Pair(x, x))
    }
}

impl Field for Pair<T4> {}

subset_of_itself!(Pair<T4>);

/// A scalar as every lane of a pair, as simba embeds it in its own SIMD types.
macro_rules! scalar_subset {
    ($($t:ty),*) => {$(
        impl SubsetOf<Pair<T4>> for $t {
            #[inline(always)]
            fn to_superset(&self) -> Pair<T4> {
                let half: T4 = self.to_superset();
                Pair(half, half)
            }
            #[inline(always)]
            fn from_superset_unchecked(element: &Pair<T4>) -> $t {
                <$t as SubsetOf<T4>>::from_superset_unchecked(&element.0)
            }
            #[inline(always)]
            fn is_in_subset(c: &Pair<T4>) -> bool {
                <$t as SubsetOf<T4>>::is_in_subset(&c.0)
                    && <$t as SubsetOf<T4>>::is_in_subset(&c.1)
                    && c.0.extract(0) == c.1.extract(0)
            }
        }
    )*};
}
scalar_subset!(f32, f64);

impl SimdPartialOrd for Pair<T4> {
    #[inline(always)]
    fn simd_gt(self, other: Self) -> Self::SimdBool {
        Pair(self.0.simd_gt(other.0), self.1.simd_gt(other.1))
    }
    #[inline(always)]
    fn simd_lt(self, other: Self) -> Self::SimdBool {
        Pair(self.0.simd_lt(other.0), self.1.simd_lt(other.1))
    }
    #[inline(always)]
    fn simd_ge(self, other: Self) -> Self::SimdBool {
        Pair(self.0.simd_ge(other.0), self.1.simd_ge(other.1))
    }
    #[inline(always)]
    fn simd_le(self, other: Self) -> Self::SimdBool {
        Pair(self.0.simd_le(other.0), self.1.simd_le(other.1))
    }
    #[inline(always)]
    fn simd_eq(self, other: Self) -> Self::SimdBool {
        Pair(self.0.simd_eq(other.0), self.1.simd_eq(other.1))
    }
    #[inline(always)]
    fn simd_ne(self, other: Self) -> Self::SimdBool {
        Pair(self.0.simd_ne(other.0), self.1.simd_ne(other.1))
    }
    #[inline(always)]
    fn simd_max(self, other: Self) -> Self {
        self.zip(other, T4::simd_max)
    }
    #[inline(always)]
    fn simd_min(self, other: Self) -> Self {
        self.zip(other, T4::simd_min)
    }
    #[inline(always)]
    fn simd_clamp(self, min: Self, max: Self) -> Self {
        Pair(self.0.simd_clamp(min.0, max.0), self.1.simd_clamp(min.1, max.1))
    }
    /// The halves' minima combined as `T`'s lanes are (`f64::min`, low half first).
    #[inline(always)]
    fn simd_horizontal_min(self) -> Self::Element {
        let (lo, hi) = (self.0.simd_horizontal_min(), self.1.simd_horizontal_min());
        f64::splat(lo).simd_min(f64::splat(hi))
    }
    #[inline(always)]
    fn simd_horizontal_max(self) -> Self::Element {
        let (lo, hi) = (self.0.simd_horizontal_max(), self.1.simd_horizontal_max());
        f64::splat(lo).simd_max(f64::splat(hi))
    }
}

impl SimdSigned for Pair<T4> {
    #[inline(always)]
    fn simd_abs(&self) -> Self {
        self.both(|x| SimdSigned::simd_abs(&x))
    }
    #[inline(always)]
    fn simd_abs_sub(&self, other: &Self) -> Self {
        self.zip(*other, |a, b| a.simd_abs_sub(&b))
    }
    #[inline(always)]
    fn simd_signum(&self) -> Self {
        self.both(|x| SimdSigned::simd_signum(&x))
    }
    #[inline(always)]
    fn is_simd_positive(&self) -> Self::SimdBool {
        Pair(self.0.is_simd_positive(), self.1.is_simd_positive())
    }
    #[inline(always)]
    fn is_simd_negative(&self) -> Self::SimdBool {
        Pair(self.0.is_simd_negative(), self.1.is_simd_negative())
    }
}

/// Lane-wise methods of `SimdComplexField`, half by half.
macro_rules! unary {
    ($($f:ident),*) => {$(
        #[inline(always)]
        fn $f(self) -> Self {
            self.both(T4::$f)
        }
    )*};
}
/// Constants of `SimdRealField`.
macro_rules! constant {
    ($($f:ident),*) => {$(
        #[inline(always)]
        fn $f() -> Self {
            Pair(T4::$f(), T4::$f())
        }
    )*};
}

impl SimdComplexField for Pair<T4> {
    type SimdRealField = Self;

    unary!(
        simd_real,
        simd_modulus,
        simd_modulus_squared,
        simd_argument,
        simd_norm1,
        simd_floor,
        simd_ceil,
        simd_round,
        simd_trunc,
        simd_fract,
        simd_recip,
        simd_conjugate,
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
        simd_sqrt,
        simd_exp,
        simd_exp2,
        simd_exp_m1,
        simd_cbrt
    );

    #[inline(always)]
    fn from_simd_real(re: Self::SimdRealField) -> Self {
        re
    }
    #[inline(always)]
    fn simd_imaginary(self) -> Self::SimdRealField {
        Self::zero()
    }
    #[inline(always)]
    fn simd_scale(self, factor: Self::SimdRealField) -> Self {
        self.zip(factor, T4::simd_scale)
    }
    #[inline(always)]
    fn simd_unscale(self, factor: Self::SimdRealField) -> Self {
        self.zip(factor, T4::simd_unscale)
    }
    #[inline(always)]
    fn simd_to_exp(self) -> (Self::SimdRealField, Self) {
        let ((a0, e0), (a1, e1)) = (self.0.simd_to_exp(), self.1.simd_to_exp());
        (Pair(a0, a1), Pair(e0, e1))
    }
    #[inline(always)]
    fn simd_signum(self) -> Self {
        self.both(<T4 as SimdComplexField>::simd_signum)
    }
    #[inline(always)]
    fn simd_abs(self) -> Self::SimdRealField {
        self.both(<T4 as SimdComplexField>::simd_abs)
    }
    #[inline(always)]
    fn simd_mul_add(self, a: Self, b: Self) -> Self {
        Pair(self.0.simd_mul_add(a.0, b.0), self.1.simd_mul_add(a.1, b.1))
    }
    #[inline(always)]
    fn simd_hypot(self, other: Self) -> Self::SimdRealField {
        self.zip(other, T4::simd_hypot)
    }
    #[inline(always)]
    fn simd_sin_cos(self) -> (Self, Self) {
        let ((s0, c0), (s1, c1)) = (self.0.simd_sin_cos(), self.1.simd_sin_cos());
        (Pair(s0, s1), Pair(c0, c1))
    }
    #[inline(always)]
    fn simd_log(self, base: Self::SimdRealField) -> Self {
        self.zip(base, T4::simd_log)
    }
    #[inline(always)]
    fn simd_powi(self, n: i32) -> Self {
        self.both(|x| x.simd_powi(n))
    }
    #[inline(always)]
    fn simd_powf(self, n: Self::SimdRealField) -> Self {
        self.zip(n, T4::simd_powf)
    }
    #[inline(always)]
    fn simd_powc(self, n: Self) -> Self {
        self.zip(n, T4::simd_powc)
    }
    /// The halves' sums added, low half first.
    #[inline(always)]
    fn simd_horizontal_sum(self) -> Self::Element {
        self.0.simd_horizontal_sum() + self.1.simd_horizontal_sum()
    }
    #[inline(always)]
    fn simd_horizontal_product(self) -> Self::Element {
        self.0.simd_horizontal_product() * self.1.simd_horizontal_product()
    }
}

impl SimdRealField for Pair<T4> {
    real_field_constants!(constant);

    #[inline(always)]
    fn simd_copysign(self, sign: Self) -> Self {
        self.zip(sign, T4::simd_copysign)
    }
    #[inline(always)]
    fn simd_atan2(self, other: Self) -> Self {
        self.zip(other, T4::simd_atan2)
    }
}
