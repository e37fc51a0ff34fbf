//! Campaign files: YAML into raw serde structs that mirror the file
//! (`deny_unknown_fields`), then validation into a fully built [`Campaign`].
//!
//! Every rejection names the field, the value and the rule, and all of a file's problems
//! are reported at once. Nothing runs and nothing is written before validation passes.
//!
//! YAML is read with `serde-saphyr`: pure Rust, YAML 1.2, maintained, and it reports the
//! line, column and a source snippet for unknown keys and wrong types. (`serde_yaml` is
//! archived by its author; `serde_yml` is deprecated and flagged by RUSTSEC-2025-0068.)

use crate::control::{AftGains, AftInitialEstimates, ControllerSpec, PdHinfGains};
use crate::dynamics::{BodyState, Disturbance, DisturbanceModel, Harmonic, Inertia, MassProperties};
use crate::scenario::{Bands, DivergenceBounds, Scenario, SimOptions};
use nalgebra::{Matrix3, Quaternion, Vector3, Vector4};
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// Largest campaign file read [bytes]; anything bigger is not a campaign.
const MAX_FILE_BYTES: u64 = 4 << 20;

// ---------------------------------------------------------------------------------------
// Raw structs: the file as written.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCampaign {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    pub chaser: RawChaser,
    pub target: RawTarget,
    pub disturbance: RawDisturbance,
    pub controllers: RawControllers,
    pub sim: RawSim,
    pub bands: RawBands,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawChaser {
    pub mass_kg: f64,
    pub inertia_kgm2: [[f64; 3]; 3],
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    pub attitude_q: [f64; 4],
    pub rate_rad_s: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTarget {
    pub mass_kg: f64,
    pub inertia_kgm2: [[f64; 3]; 3],
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    pub attitude_q: [f64; 4],
    pub rate_rad_s: [f64; 3],
    pub docking_offset_m: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDisturbance {
    pub model: DisturbanceModel,
    pub force: RawForceHarmonic,
    pub torque: RawTorqueHarmonic,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawForceHarmonic {
    pub amplitude_n: [f64; 3],
    pub frequency_rad_s: f64,
    #[serde(default)]
    pub phase_rad: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTorqueHarmonic {
    pub amplitude_nm: [f64; 3],
    pub frequency_rad_s: f64,
    #[serde(default)]
    pub phase_rad: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawControllers {
    #[serde(default)]
    pub aft: Option<RawAft>,
    #[serde(default)]
    pub pd_hinf: Option<RawPdHinf>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAft {
    #[serde(default)]
    pub gains: RawAftGains,
    #[serde(default)]
    pub initial_estimates: RawAftInitial,
}

/// Mirrors [`AftGains`]; a gain left out takes the paper's value.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawAftGains {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
    pub rho1: f64,
    pub alpha: f64,
    pub sigma1: f64,
    pub sigma2: f64,
    pub b1: f64,
    pub b2: f64,
    pub delta1: f64,
    pub delta2: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub beta3: f64,
    pub beta4: f64,
    pub beta5: f64,
    pub beta6: f64,
    pub eps1: f64,
    pub eps2: f64,
    pub eps4: f64,
    pub eps5: f64,
    pub eps6: f64,
    pub eps8: f64,
}

impl Default for RawAftGains {
    fn default() -> Self {
        let g = AftGains::default();
        Self {
            k1: g.k1,
            k2: g.k2,
            k3: g.k3,
            k4: g.k4,
            rho1: g.rho1,
            alpha: g.alpha,
            sigma1: g.sigma1,
            sigma2: g.sigma2,
            b1: g.b1,
            b2: g.b2,
            delta1: g.delta1,
            delta2: g.delta2,
            beta1: g.beta1,
            beta2: g.beta2,
            beta3: g.beta3,
            beta4: g.beta4,
            beta5: g.beta5,
            beta6: g.beta6,
            eps1: g.eps1,
            eps2: g.eps2,
            eps4: g.eps4,
            eps5: g.eps5,
            eps6: g.eps6,
            eps8: g.eps8,
        }
    }
}

impl From<&RawAftGains> for AftGains {
    fn from(r: &RawAftGains) -> Self {
        Self {
            k1: r.k1,
            k2: r.k2,
            k3: r.k3,
            k4: r.k4,
            rho1: r.rho1,
            alpha: r.alpha,
            sigma1: r.sigma1,
            sigma2: r.sigma2,
            b1: r.b1,
            b2: r.b2,
            delta1: r.delta1,
            delta2: r.delta2,
            beta1: r.beta1,
            beta2: r.beta2,
            beta3: r.beta3,
            beta4: r.beta4,
            beta5: r.beta5,
            beta6: r.beta6,
            eps1: r.eps1,
            eps2: r.eps2,
            eps4: r.eps4,
            eps5: r.eps5,
            eps6: r.eps6,
            eps8: r.eps8,
        }
    }
}

/// Mirrors [`AftInitialEstimates`]; the paper starts every estimate at zero.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawAftInitial {
    pub theta_hat_kgm2: [f64; 6],
    pub m_hat_kg: f64,
    pub vartheta_hat: f64,
    pub eta_hat: f64,
    pub c1_hat: f64,
    pub c2_hat: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPdHinf {
    #[serde(default)]
    pub gains: RawPdHinfGains,
}

/// Mirrors [`PdHinfGains`]; a gain left out takes the paper's value.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawPdHinfGains {
    pub a2: f64,
    pub b3: f64,
    pub kp1: f64,
    pub kd1: f64,
    pub kp2: f64,
    pub kp3: f64,
    pub kd2: f64,
}

impl Default for RawPdHinfGains {
    fn default() -> Self {
        let g = PdHinfGains::default();
        Self { a2: g.a2, b3: g.b3, kp1: g.kp1, kd1: g.kd1, kp2: g.kp2, kp3: g.kp3, kd2: g.kd2 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSim {
    pub horizon_s: f64,
    pub step_s: f64,
    pub final_window_s: f64,
    #[serde(default = "default_trace_step")]
    pub trace_step_s: f64,
    #[serde(default)]
    pub divergence: RawDivergence,
}

fn default_trace_step() -> f64 {
    0.01
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawDivergence {
    pub r_e_m: f64,
    pub v_e_m_s: f64,
    pub w_e_rad_s: f64,
}

impl Default for RawDivergence {
    fn default() -> Self {
        let d = DivergenceBounds::default();
        Self { r_e_m: d.r_e_m, v_e_m_s: d.v_e_m_s, w_e_rad_s: d.w_e_rad_s }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBands {
    pub q_e: f64,
    pub w_e_rad_s: f64,
    pub r_e_m: f64,
    pub v_e_m_s: f64,
}

// ---------------------------------------------------------------------------------------
// Validated campaign.

/// A validated campaign, ready to fly.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// name of the campaign; also the default output directory `results/<name>/`
    pub name: String,
    pub description: Option<String>,
    /// the nominal scenario
    pub scenario: Scenario,
    /// the controllers to fly, AFT first
    pub controllers: Vec<ControllerSpec>,
    pub sim: SimOptions,
    /// [s] spacing of trace rows (a multiple of the step)
    pub trace_step_s: f64,
}

impl Campaign {
    /// Trace decimation in steps.
    pub fn trace_every(&self) -> usize {
        (self.trace_step_s / self.sim.step_s).round() as usize
    }
}

/// One rejected value.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// dotted path of the key, e.g. `chaser.mass_kg`
    pub field: String,
    /// the value as given
    pub value: String,
    /// the rule it breaks
    pub rule: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.rule)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read campaign file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("campaign file {path} is {size} bytes; the limit is {MAX_FILE_BYTES} bytes")]
    TooLarge { path: PathBuf, size: u64 },
    #[error("campaign file {path} is not valid YAML for a campaign:\n{message}")]
    Parse { path: PathBuf, message: String },
    #[error("campaign file {path} is invalid:\n{}", list(.errors))]
    Invalid { path: PathBuf, errors: Vec<FieldError> },
}

fn list(errors: &[FieldError]) -> String {
    errors.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n")
}

/// Read, parse and validate a campaign file.
pub fn load(path: &Path) -> Result<Campaign, ConfigError> {
    let read_err = |source| ConfigError::Read { path: path.to_path_buf(), source };
    let size = std::fs::metadata(path).map_err(read_err)?.len();
    if size > MAX_FILE_BYTES {
        return Err(ConfigError::TooLarge { path: path.to_path_buf(), size });
    }
    let bytes = std::fs::read(path).map_err(read_err)?;
    let text = String::from_utf8(bytes).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: format!("not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
    })?;
    parse(&text).map_err(|e| match e {
        ParseError::Yaml(message) => ConfigError::Parse { path: path.to_path_buf(), message },
        ParseError::Invalid(errors) => ConfigError::Invalid { path: path.to_path_buf(), errors },
    })
}

/// Why a campaign text was rejected.
#[derive(Debug)]
pub enum ParseError {
    Yaml(String),
    Invalid(Vec<FieldError>),
}

/// Parse and validate campaign text.
pub fn parse(text: &str) -> Result<Campaign, ParseError> {
    if text.trim().is_empty() {
        return Err(ParseError::Yaml("the file is empty; a campaign needs at least name, chaser, target, disturbance, controllers, sim and bands".into()));
    }
    let raw: RawCampaign = serde_saphyr::from_str(text).map_err(|e| {
        let message = e.to_string();
        ParseError::Yaml(message.strip_prefix("error: ").unwrap_or(&message).to_string())
    })?;
    validate(&raw).map_err(ParseError::Invalid)
}

/// Collects every rejection while building the validated values.
#[derive(Default)]
struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    fn fail(&mut self, field: &str, value: impl fmt::Debug, rule: impl Into<String>) {
        self.errors.push(FieldError { field: field.into(), value: format!("{value:?}"), rule: rule.into() });
    }

    fn finite(&mut self, field: &str, v: f64) -> f64 {
        if !v.is_finite() {
            self.fail(field, v, "must be finite");
        }
        v
    }

    fn positive(&mut self, field: &str, v: f64) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.fail(field, v, "must be finite and > 0");
        }
        v
    }

    fn vec3(&mut self, field: &str, v: [f64; 3]) -> Vector3<f64> {
        if v.iter().any(|x| !x.is_finite()) {
            self.fail(field, v, "every component must be finite");
        }
        Vector3::from(v)
    }

    /// A scalar-last quaternion, normalised. Norms far from 1 are rejected as typos.
    fn quaternion(&mut self, field: &str, v: [f64; 4]) -> Quaternion<f64> {
        let q = Quaternion::from(Vector4::from(v));
        let norm = q.norm();
        if !(norm.is_finite() && (0.9..=1.1).contains(&norm)) {
            self.fail(field, v, format!("a scalar-last quaternion [q1, q2, q3, s] with norm within 10% of 1 (it is normalised on load); norm is {norm}"));
            return Quaternion::identity();
        }
        q / norm
    }

    fn inertia(&mut self, field: &str, rows: [[f64; 3]; 3]) -> Option<Inertia> {
        let m = Matrix3::from_fn(|i, j| rows[i][j]);
        match Inertia::new(m) {
            Ok(j) => Some(j),
            Err(e) => {
                self.fail(field, rows, format!("must be the inertia of a rigid body [kg m^2]: it {e}"));
                None
            }
        }
    }
}

fn validate(raw: &RawCampaign) -> Result<Campaign, Vec<FieldError>> {
    let mut c = Checker::default();

    let name_ok = !raw.name.is_empty()
        && !raw.name.starts_with('.')
        && raw.name.chars().all(|ch| ch.is_ascii_alphanumeric() || "_-.".contains(ch));
    if !name_ok {
        c.fail("name", &raw.name, "must be non-empty, not start with '.', and use only letters, digits, '_', '-' and '.' (it names the output directory)");
    }

    let ch = &raw.chaser;
    let chaser_mass = c.positive("chaser.mass_kg", ch.mass_kg);
    let chaser_j = c.inertia("chaser.inertia_kgm2", ch.inertia_kgm2);
    let chaser0 = BodyState {
        r_b: c.vec3("chaser.position_m", ch.position_m),
        v_b: c.vec3("chaser.velocity_m_s", ch.velocity_m_s),
        q_bi: c.quaternion("chaser.attitude_q", ch.attitude_q),
        w_b: c.vec3("chaser.rate_rad_s", ch.rate_rad_s),
    };
    let tg = &raw.target;
    let target_mass = c.positive("target.mass_kg", tg.mass_kg);
    let target_j = c.inertia("target.inertia_kgm2", tg.inertia_kgm2);
    let target0 = BodyState {
        r_b: c.vec3("target.position_m", tg.position_m),
        v_b: c.vec3("target.velocity_m_s", tg.velocity_m_s),
        q_bi: c.quaternion("target.attitude_q", tg.attitude_q),
        w_b: c.vec3("target.rate_rad_s", tg.rate_rad_s),
    };
    let docking = c.vec3("target.docking_offset_m", tg.docking_offset_m);

    let d = &raw.disturbance;
    let disturbance = Disturbance {
        model: d.model,
        force: Harmonic {
            amplitude: c.vec3("disturbance.force.amplitude_n", d.force.amplitude_n),
            frequency_rad_s: c.finite("disturbance.force.frequency_rad_s", d.force.frequency_rad_s),
            phase_rad: c.finite("disturbance.force.phase_rad", d.force.phase_rad),
        },
        torque: Harmonic {
            amplitude: c.vec3("disturbance.torque.amplitude_nm", d.torque.amplitude_nm),
            frequency_rad_s: c.finite("disturbance.torque.frequency_rad_s", d.torque.frequency_rad_s),
            phase_rad: c.finite("disturbance.torque.phase_rad", d.torque.phase_rad),
        },
    };

    let mut controllers = Vec::new();
    if let Some(aft) = &raw.controllers.aft {
        let i = &aft.initial_estimates;
        let initial = AftInitialEstimates {
            theta_hat: i.theta_hat_kgm2,
            m_hat: i.m_hat_kg,
            vartheta_hat: i.vartheta_hat,
            eta_hat: i.eta_hat,
            c1_hat: i.c1_hat,
            c2_hat: i.c2_hat,
        };
        let values = [initial.m_hat, initial.vartheta_hat, initial.eta_hat, initial.c1_hat, initial.c2_hat];
        if initial.theta_hat.iter().chain(values.iter()).any(|x| !x.is_finite()) {
            c.fail("controllers.aft.initial_estimates", i, "every estimate must be finite");
        }
        controllers.push(ControllerSpec::Aft { gains: AftGains::from(&aft.gains), initial });
    }
    if let Some(pd) = &raw.controllers.pd_hinf {
        let g = &pd.gains;
        let gains = PdHinfGains { a2: g.a2, b3: g.b3, kp1: g.kp1, kd1: g.kd1, kp2: g.kp2, kp3: g.kp3, kd2: g.kd2 };
        controllers.push(ControllerSpec::PdHinf { gains });
    }
    if controllers.is_empty() {
        c.fail("controllers", "{}", "must list at least one of aft, pd_hinf");
    }
    for spec in &controllers {
        for v in spec.violations() {
            c.fail(
                &format!("controllers.{}.gains.{}", spec.kind().name(), v.field),
                v.value,
                format!("must be {}", v.rule),
            );
        }
    }

    let s = &raw.sim;
    let horizon = c.positive("sim.horizon_s", s.horizon_s);
    let step = c.positive("sim.step_s", s.step_s);
    let window = c.positive("sim.final_window_s", s.final_window_s);
    let trace_step = c.positive("sim.trace_step_s", s.trace_step_s);
    if horizon > 0.0 && step > 0.0 && horizon.is_finite() && step.is_finite() {
        let n = horizon / step;
        if n > 1e9 {
            c.fail("sim.step_s", step, format!("gives {n:.3e} steps over the horizon; the limit is 1e9"));
        } else if (n - n.round()).abs() > 1e-6 * n.max(1.0) || n.round() < 1.0 {
            c.fail("sim.step_s", step, format!("must divide sim.horizon_s = {horizon} s into a whole number of steps"));
        }
        let w = window / step;
        if window.is_finite() && ((w - w.round()).abs() > 1e-6 * w.max(1.0) || w.round() < 1.0) {
            c.fail("sim.final_window_s", window, format!("must be a whole multiple of sim.step_s = {step} s"));
        }
        let m = trace_step / step;
        if trace_step.is_finite() && ((m - m.round()).abs() > 1e-6 * m.max(1.0) || m.round() < 1.0) {
            c.fail("sim.trace_step_s", trace_step, format!("must be a whole multiple of sim.step_s = {step} s"));
        }
        for spec in &controllers {
            if let Some((h_max, law)) = spec.max_stable_step()
                && step > h_max
            {
                c.fail(
                    "sim.step_s",
                    step,
                    format!(
                        "exceeds the RK4 stability limit {:.4} ms of the {} controller's stiffest adaptive law ({law}): RK4 is stable for a leakage rate lambda only when step * lambda <= 2.785",
                        h_max * 1e3,
                        spec.kind().name()
                    ),
                );
            }
        }
    }
    if window.is_finite() && horizon.is_finite() && window > horizon {
        c.fail("sim.final_window_s", window, format!("must not exceed sim.horizon_s = {horizon} s"));
    }
    let dv = &s.divergence;
    let divergence = DivergenceBounds {
        r_e_m: c.positive("sim.divergence.r_e_m", dv.r_e_m),
        v_e_m_s: c.positive("sim.divergence.v_e_m_s", dv.v_e_m_s),
        w_e_rad_s: c.positive("sim.divergence.w_e_rad_s", dv.w_e_rad_s),
    };
    let b = &raw.bands;
    let bands = Bands {
        q_e: c.positive("bands.q_e", b.q_e),
        w_e_rad_s: c.positive("bands.w_e_rad_s", b.w_e_rad_s),
        r_e_m: c.positive("bands.r_e_m", b.r_e_m),
        v_e_m_s: c.positive("bands.v_e_m_s", b.v_e_m_s),
    };

    match (chaser_j, target_j) {
        (Some(cj), Some(tj)) if c.errors.is_empty() => Ok(Campaign {
            name: raw.name.clone(),
            description: raw.description.clone(),
            scenario: Scenario {
                chaser: MassProperties { mass_kg: chaser_mass, inertia: cj },
                target: MassProperties { mass_kg: target_mass, inertia: tj },
                chaser0,
                target0,
                docking_offset_t_m: docking,
                disturbance,
            },
            controllers,
            sim: SimOptions { horizon_s: horizon, step_s: step, final_window_s: window, bands, divergence },
            trace_step_s: trace_step,
        }),
        _ => Err(c.errors),
    }
}
