//! Fixed-step classical RK4, generic over a copyable state so the step never allocates.
//! The same code integrates one scenario or a lane group of several in lockstep (the
//! state's numbers are then SIMD lanes, `crate::lanes`): every lane takes the same step.

use crate::lanes::{Real, c};

/// A state that the integrator can combine linearly, on one or more lanes.
pub trait OdeState: Copy {
    /// `self + h d`.
    fn add_scaled(&self, d: &Self, h: f64) -> Self;
    /// Bit `i` set where every component of lane `i` is finite.
    fn finite_lanes(&self) -> u32;
    /// Lane `i` from `self` where bit `i` of `mask` is set, else from `other`.
    fn blend(&self, mask: u32, other: &Self) -> Self;
}

impl<T: Real, const N: usize> OdeState for nalgebra::SVector<T, N> {
    #[inline(always)]
    fn add_scaled(&self, d: &Self, h: f64) -> Self {
        self + d * c::<T>(h)
    }

    /// Branch-free: the sum of `x * 0` is 0 exactly when every `x` is finite.
    #[inline(always)]
    fn finite_lanes(&self) -> u32 {
        (self * T::zero()).sum().zero_lanes()
    }

    #[inline(always)]
    fn blend(&self, mask: u32, other: &Self) -> Self {
        self.zip_map(other, |a, b| T::blend(mask, a, b))
    }
}

/// An ODE `x' = f(t, x)`. `deriv` also returns auxiliary outputs at that point (for the
/// closed loop, the errors and the commanded wrench), so that the first stage of each
/// step doubles as the observation of the state at the step's start.
pub trait Ode {
    type State: OdeState;
    type Aux;
    fn deriv(&self, t: f64, x: &Self::State) -> (Self::State, Self::Aux);
    /// Projection applied after each step (quaternion renormalisation).
    fn project(&self, _x: &mut Self::State) {}
}

/// Real-axis stability limit of classical RK4: the step is stable for `x' = -lambda x`
/// only when `h lambda <= 2.785293563405282`.
pub const RK4_REAL_AXIS_LIMIT: f64 = 2.785_293_563_405_282;

/// One RK4 step from `(t, x)` given the already evaluated first stage `k1 = f(t, x)`.
#[inline(always)]
pub fn rk4_step<S: Ode>(sys: &S, t: f64, x: &S::State, k1: &S::State, h: f64) -> S::State {
    let half = 0.5 * h;
    let (k2, _) = sys.deriv(t + half, &x.add_scaled(k1, half));
    let (k3, _) = sys.deriv(t + half, &x.add_scaled(&k2, half));
    let (k4, _) = sys.deriv(t + h, &x.add_scaled(&k3, h));
    let mut next = x.add_scaled(k1, h / 6.0).add_scaled(&k2, h / 3.0).add_scaled(&k3, h / 3.0).add_scaled(&k4, h / 6.0);
    sys.project(&mut next);
    next
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    struct Oscillator;
    impl Ode for Oscillator {
        type State = Vector2<f64>;
        type Aux = ();
        fn deriv(&self, _t: f64, x: &Vector2<f64>) -> (Vector2<f64>, ()) {
            (Vector2::new(x.y, -x.x), ())
        }
    }

    fn integrate(h: f64, t_end: f64) -> Vector2<f64> {
        let mut x = Vector2::new(1.0, 0.0);
        let n = (t_end / h).round() as usize;
        for k in 0..n {
            let t = k as f64 * h;
            let (k1, _) = Oscillator.deriv(t, &x);
            x = rk4_step(&Oscillator, t, &x, &k1, h);
        }
        x
    }

    #[test]
    fn is_finite_finds_every_non_finite_component_and_no_finite_one() {
        let big = nalgebra::SVector::<f64, 5>::from_element(f64::MAX);
        assert_eq!(big.finite_lanes(), 1, "finite values whose sum overflows are finite");
        assert_eq!(nalgebra::SVector::<f64, 5>::zeros().finite_lanes(), 1);
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            for k in 0..5 {
                let mut v = big;
                v[k] = bad;
                assert_eq!(v.finite_lanes(), 0, "{bad} at {k}");
            }
        }
    }

    #[test]
    fn fourth_order_convergence() {
        let exact = Vector2::new(5f64.cos(), -5f64.sin());
        let e1 = (integrate(0.1, 5.0) - exact).norm();
        let e2 = (integrate(0.05, 5.0) - exact).norm();
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.1, "observed order {order}");
    }

    struct Decay(f64);
    impl Ode for Decay {
        type State = nalgebra::Vector1<f64>;
        type Aux = ();
        fn deriv(&self, _t: f64, x: &Self::State) -> (Self::State, ()) {
            (x * -self.0, ())
        }
    }

    #[test]
    fn real_axis_stability_limit() {
        // The amplification factor of RK4 for x' = -lambda x is 1 - z + z^2/2 - z^3/6 + z^4/24.
        let g = |z: f64| 1.0 - z + z * z / 2.0 - z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!((g(RK4_REAL_AXIS_LIMIT).abs() - 1.0).abs() < 1e-12);
        for (z, grows) in [(RK4_REAL_AXIS_LIMIT * 0.99, false), (RK4_REAL_AXIS_LIMIT * 1.01, true)] {
            let sys = Decay(1000.0);
            let h = z / 1000.0;
            let mut x = nalgebra::Vector1::new(1.0);
            for _ in 0..2000 {
                let (k1, _) = sys.deriv(0.0, &x);
                x = rk4_step(&sys, 0.0, &x, &k1, h);
            }
            assert_eq!(x[0].abs() > 1.0, grows, "z = {z}");
        }
    }
}
