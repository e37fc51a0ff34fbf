//! The campaign file as written: serde structs that mirror the YAML one to one.
//!
//! Every struct denies unknown keys, so a typo is an error with its line and column. The
//! same structs serialise the resolved campaign (defaults filled in) for `prox-mc check`
//! and manifest.json, and derive the JSON Schema of `prox-mc schema` (schemars), so the
//! three can never disagree.
//!
//! A value that may be either plain or dispersed (a scalar or a distribution, a vector or
//! a vector distribution, ...) is an untagged enum for serialising and for the schema,
//! with a hand-written `Deserialize` that picks the form from the YAML node's kind (number,
//! sequence or mapping). serde's derived untagged deserialiser would buffer the node and
//! lose both the line/column and the reason a branch failed.

use crate::control::{AftGains, PdHinfGains};
use crate::scenario::DivergenceBounds;
use schemars::JsonSchema;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::marker::PhantomData;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
/// A prox-mc campaign: the scenario (fixed values or distributions), the controllers, how
/// to fly and score each run, how many runs, and the CI gates.
pub struct RawCampaign {
    /// name of the campaign; the default output directory is `results/<name>/`
    pub name: String,
    /// one line on what the campaign is for (report.html and the manifest)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// number of sampled scenarios, each flown by every listed controller; or
    /// `{max: N, until: decided}` to stop at the first 256-run chunk boundary where every
    /// gate is decided
    #[serde(default = "default_runs")]
    pub runs: RawRuns,
    /// campaign seed: with the run index and parameter path it keys every random stream
    #[serde(default)]
    pub seed: u64,
    /// the chaser: mass, inertia and initial state (own body frame)
    pub chaser: RawChaser,
    /// the tumbling target: mass, inertia, initial state and the docking offset p_t
    pub target: RawTarget,
    /// the external disturbance on the chaser (paper Case 1 or 2)
    pub disturbance: RawDisturbance,
    /// the controllers flown on every scenario: aft and/or pd_hinf
    pub controllers: RawControllers,
    /// horizon, RK4 step, final window, trace spacing and divergence bounds
    pub sim: RawSim,
    /// the settling bands of the four errors, in their units
    pub bands: RawBands,
    /// sampled-data flight software; without it the loop is the paper's continuous one
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flight_software: Option<RawFlightSoftware>,
    /// actuator limits, lag, scale and misalignment (needs flight_software)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuators: Option<RawActuators>,
    /// navigation noise and biases on what the chaser measures (needs flight_software)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub navigation: Option<RawNavigation>,
    /// the keep-out sphere and approach corridor every run is scored against (without it:
    /// a radius of 0.9 |p_t| and a half-angle of 10 degrees)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<RawSafety>,
    /// the parameter of fig_success_vs_parameter: a `p_*` column of runs.parquet or a
    /// derived parameter (target_rate_norm_rad_s, chaser_rate_norm_rad_s, separation0_m,
    /// attitude_offset0_deg); default: the one with the strongest rank correlation
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_parameter: Option<String>,
    /// CI gates, evaluated on summary.parquet after the campaign
    #[serde(default)]
    pub thresholds: Vec<RawThreshold>,
}

