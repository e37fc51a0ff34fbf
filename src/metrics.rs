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

    #[inline(always)]
    pub fn sample(&mut self, t_s: f64, e: &Vector3<f64>) {
        self.sample_parts(t_s, e.amax(), e.norm_squared());
    }

    /// [`ErrorObserver::sample`] with `m = max_i |e_i|` and `sq = |e|^2`, which the loop
    /// computes on all lanes at once: the same operations, so the same bits for finite
    /// errors (wide's four-lane `max` and `f64::max` differ only where a component is
    /// NaN). The loop samples only lanes whose state is finite and within the sanity
    /// bounds, where every error is finite.
    #[inline(always)]
    pub fn sample_parts(&mut self, t_s: f64, m: f64, sq: f64) {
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

/// The safety of the approach in one run (issue 22), from the truth states: the
/// separation `d` of the chaser's mass centre from the target's, the keep-out sphere of
/// radius `R` about the target's mass centre and the approach corridor, the cone of
/// half-angle `theta` about the docking axis. See README, "Safety of the approach".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetySummary {
    /// [m] `min |d|` over the run, along the straight chord between consecutive
    /// integration steps (within `max |d''| h^2 / 8` of the true minimum)
    pub min_separation_m: f64,
    /// [s] when it happened
    pub min_separation_t_s: f64,
    /// [s] time with `|d| < R`; a crossing is located by linear interpolation of `R - |d|`
    /// between the two steps that bracket it
    pub keep_out_time_s: f64,
    /// [s] time with `|d| < R` and the angle between `d` and the docking axis above
    /// `theta`: `min(R - |d|, |d| cos(theta) - d . a) > 0`, crossings interpolated alike
    pub corridor_violation_time_s: f64,
    /// [m/s] the largest closing speed `-d . d_dot / |d|` while inside the sphere: over
    /// the steps inside and the interpolated entry and exit (the closing speed linearly
    /// interpolated to the crossing); 0 when the chaser never entered it (or never closed
    /// while inside)
    pub max_closing_speed_m_s: f64,
}

/// The time in `[t0, t0 + dt]` where a linearly interpolated `g` is positive, for
/// `g(t0) = g0`, `g(t0 + dt) = g1`.
#[inline(always)]
pub fn time_positive(g0: f64, g1: f64, dt: f64) -> f64 {
    match (g0 > 0.0, g1 > 0.0) {
        (true, true) => dt,
        (false, false) => 0.0,
        (true, false) => dt * g0 / (g0 - g1),
        (false, true) => dt * g1 / (g1 - g0),
    }
}

/// What [`SafetyObserver`] keeps of the previous sample.
#[derive(Debug, Clone, Copy)]
struct Previous {
    /// [s]
    t_s: f64,
    /// [m] the separation and its length
    d: Vector3<f64>,
    dist: f64,
    /// [m] `R - |d|` and the violation margin
    inside: f64,
    violation: f64,
    /// [m^2/s] `d . d_dot`
    rate: f64,
}

/// The closing speed `-d . d_dot / |d|` [m/s] of `rate = d . d_dot` at distance `dist`.
#[inline(always)]
fn closing(rate: f64, dist: f64) -> f64 {
    if dist > 0.0 { -rate / dist } else { 0.0 }
}

/// Online observer of [`SafetySummary`]: O(1) memory, one sample per integration step.
/// Every vector is in one frame (any frame: only lengths and angles enter).
#[derive(Debug, Clone)]
pub struct SafetyObserver {
    /// [m] keep-out radius `R`
    radius_m: f64,
    /// `cos(theta)` of the corridor's half-angle
    cos_half_angle: f64,
    /// the previous sample
    prev: Option<Previous>,
    summary: SafetySummary,
}

impl SafetyObserver {
    /// `radius_m` [m] > 0, `half_angle_deg` [deg] in (0, 90].
    pub fn new(radius_m: f64, half_angle_deg: f64) -> Self {
        Self {
            radius_m,
            cos_half_angle: half_angle_deg.to_radians().cos(),
            prev: None,
            summary: SafetySummary {
                min_separation_m: f64::INFINITY,
                min_separation_t_s: 0.0,
                keep_out_time_s: 0.0,
                corridor_violation_time_s: 0.0,
                max_closing_speed_m_s: 0.0,
            },
        }
    }

