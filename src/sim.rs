//! Fly one scenario with one controller: the closed loop of truth model, perfect
//! measurement (Assumption 2) and controller, integrated by RK4, scored online.

use crate::control::{Aft, Controller, ControllerKind, ControllerSpec, Measurement, N_ESTIMATES, PdHinf, Wrench};
use crate::dynamics::body::{body_derivative, renormalise};
use crate::dynamics::{BodyState, RelativeErrors, relative_errors};
use crate::integrate::{Ode, OdeState, rk4_step};
use crate::metrics::{EffortSummary, ErrorObserver, ErrorSummary};
use crate::scenario::{Scenario, SimOptions};
use nalgebra::Vector3;
use std::cell::Cell;

/// The four errors, in the order used everywhere (columns, tables, arrays).
pub const ERROR_NAMES: [&str; 4] = ["q_e", "w_e", "r_e", "v_e"];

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
pub const N_METRICS: usize = 4 * 3 + 5;

/// The metric columns of runs.parquet, in the order of [`RunMetrics::values`]: for each
/// error `<e>_settle_s` [s] (null when the error never settles), `<e>_steady_peak` and
/// `<e>_steady_rms` (in the error's unit), then the effort metrics.
pub static METRIC_NAMES: std::sync::LazyLock<[String; N_METRICS]> = std::sync::LazyLock::new(|| {
    let mut names: Vec<String> = ERROR_NAMES
        .iter()
        .flat_map(|e| ["settle_s", "steady_peak", "steady_rms"].map(|s| format!("{e}_{s}")))
        .collect();
    names.extend(
        ["force_impulse_ns", "torque_impulse_nms", "force_peak_n", "torque_peak_nm", "delta_v_m_s"].map(String::from),
    );
    names.try_into().expect("N_METRICS matches the names")
});

/// Whether a metric is a settling time, null when the error never settles.
pub fn is_settle_metric(name: &str) -> bool {
    name.ends_with("_settle_s")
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
        out
    }
}

/// The scored metrics of a run that completed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunMetrics {
    /// in the order of [`ERROR_NAMES`]
    pub errors: [ErrorSummary; 4],
    pub effort: EffortSummary,
}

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
pub struct LoopState<A> {
    pub chaser: BodyState,
    pub target: BodyState,
    pub adaptive: A,
    pub effort: Vector3<f64>,
}

impl<A: OdeState> OdeState for LoopState<A> {
    #[inline]
    fn add_scaled(&self, d: &Self, h: f64) -> Self {
        Self {
            chaser: self.chaser.add_scaled(&d.chaser, h),
            target: self.target.add_scaled(&d.target, h),
            adaptive: self.adaptive.add_scaled(&d.adaptive, h),
            effort: self.effort + d.effort * h,
        }
    }

    #[inline]
    fn is_finite(&self) -> bool {
        self.chaser.is_finite()
            && self.target.is_finite()
            && self.adaptive.is_finite()
            && (self.effort * 0.0).sum() == 0.0
    }
}

/// What the loop evaluates at a point besides the derivative.
#[derive(Debug, Clone, Copy)]
pub struct LoopAux {
    pub errors: RelativeErrors,
    pub wrench: Wrench,
    /// [N] `|f|`
    pub f_norm_n: f64,
    /// [N m] `|tau|`
    pub tau_norm_nm: f64,
}

/// Truth model plus controller as one ODE.
pub struct ClosedLoop<'a, C> {
    pub scenario: &'a Scenario,
    pub controller: C,
    harmonics: HarmonicMemo,
}

/// The disturbance harmonics (the time-only part, one `sin_cos` each) at the last two
/// times asked. An RK4 step asks for t, t + h/2 twice and t + h, and the next step starts
/// at t + h, so two of every four evaluations are repeats. The values are the same bits
/// as recomputing them.
#[derive(Default)]
struct HarmonicMemo {
    slots: Cell<[Option<(f64, Harmonics)>; 2]>,
    oldest: Cell<usize>,
}

/// [N], [N m] The disturbance force and torque harmonics at one time.
type Harmonics = (Vector3<f64>, Vector3<f64>);

impl HarmonicMemo {
    #[inline]
    fn get(&self, t_s: f64, compute: impl FnOnce() -> Harmonics) -> Harmonics {
        let mut slots = self.slots.get();
        if let Some((_, h)) = slots.iter().flatten().find(|(t, _)| t.to_bits() == t_s.to_bits()) {
            return *h;
        }
        let h = compute();
        let k = self.oldest.get();
        slots[k] = Some((t_s, h));
        self.slots.set(slots);
        self.oldest.set(1 - k);
        h
    }
}

impl<'a, C: Controller> ClosedLoop<'a, C> {
    pub fn new(scenario: &'a Scenario, controller: C) -> Self {
        Self { scenario, controller, harmonics: HarmonicMemo::default() }
    }
}

impl<C: Controller> ClosedLoop<'_, C> {
    /// The measurement of Assumption 2 taken from the truth state.
    #[inline]
    pub fn measure(t_s: f64, chaser: &BodyState, e: &RelativeErrors) -> Measurement {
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

    pub fn initial_state(&self) -> LoopState<C::Adaptive> {
        LoopState {
            chaser: self.scenario.chaser0,
            target: self.scenario.target0,
            adaptive: self.controller.initial(),
            effort: Vector3::zeros(),
        }
    }
}