fn default_runs() -> RawRuns {
    RawRuns::Fixed(1)
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawChaser {
    /// [kg] true chaser mass (hidden from the AFT controller)
    pub mass_kg: RawScalar,
    /// [kg m^2] true chaser inertia about the mass centre, chaser frame
    pub inertia_kgm2: RawInertia,
    /// [m] initial inertial position of the mass centre, chaser-frame components
    pub position_m: RawVec3,
    /// [m/s] initial inertial velocity, chaser-frame components
    pub velocity_m_s: RawVec3,
    /// initial attitude, scalar-last [q1, q2, q3, s], chaser to inertial
    pub attitude_q: RawAttitude,
    /// [rad/s] initial body rate, chaser frame
    pub rate_rad_s: RawVec3,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawTarget {
    /// [kg] target mass
    pub mass_kg: RawScalar,
    /// [kg m^2] target inertia, target frame (hidden from both controllers)
    pub inertia_kgm2: RawInertia,
    /// [m] initial position, target-frame components
    pub position_m: RawVec3,
    /// [m/s] initial velocity, target-frame components
    pub velocity_m_s: RawVec3,
    /// initial attitude, scalar-last
    pub attitude_q: RawAttitude,
    /// [rad/s] initial body rate (the tumble), target frame
    pub rate_rad_s: RawVec3,
    /// [m] docking point relative to the target mass centre, target frame (known to the chaser)
    pub docking_offset_m: RawVec3,
}

/// Which of the paper's two disturbance cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawDisturbanceModel {
    /// Case 1: scaled by 1 + |v|^2 (force) and 1 + |w|^2 (torque)
    StateDependent,
    /// Case 2: bounded harmonics
    Bounded,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawDisturbance {
    /// state_dependent (Case 1) or bounded (Case 2)
    pub model: RawDisturbanceModel,
    /// the force harmonic on the chaser, chaser frame
    pub force: RawForceHarmonic,
    /// the torque harmonic on the chaser, chaser frame
    pub torque: RawTorqueHarmonic,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawForceHarmonic {
    /// [N] amplitude per chaser axis
    pub amplitude_n: RawVec3,
    /// [rad/s] angular frequency
    pub frequency_rad_s: RawScalar,
    /// [rad] phase
    #[serde(default = "zero")]
    pub phase_rad: RawScalar,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawTorqueHarmonic {
    /// [N m] amplitude per chaser axis
    pub amplitude_nm: RawVec3,
    /// [rad/s] angular frequency
    pub frequency_rad_s: RawScalar,
    /// [rad] phase
    #[serde(default = "zero")]
    pub phase_rad: RawScalar,
}

fn zero() -> RawScalar {
    RawScalar::Fixed(0.0)
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawControllers {
    /// adaptive finite-time controller, eqs. (23)-(30)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aft: Option<RawAft>,
    /// PD-type H-infinity baseline
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pd_hinf: Option<RawPdHinf>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawAft {
    /// the AFT gains; a gain left out takes the paper's value
    #[serde(default)]
    pub gains: RawAftGains,
    /// the adaptive estimates at t = 0 (default: all zero, as in the paper)
    #[serde(default)]
    pub initial_estimates: RawAftInitial,
}

/// AFT gains; a gain left out takes the paper's value.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RawAftGains {
    /// attitude stiffness, eq. (23); > 0
    pub k1: f64,
    /// finite-time rate gain on chi sig^alpha(w_e), eq. (23); > 0
    pub k2: f64,
    /// finite-time velocity gain on sig^alpha(v_e), eq. (24); > 0
    pub k3: f64,
    /// linear velocity gain, eq. (24); > 0
    pub k4: f64,
    /// position stiffness, eq. (24); > 0
    pub rho1: f64,
    /// finite-time exponent of sig^alpha, 0 < alpha < 1
    pub alpha: f64,
    /// chi = 1 + sigma1 - exp(-sigma2 t), 0 < sigma1 < 1
    pub sigma1: f64,
    /// [1/s] rate of chi; > 0
    pub sigma2: f64,
    /// theta_hat adaptation gain, eq. (25); b1 b2 >= 1 (Theorem 1)
    pub b1: f64,
    /// theta_hat leakage, eq. (25); > 0
    pub b2: f64,
    /// m_hat adaptation gain, eq. (26); delta1 delta2 >= 1 (Theorem 1)
    pub delta1: f64,
    /// m_hat leakage, eq. (26); > 0 (delta1 delta2 also bounds the RK4 step)
    pub delta2: f64,
    /// vartheta_hat adaptation gain, eq. (27); beta1 beta3 >= 1 (Theorem 1)
    pub beta1: f64,
    /// slope of tanh(beta2 w_e), eqs. (23) and (27); > 0
    pub beta2: f64,
    /// vartheta_hat leakage, eq. (27); > 0
    pub beta3: f64,
    /// eta_hat adaptation gain, eq. (28); beta4 beta6 >= 1 (Theorem 1)
    pub beta4: f64,
    /// slope of tanh(beta5 v_e), eqs. (24) and (28); > 0
    pub beta5: f64,
    /// eta_hat leakage, eq. (28); > 0
    pub beta6: f64,
    /// c1_hat leakage, eq. (29); >= 1 (Theorem 1; also bounds the RK4 step)
    pub eps1: f64,
    /// c1_hat gain, eq. (29); > 0
    pub eps2: f64,
    /// eps3 = eps4 / (1 + psi1), eq. (29); > 0
    pub eps4: f64,
    /// c2_hat leakage, eq. (30); >= 1 (Theorem 1; also bounds the RK4 step)
    pub eps5: f64,
    /// c2_hat gain, eq. (30); > 0
    pub eps6: f64,
    /// eps7 = eps8 / (1 + psi2), eq. (30); > 0
    pub eps8: f64,
}

/// Field-for-field copies between the raw and the typed gains, both directions.
macro_rules! mirror {
    ($raw:ty, $typed:ty, $($f:ident),+) => {
        impl From<&$raw> for $typed {
            fn from(r: &$raw) -> Self {
                Self { $($f: r.$f),+ }
            }
        }
        impl Default for $raw {
            fn default() -> Self {
                let g = <$typed>::default();
                Self { $($f: g.$f),+ }
            }
        }
    };
}

mirror!(
    RawAftGains,
    AftGains,
    k1,
    k2,
    k3,
    k4,
    rho1,
    alpha,
    sigma1,
    sigma2,
    b1,
    b2,
    delta1,
    delta2,
    beta1,
    beta2,
    beta3,
    beta4,
    beta5,
    beta6,
    eps1,
    eps2,
    eps4,
    eps5,
    eps6,
    eps8
);
mirror!(RawPdHinfGains, PdHinfGains, a2, b3, kp1, kd1, kp2, kp3, kd2);

/// Initial AFT estimates; the paper starts every estimate at zero.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RawAftInitial {
    /// [kg m^2] [J11, J22, J33, J23, J13, J12] estimate
    pub theta_hat_kgm2: [f64; 6],
    /// [kg] mass estimate
    pub m_hat_kg: f64,
    /// [kg m^2] estimate of `|J| |J_t^-1| |J_t|` (it multiplies a rate squared to give a
    /// torque, eq. 23)
    pub vartheta_hat: f64,
    /// [kg] estimate of `m |J_t^-1| |J_t| = m cond(J_t)` (it multiplies `|p_t|` and a rate
    /// squared to give a force; the corrected eq. 22)
    pub eta_hat: f64,
    /// [N m] torque disturbance bound estimate
    pub c1_hat: f64,
    /// [N] force disturbance bound estimate
    pub c2_hat: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawPdHinf {
    /// the PD-H-infinity gains; a gain left out takes the paper's value
    #[serde(default)]
    pub gains: RawPdHinfGains,
}

/// PD-H-infinity gains; a gain left out takes the paper's value.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RawPdHinfGains {
    /// f = -(1/a2)(kp1 r_e + kd1 v_e); > 0
    pub a2: f64,
    /// tau = -(1/b3)(K_qe q_e + kd2 w_e); > 0
    pub b3: f64,
    /// [N/m]
    pub kp1: f64,
    /// [N s/m]
    pub kd1: f64,
    /// [N m] K_qe = (s_e I - q_e^x) kp2 + kp3 (1 - s_e) I; > 0
    pub kp2: f64,
    /// [N m] see kp2; > 0
    pub kp3: f64,
    /// [N m s/rad]
    pub kd2: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSim {
    /// [s] simulated duration
    pub horizon_s: f64,
    /// [s] fixed RK4 step. Default: 0.0005 s, the cheapest step of the README's step
    /// study whose every metric stays within 0.1% of a 0.25 ms reference on paper case 1
    /// and robustness.yaml. The paper's own setting is 0.001 s.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "some_number")]
    #[schemars(with = "f64", extend("default" = 0.0005))]
    pub step_s: Option<f64>,
    /// [s] final window of the steady-state peak and rms
    pub final_window_s: f64,
    /// [s] spacing of trace.parquet rows (`prox-mc sim`); a whole multiple of `step_s`.
    /// Default: the multiple of `step_s` nearest to 0.01 s (at least one step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_step_s: Option<f64>,
    /// most trace.parquet rows per controller (`prox-mc sim`, `replay`): a guard against a
    /// trace step that would fill the disk and the memory
    #[serde(default = "default_max_trace_rows")]
    pub max_trace_rows: u64,
    /// sanity bounds on |r_e|, |v_e| and |w_e|: past one, a run is diverged
    #[serde(default)]
    pub divergence: RawDivergence,
    /// ensemble traces of `prox-mc run`: the time histories of chosen runs
    /// (traces.parquet) and the error bands over time (fig_ensemble_*); without it, none
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traces: Option<RawTraces>,
}

/// Which runs of a campaign keep their time histories.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawKeep {
    /// the runs in which a controller did not settle an error, diverged or was not flown
    Failed,
    /// the first max_runs runs
    All,
    /// max_runs runs evenly spaced over the campaign
    Sample,
}

/// `sim.traces`: which runs keep a decimated trace, how many, how finely.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawTraces {
    /// failed, all or sample
    pub keep: RawKeep,
    /// most runs kept (1 to 1000); also the size of the evenly spaced sample the
    /// figures' quantile band is computed from
    #[serde(default = "default_traced_runs")]
    pub max_runs: u64,
    /// [s] spacing of the kept rows; a whole multiple of `sim.step_s`. Default 0.1 s
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_s: Option<f64>,
}

fn default_traced_runs() -> u64 {
    50
}

/// An optional number that, when the key is there, must be a number: `step_s: null` is
/// refused (with its line and column) rather than read as "not set".
fn some_number<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    f64::deserialize(d).map(Some)
}

fn default_max_trace_rows() -> u64 {
    1_000_000
}

/// Sanity bounds past which a run is `diverged`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RawDivergence {
    /// [m]
    pub r_e_m: f64,
    /// [m/s]
    pub v_e_m_s: f64,
    /// [rad/s]
    pub w_e_rad_s: f64,
}

impl Default for RawDivergence {
    fn default() -> Self {
        let d = DivergenceBounds::default();
        Self { r_e_m: d.r_e_m, v_e_m_s: d.v_e_m_s, w_e_rad_s: d.w_e_rad_s }
    }
}

/// Settling bands, on max_i |e_i|.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBands {
    /// [-] settling band of max_i |q_e,i|, the attitude error's vector part; > 0
    pub q_e: f64,
    /// [rad/s]
    pub w_e_rad_s: f64,
    /// [m]
    pub r_e_m: f64,
    /// [m/s]
    pub v_e_m_s: f64,
}

