//! Fly one scenario with one controller: the closed loop of truth model, perfect
//! measurement (Assumption 2) and controller, integrated by RK4, scored online.

use crate::control::{Aft, Controller, ControllerKind, ControllerSpec, Measurement, N_ESTIMATES, PdHinf, Wrench};
use crate::dynamics::body::{BodyParams, body_derivative, renormalise};
use crate::dynamics::disturbance::{HarmonicLanes, Wrenches, scaled_lanes};
use crate::dynamics::{BodyState, RelativeErrors, relative_errors};
use crate::hardware::Hardware;
use crate::integrate::{Ode, OdeState, rk4_step};
use crate::lanes::{MAX_LANES, Real, WideF64x4, all_lanes, c, gather};
use crate::metrics::{EffortSummary, ErrorObserver, ErrorSummary, SafetyObserver, SafetySummary};
use crate::safety::Safety;
use crate::scenario::{Scenario, SimOptions};
use nalgebra::{Matrix3, Quaternion, Vector3};
use simba::simd::{SimdBool, SimdValue};
use std::cell::Cell;

pub mod sampled;

/// The four errors, in the order used everywhere (columns, tables, arrays).
pub const ERROR_NAMES: [&str; 4] = ["q_e", "w_e", "r_e", "v_e"];

/// Units of the errors, in the order of [`ERROR_NAMES`]: the attitude error is the
/// quaternion's vector part (dimensionless), then rad/s, m and m/s.
pub const ERROR_UNITS: [&str; 4] = ["-", "rad/s", "m", "m/s"];

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    Ok,
    /// A non-finite state or an error past its sanity bound at `at_s` [s].
    Diverged {
        at_s: f64,
        reason: String,
    },
    /// The run's scenario could not be drawn (see `scenario::SampleError`); nothing flew.
    SampleFailed {
        reason: String,
    },
    /// The run panicked (a bug); the campaign caught it and went on.
    Panicked {
        reason: String,
    },
}

impl RunStatus {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Diverged { .. } => "diverged",
            Self::SampleFailed { .. } => "sample_failed",
            Self::Panicked { .. } => "panicked",
        }
    }

    /// The message of a run that did not complete.
    pub fn message(&self) -> Option<&str> {
        match self {
            Self::Ok => None,
            Self::Diverged { reason, .. } | Self::SampleFailed { reason } | Self::Panicked { reason } => Some(reason),
        }
    }
}

/// Number of scored metrics of a run.
pub const N_METRICS: usize = 4 * 3 + 5 + SAFETY_NAMES.len();

/// The safety metrics ([`SafetySummary`]), the last columns of [`METRIC_NAMES`].
pub const SAFETY_NAMES: [&str; 5] =
    ["min_separation_m", "min_separation_t_s", "keep_out_time_s", "corridor_violation_time_s", "max_closing_speed_m_s"];

/// The metric columns of runs.parquet, in the order of [`RunMetrics::values`]: for each
/// error `<e>_settle_s` [s] (null when the error never settles), `<e>_steady_peak` and
/// `<e>_steady_rms` (in the error's unit), then the effort metrics, then the safety
/// metrics ([`SAFETY_NAMES`]).
pub static METRIC_NAMES: std::sync::LazyLock<[String; N_METRICS]> = std::sync::LazyLock::new(|| {
    let mut names: Vec<String> = ERROR_NAMES
        .iter()
        .flat_map(|e| ["settle_s", "steady_peak", "steady_rms"].map(|s| format!("{e}_{s}")))
        .collect();
    names.extend(
        ["force_impulse_ns", "torque_impulse_nms", "force_peak_n", "torque_peak_nm", "delta_v_m_s"].map(String::from),
    );
    names.extend(SAFETY_NAMES.map(String::from));
    names.try_into().expect("N_METRICS matches the names")
});

/// Whether a metric is a settling time, null when the error never settles.
pub fn is_settle_metric(name: &str) -> bool {
    name.ends_with("_settle_s")
}

/// Whether a metric is a time spent in violation, 0 in a run that never violated
/// (`keep_out_time_s`, `corridor_violation_time_s`).
pub fn is_violation_metric(name: &str) -> bool {
    matches!(name, "keep_out_time_s" | "corridor_violation_time_s")
}

/// Which way a metric is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Better {
    Lower,
    Higher,
    /// neither: a time of an event (`min_separation_t_s`)
    Neither,
}

/// Which way metric `name` is better: lower for every error, effort and violation
/// metric, higher for `min_separation_m`.
pub fn better(name: &str) -> Better {
    match name {
        "min_separation_m" => Better::Higher,
        "min_separation_t_s" => Better::Neither,
        _ => Better::Lower,
    }
}

impl RunMetrics {
    /// The metrics in the order of [`METRIC_NAMES`].
    pub fn values(&self) -> [Option<f64>; N_METRICS] {
        let mut out = [None; N_METRICS];
        for (i, e) in self.errors.iter().enumerate() {
            out[3 * i] = e.settle_s;
            out[3 * i + 1] = Some(e.steady_peak);
            out[3 * i + 2] = Some(e.steady_rms);
        }
        let f = &self.effort;
        let effort = [f.force_impulse_ns, f.torque_impulse_nms, f.force_peak_n, f.torque_peak_nm, f.delta_v_m_s];
        for (k, v) in effort.into_iter().enumerate() {
            out[12 + k] = Some(v);
        }
        let s = &self.safety;
        let safety = [
            s.min_separation_m,
            s.min_separation_t_s,
            s.keep_out_time_s,
            s.corridor_violation_time_s,
            s.max_closing_speed_m_s,
        ];
        for (k, v) in safety.into_iter().enumerate() {
            out[17 + k] = Some(v);
        }
        out
    }
}

/// The scored metrics of a run that completed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunMetrics {
    /// in the order of [`ERROR_NAMES`]
    pub errors: [ErrorSummary; 4],
    /// of the applied force and torque
    pub effort: EffortSummary,
    /// closest approach, keep-out sphere and corridor, from the truth states
    pub safety: SafetySummary,
    /// with `actuators:`, `[force, torque]` saturated fractions: the fraction of control
    /// periods in which any axis (or the norm) was at its limit ([`SATURATION_NAMES`])
    pub saturation: Option<[f64; 2]>,
}