impl<C: Controller> Ode for ClosedLoop<'_, C> {
    type State = LoopState<C::Adaptive>;
    type Aux = LoopAux;

    #[inline]
    fn deriv(&self, t: f64, x: &Self::State) -> (Self::State, LoopAux) {
        let sc = self.scenario;
        let errors = relative_errors(&x.chaser, &x.target, &sc.docking_offset_t_m);
        let meas = Self::measure(t, &x.chaser, &errors);
        let (wrench, a_dot) = self.controller.command(&meas, &x.adaptive);
        let harmonics = self.harmonics.get(t, || sc.disturbance.harmonics(t));
        let (d_f, d_tau) = sc.disturbance.scaled(harmonics, &x.chaser.v_b, &x.chaser.w_b);
        let f_norm = wrench.f_b.norm();
        let tau_norm = wrench.tau_b.norm();
        let dx = LoopState {
            chaser: body_derivative(&sc.chaser, &x.chaser, &(wrench.f_b + d_f), &(wrench.tau_b + d_tau)),
            target: body_derivative(&sc.target, &x.target, &Vector3::zeros(), &Vector3::zeros()),
            adaptive: a_dot,
            effort: Vector3::new(f_norm, tau_norm, f_norm / sc.chaser.mass_kg),
        };
        (dx, LoopAux { errors, wrench, f_norm_n: f_norm, tau_norm_nm: tau_norm })
    }

    #[inline]
    fn project(&self, x: &mut Self::State) {
        renormalise(&mut x.chaser);
        renormalise(&mut x.target);
    }
}

/// One sample handed to an observer, at an integration step.
pub struct Sample<'a> {
    pub t_s: f64,
    pub step: usize,
    pub errors: &'a RelativeErrors,
    pub wrench: &'a Wrench,
    /// `chi(t)` and the adaptive estimates, when the controller has them
    pub diagnostics: Option<(f64, [f64; N_ESTIMATES])>,
}

/// Sees the run as it is flown. `wants` is asked first, so that a sparse observer costs
/// nothing on the steps it skips.
pub trait Observer {
    fn wants(&self, step: usize) -> bool;
    fn sample(&mut self, controller: ControllerKind, s: &Sample<'_>);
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
    let (status, metrics) = match *spec {
        ControllerSpec::Aft { gains, initial } => {
            integrate_loop(ClosedLoop::new(scenario, Aft::new(gains, initial, p_t)), kind, opts, obs)
        }
        ControllerSpec::PdHinf { gains } => {
            integrate_loop(ClosedLoop::new(scenario, PdHinf::new(gains)), kind, opts, obs)
        }
    };
    RunRecord { run, controller: spec.kind(), status, metrics }
}

fn divergence(x_finite: bool, e: &RelativeErrors, opts: &SimOptions) -> Option<String> {
    let b = &opts.divergence;
    if !x_finite {
        return Some("non-finite state".into());
    }
    for (name, value, bound, unit) in [
        ("|r_e|", e.r_e.norm(), b.r_e_m, "m"),
        ("|v_e|", e.v_e.norm(), b.v_e_m_s, "m/s"),
        ("|w_e|", e.w_e.norm(), b.w_e_rad_s, "rad/s"),
    ] {
        if value.is_nan() || value > bound {
            return Some(format!("{name} = {value:.4e} {unit} exceeds the sanity bound {bound:e} {unit}"));
        }
    }
    None
}

fn integrate_loop<C: Controller, O: Observer>(
    sys: ClosedLoop<'_, C>,
    kind: ControllerKind,
    opts: &SimOptions,
    obs: &mut O,
) -> (RunStatus, Option<RunMetrics>) {
    let h = opts.step_s;
    let n = opts.steps();
    let window_start = opts.horizon_s - opts.final_window_s - 1e-9 * h;
    let b = &opts.bands;
    let mut observers = [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s].map(|band| ErrorObserver::new(band, window_start));
    let (mut f_peak, mut tau_peak) = (0.0f64, 0.0f64);
    let mut x = sys.initial_state();
    for k in 0..=n {
        let t = k as f64 * h;
        let (k1, aux) = sys.deriv(t, &x);
        if let Some(reason) = divergence(x.is_finite() && k1.is_finite(), &aux.errors, opts) {
            return (RunStatus::Diverged { at_s: t, reason }, None);
        }
        let e = &aux.errors;
        for (o, v) in observers.iter_mut().zip([e.q_e.imag(), e.w_e, e.r_e, e.v_e]) {
            o.sample(t, &v);
        }
        f_peak = f_peak.max(aux.f_norm_n);
        tau_peak = tau_peak.max(aux.tau_norm_nm);
        if obs.wants(k) {
            let diagnostics = sys.controller.diagnostics(t, &x.adaptive);
            obs.sample(kind, &Sample { t_s: t, step: k, errors: e, wrench: &aux.wrench, diagnostics });
        }
        if k == n {
            break;
        }
        x = rk4_step(&sys, t, &x, &k1, h);
    }
    let metrics = RunMetrics {
        errors: observers.map(|o| o.finish()),
        effort: EffortSummary {
            force_impulse_ns: x.effort.x,
            torque_impulse_nms: x.effort.y,
            force_peak_n: f_peak,
            torque_peak_nm: tau_peak,
            delta_v_m_s: x.effort.z,
        },
    };
    (RunStatus::Ok, Some(metrics))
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