/// Controller names as written in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawControllerName {
    Aft,
    PdHinf,
}

/// A CI gate: `stat` of `metric` for `controller` must be at most `max` or at least `min`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawThreshold {
    /// the controller whose statistic is gated: aft or pd_hinf
    pub controller: RawControllerName,
    /// a runs.parquet metric column, e.g. `q_e_settle_s`, `r_e_steady_peak`, `force_peak_n`
    pub metric: String,
    /// a summary.parquet statistic: count, ok_count, settled_fraction, settled_lo95,
    /// settled_hi95, mean, std, min, p05, p50, p90, p95, p99, max, clear_fraction,
    /// clear_lo95, clear_hi95, a quantile's 95% interval bound (p05_lo95 ... p99_hi95), or
    /// settled_cp_lo95, settled_cp_hi95
    pub stat: String,
    /// the statistic must be at most this (give max or min)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// the statistic must be at least this (give max or min)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// confidence level in (0, 1), e.g. 0.95: the gate passes only when the one-sided
    /// bound of the statistic is within the limit, fails when the bound on the other side
    /// is beyond it, and is otherwise undecided (quantiles, settled_fraction,
    /// clear_fraction, max with max:, min with min:)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
    /// for max (or min) with confidence: the fraction of runs the limit must cover, in
    /// (0, 1); default: the confidence (95/95)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<f64>,
    /// what an undecided gate does: fail (default) or pass
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub undecided: Option<RawUndecided>,
}