/// The runs.parquet columns of [`RunMetrics::saturation`], present with `actuators:`.
pub const SATURATION_NAMES: [&str; 2] = ["force_saturated_fraction", "torque_saturated_fraction"];

/// One row of runs.parquet. A diverged run has no metrics: they are null, never mixed
/// into statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    pub run: u64,
    pub controller: ControllerKind,
    pub status: RunStatus,
    pub metrics: Option<RunMetrics>,
}

/// The closed-loop state: both bodies, the controller's adaptive state, and the effort
/// integrals `[int |f| dt, int |tau| dt, int |f|/m dt]` carried as quadrature states.
#[derive(Debug, Clone, Copy)]
pub struct LoopState<A, T = f64> {
    pub chaser: BodyState<T>,
    pub target: BodyState<T>,
    pub adaptive: A,
    pub effort: Vector3<T>,
}

impl<A: OdeState, T: Real> OdeState for LoopState<A, T> {
    #[inline(always)]
    fn add_scaled(&self, d: &Self, h: f64) -> Self {
        Self {
            chaser: self.chaser.add_scaled(&d.chaser, h),
            target: self.target.add_scaled(&d.target, h),
            adaptive: self.adaptive.add_scaled(&d.adaptive, h),
            effort: self.effort.add_scaled(&d.effort, h),
        }
    }

    #[inline(always)]
    fn finite_lanes(&self) -> u32 {
        self.chaser.finite_lanes()
            & self.target.finite_lanes()
            & self.adaptive.finite_lanes()
            & self.effort.finite_lanes()
    }

    #[inline(always)]
    fn blend(&self, mask: u32, other: &Self) -> Self {
        Self {
            chaser: self.chaser.blend(mask, &other.chaser),
            target: self.target.blend(mask, &other.target),
            adaptive: self.adaptive.blend(mask, &other.adaptive),
            effort: self.effort.blend(mask, &other.effort),
        }
    }
}

impl<A: OdeState> LoopState<A, f64> {
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.finite_lanes() == 1
    }
}

/// What the loop evaluates at a point besides the derivative.
#[derive(Debug, Clone, Copy)]
pub struct LoopAux<T: Real = f64> {
    pub errors: RelativeErrors<T>,
    pub wrench: Wrench<T>,
    /// [N] `|f|`
    pub f_norm_n: T,
    /// [N m] `|tau|`
    pub tau_norm_nm: T,
}

/// The truth-model constants and initial states of the closed loop on lanes, gathered
/// once per run (or lane group) from the scenarios.
#[derive(Debug, Clone, Copy)]
struct LoopParams<T> {
    /// the states at t = 0
    chaser0: BodyState<T>,
    target0: BodyState<T>,
    chaser: BodyParams<T>,
    target: BodyParams<T>,
    /// [m] docking offset `p_t`, target frame
    p_t_t: Vector3<T>,
    /// the docking axis `p_t / |p_t|`, target frame (zero where `p_t` is)
    axis_t: Vector3<T>,
    /// the keep-out sphere and corridor of each lane
    safety: [Safety; MAX_LANES],
    /// bit `i`: lane `i` has the state-dependent disturbance of Case 1
    state_dependent: u32,
    /// the disturbance harmonics, force [N] and torque [N m]
    force: HarmonicLanes<T>,
    torque: HarmonicLanes<T>,
}

/// Truth model plus controller as one ODE, on as many scenarios as `T` has lanes (one
/// for `T = f64`; four in lockstep for [`WideF64x4`], one per SIMD lane).
pub struct ClosedLoop<C, T: Real = f64> {
    params: LoopParams<T>,
    pub controller: C,
    harmonics: HarmonicMemo<T>,
}

/// The disturbance harmonics (the time-only part, one `sin_cos` each) at the last two
/// times asked. An RK4 step asks for t, t + h/2 twice and t + h, and the next step starts
/// at t + h, so two of every four evaluations are repeats. The values are the same bits
/// as recomputing them.
struct HarmonicMemo<T> {
    /// the bits of each slot's time, `None` while empty
    times: [Cell<Option<u64>>; 2],
    values: [Cell<Wrenches<T>>; 2],
    oldest: Cell<usize>,
}

impl<T: Real> Default for HarmonicMemo<T> {
    fn default() -> Self {
        let zero = || Cell::new((Vector3::zeros(), Vector3::zeros()));
        Self { times: [Cell::new(None), Cell::new(None)], values: [zero(), zero()], oldest: Cell::new(0) }
    }
}

impl<T: Real> HarmonicMemo<T> {
    /// [`Self::lookup`], else `compute()` held by [`Self::insert`]: what
    /// `truth_derivative` does (the test's way in).
    #[cfg(test)]
    fn get(&self, t_s: f64, compute: impl FnOnce() -> Wrenches<T>) -> Wrenches<T> {
        self.lookup(t_s).unwrap_or_else(|| self.insert(t_s, compute()))
    }

    /// The value held for `t_s`, if any. Slot by slot, so that a lookup copies one value
    /// rather than the whole memo.
    #[inline(always)]
    fn lookup(&self, t_s: f64) -> Option<Wrenches<T>> {
        let bits = Some(t_s.to_bits());
        for k in 0..2 {
            if self.times[k].get() == bits {
                return Some(self.values[k].get());
            }
        }
        None
    }

    /// Hold `h`, the value at `t_s`, in the older slot, and return it.
    #[inline(always)]
    fn insert(&self, t_s: f64, h: Wrenches<T>) -> Wrenches<T> {
        let k = self.oldest.get();
        self.times[k].set(Some(t_s.to_bits()));
        self.values[k].set(h);
        self.oldest.set(1 - k);
        h
    }
}

impl<C: Controller> ClosedLoop<C> {
    /// The loop of one scenario.
    pub fn new(scenario: &Scenario, controller: C) -> Self {
        Self::gather(&[scenario], controller)
    }
}

