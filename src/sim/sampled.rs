//! The sampled-data loop (issue 16): the flight software runs at `rate_hz`, reads the
//! measurement taken `latency_s` earlier (corrupted by the navigation errors), and holds
//! its command (zero-order hold) until the next control instant; the actuators deliver a
//! misaligned, scaled, saturated and lagged version of it; the truth model integrates
//! with RK4 at `sim.step_s` in between.
//!
//! At step `k` (time `t = k h`), in this order:
//! 1. if `k + L` is a multiple of `P` (steps), the truth is measured and corrupted with
//!    the noise sample of control instant `(k + L) / P`, and queued;
//! 2. if `k` is a multiple of `P`, the control instant: the oldest queued measurement
//!    (taken at `t - L h`) gives the command and the adaptive update
//!    ([`Controller::hold_update`]); before the first measurement exists (`t < L h`) the
//!    command is zero and the estimates keep their initial values;
//! 3. the step is scored on the true errors and integrated with the held wrench.
//!
//! The actuator lag is exact: within a period the applied wrench is
//! `u(t) = c + (u_k - c) exp(-(t - t_k) / T)`, evaluated at RK4's stage times from a
//! table made once per run, so it adds no stiffness whatever `T` is.

use super::*;
use crate::dynamics::quat::rot_body_to_inertial;
use crate::hardware::{ActuatorSet, Hardware, Navigation, NoiseStreams, Schedule};
use nalgebra::{SVector, UnitQuaternion};

/// The plant state of the sampled-data loop: no adaptive part (the controller's state
/// lives in the flight computer).
type PlantState<T> = LoopState<SVector<T, 0>, T>;

/// The truth model driven by the applied wrench of the current control period.
struct Plant<'a, T: Real> {
    params: &'a LoopParams<T>,
    harmonics: &'a HarmonicMemo<T>,
    /// the wrench the actuators are driven towards in this period (after saturation)
    target: Wrench<T>,
    /// the applied wrench at the period's start
    start: Wrench<T>,
    /// [s] the period's start
    t0_s: f64,
    /// `exp(-j (h/2) / T)` per lane for `j = 0..=2P`, `None` when no lane has a lag
    decay: Option<&'a [T]>,
    /// [s] `h / 2`
    half_step_s: f64,
    /// the per-axis `[force, torque]` limits of each lane (`inf` without actuators): the
    /// lag's blend of two values inside a limit is clamped to it, so that rounding never
    /// lets it past
    limits: [Vector3<T>; 2],
}

impl<T: Real> Plant<'_, T> {
    /// The applied wrench at `t_s` [s] (a step boundary or an RK4 stage time).
    #[inline(always)]
    fn applied(&self, t_s: f64) -> Wrench<T> {
        match self.decay {
            None => self.target,
            Some(decay) => {
                let j = ((t_s - self.t0_s) / self.half_step_s).round() as usize;
                let e = decay[j.min(decay.len() - 1)];
                let blend = |target: &Vector3<T>, start: &Vector3<T>, limit: &Vector3<T>| {
                    (target + (start - target) * e).zip_map(limit, |x, l| x.simd_clamp(-l, l))
                };
                Wrench {
                    f_b: blend(&self.target.f_b, &self.start.f_b, &self.limits[0]),
                    tau_b: blend(&self.target.tau_b, &self.start.tau_b, &self.limits[1]),
                }
            }
        }
    }
}

impl<T: Real> Ode for Plant<'_, T> {
    type State = PlantState<T>;
    type Aux = LoopAux<T>;

    #[inline(always)]
    fn deriv(&self, t: f64, x: &Self::State) -> (Self::State, LoopAux<T>) {
        let p = self.params;
        let errors = relative_errors(&x.chaser, &x.target, &p.p_t_t);
        truth_derivative(p, self.harmonics, t, x, self.applied(t), errors, SVector::zeros())
    }

    #[inline(always)]
    fn project(&self, x: &mut Self::State) {
        renormalise(&mut x.chaser);
        renormalise(&mut x.target);
    }
}

/// Lane `i` of a measurement.
fn lane_measurement<T: Real>(m: &Measurement<T>, i: usize) -> Measurement<f64> {
    Measurement {
        t_s: m.t_s,
        r_b: lane_vector(&m.r_b, i),
        v_b: lane_vector(&m.v_b, i),
        q_bi: Quaternion::from(m.q_bi.coords.map(|x| x.lane(i))),
        w_b: lane_vector(&m.w_b, i),
        q_e: Quaternion::from(m.q_e.coords.map(|x| x.lane(i))),
        n: Matrix3::from_fn(|r, k| m.n[(r, k)].lane(i)),
        r_e: lane_vector(&m.r_e, i),
        v_e: lane_vector(&m.v_e, i),
        w_e: lane_vector(&m.w_e, i),
    }
}