    /// The sample at `t_s` [s]: separation `d` [m] (chaser mass centre minus target mass
    /// centre), its inertial rate of change `d_dot` [m/s] and the unit docking axis
    /// `axis`, all in one frame.
    #[inline(always)]
    pub fn sample(&mut self, t_s: f64, d: &Vector3<f64>, d_dot: &Vector3<f64>, axis: &Vector3<f64>) {
        self.sample_parts(t_s, d, d.norm(), d.dot(axis), d.dot(d_dot));
    }

    /// [`SafetyObserver::sample`] with the scalars the loop computes on all lanes at once:
    /// `dist = |d|`, `along = d . axis` [m] and `rate = d . d_dot` [m^2/s].
    #[inline(always)]
    pub fn sample_parts(&mut self, t_s: f64, d: &Vector3<f64>, dist: f64, along: f64, rate: f64) {
        let inside = self.radius_m - dist;
        let violation = inside.min(dist * self.cos_half_angle - along);
        let s = &mut self.summary;
        match self.prev {
            None => {
                s.min_separation_m = dist;
                s.min_separation_t_s = t_s;
            }
            Some(p) => {
                let dt = t_s - p.t_s;
                // the closest point of the chord p.d -> d to the target's mass centre: an
                // endpoint unless its parameter -p.d . chord / |chord|^2 is in (0, 1)
                let chord = d - p.d;
                let (len2, toward) = (chord.norm_squared(), -p.d.dot(&chord));
                let (closest, frac) = if toward <= 0.0 {
                    (p.dist, 0.0)
                } else if toward >= len2 {
                    (dist, 1.0)
                } else {
                    let frac = toward / len2;
                    ((p.d + chord * frac).norm(), frac)
                };
                if closest < s.min_separation_m {
                    s.min_separation_m = closest;
                    s.min_separation_t_s = p.t_s + frac * dt;
                }
                s.keep_out_time_s += time_positive(p.inside, inside, dt);
                s.corridor_violation_time_s += time_positive(p.violation, violation, dt);
                if (p.inside > 0.0) != (inside > 0.0) {
                    // entry or exit between the steps: the closing speed at the crossing
                    let frac = p.inside / (p.inside - inside);
                    let (c0, c1) = (closing(p.rate, p.dist), closing(rate, dist));
                    s.max_closing_speed_m_s = s.max_closing_speed_m_s.max(c0 + frac * (c1 - c0));
                }
            }
        }
        if inside > 0.0 {
            s.max_closing_speed_m_s = s.max_closing_speed_m_s.max(closing(rate, dist));
        }
        self.prev = Some(Previous { t_s, d: *d, dist, inside, violation, rate });
    }

    pub fn finish(&self) -> SafetySummary {
        self.summary
    }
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

    /// Feed `d(t)` for t = 0, h, ..., n h; the rate by central difference of `d`, the
    /// docking axis `axis(t)`.
    fn fly_path(
        obs: &mut SafetyObserver,
        d: impl Fn(f64) -> Vector3<f64>,
        axis: impl Fn(f64) -> Vector3<f64>,
        h: f64,
        n: usize,
    ) -> SafetySummary {
        for k in 0..=n {
            let t = k as f64 * h;
            let rate = (d(t + 1e-6) - d(t - 1e-6)) / 2e-6;
            obs.sample(t, &d(t), &rate, &axis(t));
        }
        obs.finish()
    }