impl<C: Controller<T>, T: Real> ClosedLoop<C, T> {
    /// The loop of one scenario per lane of `T`, lane `i` flying `scenarios[i]`;
    /// `controller` must have been built for the same lanes (its docking offsets).
    ///
    /// # Panics
    /// If `scenarios` does not hold exactly one scenario per lane.
    pub fn gather(scenarios: &[&Scenario], controller: C) -> Self {
        assert_eq!(scenarios.len(), <T as SimdValue>::LANES, "one scenario per lane");
        let lanes: [&Scenario; MAX_LANES] = std::array::from_fn(|i| scenarios[i.min(<T as SimdValue>::LANES - 1)]);
        let state_dependent = (0..<T as SimdValue>::LANES)
            .map(|i| lanes[i].disturbance.state_dependent_lanes() << i)
            .fold(0, |a, b| a | b);
        let params = LoopParams {
            chaser0: BodyState::gather(|i| lanes[i].chaser0),
            target0: BodyState::gather(|i| lanes[i].target0),
            chaser: BodyParams::gather(|i| lanes[i].chaser),
            target: BodyParams::gather(|i| lanes[i].target),
            p_t_t: gather(|i| lanes[i].docking_offset_t_m),
            axis_t: gather(|i| {
                let p = lanes[i].docking_offset_t_m;
                let n = p.norm();
                if n > 0.0 { p / n } else { Vector3::zeros() }
            }),
            safety: lanes.map(|s| s.safety),
            state_dependent,
            force: HarmonicLanes::gather(|i| lanes[i].disturbance.force),
            torque: HarmonicLanes::gather(|i| lanes[i].disturbance.torque),
        };
        Self { params, controller, harmonics: HarmonicMemo::default() }
    }

    /// [m] The docking offsets `p_t`, target frame, on lanes.
    pub fn docking_offset(&self) -> &Vector3<T> {
        &self.params.p_t_t
    }

    /// The measurement of Assumption 2 taken from the truth state.
    #[inline(always)]
    pub fn measure(t_s: f64, chaser: &BodyState<T>, e: &RelativeErrors<T>) -> Measurement<T> {
        Measurement {
            t_s,
            r_b: chaser.r_b,
            v_b: chaser.v_b,
            q_bi: chaser.q_bi,
            w_b: chaser.w_b,
            q_e: e.q_e,
            n: e.n,
            r_e: e.r_e,
            v_e: e.v_e,
            w_e: e.w_e,
        }
    }

    pub fn initial_state(&self) -> LoopState<C::Adaptive, T> {
        LoopState {
            chaser: self.params.chaser0,
            target: self.params.target0,
            adaptive: self.controller.initial(),
            effort: Vector3::zeros(),
        }
    }
}

/// Lane `i` of a vector.
#[inline(always)]
fn lane_vector<T: Real>(v: &Vector3<T>, i: usize) -> Vector3<f64> {
    Vector3::new(v.x.lane(i), v.y.lane(i), v.z.lane(i))
}

/// Lane `i` of the errors.
fn lane_errors<T: Real>(e: &RelativeErrors<T>, i: usize) -> RelativeErrors<f64> {
    RelativeErrors {
        q_e: Quaternion::from(e.q_e.coords.map(|x| x.lane(i))),
        n: Matrix3::from_fn(|r, k| e.n[(r, k)].lane(i)),
        r_e: lane_vector(&e.r_e, i),
        w_e: lane_vector(&e.w_e, i),
        v_e: lane_vector(&e.v_e, i),
    }
}

impl<C: Controller<T>, T: Real> Ode for ClosedLoop<C, T> {
    type State = LoopState<C::Adaptive, T>;
    type Aux = LoopAux<T>;

    // Always inlined (into the step loop's first stage and RK4's three others), so that
    // the 2.3 kB it returns is built where it is used instead of copied there: -6% of an
    // AFT run's instructions, -4% wall time of a campaign, the same bits.
    #[inline(always)]
    fn deriv(&self, t: f64, x: &Self::State) -> (Self::State, LoopAux<T>) {
        let p = &self.params;
        let errors = relative_errors(&x.chaser, &x.target, &p.p_t_t);
        let meas = Self::measure(t, &x.chaser, &errors);
        let (wrench, a_dot) = self.controller.command(&meas, &x.adaptive);
        truth_derivative(p, &self.harmonics, t, x, wrench, errors, a_dot)
    }

    #[inline(always)]
    fn project(&self, x: &mut Self::State) {
        renormalise(&mut x.chaser);
        renormalise(&mut x.target);
    }
}

/// The truth model's derivative (eqs. 1-8 for both bodies, the disturbance on the chaser)
/// under the applied `wrench`, with the effort integrands and `a_dot` as the derivative of
/// the controller's part of the state: what the continuous loop and the sampled-data
/// plant (`sampled`) share, operation for operation.
#[inline(always)]
fn truth_derivative<A: OdeState, T: Real>(
    p: &LoopParams<T>,
    memo: &HarmonicMemo<T>,
    t: f64,
    x: &LoopState<A, T>,
    wrench: Wrench<T>,
    errors: RelativeErrors<T>,
    a_dot: A,
) -> (LoopState<A, T>, LoopAux<T>) {
    // not `get` with a closure: a closure the compiler does not inline would run as
    // x86-64-v3 code (see `fly_loop_v4`)
    let harmonics = match memo.lookup(t) {
        Some(h) => h,
        None => memo.insert(t, (p.force.at(t), p.torque.at(t))),
    };
    let (d_f, d_tau) = scaled_lanes(p.state_dependent, harmonics, &x.chaser.v_b, &x.chaser.w_b);
    let f_norm = wrench.f_b.norm();
    let tau_norm = wrench.tau_b.norm();
    let zero = Vector3::zeros();
    let dx = LoopState {
        chaser: body_derivative(&p.chaser, &x.chaser, &(wrench.f_b + d_f), &(wrench.tau_b + d_tau)),
        target: body_derivative(&p.target, &x.target, &zero, &zero),
        adaptive: a_dot,
        effort: Vector3::new(f_norm, tau_norm, f_norm / p.chaser.mass_kg),
    };
    (dx, LoopAux { errors, wrench, f_norm_n: f_norm, tau_norm_nm: tau_norm })
}