/// `v` with lane `i` replaced by `x`.
#[inline(always)]
fn with_lane<T: Real>(v: T, i: usize, x: f64) -> T {
    T::from_lanes(|j| if j == i { x } else { v.lane(j) })
}

fn set_vector<T: Real>(v: &mut Vector3<T>, i: usize, x: &Vector3<f64>) {
    for r in 0..3 {
        v[r] = with_lane(v[r], i, x[r]);
    }
}

/// One lane's navigation: its channels and noise streams.
struct LaneNavigation {
    navigation: Navigation,
    streams: NoiseStreams,
}

impl LaneNavigation {
    /// The error of channel `c` at sample `index`: `std * z + bias`, `z ~ N(0, I)`.
    fn error(&mut self, c: usize, index: u64) -> Option<Vector3<f64>> {
        let ch = self.navigation.channels[c];
        if ch.is_null() {
            return None;
        }
        Some(ch.noise_std.component_mul(&self.streams.sample(c, index)) + ch.bias)
    }

    /// Corrupt the measurement `m` of sample `index` (Assumption 2's quantities, in the
    /// order of `hardware::CHANNELS`); `N` follows the corrupted `Q_e`.
    fn corrupt(&mut self, m: &mut Measurement<f64>, index: u64) {
        if let Some(e) = self.error(0, index) {
            m.r_e += e;
        }
        if let Some(e) = self.error(1, index) {
            m.v_e += e;
        }
        if let Some(e) = self.error(2, index) {
            // a small rotation in the chaser frame: Q_e (x) exp(phi / 2)
            let dq = UnitQuaternion::from_scaled_axis(e.map(f64::to_radians)).into_inner();
            m.q_e *= dq;
            m.n = rot_body_to_inertial(&m.q_e).transpose();
        }
        if let Some(e) = self.error(3, index) {
            m.w_e += e;
        }
        if let Some(e) = self.error(4, index) {
            m.w_b += e;
        }
        if let Some(e) = self.error(5, index) {
            m.v_b += e;
        }
    }
}

/// The flight computer of a lane group: the controller, its state, the measurement queue,
/// the navigation errors and the actuators of every lane.
pub struct FlightComputer<'a, C: Controller<T>, T: Real> {
    controller: &'a C,
    schedule: Schedule,
    /// [s]
    period_s: f64,
    adaptive: C::Adaptive,
    /// measurements taken and not yet used, a ring of `queue.len()` slots
    queue: Vec<Measurement<T>>,
    head: usize,
    queued: usize,
    navigation: [Option<LaneNavigation>; MAX_LANES],
    actuators: [Option<(ActuatorSet, ActuatorSet)>; MAX_LANES],
    lanes: usize,
    /// control periods with a saturated `[force, torque]`, per lane
    saturated: [[u32; 2]; MAX_LANES],
    /// control instants so far
    periods: u32,
    /// the controller's command of the current period (zero before the first measurement)
    pub command: Wrench<T>,
    /// what the actuators are driven towards in the current period
    pub delivered: Wrench<T>,
    /// the measurement the current command used
    pub measured: Option<Measurement<T>>,
}

impl<'a, C: Controller<T>, T: Real> FlightComputer<'a, C, T> {
    /// The flight computer of the lanes flying `hardware` (one per lane; every lane has
    /// the same schedule), with its controller at its initial state.
    ///
    /// # Panics
    /// If a lane has no flight software, or the lanes' schedules differ.
    pub fn new(controller: &'a C, hardware: &[&Hardware], step_s: f64) -> Self {
        let schedules: Vec<Schedule> = hardware
            .iter()
            .map(|h| h.flight_software.expect("the sampled-data loop needs flight software").schedule(step_s))
            .collect();
        let schedule = schedules[0];
        assert!(schedules.iter().all(|s| *s == schedule), "the lanes of a group share one control schedule");
        let lanes = hardware.len();
        let slots = schedule.latency_steps / schedule.period_steps + 2;
        Self {
            controller,
            schedule,
            period_s: schedule.period_steps as f64 * step_s,
            adaptive: controller.initial(),
            queue: Vec::with_capacity(slots),
            head: 0,
            queued: 0,
            navigation: std::array::from_fn(|i| {
                let n = hardware.get(i)?.navigation?;
                Some(LaneNavigation { navigation: n, streams: n.streams() })
            }),
            actuators: std::array::from_fn(|i| hardware.get(i)?.actuators.map(|a| a.sets())),
            lanes,
            saturated: [[0; 2]; MAX_LANES],
            periods: 0,
            command: Wrench { f_b: Vector3::zeros(), tau_b: Vector3::zeros() },
            delivered: Wrench { f_b: Vector3::zeros(), tau_b: Vector3::zeros() },
            measured: None,
        }
    }