/// What an undecided confidence gate does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawUndecided {
    /// the gate fails (the default: no evidence is not a pass)
    Fail,
    /// the gate passes, shown as UNDECIDED
    Pass,
}

/// `runs`: a number of runs, or `{max: N, until: decided}`.
// Deserialised by hand, not untagged, so that a wrong value gets its line and column and
// what was expected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum RawRuns {
    /// fly exactly this many runs
    Fixed(u64),
    /// fly chunk after chunk of 256 runs until every gate is decided, or max runs
    Until(RawRunsUntil),
}

/// `runs: {max: N, until: decided}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawRunsUntil {
    /// the most runs flown (at least one chunk of 256)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<u64>,
    /// `decided`: stop at the first chunk boundary where every gate (each with a
    /// confidence) is decided
    pub until: RawUntil,
}

/// When an open-ended campaign stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawUntil {
    /// every gate is decided
    Decided,
}

impl<'de> Deserialize<'de> for RawRuns {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Runs;
        impl<'de> serde::de::Visitor<'de> for Runs {
            type Value = RawRuns;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a whole number of runs, or {max: N, until: decided}")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<RawRuns, E> {
                Ok(RawRuns::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<RawRuns, E> {
                u64::try_from(v)
                    .map(RawRuns::Fixed)
                    .map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<RawRuns, A::Error> {
                RawRunsUntil::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(RawRuns::Until)
            }
        }
        d.deserialize_any(Runs)
    }
}

impl RawRuns {
    /// The runs flown at most (a missing `max` as 0, which validation refuses).
    pub fn max(&self) -> u64 {
        match *self {
            Self::Fixed(n) => n,
            Self::Until(u) => u.max.unwrap_or(0),
        }
    }