/// The approach geometry at a sample, from the truth states (README, "Safety of the
/// approach").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// [m] `|d|`, the chaser's mass centre from the target's
    pub separation_m: f64,
    /// [deg] the angle between `d` and the docking axis (90 where `p_t = 0`)
    pub off_axis_deg: f64,
    /// [m/s] `-d . d_dot / |d|`, positive while closing
    pub closing_speed_m_s: f64,
    /// [m/s] `|d_dot|`, the speed relative to the target's mass centre
    pub relative_speed_m_s: f64,
}

impl Geometry {
    /// Of separation `d` [m], its rate `d_dot` [m/s] and the unit docking axis, in one frame.
    pub fn of(d: &Vector3<f64>, d_dot: &Vector3<f64>, axis: &Vector3<f64>) -> Self {
        let separation_m = d.norm();
        let (cos, closing) =
            if separation_m > 0.0 { (d.dot(axis) / separation_m, -d.dot(d_dot) / separation_m) } else { (1.0, 0.0) };
        Self {
            separation_m,
            off_axis_deg: cos.clamp(-1.0, 1.0).acos().to_degrees(),
            closing_speed_m_s: closing,
            relative_speed_m_s: d_dot.norm(),
        }
    }
}

/// The separation of the chaser's mass centre from the target's and its inertial rate,
/// chaser frame, on lanes: `d = r - N r_t`, `d_dot = v - N v_t` (both bodies' inertial
/// position and velocity are written in their own frames, and `N` turns the target's
/// frame into the chaser's, eq. 13), with the docking axis `N p_t / |p_t|`.
#[inline(always)]
fn approach<T: Real>(
    chaser: &BodyState<T>,
    target: &BodyState<T>,
    n: &Matrix3<T>,
    axis_t: &Vector3<T>,
) -> [Vector3<T>; 3] {
    [chaser.r_b - n * target.r_b, chaser.v_b - n * target.v_b, n * axis_t]
}

/// One sample handed to an observer, at an integration step.
pub struct Sample<'a> {
    pub t_s: f64,
    pub step: usize,
    pub errors: &'a RelativeErrors,
    pub wrench: &'a Wrench,
    /// the approach geometry
    pub geometry: Geometry,
    /// `chi(t)` and the adaptive estimates, when the controller has them
    pub diagnostics: Option<(f64, [f64; N_ESTIMATES])>,
    /// with flight software: the controller's held command and the measurement it used
    pub hardware: Option<SampleHardware<'a>>,
}

/// What the sampled-data loop adds to a sample.
pub struct SampleHardware<'a> {
    /// the controller's command, before the actuators (held since the last control instant)
    pub command: &'a Wrench,
    /// the (corrupted) measurement the command was computed from; `None` before the first
    pub measured: Option<&'a Measurement>,
}

/// Sees the run as it is flown. `wants` is asked first, so that a sparse observer costs
/// nothing on the steps it skips.
pub trait Observer {
    fn wants(&self, step: usize) -> bool;
    fn sample(&mut self, controller: ControllerKind, s: &Sample<'_>);
    /// A sample of lane `lane` of a lane group. An observer of one run sees lane 0 only
    /// (the scalar loop's one lane), so that other lanes never interleave into its rows;
    /// [`LaneTraces`] keeps every lane.
    #[inline]
    fn sample_lane(&mut self, lane: usize, controller: ControllerKind, s: &Sample<'_>) {
        if lane == 0 {
            self.sample(controller, s)
        }
    }
}

/// One [`Trace`] per lane of a lane group, every one decimated alike.
pub struct LaneTraces {
    pub traces: Vec<Trace>,
}

impl LaneTraces {
    /// `lanes` empty traces with a row every `every` steps.
    pub fn new(every: usize, lanes: usize) -> Self {
        Self { traces: (0..lanes).map(|_| Trace::new(every)).collect() }
    }
}

impl Observer for LaneTraces {
    #[inline]
    fn wants(&self, step: usize) -> bool {
        self.traces[0].wants(step)
    }
    fn sample(&mut self, controller: ControllerKind, s: &Sample<'_>) {
        self.sample_lane(0, controller, s)
    }
    fn sample_lane(&mut self, lane: usize, controller: ControllerKind, s: &Sample<'_>) {
        // the padding lanes of a partial group are dropped
        if let Some(trace) = self.traces.get_mut(lane) {
            trace.sample(controller, s)
        }
    }
}

/// The observer that stores nothing.
pub struct NoTrace;

impl Observer for NoTrace {
    #[inline]
    fn wants(&self, _step: usize) -> bool {
        false
    }
    fn sample(&mut self, _: ControllerKind, _: &Sample<'_>) {}
}

/// One decimated row of trace.parquet; vectors are chaser-frame components, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRow {
    pub t_s: f64,
    pub controller: ControllerKind,
    pub q_e: [f64; 3],
    pub w_e: [f64; 3],
    pub r_e: [f64; 3],
    pub v_e: [f64; 3],
    pub f_b: [f64; 3],
    pub tau_b: [f64; 3],
    pub chi: Option<f64>,
    pub estimates: Option<[f64; N_ESTIMATES]>,
    /// the approach geometry
    pub geometry: Geometry,
    /// with flight software: the command and what the controller measured
    pub hardware: Option<TraceHardware>,
}

/// The sampled-data columns of a trace row (chaser-frame components, SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceHardware {
    /// [N] the controller's command before the actuators
    pub f_cmd: [f64; 3],
    /// [N m]
    pub tau_cmd: [f64; 3],
    /// the measured `[r_e, v_e, q_e (vector part), w_e, w, v]` the command used (NaN
    /// before the first measurement)
    pub measured: [[f64; 3]; 6],
}

/// Stores every `every`-th step.
pub struct Trace {
    pub every: usize,
    pub rows: Vec<TraceRow>,
}