    /// The schedule in steps.
    pub fn schedule(&self) -> Schedule {
        self.schedule
    }

    fn push(&mut self, m: Measurement<T>) {
        let cap = self.queue.capacity();
        let slot = (self.head + self.queued) % cap;
        if slot == self.queue.len() {
            self.queue.push(m); // fills the ring's reserved slots, once
        } else {
            self.queue[slot] = m;
        }
        self.queued += 1;
        debug_assert!(self.queued <= cap);
    }

    fn pop(&mut self) -> Measurement<T> {
        assert!(self.queued > 0, "a control instant after the latency has its measurement");
        let m = self.queue[self.head];
        self.head = (self.head + 1) % self.queue.capacity();
        self.queued -= 1;
        m
    }

    /// Step `k` at `t_s` [s]: take the measurement if this is a measurement instant
    /// (`measure` gives the truth's), act if this is a control instant. True at a
    /// control instant, when the command may have changed.
    pub fn step(&mut self, k: usize, t_s: f64, measure: impl FnOnce() -> Measurement<T>) -> bool {
        let Schedule { period_steps: p, latency_steps: l } = self.schedule;
        if (k + l).is_multiple_of(p) {
            let index = ((k + l) / p) as u64;
            let mut m = measure();
            for i in 0..self.lanes {
                if let Some(nav) = &mut self.navigation[i] {
                    let mut lane = lane_measurement(&m, i);
                    nav.corrupt(&mut lane, index);
                    set_lane(&mut m, i, &lane);
                }
            }
            self.push(m);
        }
        if !k.is_multiple_of(p) {
            return false;
        }
        self.periods += 1;
        if k < l {
            return true; // no measurement yet: the command stays zero
        }
        let mut m = self.pop();
        m.t_s = t_s; // the controller's clock (chi) is the control instant's
        let (command, a_dot) = self.controller.command(&m, &self.adaptive);
        self.adaptive = self.controller.hold_update(&self.adaptive, &a_dot, self.period_s);
        self.command = command;
        self.measured = Some(m);
        self.delivered = command;
        for i in 0..self.lanes {
            if let Some((thrusters, torquers)) = &self.actuators[i] {
                let f = thrusters.deliver(&lane_vector(&command.f_b, i));
                let tau = torquers.deliver(&lane_vector(&command.tau_b, i));
                set_vector(&mut self.delivered.f_b, i, &f.value);
                set_vector(&mut self.delivered.tau_b, i, &tau.value);
                self.saturated[i][0] += u32::from(f.saturated);
                self.saturated[i][1] += u32::from(tau.saturated);
            }
        }
        true
    }

    /// The `[force, torque]` saturated fractions of lane `i` (with actuators).
    pub fn saturation(&self, i: usize) -> Option<[f64; 2]> {
        self.actuators[i]?;
        let n = f64::from(self.periods.max(1));
        Some(self.saturated[i].map(|s| f64::from(s) / n))
    }

    /// `chi` and the estimates of lane `i`, for traces.
    fn diagnostics(&self, t_s: f64, lane: usize) -> Option<(f64, [f64; N_ESTIMATES])> {
        self.controller.diagnostics(t_s, &self.adaptive, lane)
    }
}

/// Lane `i` of `m` replaced by `x`.
fn set_lane<T: Real>(m: &mut Measurement<T>, i: usize, x: &Measurement<f64>) {
    set_vector(&mut m.r_b, i, &x.r_b);
    set_vector(&mut m.v_b, i, &x.v_b);
    set_vector(&mut m.w_b, i, &x.w_b);
    set_vector(&mut m.r_e, i, &x.r_e);
    set_vector(&mut m.v_e, i, &x.v_e);
    set_vector(&mut m.w_e, i, &x.w_e);
    for r in 0..4 {
        m.q_bi.coords[r] = with_lane(m.q_bi.coords[r], i, x.q_bi.coords[r]);
        m.q_e.coords[r] = with_lane(m.q_e.coords[r], i, x.q_e.coords[r]);
    }
    for r in 0..3 {
        for k in 0..3 {
            m.n[(r, k)] = with_lane(m.n[(r, k)], i, x.n[(r, k)]);
        }
    }
}