    /// Whether the campaign stops when its gates are decided.
    pub fn until_decided(&self) -> bool {
        matches!(self, Self::Until(_))
    }
}

// ---------------------------------------------------------------------------------------
// Values that may be dispersed.

/// A number, or a distribution to draw it from.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum RawScalar {
    Fixed(f64),
    Dist(RawDist),
}

/// The scalar distributions.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RawDist {
    /// a normal distribution (unbounded: refused where a sign must hold)
    Normal {
        /// mean of the normal
        mean: f64,
        /// standard deviation (>= 0)
        #[schemars(range(min = 0))]
        std: f64,
    },
    /// uniform on [min, max]
    Uniform {
        /// lower end (inclusive)
        min: f64,
        /// upper end, > min
        max: f64,
    },
    /// sampled exactly by inverse CDF, never by clipping
    TruncatedNormal {
        /// mean of the untruncated normal
        mean: f64,
        /// standard deviation of the untruncated normal (> 0)
        #[schemars(extend("exclusiveMinimum" = 0))]
        std: f64,
        /// lower truncation point
        min: f64,
        /// upper truncation point, > min
        max: f64,
    },
    /// `median * exp(sigma z)`
    LogNormal {
        /// the median (> 0)
        #[schemars(extend("exclusiveMinimum" = 0))]
        median: f64,
        /// the standard deviation of the log (>= 0)
        #[schemars(range(min = 0))]
        sigma: f64,
    },
    /// one of the values, each equally likely; the first is the nominal
    Choice(Vec<f64>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeanStd {
    mean: f64,
    std: f64,
}
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MinMax {
    min: f64,
    max: f64,
}
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Truncated {
    mean: f64,
    std: f64,
    min: f64,
    max: f64,
}
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MedianSigma {
    median: f64,
    sigma: f64,
}

/// The mapping form of a scalar: exactly one distribution key.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DistMap {
    normal: Option<MeanStd>,
    uniform: Option<MinMax>,
    truncated_normal: Option<Truncated>,
    log_normal: Option<MedianSigma>,
    choice: Option<Vec<f64>>,
}

/// "Exactly one of these keys", or the error naming what was found.
fn exactly_one<T>(found: Vec<(&str, Option<T>)>, what: &str) -> Result<T, String> {
    let names: Vec<&str> = found.iter().filter(|(_, v)| v.is_some()).map(|(k, _)| *k).collect();
    let all: Vec<&str> = found.iter().map(|(k, _)| *k).collect();
    match names.len() {
        1 => Ok(found.into_iter().find_map(|(_, v)| v).expect("one is present")),
        0 => Err(format!("{what} needs one of the keys {}", all.join(", "))),
        _ => Err(format!("{what} takes exactly one of {}; found {}", all.join(", "), names.join(" and "))),
    }
}

impl TryFrom<DistMap> for RawDist {
    type Error = String;
    fn try_from(m: DistMap) -> Result<Self, String> {
        exactly_one(
            vec![
                ("normal", m.normal.map(|p| Self::Normal { mean: p.mean, std: p.std })),
                ("uniform", m.uniform.map(|p| Self::Uniform { min: p.min, max: p.max })),
                (
                    "truncated_normal",
                    m.truncated_normal.map(|p| Self::TruncatedNormal {
                        mean: p.mean,
                        std: p.std,
                        min: p.min,
                        max: p.max,
                    }),
                ),
                ("log_normal", m.log_normal.map(|p| Self::LogNormal { median: p.median, sigma: p.sigma })),
                ("choice", m.choice.map(Self::Choice)),
            ],
            "a distribution",
        )
    }
}

