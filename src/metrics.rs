//! Online run metrics: O(1) memory per run, fed one sample per integration step.

use nalgebra::Vector3;

/// Settling and steady-state statistics of one error vector (`q_e`, `w_e`, `r_e` or
/// `v_e`), in that error's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSummary {
    /// [s] earliest time after which `max_i |e_i|` stays below the band until the horizon;
    /// `None` when the error is at or above the band at the end. The crossing is located
    /// by linear interpolation between the two samples that bracket it.
    pub settle_s: Option<f64>,
    /// largest `max_i |e_i|` over the final window
    pub steady_peak: f64,
    /// root mean square of the components `e_i` over the final window, time-averaged with
    /// the trapezoidal rule: `sqrt(1/(3 W) int sum_i e_i^2 dt)`
    pub steady_rms: f64,
}

/// Online observer of one error vector.
#[derive(Debug, Clone)]
pub struct ErrorObserver {
    band: f64,
    window_start_s: f64,
    prev: Option<(f64, f64, f64)>, // (t, max |e_i|, sum e_i^2) of the previous sample
    settle_s: Option<f64>,
    peak: f64,
    sq_integral: f64,
    window_s: f64,
}

impl ErrorObserver {
    /// `band` in the error's unit; the final window starts at `window_start_s` [s].
    pub fn new(band: f64, window_start_s: f64) -> Self {
        Self { band, window_start_s, prev: None, settle_s: None, peak: 0.0, sq_integral: 0.0, window_s: 0.0 }
    }

    #[inline]
    pub fn sample(&mut self, t_s: f64, e: &Vector3<f64>) {
        let m = e.amax();
        let sq = e.norm_squared();
        match self.prev {
            None => self.settle_s = (m < self.band).then_some(t_s),
            Some((t0, m0, sq0)) => {
                if m >= self.band {
                    self.settle_s = None;
                } else if m0 >= self.band {
                    let frac = (m0 - self.band) / (m0 - m);
                    self.settle_s = Some(t0 + frac * (t_s - t0));
                }
                if t0 >= self.window_start_s {
                    self.sq_integral += 0.5 * (sq0 + sq) * (t_s - t0);
                    self.window_s += t_s - t0;
                }
            }
        }
        if t_s >= self.window_start_s {
            self.peak = self.peak.max(m);
        }
        self.prev = Some((t_s, m, sq));
    }

    pub fn finish(&self) -> ErrorSummary {
        // A window of a single sample (or none) falls back to the last sample's value.
        let last_sq = self.prev.map_or(0.0, |p| p.2);
        let mean_sq = if self.window_s > 0.0 { self.sq_integral / self.window_s } else { last_sq };
        ErrorSummary { settle_s: self.settle_s, steady_peak: self.peak, steady_rms: (mean_sq / 3.0).sqrt() }
    }
}

/// Control effort of one run, SI units. The impulses and `delta_v` are integrated by RK4
/// together with the plant; the peaks are taken over the integration steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EffortSummary {
    /// [N s] `int |f| dt`
    pub force_impulse_ns: f64,
    /// [N m s] `int |tau| dt`
    pub torque_impulse_nms: f64,
    /// [N] `max |f|`
    pub force_peak_n: f64,
    /// [N m] `max |tau|`
    pub torque_peak_nm: f64,
    /// [m/s] `int |f|/m dt` with the chaser's true mass
    pub delta_v_m_s: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(obs: &mut ErrorObserver, f: impl Fn(f64) -> f64, h: f64, n: usize) {
        for k in 0..=n {
            let t = k as f64 * h;
            obs.sample(t, &Vector3::new(f(t), -0.5 * f(t), 0.0));
        }
    }

    #[test]
    fn settle_time_of_an_exponential_is_interpolated() {
        // e(t) = exp(-t) crosses 0.01 at ln(100) = 4.605 s; linear interpolation over a
        // 10 ms step is exact to about h^2/8 = 1.25e-5 s.
        let mut obs = ErrorObserver::new(0.01, 8.0);
        feed(&mut obs, |t| (-t).exp(), 0.01, 1000);
        let s = obs.finish();
        assert!((s.settle_s.unwrap() - 100f64.ln()).abs() < 2e-5, "{:?}", s.settle_s);
        assert!((s.steady_peak - (-8.0f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn a_late_excursion_resets_the_settle_time_and_an_unsettled_end_is_none() {
        let mut obs = ErrorObserver::new(0.1, 5.0);
        feed(&mut obs, |t| if (6.0..6.5).contains(&t) { 1.0 } else { 0.0 }, 0.01, 1000);
        let s = obs.finish();
        assert!((s.settle_s.unwrap() - 6.5).abs() < 0.011);
        assert_eq!(s.steady_peak, 1.0);
        let mut obs = ErrorObserver::new(0.1, 5.0);
        feed(&mut obs, |t| t / 10.0, 0.01, 1000);
        assert_eq!(obs.finish().settle_s, None);
        let mut obs = ErrorObserver::new(0.1, 5.0);
        feed(&mut obs, |_| 0.0, 0.01, 100);
        assert_eq!(obs.finish().settle_s, Some(0.0));
    }

    #[test]
    fn steady_rms_of_a_sinusoid() {
        // e = [sin t, -0.5 sin t, 0]: mean of sum e_i^2 = 1.25 / 2 over whole periods.
        let mut obs = ErrorObserver::new(1.0, 20.0 * std::f64::consts::PI - 10.0 * std::f64::consts::PI);
        let h = std::f64::consts::PI / 1000.0;
        feed(&mut obs, f64::sin, h, 20_000);
        let s = obs.finish();
        assert!((s.steady_rms - (1.25 / 2.0 / 3.0f64).sqrt()).abs() < 1e-6, "{}", s.steady_rms);
        assert!((s.steady_peak - 1.0).abs() < 1e-6);
    }
}