    #[test]
    fn a_straight_pass_through_the_sphere_has_the_chord_time_and_the_closest_approach() {
        // d(t) = (-10.005 + v t, b, 0) at v = 1 m/s, axis z: the path lies in the xy-plane,
        // 90 degrees off the axis, so all of its time inside is a corridor violation.
        let z = |_: f64| Vector3::z();
        for b in [0.0, 1.5, 3.9] {
            let mut obs = SafetyObserver::new(4.0, 10.0);
            let s = fly_path(&mut obs, |t| Vector3::new(-10.005 + t, b, 0.0), z, 0.01, 2000);
            let chord = 2.0 * (16.0f64 - b * b).sqrt();
            assert!((s.min_separation_m - b).abs() < 1e-12, "b {b}: {s:?}");
            assert!((s.min_separation_t_s - 10.005).abs() < 1e-9, "b {b}: {s:?}");
            // R - |d| is curved, so the interpolated crossings are within O(h^2)
            assert!((s.keep_out_time_s - chord).abs() < 1e-4, "b {b}: {s:?} against {chord}");
            assert_eq!(s.corridor_violation_time_s, s.keep_out_time_s);
            // the largest closing speed inside is at the entry, cos of the entry angle
            let entry = (16.0f64 - b * b).sqrt() / 4.0;
            // (at the crossing, interpolated between the steps around it)
            assert!((s.max_closing_speed_m_s - entry).abs() < 1e-4, "b {b}: {s:?} against {entry}");
        }
    }

    #[test]
    fn a_path_just_inside_the_corridor_edge_violates_nothing_and_just_outside_violates_all() {
        // radial approach from 6 m to 1 m at 1 m/s, at 10 -+ 0.01 degrees from the axis
        for (angle_deg, violated) in [(9.99f64, false), (10.01, true)] {
            let u = Vector3::new(angle_deg.to_radians().sin(), 0.0, angle_deg.to_radians().cos());
            let mut obs = SafetyObserver::new(4.0, 10.0);
            let s = fly_path(&mut obs, |t| u * (6.0 - t), |_| Vector3::z(), 0.001, 5000);
            assert!((s.keep_out_time_s - 3.0).abs() < 1e-9, "{s:?}");
            let want = if violated { 3.0 } else { 0.0 };
            assert!((s.corridor_violation_time_s - want).abs() < 1e-9, "{angle_deg}: {s:?}");
            assert!((s.max_closing_speed_m_s - 1.0).abs() < 1e-6);
            assert!((s.min_separation_m - 1.0).abs() < 1e-12 && (s.min_separation_t_s - 5.0).abs() < 1e-9);
        }
    }

    #[test]
    fn entering_off_axis_and_swinging_onto_the_axis_violates_until_the_cone() {
        // inside the sphere at r = 3 m from t = 0, 45 degrees off the axis, swinging onto
        // it at 5 deg/s: outside the 10-degree cone for 7 s, then inside it; the axis
        // itself turns (the target tumbles), which only the relative angle sees.
        let w = 5f64.to_radians();
        let turn = |t: f64| 0.3 * t;
        let axis = |t: f64| Vector3::new(turn(t).sin(), 0.0, turn(t).cos());
        let d = |t: f64| {
            let phi = (45f64.to_radians() - w * t).max(0.0) + turn(t);
            Vector3::new(phi.sin(), 0.0, phi.cos()) * 3.0
        };
        let mut obs = SafetyObserver::new(4.0, 10.0);
        let s = fly_path(&mut obs, d, axis, 0.001, 12_000);
        assert!((s.keep_out_time_s - 12.0).abs() < 1e-9);
        assert!((s.corridor_violation_time_s - 7.0).abs() < 1e-6, "{s:?}");
        // never entered: no keep-out time, no violation, no closing speed
        let mut obs = SafetyObserver::new(2.0, 10.0);
        let s = fly_path(&mut obs, d, axis, 0.001, 12_000);
        assert_eq!((s.keep_out_time_s, s.corridor_violation_time_s, s.max_closing_speed_m_s), (0.0, 0.0, 0.0));
        // on a circle the chords cut inside by r (1 - cos(dphi / 2)), dphi < 4e-4 rad a step
        assert!(s.min_separation_m <= 3.0 && 3.0 - s.min_separation_m < 3.0 * (2e-4f64).powi(2) / 2.0, "{s:?}");
    }

    #[test]
    fn time_positive_splits_an_interval_at_the_linear_crossing() {
        assert_eq!(time_positive(1.0, 3.0, 0.5), 0.5);
        assert_eq!(time_positive(-1.0, 0.0, 0.5), 0.0);
        assert_eq!(time_positive(1.0, -3.0, 2.0), 0.5);
        assert_eq!(time_positive(-3.0, 1.0, 2.0), 0.5);
    }
}