/// The lag table of a lane group: `exp(-j (h/2) / T_i)` for `j = 0..=2P` on lane `i`
/// (0 on a lane without lag, which then follows its command at once); `None` when no
/// lane has a lag.
fn lag_table<T: Real>(hardware: &[&Hardware], step_s: f64, period_steps: usize) -> Option<Vec<T>> {
    let lags: Vec<f64> = hardware.iter().map(|h| h.actuators.map_or(0.0, |a| a.lag_s)).collect();
    if lags.iter().all(|&t| t == 0.0) {
        return None;
    }
    Some(
        (0..=2 * period_steps)
            .map(|j| {
                T::from_lanes(|i| {
                    let lag = lags[i.min(lags.len() - 1)];
                    if lag == 0.0 { 0.0 } else { (-(j as f64) * 0.5 * step_s / lag).exp() }
                })
            })
            .collect(),
    )
}

/// Fly the sampled-data loop of `sys`'s lanes (`hardware` one per lane) over the horizon
/// and score every lane on the true errors; the observer sees the applied wrench, the
/// command and the measurement used.
#[inline(always)]
pub(super) fn integrate_sampled<C: Controller<T>, T: Real, O: Observer>(
    sys: ClosedLoop<C, T>,
    hardware: &[&Hardware],
    kind: ControllerKind,
    opts: &SimOptions,
    obs: &mut O,
) -> [LaneResult; MAX_LANES] {
    let h = opts.step_s;
    let n = opts.steps();
    let lanes = <T as SimdValue>::LANES;
    assert_eq!(hardware.len(), lanes, "one hardware per lane");
    let mut fc = FlightComputer::new(&sys.controller, hardware, h);
    let period_steps = fc.schedule().period_steps;
    let decay = lag_table::<T>(hardware, h, period_steps);
    let mut plant = Plant {
        params: &sys.params,
        harmonics: &sys.harmonics,
        target: fc.delivered,
        start: fc.delivered,
        t0_s: 0.0,
        decay: decay.as_deref(),
        half_step_s: 0.5 * h,
        limits: [
            gather(|i| hardware[i].actuators.map_or(Vector3::repeat(f64::INFINITY), |a| a.force_limit_n)),
            gather(|i| hardware[i].actuators.map_or(Vector3::repeat(f64::INFINITY), |a| a.torque_limit_nm)),
        ],
    };
    let mut scorer = Scorer::new(opts, lanes, &sys.params.safety);
    let p = &sys.params;
    let x0: PlantState<T> =
        LoopState { chaser: p.chaser0, target: p.target0, adaptive: SVector::zeros(), effort: Vector3::zeros() };
    let hold = hold_state(&x0, SVector::zeros());
    let mut x = x0;
    for k in 0..=n {
        let t = k as f64 * h;
        let truth = |x: &PlantState<T>| {
            let errors = relative_errors(&x.chaser, &x.target, &p.p_t_t);
            ClosedLoop::<C, T>::measure(t, &x.chaser, &errors)
        };
        if fc.step(k, t, || truth(&x)) {
            plant.start = plant.applied(t);
            plant.target = fc.delivered;
            plant.t0_s = t;
        }
        let (k1, aux) = plant.deriv(t, &x);
        let finite = x.finite_lanes() & k1.finite_lanes();
        let step = Step { k, t, finite, aux: &aux, chaser: &x.chaser, target: &x.target, axis_t: &p.axis_t };
        scorer.step(step, obs, |obs, i, errors, wrench, geometry| {
            let command = Wrench { f_b: lane_vector(&fc.command.f_b, i), tau_b: lane_vector(&fc.command.tau_b, i) };
            let measured = fc.measured.as_ref().map(|m| lane_measurement(m, i));
            let hardware = Some(SampleHardware { command: &command, measured: measured.as_ref() });
            let diagnostics = fc.diagnostics(t, i);
            obs.sample_lane(i, kind, &Sample { t_s: t, step: k, errors, wrench, geometry, diagnostics, hardware });
        });
        if scorer.flying == 0 || k == n {
            break;
        }
        x = rk4_step(&plant, t, &x, &k1, h);
        if scorer.flying != scorer.all {
            x = x.blend(scorer.flying, &hold);
        }
    }
    scorer.finish(&x.effort, |i| fc.saturation(i))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hardware::FlightSoftware;

    /// A static law that commands the measured position error's first component as its
    /// force: the command reveals which measurement it used.
    struct Echo;
    impl Controller for Echo {
        type Adaptive = SVector<f64, 0>;
        fn initial(&self) -> Self::Adaptive {
            SVector::zeros()
        }
        fn command(&self, m: &Measurement, _a: &Self::Adaptive) -> (Wrench, Self::Adaptive) {
            (Wrench { f_b: m.r_e, tau_b: Vector3::new(m.t_s, 0.0, 0.0) }, SVector::zeros())
        }
    }

    fn measurement(t_s: f64) -> Measurement {
        let z = Vector3::zeros();
        Measurement {
            t_s,
            r_b: z,
            v_b: z,
            q_bi: Quaternion::identity(),
            w_b: z,
            q_e: Quaternion::identity(),
            n: Matrix3::identity(),
            r_e: Vector3::new((7.0 * t_s).sin() + t_s, 0.0, 0.0),
            v_e: z,
            w_e: z,
        }
    }

    /// The command of every step, flying `Echo` on the same measurement sequence.
    fn commands(rate_hz: f64, latency_s: f64, step_s: f64, steps: usize) -> Vec<f64> {
        let hw = Hardware {
            flight_software: Some(FlightSoftware { rate_hz, latency_s }),
            actuators: None,
            navigation: None,
        };
        let mut fc = FlightComputer::new(&Echo, &[&hw], step_s);
        (0..steps)
            .map(|k| {
                let t = k as f64 * step_s;
                fc.step(k, t, || measurement(t));
                fc.command.f_b.x
            })
            .collect()
    }

    #[test]
    fn the_command_is_held_over_each_period_and_changes_only_at_its_instants() {
        let c = commands(20.0, 0.0, 0.001, 500);
        for (k, w) in c.windows(2).enumerate() {
            if !(k + 1).is_multiple_of(50) {
                assert_eq!(w[0].to_bits(), w[1].to_bits(), "the command changed inside a period at step {}", k + 1);
            } else {
                assert_ne!(w[0], w[1], "the command did not change at the instant of step {}", k + 1);
            }
        }
        assert_eq!(c[0], measurement(0.0).r_e.x);
    }

    #[test]
    fn a_latency_of_d_periods_shifts_the_command_by_exactly_d_periods() {
        let (p, steps) = (50, 1000);
        let base = commands(20.0, 0.0, 0.001, steps);
        for d in 1..=3 {
            let late = commands(20.0, d as f64 * 0.05, 0.001, steps);
            for k in 0..steps {
                let want = if k < d * p { 0.0 } else { base[k - d * p] };
                assert_eq!(late[k].to_bits(), want.to_bits(), "latency {d} periods, step {k}");
            }
        }
        // a latency that is not a whole number of periods (but of steps) reads t_k - L
        let late = commands(20.0, 0.013, 0.001, steps);
        assert_eq!(late[100], measurement(0.1 - 0.013).r_e.x);
        assert_eq!(late[100].to_bits(), measurement(87.0 * 0.001).r_e.x.to_bits());
    }

    #[test]
    fn the_exponential_update_is_exact_for_the_leakage_and_stable_at_any_period() {
        use crate::control::{Aft, AftGains};
        let aft = Aft::<f64>::new(AftGains::default(), Default::default(), Vector3::zeros());
        let a = SVector::<f64, N_ESTIMATES>::repeat(2.0);
        let rates = AftGains::default().leakage_rates();
        // a_dot = -lambda a (no driving term): the exact solution is a e^{-lambda P}
        let a_dot = SVector::<f64, N_ESTIMATES>::from_fn(|r, _| -rates[r] * a[r]);
        for period in [0.001, 0.05, 1.0] {
            let next = aft.hold_update(&a, &a_dot, period);
            for r in 0..N_ESTIMATES {
                let exact = 2.0 * (-rates[r] * period).exp();
                assert!((next[r] - exact).abs() <= 1e-14 * 2.0, "{r} at {period}: {} vs {exact}", next[r]);
                assert!(next[r].abs() <= a[r].abs(), "never grows");
            }
        }
        // forward Euler would explode at 20 Hz: |1 - 1000 * 0.05| = 49
        assert!((1.0 - rates[6] * 0.05f64).abs() > 1.0);
    }
}