impl Trace {
    pub fn new(every: usize) -> Self {
        Self { every: every.max(1), rows: Vec::new() }
    }
}

impl Observer for Trace {
    fn wants(&self, step: usize) -> bool {
        step.is_multiple_of(self.every)
    }
    fn sample(&mut self, controller: ControllerKind, s: &Sample<'_>) {
        let v = |x: &Vector3<f64>| [x.x, x.y, x.z];
        self.rows.push(TraceRow {
            t_s: s.t_s,
            controller,
            q_e: v(&s.errors.q_e.imag()),
            w_e: v(&s.errors.w_e),
            r_e: v(&s.errors.r_e),
            v_e: v(&s.errors.v_e),
            f_b: v(&s.wrench.f_b),
            tau_b: v(&s.wrench.tau_b),
            chi: s.diagnostics.map(|d| d.0),
            estimates: s.diagnostics.map(|d| d.1),
            geometry: s.geometry,
            hardware: s.hardware.as_ref().map(|hw| TraceHardware {
                f_cmd: v(&hw.command.f_b),
                tau_cmd: v(&hw.command.tau_b),
                measured: match hw.measured {
                    Some(m) => [v(&m.r_e), v(&m.v_e), v(&m.q_e.imag()), v(&m.w_e), v(&m.w_b), v(&m.v_b)],
                    None => [[f64::NAN; 3]; 6],
                },
            }),
        });
    }
}

/// Fly `scenario` with `spec` and score it. Never panics on a diverging loop: it
/// returns status `diverged` with the time and the reason.
pub fn fly(run: u64, scenario: &Scenario, spec: &ControllerSpec, opts: &SimOptions) -> RunRecord {
    fly_observed(run, scenario, spec, opts, &mut NoTrace)
}

/// [`fly`] with an observer attached (a trace, for `prox-mc sim`).
pub fn fly_observed<O: Observer>(
    run: u64,
    scenario: &Scenario,
    spec: &ControllerSpec,
    opts: &SimOptions,
    obs: &mut O,
) -> RunRecord {
    let p_t = scenario.docking_offset_t_m;
    let kind = spec.kind();
    let hardware = [&scenario.hardware];
    let [(status, metrics), ..] = match *spec {
        ControllerSpec::Aft { gains, initial } => {
            fly_loop(ClosedLoop::new(scenario, Aft::new(gains, initial, p_t)), &hardware, kind, opts, obs)
        }
        ControllerSpec::PdHinf { gains } => {
            fly_loop(ClosedLoop::new(scenario, PdHinf::new(gains)), &hardware, kind, opts, obs)
        }
    };
    RunRecord { run, controller: kind, status, metrics }
}

/// The number of scenarios a campaign's or a search's lane group flies in lockstep by
/// default: four, one [`WideF64x4`]; eight in a build for AVX-512 (`-C
/// target-cpu=x86-64-v4`), one `lanes::Avx512F64x8` (README, "Benchmarks, profile and
/// step size").
pub const LANE_GROUP: usize = if cfg!(all(target_arch = "x86_64", target_feature = "avx512f")) { 8 } else { 4 };

/// The most scenarios one lane group flies: eight. In the shipped x86-64-v3 build, as two
/// four-lane groups interleaved in one instruction stream ([`crate::lanes::WideF64x8`]), which gives the
/// same bits as four but measured slower (README, "Benchmarks, profile and step size"), so
/// it is flown only when `PROX_MC_LANE_WIDTH=8` asks for it, and always in x86-64-v3 code
/// (no AVX-512 copy). In a build for AVX-512, in one 512-bit register
/// (`lanes::Avx512F64x8`), the default there.
pub const MAX_LANE_GROUP: usize = 8;

/// The lane-group width that campaigns, searches and the ensemble traces fly:
/// [`LANE_GROUP`], or the environment variable `PROX_MC_LANE_WIDTH` (1, 4 or 8), read
/// once. Every width gives the same bits; the variable is for benchmarks and for the
/// tests that compare widths.
///
/// # Errors
/// The value given, when `PROX_MC_LANE_WIDTH` is set to anything but 1, 4 or 8 (the
/// binary refuses it at start-up with exit 2).
pub fn lane_width() -> Result<usize, String> {
    static WIDTH: std::sync::OnceLock<Result<usize, String>> = std::sync::OnceLock::new();
    WIDTH
        .get_or_init(|| match std::env::var("PROX_MC_LANE_WIDTH") {
            Err(_) => Ok(LANE_GROUP),
            Ok(v) => match v.trim() {
                "1" => Ok(1),
                "4" => Ok(4),
                "8" => Ok(8),
                _ => Err(v),
            },
        })
        .clone()
}

/// The instruction set the four-lane flight loop runs on. The shipped binary is built for
/// x86-64-v3 (AVX2, FMA; `.cargo/config.toml`); its four-lane loop is compiled a second
/// time with AVX-512 enabled ([`fly_loop_v4`]), which it flies where the CPU has it.
/// Both give the same bits. (In a build for AVX-512 both copies are AVX-512 code, and its
/// default lane groups of eight fly neither.)
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InstructionSet {
    /// the build's own: AVX2 and FMA, 16 vector registers
    X86_64V3,
    /// AVX-512 F, VL, DQ, BW and CD: 32 vector registers
    X86_64V4,
}

impl InstructionSet {
    /// Its name, as `PROX_MC_ISA` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::X86_64V3 => "x86-64-v3",
            Self::X86_64V4 => "x86-64-v4",
        }
    }
}

/// Whether this CPU (and its OS, which must save the AVX-512 registers) has everything
/// [`InstructionSet::X86_64V4`] needs: AVX-512 F, VL, DQ, BW and CD, and the AVX2, FMA
/// and F16C that rustc's `avx512f` implies.
pub fn cpu_has_x86_64_v4() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
            && std::is_x86_feature_detected!("f16c")
            && std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512vl")
            && std::is_x86_feature_detected!("avx512dq")
            && std::is_x86_feature_detected!("avx512bw")
            && std::is_x86_feature_detected!("avx512cd")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The instruction set of the four-lane loop: x86-64-v4 where the CPU has it, else