impl<'de> Deserialize<'de> for RawScalar {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawScalar;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, or one of {normal: {mean, std}}, {uniform: {min, max}}, {truncated_normal: {mean, std, min, max}}, {log_normal: {median, sigma}}, {choice: [..]}")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawScalar, E> {
                Ok(RawScalar::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawScalar, E> {
                Ok(RawScalar::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawScalar, E> {
                Ok(RawScalar::Fixed(v as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawScalar, A::Error> {
                let m = DistMap::deserialize(de::value::MapAccessDeserializer::new(map))?;
                RawDist::try_from(m).map(RawScalar::Dist).map_err(de::Error::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// A sequence means `Seq`, a mapping means `Map`; both convert into `Out`.
struct SeqOrMap<Seq, Map, Out>(&'static str, PhantomData<(Seq, Map, Out)>);

impl<'de, Seq, Map, Out> Visitor<'de> for SeqOrMap<Seq, Map, Out>
where
    Seq: Deserialize<'de> + Into<Out>,
    Map: Deserialize<'de> + TryInto<Out, Error = String>,
{
    type Value = Out;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.0)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Out, A::Error> {
        // serde's fixed-size arrays stop reading at their length, so extra elements would
        // be dropped silently: count what was read, and refuse anything after it.
        let mut counted = Counted { seq, read: 0 };
        let value = Seq::deserialize(de::value::SeqAccessDeserializer::new(&mut counted))?;
        let wanted = counted.read;
        let mut extra = 0;
        while counted.seq.next_element::<de::IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(de::Error::custom(format!(
                "this sequence has {} elements; exactly {wanted} are required",
                wanted + extra
            )));
        }
        Ok(value.into())
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Out, A::Error> {
        let m = Map::deserialize(de::value::MapAccessDeserializer::new(map))?;
        m.try_into().map_err(de::Error::custom)
    }
}

/// A sequence that counts the elements read from it.
struct Counted<A> {
    seq: A,
    read: usize,
}

impl<'de, A: SeqAccess<'de>> SeqAccess<'de> for &mut Counted<A> {
    type Error = A::Error;
    fn next_element_seed<T: de::DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, A::Error> {
        let next = self.seq.next_element_seed(seed)?;
        self.read += usize::from(next.is_some());
        Ok(next)
    }
    fn size_hint(&self) -> Option<usize> {
        self.seq.size_hint()
    }
}

/// A 3-vector: per-element values (each a number or a distribution), or a whole-vector
/// distribution.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged, deny_unknown_fields)]
pub enum RawVec3 {
    Elements([RawScalar; 3]),
    /// independent normals per element
    NormalVector {
        /// per-element means and standard deviations
        normal_vector: RawNormalVector,
    },
    /// a direction uniform on the sphere, times a magnitude
    Direction {
        /// uniform_sphere: a direction uniform on the unit sphere
        direction: RawDirection,
        /// the vector's length, in its unit (a number or a distribution)
        magnitude: RawScalar,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawNormalVector {
    /// per-element means, in the vector's unit
    pub mean: [f64; 3],
    /// per-element standard deviations (>= 0), in the vector's unit
    pub std: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawDirection {
    UniformSphere,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Vec3Map {
    normal_vector: Option<RawNormalVector>,
    direction: Option<RawDirection>,
    magnitude: Option<RawScalar>,
}

impl From<[RawScalar; 3]> for RawVec3 {
    fn from(e: [RawScalar; 3]) -> Self {
        Self::Elements(e)
    }
}

impl TryFrom<Vec3Map> for RawVec3 {
    type Error = String;
    fn try_from(m: Vec3Map) -> Result<Self, String> {
        match (m.normal_vector, m.direction, m.magnitude) {
            (Some(normal_vector), None, None) => Ok(Self::NormalVector { normal_vector }),
            (None, Some(direction), Some(magnitude)) => Ok(Self::Direction { direction, magnitude }),
            (None, Some(_), None) => Err("direction: uniform_sphere needs a magnitude".into()),
            (None, None, Some(_)) => Err("magnitude needs direction: uniform_sphere".into()),
            (None, None, None) => Err("a vector mapping needs normal_vector, or direction and magnitude".into()),
            _ => Err("a vector takes either normal_vector or direction and magnitude, not both".into()),
        }
    }
}

impl<'de> Deserialize<'de> for RawVec3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SeqOrMap::<[RawScalar; 3], Vec3Map, RawVec3>(
            "a 3-vector [x, y, z] (each a number or a distribution), {normal_vector: {mean: [..], std: [..]}} or {direction: uniform_sphere, magnitude: ..}",
            PhantomData,
        ))
    }
}

/// An attitude: a scalar-last quaternion, or a distribution of attitudes.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged, deny_unknown_fields)]
pub enum RawAttitude {
    /// [q1, q2, q3, s], normalised on load
    Fixed([f64; 4]),
    /// uniform over all rotations (Haar measure)
    UniformSo3 {
        /// true: uniform over all rotations
        uniform_so3: bool,
    },
    /// `about (x) exp(phi/2)`, rotation vector `phi ~ N(0, sigma^2 I)`
    Gaussian {
        /// [q1, q2, q3, s] the mean attitude
        about: [f64; 4],
        /// [deg] sigma: the per-axis standard deviation of the rotation vector, so the
        /// rotation angle is Maxwell-distributed with RMS sqrt(3) sigma
        angle_std_deg: f64,
    },
    /// Haar measure restricted to rotations within `max_angle_deg` of `about`
    Within {
        /// [q1, q2, q3, s] the centre attitude
        about: [f64; 4],
        /// [deg] the largest rotation from `about`
        max_angle_deg: f64,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AttitudeMap {
    uniform_so3: Option<bool>,
    about: Option<[f64; 4]>,
    angle_std_deg: Option<f64>,
    max_angle_deg: Option<f64>,
}

impl From<[f64; 4]> for RawAttitude {
    fn from(q: [f64; 4]) -> Self {
        Self::Fixed(q)
    }
}

impl TryFrom<AttitudeMap> for RawAttitude {
    type Error = String;
    fn try_from(m: AttitudeMap) -> Result<Self, String> {
        match (m.uniform_so3, m.about, m.angle_std_deg, m.max_angle_deg) {
            (Some(uniform_so3), None, None, None) => Ok(Self::UniformSo3 { uniform_so3 }),
            (None, Some(about), Some(angle_std_deg), None) => Ok(Self::Gaussian { about, angle_std_deg }),
            (None, Some(about), None, Some(max_angle_deg)) => Ok(Self::Within { about, max_angle_deg }),
            (None, Some(_), None, None) => Err("about needs angle_std_deg or max_angle_deg".into()),
            (None, Some(_), Some(_), Some(_)) => Err("about takes angle_std_deg or max_angle_deg, not both".into()),
            _ => Err("an attitude mapping is {uniform_so3: true}, {about: [q], angle_std_deg: x} or {about: [q], max_angle_deg: x}".into()),
        }
    }
}

impl<'de> Deserialize<'de> for RawAttitude {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SeqOrMap::<[f64; 4], AttitudeMap, RawAttitude>(
            "a quaternion [q1, q2, q3, s], {uniform_so3: true}, {about: [q], angle_std_deg: x} or {about: [q], max_angle_deg: x}",
            PhantomData,
        ))
    }
}

/// An inertia: a 3x3 tensor, or a dispersion around one.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum RawInertia {
    Fixed([[f64; 3]; 3]),
    Dispersed(RawInertiaDispersion),
}

/// Principal second moments perturbed log-normally, axes tilted: always a rigid body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawInertiaDispersion {
    /// [kg m^2] nominal tensor (non-diagonal allowed)
    pub nominal: [[f64; 3]; 3],
    /// [%] log-normal spread of the principal second moments
    #[serde(default)]
    pub principal_std_pct: f64,
    /// [deg] std of the principal-axis tilt
    #[serde(default)]
    pub axis_std_deg: f64,
    /// scale the tensor by drawn mass / nominal mass
    #[serde(default)]
    pub scale_with_mass: bool,
}

impl From<[[f64; 3]; 3]> for RawInertia {
    fn from(m: [[f64; 3]; 3]) -> Self {
        Self::Fixed(m)
    }
}

impl TryFrom<RawInertiaDispersion> for RawInertia {
    type Error = String;
    fn try_from(d: RawInertiaDispersion) -> Result<Self, String> {
        Ok(Self::Dispersed(d))
    }
}

impl<'de> Deserialize<'de> for RawInertia {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SeqOrMap::<[[f64; 3]; 3], RawInertiaDispersion, RawInertia>(
            "a 3x3 inertia [[..], [..], [..]] or {nominal: [[..]], principal_std_pct, axis_std_deg, scale_with_mass}",
            PhantomData,
        ))
    }
}

// ---------------------------------------------------------------------------------------
// The hardware sections (issue 16); validated in `config::hardware`.

/// Sampled-data flight software: the controller runs at `rate_hz`, on the measurement
/// taken `latency_s` earlier, and its command is held until the next control instant.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawFlightSoftware {
    /// [Hz] control rate; its period must be a whole number of `sim.step_s` (dispersed:
    /// a `choice` of such rates)
    pub rate_hz: RawScalar,
    /// [s] measurement-to-actuation latency, a whole number of `sim.step_s` (dispersed: a
    /// `choice`); default 0
    #[serde(default = "zero")]
    pub latency_s: RawScalar,
}

/// What the vehicle's thrusters and torquers can do, chaser body frame. The command is
/// misaligned, then scaled, then saturated per axis, then by the norm limit, then lagged.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawActuators {
    /// [N] per-axis force limit, each element > 0 in every draw
    pub force_limit_n: RawVec3,
    /// [N m] per-axis torque limit, each element > 0 in every draw
    pub torque_limit_nm: RawVec3,
    /// [N] optional limit on the force's norm
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_norm_limit_n: Option<RawScalar>,
    /// [N m] optional limit on the torque's norm
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_norm_limit_nm: Option<RawScalar>,
    /// [s] first-order lag time constant of the delivered force and torque (>= 0; 0: none)
    #[serde(default = "zero")]
    pub lag_s: RawScalar,
    /// [-] per-axis scale-factor error e: the axis delivers (1 + e) times its command
    #[serde(default = "zero_vec3")]
    pub force_scale_error: RawVec3,
    /// [-] per-axis torque scale-factor error
    #[serde(default = "zero_vec3")]
    pub torque_scale_error: RawVec3,
    /// [deg] rotation vector of the force misalignment (commanded to delivered)
    #[serde(default = "zero_vec3")]
    pub force_misalignment_deg: RawVec3,
    /// [deg] rotation vector of the torque misalignment
    #[serde(default = "zero_vec3")]
    pub torque_misalignment_deg: RawVec3,
}

/// One measured quantity's error: white Gaussian noise plus a constant bias drawn per run.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawChannel {
    /// per-axis 1-sigma of the white noise, in the channel's unit (>= 0 in every draw);
    /// a fresh sample at every control instant
    #[serde(default = "zero_vec3")]
    pub noise_std: RawVec3,
    /// constant bias, in the channel's unit, drawn once per run
    #[serde(default = "zero_vec3")]
    pub bias: RawVec3,
}

/// Errors of what the chaser measures (Assumption 2). The controllers see only the
/// corrupted measurement; the metrics are scored on the true errors.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawNavigation {
    /// [m] relative position r_e, chaser frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_position_m: Option<RawChannel>,
    /// [m/s] relative velocity v_e, chaser frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_velocity_m_s: Option<RawChannel>,
    /// [deg] relative attitude Q_e: the rotation vector of a small chaser-frame rotation
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_attitude_deg: Option<RawChannel>,
    /// [rad/s] relative rate w_e, chaser frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_rate_rad_s: Option<RawChannel>,
    /// [rad/s] the chaser's own rate w, chaser frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chaser_rate_rad_s: Option<RawChannel>,
    /// [m/s] the chaser's own velocity v, chaser frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chaser_velocity_m_s: Option<RawChannel>,
    /// draw every run's noise from the streams of this run instead of its own: what
    /// `prox-mc replay --as-yaml` writes, so that `sim` flies the replayed run's noise
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_run: Option<u64>,
}

impl RawNavigation {
    /// The channels given, in the order of `hardware::CHANNELS`.
    pub(super) fn channels(&self) -> [Option<&RawChannel>; 6] {
        [
            self.relative_position_m.as_ref(),
            self.relative_velocity_m_s.as_ref(),
            self.relative_attitude_deg.as_ref(),
            self.relative_rate_rad_s.as_ref(),
            self.chaser_rate_rad_s.as_ref(),
            self.chaser_velocity_m_s.as_ref(),
        ]
    }

    /// [`RawNavigation::channels`], mutable.
    pub(super) fn channels_mut(&mut self) -> [Option<&mut RawChannel>; 6] {
        [
            self.relative_position_m.as_mut(),
            self.relative_velocity_m_s.as_mut(),
            self.relative_attitude_deg.as_mut(),
            self.relative_rate_rad_s.as_mut(),
            self.chaser_rate_rad_s.as_mut(),
            self.chaser_velocity_m_s.as_mut(),
        ]
    }
}

fn zero_vec3() -> RawVec3 {
    RawVec3::Elements([zero(), zero(), zero()])
}

/// The keep-out sphere about the target's mass centre and the approach corridor, the cone
/// about the docking axis (the direction of `p_t`, target frame) inside which alone the
/// sphere may be entered. Each key may be dispersed; a key left out takes its default.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSafety {
    /// [m] keep-out radius, > 0 in every draw; default 0.9 |p_t| of the run, just inside
    /// the docking point
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keep_out_radius_m: Option<RawScalar>,
    /// [deg] corridor half-angle about the docking axis, in (0, 90] in every draw;
    /// default 10
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corridor_half_angle_deg: Option<RawScalar>,
}