/// x86-64-v3, or what the environment variable `PROX_MC_ISA` names (`x86-64-v3`,
/// `x86-64-v4` or `auto`), read once. For benchmarks and for the tests that compare the
/// two.
///
/// # Errors
/// The value of `PROX_MC_ISA` and the rule it breaks: a value that names no instruction
/// set, or `x86-64-v4` on a CPU without it (the binary refuses either at start-up with
/// exit 2).
pub fn instruction_set() -> Result<InstructionSet, (String, &'static str)> {
    type Choice = Result<InstructionSet, (String, &'static str)>;
    static ISA: std::sync::OnceLock<Choice> = std::sync::OnceLock::new();
    ISA.get_or_init(|| {
        let detected = if cpu_has_x86_64_v4() { InstructionSet::X86_64V4 } else { InstructionSet::X86_64V3 };
        match std::env::var("PROX_MC_ISA") {
            Err(_) => Ok(detected),
            Ok(v) => match v.trim() {
                "auto" => Ok(detected),
                "x86-64-v3" => Ok(InstructionSet::X86_64V3),
                "x86-64-v4" if detected == InstructionSet::X86_64V4 => Ok(InstructionSet::X86_64V4),
                "x86-64-v4" => Err((v, "this CPU lacks one of AVX-512 F, VL, DQ, BW and CD")),
                _ => Err((v, "must be x86-64-v3, x86-64-v4 or auto")),
            },
        }
    })
    .clone()
}

/// Fly up to [`MAX_LANE_GROUP`] scenarios with the same `spec` in lockstep, one per SIMD lane
/// ([`WideF64x4`] for up to four; for more, [`crate::lanes::WideF64x8`], or in a build for
/// AVX-512 `lanes::Avx512F64x8`), and score each. Every lane
/// performs the operations of [`fly`] on its scenario (the arithmetic and the kernels of
/// `crate::transcendental` on all lanes at once; chi's `exp` shared), so each record is
/// bit for bit the record [`fly`] returns. A lane that diverges is recorded and then held
/// at its initial state (or at rest, where that is not finite: masked) while the others
/// fly on. A group with fewer scenarios than lanes is padded with copies of the first,
/// whose results are dropped.
///
/// # Panics
/// If `runs` is empty or holds more than [`MAX_LANE_GROUP`] scenarios.
pub fn fly_lanes(runs: &[(u64, &Scenario)], spec: &ControllerSpec, opts: &SimOptions) -> Vec<RunRecord> {
    fly_lanes_observed(runs, spec, opts, &mut NoTrace)
}

/// [`fly_lanes`] with an observer, which sees lane `i` (run `runs[i]`) through
/// [`Observer::sample_lane`]: with [`LaneTraces`], each run's trace as [`fly_observed`]
/// records it.
///
/// # Panics
/// As [`fly_lanes`].
pub fn fly_lanes_observed<O: Observer>(
    runs: &[(u64, &Scenario)],
    spec: &ControllerSpec,
    opts: &SimOptions,
    obs: &mut O,
) -> Vec<RunRecord> {
    assert!(!runs.is_empty() && runs.len() <= MAX_LANE_GROUP, "1..={MAX_LANE_GROUP} scenarios per lane group");
    if runs.len() <= <WideF64x4 as SimdValue>::LANES {
        return fly_group::<WideF64x4, O>(runs, spec, opts, obs);
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    return fly_group::<crate::lanes::Avx512F64x8, O>(runs, spec, opts, obs);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
    fly_group::<crate::lanes::WideF64x8, O>(runs, spec, opts, obs)
}

/// [`fly_lanes_observed`] on the lanes of `T`.
fn fly_group<T: Real, O: Observer>(
    runs: &[(u64, &Scenario)],
    spec: &ControllerSpec,
    opts: &SimOptions,
    obs: &mut O,
) -> Vec<RunRecord> {
    let n = <T as SimdValue>::LANES;
    let lanes: [&Scenario; MAX_LANES] = std::array::from_fn(|i| runs.get(i).unwrap_or(&runs[0]).1);
    let (lanes, hardware) = (&lanes[..n], lanes.map(|s| &s.hardware));
    let kind = spec.kind();
    let results = match *spec {
        ControllerSpec::Aft { gains, initial } => {
            let p_t = gather::<T, 3, 1>(|i| lanes[i].docking_offset_t_m);
            fly_loop(ClosedLoop::gather(lanes, Aft::new(gains, initial, p_t)), &hardware[..n], kind, opts, obs)
        }
        ControllerSpec::PdHinf { gains } => {
            fly_loop(ClosedLoop::<_, T>::gather(lanes, PdHinf::new(gains)), &hardware[..n], kind, opts, obs)
        }
    };
    runs.iter()
        .zip(results)
        .map(|(&(run, _), (status, metrics))| RunRecord { run, controller: kind, status, metrics })
        .collect()
}

/// Fly the ideal loop, or the sampled-data loop when the lanes have flight software (all
/// or none of them, with one schedule: `campaign` groups them so), four-lane groups on
/// the instruction set of [`instruction_set`].
fn fly_loop<C: Controller<T>, T: Real, O: Observer>(
    sys: ClosedLoop<C, T>,
    hardware: &[&Hardware],
    kind: ControllerKind,
    opts: &SimOptions,
    obs: &mut O,
) -> [LaneResult; MAX_LANES] {
    // Only the four-lane groups of campaigns and searches, by a constant condition, so
    // that no AVX-512 copy of the other loops is built (build time for nothing flown).
    #[cfg(target_arch = "x86_64")]
    if const { <T as SimdValue>::LANES == <WideF64x4 as SimdValue>::LANES }
        && instruction_set() == Ok(InstructionSet::X86_64V4)
    {
        // SAFETY: `instruction_set` gives x86-64-v4 only where `cpu_has_x86_64_v4` found
        // every feature the function is compiled with (and those they imply).
        return unsafe { fly_loop_v4(sys, hardware, kind, opts, obs) };
    }
    fly_loop_inlined(sys, hardware, kind, opts, obs)
}

/// [`fly_loop`] compiled with AVX-512 (F, VL, DQ, BW, CD) enabled. The loop is inlined
/// into it (everything it calls per step is `#[inline(always)]`), so the four-lane code
/// has the 32 vector registers of EVEX instead of 16, and spills less: the same IEEE
/// operations on the same 256-bit lanes (encoded with EVEX, and masks in mask
/// registers), so the same bits (tests/it/lanes.rs). Per-step code that is not inlined
/// runs as x86-64-v3 code called from here: the same bits, only slower, so anything
/// added to the step must stay `#[inline(always)]` (closures included).
///
/// # Safety
/// The CPU must have those features.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx512cd")]
unsafe fn fly_loop_v4<C: Controller<T>, T: Real, O: Observer>(
    sys: ClosedLoop<C, T>,
    hardware: &[&Hardware],
    kind: ControllerKind,
    opts: &SimOptions,
    obs: &mut O,
) -> [LaneResult; MAX_LANES] {
    fly_loop_inlined(sys, hardware, kind, opts, obs)
}

/// The body of [`fly_loop`], inlined into each of its instruction sets.
#[inline(always)]
fn fly_loop_inlined<C: Controller<T>, T: Real, O: Observer>(
    sys: ClosedLoop<C, T>,
    hardware: &[&Hardware],
    kind: ControllerKind,
    opts: &SimOptions,
    obs: &mut O,
) -> [LaneResult; MAX_LANES] {
    if hardware[0].flight_software.is_some() {
        sampled::integrate_sampled(sys, hardware, kind, opts, obs)
    } else {
        integrate_loop(sys, kind, opts, obs)
    }
}

/// The divergence check of one lane: the state's finiteness and the sanity bounds on the
/// error norms `[|r_e|, |v_e|, |w_e|]`.
fn divergence(x_finite: bool, norms: [f64; 3], opts: &SimOptions) -> Option<String> {
    let b = &opts.divergence;
    if !x_finite {
        return Some("non-finite state".into());
    }
    for ((name, bound, unit), value) in
        [("|r_e|", b.r_e_m, "m"), ("|v_e|", b.v_e_m_s, "m/s"), ("|w_e|", b.w_e_rad_s, "rad/s")].into_iter().zip(norms)
    {
        if value.is_nan() || value > bound {
            return Some(format!("{name} = {value:.4e} {unit} exceeds the sanity bound {bound:e} {unit}"));
        }
    }
    None
}

/// The outcome of one lane.
type LaneResult = (RunStatus, Option<RunMetrics>);

/// The online scoring of every lane of a loop: the divergence check, the error observers,
/// the wrench peaks and the trace observer, step by step. The ideal and the sampled-data
/// loops share it, so a metric means the same in both.
struct Scorer {
    observers: [[ErrorObserver; 4]; MAX_LANES],
    safety: [SafetyObserver; MAX_LANES],
    f_peak: [f64; MAX_LANES],
    tau_peak: [f64; MAX_LANES],
    diverged: [Option<RunStatus>; MAX_LANES],
    lanes: usize,
    all: u32,
    /// bit `i`: lane `i` is still flying
    flying: u32,
    /// the divergence bounds
    opts: SimOptions,
}

/// What the scorer sees of an integration step.
struct Step<'a, T: Real> {
    k: usize,
    /// [s]
    t: f64,
    /// the lanes whose state and derivative are finite
    finite: u32,
    /// what the first RK4 stage saw
    aux: &'a LoopAux<T>,
    chaser: &'a BodyState<T>,
    target: &'a BodyState<T>,
    /// the docking axis, target frame
    axis_t: &'a Vector3<T>,
}

impl Scorer {
    /// For `lanes` lanes, lane `i` scored against `safety[i]`.
    fn new(opts: &SimOptions, lanes: usize, safety: &[Safety; MAX_LANES]) -> Self {
        let h = opts.step_s;
        let window_start = opts.horizon_s - opts.final_window_s - 1e-9 * h;
        let b = &opts.bands;
        let new_observers =
            || [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s].map(|band| ErrorObserver::new(band, window_start));
        let all = all_lanes(lanes);
        Self {
            observers: std::array::from_fn(|_| new_observers()),
            safety: safety.map(|s| SafetyObserver::new(s.keep_out_radius_m, s.corridor_half_angle_deg)),
            f_peak: [0.0; MAX_LANES],
            tau_peak: [0.0; MAX_LANES],
            diverged: Default::default(),
            lanes,
            all,
            flying: all,
            opts: *opts,
        }
    }

    /// Score a step. `trace(i, errors, wrench, geometry)` hands a wanted sample of lane
    /// `i` to the observer.
    #[inline(always)]
    fn step<T: Real, O: Observer>(
        &mut self,
        s: Step<'_, T>,
        obs: &mut O,
        mut trace: impl FnMut(&mut O, usize, &RelativeErrors, &Wrench, Geometry),
    ) {
        let Step { k, t, finite, aux, .. } = s;
        let e = &aux.errors;
        let norms = [e.r_e.norm(), e.v_e.norm(), e.w_e.norm()];
        // bit `i`: lane `i` is not finite or not within a sanity bound (`<=` is false for
        // NaN), found on all lanes at once; `divergence` is asked only there, for the
        // reason (the same conditions, so the same verdicts)
        let b = &self.opts.divergence;
        let suspect = [b.r_e_m, b.v_e_m_s, b.w_e_rad_s]
            .into_iter()
            .zip(&norms)
            .fold(!finite, |m, (bound, v)| m | !(v.simd_le(c(bound)).bitmask() as u32));
        let [d, d_dot, axis] = approach(s.chaser, s.target, &e.n, s.axis_t);
        // on all lanes at once: |d|, d . axis and d . d_dot
        let (dist, along, rate) = (d.norm(), d.dot(&axis), d.dot(&d_dot));
        // max_i |e_i| and |e|^2 of the four errors, on all lanes at once
        let parts = [e.q_e.imag(), e.w_e, e.r_e, e.v_e].map(|v| (v.amax(), v.norm_squared()));
        for i in 0..self.lanes {
            if self.flying >> i & 1 == 0 {
                continue;
            }
            if suspect >> i & 1 == 1
                && let Some(reason) = divergence(finite >> i & 1 == 1, norms.map(|v| v.lane(i)), &self.opts)
            {
                self.diverged[i] = Some(RunStatus::Diverged { at_s: t, reason });
                self.flying &= !(1 << i);
                continue;
            }
            for (o, (m, sq)) in self.observers[i].iter_mut().zip(&parts) {
                o.sample_parts(t, m.lane(i), sq.lane(i));
            }
            self.f_peak[i] = self.f_peak[i].max(aux.f_norm_n.lane(i));
            self.tau_peak[i] = self.tau_peak[i].max(aux.tau_norm_nm.lane(i));
            let d_i = lane_vector(&d, i);
            self.safety[i].sample_parts(t, &d_i, dist.lane(i), along.lane(i), rate.lane(i));
            if obs.wants(k) {
                let wrench = Wrench { f_b: lane_vector(&aux.wrench.f_b, i), tau_b: lane_vector(&aux.wrench.tau_b, i) };
                let geometry = Geometry::of(&d_i, &lane_vector(&d_dot, i), &lane_vector(&axis, i));
                trace(obs, i, &lane_errors(e, i), &wrench, geometry);
            }
        }
    }

    /// The result of every lane, with the effort integrals `[int |f|, int |tau|,
    /// int |f|/m]` of the final state and the saturated fractions of lane `i`, if any.
    fn finish<T: Real>(
        mut self,
        effort: &Vector3<T>,
        saturation: impl Fn(usize) -> Option<[f64; 2]>,
    ) -> [LaneResult; MAX_LANES] {
        std::array::from_fn(|i| match self.diverged[i].take() {
            Some(status) => (status, None),
            None if i >= self.lanes => (RunStatus::Ok, None),
            None => {
                let metrics = RunMetrics {
                    errors: self.observers[i].clone().map(|o| o.finish()),
                    effort: EffortSummary {
                        force_impulse_ns: effort.x.lane(i),
                        torque_impulse_nms: effort.y.lane(i),
                        force_peak_n: self.f_peak[i],
                        torque_peak_nm: self.tau_peak[i],
                        delta_v_m_s: effort.z.lane(i),
                    },
                    safety: self.safety[i].finish(),
                    saturation: saturation(i),
                };
                (RunStatus::Ok, Some(metrics))
            }
        })
    }
}

/// What a diverged lane is held at: its initial state, or a state at rest where even
/// that is not finite.
fn hold_state<A: OdeState, T: Real>(x0: &LoopState<A, T>, adaptive0: A) -> LoopState<A, T> {
    let rest = LoopState {
        chaser: BodyState::rest(),
        target: BodyState::rest(),
        adaptive: adaptive0,
        effort: Vector3::zeros(),
    };
    x0.blend(x0.finite_lanes(), &rest)
}

/// Fly the loop over the horizon and score every lane; entries past `<T as SimdValue>::LANES` are
/// unused. The observer sees every lane that is still flying.
#[inline(always)]
fn integrate_loop<C: Controller<T>, T: Real, O: Observer>(
    sys: ClosedLoop<C, T>,
    kind: ControllerKind,
    opts: &SimOptions,
    obs: &mut O,
) -> [LaneResult; MAX_LANES] {
    let h = opts.step_s;
    let n = opts.steps();
    let mut scorer = Scorer::new(opts, <T as SimdValue>::LANES, &sys.params.safety);
    let x0 = sys.initial_state();
    let hold = hold_state(&x0, sys.controller.initial());
    let mut x = x0;
    for k in 0..=n {
        let t = k as f64 * h;
        let (k1, aux) = sys.deriv(t, &x);
        let finite = x.finite_lanes() & k1.finite_lanes();
        let step = Step { k, t, finite, aux: &aux, chaser: &x.chaser, target: &x.target, axis_t: &sys.params.axis_t };
        scorer.step(step, obs, |obs, i, errors, wrench, geometry| {
            let diagnostics = sys.controller.diagnostics(t, &x.adaptive, i);
            obs.sample_lane(
                i,
                kind,
                &Sample { t_s: t, step: k, errors, wrench, geometry, diagnostics, hardware: None },
            );
        });
        if scorer.flying == 0 || k == n {
            break;
        }
        x = rk4_step(&sys, t, &x, &k1, h);
        if scorer.flying != scorer.all {
            // A diverged lane is held at its initial state (at rest where that is not
            // finite) instead of running on to inf and NaN. Lanes never mix, so this is
            // hygiene, not correctness: its derivative may still be non-finite, and it
            // is no longer looked at.
            x = x.blend(scorer.flying, &hold);
        }
    }
    scorer.finish(&x.effort, |_| None)
}

#[cfg(test)]
mod memo_tests {
    use super::*;

    /// The memo returns what recomputing returns, bit for bit, whatever the order of the
    /// times asked (RK4's t, t + h/2, t + h/2, t + h, then new times and old ones), and
    /// computes only what it does not hold.
    #[test]
    fn the_harmonic_memo_returns_the_recomputed_values_and_skips_repeats() {
        let f = |t: f64| (Vector3::new(t.sin(), t.cos(), t), Vector3::new(-t, t * t, t.exp()));
        let memo = HarmonicMemo::default();
        let calls = Cell::new(0);
        let ask = |t: f64| {
            memo.get(t, || {
                calls.set(calls.get() + 1);
                f(t)
            })
        };
        let times = [0.0, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 2.0, 0.25, 2.0, 0.25, 1.5];
        for t in times {
            let (a, b) = ask(t);
            let (x, y) = f(t);
            assert!(a.iter().chain(b.iter()).zip(x.iter().chain(y.iter())).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
        // computed: 0, 0.5, 1.0, 1.5, 2.0, 0.25 and 1.5 again (evicted by 0.25)
        assert_eq!(calls.get(), 7);
    }
}
