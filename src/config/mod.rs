//! Campaign files: YAML into raw serde structs that mirror the file
//! (`deny_unknown_fields`), then validation into a [`CampaignFile`]: the engine's
//! [`Campaign`], fully built, with the resolved file beside it.
//!
//! Every rejection names the field, the value and the rule, and all of a file's problems
//! are reported at once. Nothing runs and nothing is written before validation passes.
//!
//! YAML is read with `serde-saphyr`: pure Rust, YAML 1.2, maintained, and it reports the
//! line, column and a source snippet for unknown keys and wrong types. (`serde_yaml` is
//! archived by its author; `serde_yml` is deprecated and flagged by RUSTSEC-2025-0068.)

mod fixed;
mod hardware;
pub mod raw;
mod safety;
pub mod schema;
pub use fixed::fixed_campaign;
pub mod tune;

use crate::campaign::{CHUNK_RUNS, Campaign, TraceSpec};
use crate::control::{AftGains, AftInitialEstimates, ControllerKind, ControllerSpec, PdHinfGains};
use crate::dynamics::{DisturbanceModel, Inertia};
use crate::gates::{Bound, GateConfidence, Threshold};
use crate::sampling::{AttitudeSpec, InertiaDispersion, InertiaSpec, Scalar, Vec3Spec};
use crate::scenario::{Bands, BodySpec, DivergenceBounds, HarmonicSpec, ScenarioSpec, SimOptions};
use crate::summary::stat_rules;
use nalgebra::{Matrix3, Quaternion, Vector3, Vector4};
use raw::*;
use std::fmt;
use std::path::{Path, PathBuf};

/// [s] the RK4 step of a campaign that does not set `sim.step_s`: the cheapest step of the
/// README's step study ("Step size") whose every metric, both controllers, stays within
/// 0.1% of a 0.25 ms reference on paper case 1 and the first 200 runs of robustness.yaml.
/// At 1 ms, the paper's setting, 4 of those 6,800 values (the AFT's steady-state w_e peak
/// and rms of dispersed runs) are up to 0.65% off; the shipped campaigns state 1 ms.
pub const DEFAULT_STEP_S: f64 = 5e-4;

/// Largest campaign file read [bytes]; anything bigger is not a campaign.
const MAX_FILE_BYTES: u64 = 4 << 20;

/// A campaign file, validated: the engine's [`Campaign`], and the file as parsed with every
/// default filled in (manifest.json records it, `prox-mc check` prints it, and its
/// [`CampaignFile::hash`] identifies the campaign to resume and merge).
#[derive(Debug, Clone)]
pub struct CampaignFile {
    pub campaign: Campaign,
    pub resolved: RawCampaign,
}

impl CampaignFile {
    /// Override the number of runs and the seed (the command line's `--runs`, `--seed`).
    pub fn override_with(&mut self, runs: Option<u64>, seed: Option<u64>) -> Result<(), ConfigError> {
        if let Some(runs) = runs {
            if !(1..=MAX_RUNS).contains(&runs) {
                return Err(ConfigError::Override {
                    flag: "--runs",
                    value: runs.to_string(),
                    rule: format!("must be between 1 and {MAX_RUNS}"),
                });
            }
            self.campaign.runs = runs;
            self.resolved.runs = match self.resolved.runs {
                RawRuns::Fixed(_) => RawRuns::Fixed(runs),
                RawRuns::Until(u) => RawRuns::Until(RawRunsUntil { max: Some(runs), ..u }),
            };
        }
        if let Some(seed) = seed {
            self.campaign.seed = seed;
            self.resolved.seed = seed;
        }
        Ok(())
    }

    /// `--until-decided`: make the campaign `runs: {max: runs, until: decided}`, validated
    /// as if the file said so.
    pub fn until_decided(&mut self) -> Result<(), ConfigError> {
        let mut raw = self.resolved.clone();
        raw.runs = RawRuns::Until(RawRunsUntil { max: Some(raw.runs.max()), until: RawUntil::Decided });
        *self = validate(&raw).map_err(|errors| ConfigError::Override {
            flag: "--until-decided",
            value: "set".into(),
            rule: errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "),
        })?;
        Ok(())
    }

    /// The hash of the resolved campaign (with its `runs` and `seed`) and the prox-mc
    /// version: 128 bits of FNV-1a over its JSON, as 32 hex digits. Resume and merge refuse
    /// results whose hash differs. (A change detector, not a cryptographic digest.)
    ///
    /// `sim.traces` is left out: it chooses which runs are flown again for their traces
    /// after the campaign, and changes nothing that runs.parquet holds, so a campaign
    /// resumed or merged with other trace settings is the same campaign.
    pub fn hash(&self) -> String {
        let mut resolved = self.resolved.clone();
        resolved.sim.traces = None;
        let json = serde_json::to_string(&resolved).expect("JSON values serialise");
        let text = format!("prox-mc {}\n{json}", env!("CARGO_PKG_VERSION"));
        let (a, b) = crate::sampling::fnv1a128(text.as_bytes());
        format!("{a:016x}{b:016x}")
    }

    /// The resolved campaign as YAML, every default filled in (`prox-mc check`).
    pub fn resolved_yaml(&self) -> Result<String, String> {
        serde_saphyr::to_string(&self.resolved).map_err(|e| e.to_string())
    }
}

/// Most runs a campaign may ask for (defined beside the searches that stop there).
pub use crate::confidence::MAX_RUNS;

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
    #[error("campaign file {} is too large: the limit is {MAX_FILE_BYTES} bytes{}", .path.display(), if *.regular { "" } else { " (it is not a regular file; no more than the limit and one byte were read)" })]
    TooLarge { path: PathBuf, regular: bool },
    #[error("campaign file {path} is not valid YAML for a campaign:\n{message}")]
    Parse { path: PathBuf, message: String },
    #[error("campaign file {path} is invalid:\n{}", list(.errors))]
    Invalid { path: PathBuf, errors: Vec<FieldError> },
    #[error("{flag} {value}: {rule}")]
    Override { flag: &'static str, value: String, rule: String },
}

fn list(errors: &[FieldError]) -> String {
    errors.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n")
}

/// The text of a campaign or tune file: at most [`MAX_FILE_BYTES`], UTF-8.
/// Whatever the file is (a regular file, a pipe, a device such as /dev/zero), at most
/// `MAX_FILE_BYTES + 1` bytes are read, so an endless input is refused at once.
fn read_text(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let read_err = |source| ConfigError::Read { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let regular = file.metadata().map(|m| m.is_file()).unwrap_or(false);
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(read_err)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ConfigError::TooLarge { path: path.to_path_buf(), regular });
    }
    String::from_utf8(bytes).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: format!("not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
    })
}

/// Read, parse and validate a campaign file.
pub fn load(path: &Path) -> Result<Campaign, ConfigError> {
    load_file(path).map(|f| f.campaign)
}

/// Read, parse and validate a campaign file, keeping the resolved file.
pub fn load_file(path: &Path) -> Result<CampaignFile, ConfigError> {
    let text = read_text(path)?;
    parse_file(&text).map_err(|e| e.at(path))
}

/// Why a campaign text was rejected.
#[derive(Debug)]
pub enum ParseError {
    Yaml(String),
    Invalid(Vec<FieldError>),
}

impl ParseError {
    /// The error of the file at `path`.
    pub fn at(self, path: &Path) -> ConfigError {
        match self {
            Self::Yaml(message) => ConfigError::Parse { path: path.to_path_buf(), message },
            Self::Invalid(errors) => ConfigError::Invalid { path: path.to_path_buf(), errors },
        }
    }
}

/// Parse and validate campaign text.
pub fn parse(text: &str) -> Result<Campaign, ParseError> {
    parse_file(text).map(|f| f.campaign)
}

/// Parse and validate campaign text, keeping the resolved file.
pub fn parse_file(text: &str) -> Result<CampaignFile, ParseError> {
    if text.trim().is_empty() {
        return Err(ParseError::Yaml("the file is empty; a campaign needs at least name, chaser, target, disturbance, controllers, sim and bands".into()));
    }
    let raw: RawCampaign = from_yaml(text).map_err(ParseError::Yaml)?;
    validate(&raw).map_err(ParseError::Invalid)
}

/// Deserialize YAML `text`; a refusal is serde-saphyr's message (line, column, snippet),
/// led by the dotted key path of the value refused (`target.position_m: ...`).
fn from_yaml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    let mut path = String::new();
    let value = serde_saphyr::with_deserializer_from_str(text, |d| {
        serde_path_to_error::deserialize(d).map_err(|e| {
            path = e.path().to_string();
            e.into_inner()
        })
    });
    value.map_err(|e| {
        let message = e.to_string();
        let message = message.strip_prefix("error: ").unwrap_or(&message);
        if path.is_empty() || path == "." || path == "?" { message.to_string() } else { format!("{path}: {message}") }
    })
}

/// Validate a resolved campaign as a manifest.json records it (`prox-mc merge`).
pub fn from_resolved(raw: &RawCampaign) -> Result<CampaignFile, Vec<FieldError>> {
    validate(raw)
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

    /// Like `fail`, showing the value as it would be written (JSON flow style).
    fn fail_value(&mut self, field: &str, value: &impl serde::Serialize, rule: impl Into<String>) {
        let value = serde_json::to_string(value).unwrap_or_else(|_| "?".into());
        self.errors.push(FieldError { field: field.into(), value, rule: rule.into() });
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

    fn non_negative(&mut self, field: &str, v: f64) -> f64 {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(field, v, "must be finite and >= 0");
        }
        v
    }

    fn scalar(&mut self, field: &str, raw: &RawScalar) -> Scalar {
        let s = match raw {
            RawScalar::Fixed(v) => Scalar::Fixed(*v),
            RawScalar::Dist(d) => match d {
                RawDist::Normal { mean, std } => Scalar::Normal { mean: *mean, std: *std },
                RawDist::Uniform { min, max } => Scalar::Uniform { min: *min, max: *max },
                RawDist::TruncatedNormal { mean, std, min, max } => {
                    Scalar::TruncatedNormal { mean: *mean, std: *std, min: *min, max: *max }
                }
                RawDist::LogNormal { median, sigma } => Scalar::LogNormal { median: *median, sigma: *sigma },
                RawDist::Choice(values) => Scalar::Choice(values.clone()),
            },
        };
        if let Err(rule) = s.check() {
            self.fail_value(field, raw, rule);
        }
        s
    }

    /// A scalar every draw of which is > 0 (a mass, say), or `>= 0` unless `strict` (a
    /// magnitude).
    fn bounded_scalar(&mut self, field: &str, raw: &RawScalar, strict: bool) -> Scalar {
        let n = self.errors.len();
        let s = self.scalar(field, raw);
        let log_normal = matches!(s, Scalar::LogNormal { .. }); // > 0 though its infimum is 0
        let low = s.lowest();
        let breaks = if strict { low <= 0.0 && !log_normal } else { low < 0.0 };
        if self.errors.len() == n && breaks {
            let op = if strict { ">" } else { ">=" };
            let rule = match s {
                Scalar::Normal { .. } => format!(
                    "must be {op} 0 in every draw; a normal can draw any value, use truncated_normal with min {op} 0 or log_normal"
                ),
                _ => format!("must be {op} 0 in every draw; the smallest possible draw is {low}"),
            };
            self.fail_value(field, raw, rule);
        }
        s
    }

    fn vec3(&mut self, field: &str, raw: &RawVec3) -> Vec3Spec {
        match raw {
            RawVec3::Elements(e) => Vec3Spec::Elements([0, 1, 2].map(|i| self.scalar(&format!("{field}[{i}]"), &e[i]))),
            RawVec3::NormalVector { normal_vector: RawNormalVector { mean, std } } => {
                if mean.iter().any(|x| !x.is_finite()) {
                    self.fail(&format!("{field}.normal_vector.mean"), mean, "every component must be finite");
                }
                if std.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    self.fail(&format!("{field}.normal_vector.std"), std, "every component must be finite and >= 0");
                }
                Vec3Spec::NormalVector { mean: Vector3::from(*mean), std: Vector3::from(*std) }
            }
            RawVec3::Direction { direction: RawDirection::UniformSphere, magnitude } => {
                let magnitude = self.bounded_scalar(&format!("{field}.magnitude"), magnitude, false);
                Vec3Spec::Direction { magnitude }
            }
        }
    }

    /// A scalar-last quaternion, normalised. Norms far from 1 are rejected as typos. A
    /// quaternion already unit to within 4 ulp is kept as written, bit for bit: dividing
    /// by a norm that rounds to 1 +- 1 ulp would move it by an ulp, and a drawn attitude
    /// written back by `replay --as-yaml` must fly to the same bits.
    fn quaternion(&mut self, field: &str, v: [f64; 4]) -> Quaternion<f64> {
        let q = Quaternion::from(Vector4::from(v));
        let norm = q.norm();
        if !(norm.is_finite() && (0.9..=1.1).contains(&norm)) {
            self.fail(field, v, format!("a scalar-last quaternion [q1, q2, q3, s] with norm within 10% of 1 (it is normalised on load); norm is {norm}"));
            return Quaternion::identity();
        }
        if (norm - 1.0).abs() <= 4.0 * f64::EPSILON { q } else { q / norm }
    }

    fn attitude(&mut self, field: &str, raw: &RawAttitude) -> AttitudeSpec {
        match raw {
            RawAttitude::Fixed(q) => AttitudeSpec::Fixed(self.quaternion(field, *q)),
            RawAttitude::UniformSo3 { uniform_so3 } => {
                if !uniform_so3 {
                    self.fail(
                        &format!("{field}.uniform_so3"),
                        false,
                        "must be true; give a quaternion for a fixed attitude",
                    );
                }
                AttitudeSpec::UniformSo3
            }
            RawAttitude::Gaussian { about, angle_std_deg } => {
                let f = format!("{field}.angle_std_deg");
                if !(angle_std_deg.is_finite() && (0.0..=180.0).contains(angle_std_deg)) {
                    self.fail(&f, angle_std_deg, "must be in [0, 180] degrees; for an attitude uniform over all rotations use {uniform_so3: true}");
                }
                AttitudeSpec::Gaussian {
                    about: self.quaternion(&format!("{field}.about"), *about),
                    sigma_rad: angle_std_deg.to_radians(),
                }
            }
            RawAttitude::Within { about, max_angle_deg } => {
                let f = format!("{field}.max_angle_deg");
                if !(max_angle_deg.is_finite() && *max_angle_deg > 0.0 && *max_angle_deg <= 180.0) {
                    self.fail(&f, max_angle_deg, "must be in (0, 180] degrees");
                }
                AttitudeSpec::Within {
                    about: self.quaternion(&format!("{field}.about"), *about),
                    max_rad: max_angle_deg.to_radians(),
                }
            }
        }
    }

    fn tensor(&mut self, field: &str, rows: [[f64; 3]; 3]) -> Option<Inertia> {
        let m = Matrix3::from_fn(|i, j| rows[i][j]);
        match Inertia::new(m) {
            Ok(j) => Some(j),
            Err(e) => {
                self.fail(field, rows, format!("must be the inertia of a rigid body [kg m^2]: it {e}"));
                None
            }
        }
    }

    fn inertia(&mut self, field: &str, raw: &RawInertia) -> Option<InertiaSpec> {
        match raw {
            RawInertia::Fixed(rows) => self.tensor(field, *rows).map(InertiaSpec::Fixed),
            RawInertia::Dispersed(d) => {
                let pct = self.non_negative(&format!("{field}.principal_std_pct"), d.principal_std_pct);
                let deg = self.non_negative(&format!("{field}.axis_std_deg"), d.axis_std_deg);
                let nominal = self.tensor(&format!("{field}.nominal"), d.nominal)?;
                let dispersion = InertiaDispersion { nominal, principal_std_pct: pct, axis_std_deg: deg };
                Some(InertiaSpec::Dispersed { dispersion, scale_with_mass: d.scale_with_mass })
            }
        }
    }

    fn body(
        &mut self,
        name: &str,
        mass: &RawScalar,
        inertia: &RawInertia,
        vectors: [&RawVec3; 3],
        attitude: &RawAttitude,
    ) -> Option<BodySpec> {
        let f = |key: &str| format!("{name}.{key}");
        let mass_kg = self.bounded_scalar(&f("mass_kg"), mass, true);
        let inertia_kgm2 = self.inertia(&f("inertia_kgm2"), inertia);
        let position_m = self.vec3(&f("position_m"), vectors[0]);
        let velocity_m_s = self.vec3(&f("velocity_m_s"), vectors[1]);
        let attitude_q = self.attitude(&f("attitude_q"), attitude);
        let rate_rad_s = self.vec3(&f("rate_rad_s"), vectors[2]);
        Some(BodySpec { mass_kg, inertia_kgm2: inertia_kgm2?, position_m, velocity_m_s, attitude_q, rate_rad_s })
    }

    fn harmonic(
        &mut self,
        path: &str,
        amplitude_key: &str,
        amplitude: &RawVec3,
        freq: &RawScalar,
        phase: &RawScalar,
    ) -> HarmonicSpec {
        HarmonicSpec {
            amplitude: self.vec3(&format!("{path}.{amplitude_key}"), amplitude),
            frequency_rad_s: self.scalar(&format!("{path}.frequency_rad_s"), freq),
            phase_rad: self.scalar(&format!("{path}.phase_rad"), phase),
        }
    }

    /// `sim.traces`: `max_runs` in 1..=MAX_TRACED_RUNS, `step_s` a whole multiple of the
    /// step, and the rows it keeps (every controller of every kept run) within
    /// `sim.max_trace_rows`, the same guard as `prox-mc sim`'s trace.
    fn traces(&mut self, raw: &RawTraces, horizon: f64, step: f64, max_rows: u64, controllers: usize) -> TraceSpec {
        use crate::campaign::{Keep, MAX_TRACED_RUNS};
        if !(1..=MAX_TRACED_RUNS).contains(&raw.max_runs) {
            self.fail("sim.traces.max_runs", raw.max_runs, format!("must be between 1 and {MAX_TRACED_RUNS}"));
        }
        let default = step * (0.1 / step).round().max(1.0);
        let step_s = match raw.step_s {
            Some(v) => self.positive("sim.traces.step_s", v),
            None => default,
        };
        if step_s > 0.0 && step > 0.0 && step_s.is_finite() {
            self.whole_steps(
                "sim.traces.step_s",
                step_s,
                step_s / step,
                format!("must be a whole multiple of sim.step_s = {step} s"),
            );
            let rows = ((horizon / step_s).floor() + 1.0) * raw.max_runs as f64 * controllers as f64;
            if rows > max_rows as f64 {
                self.fail(
                    "sim.traces.step_s",
                    step_s,
                    format!(
                        "keeps {rows} trace rows ({} runs x {controllers} controller(s)); the limit is sim.max_trace_rows = {max_rows}",
                        raw.max_runs
                    ),
                );
            }
        }
        let keep = match raw.keep {
            RawKeep::Failed => Keep::Failed,
            RawKeep::All => Keep::All,
            RawKeep::Sample => Keep::Sample,
        };
        TraceSpec { keep, max_runs: raw.max_runs, step_s }
    }

    /// `ratio` (a duration over the step) is a whole number >= 1; else `field = shown` fails.
    fn whole_steps(&mut self, field: &str, shown: f64, ratio: f64, rule: String) {
        if ratio.is_finite() && ((ratio - ratio.round()).abs() > 1e-6 * ratio.max(1.0) || ratio.round() < 1.0) {
            self.fail(field, shown, rule);
        }
    }

    fn threshold(&mut self, i: usize, t: &RawThreshold, controllers: &[ControllerSpec]) -> Option<Threshold> {
        let field = |key: &str| format!("thresholds[{i}].{key}");
        let controller = match t.controller {
            RawControllerName::Aft => ControllerKind::Aft,
            RawControllerName::PdHinf => ControllerKind::PdHinf,
        };
        let n = self.errors.len();
        if !controllers.iter().any(|c| c.kind() == controller) {
            self.fail(
                &field("controller"),
                controller.name(),
                "names a controller the campaign does not fly (see controllers)",
            );
        }
        for rule in stat_rules(&t.metric, &t.stat) {
            if rule.on_statistic() {
                self.fail(&field("stat"), &t.stat, rule.text());
            } else {
                self.fail(&field("metric"), &t.metric, rule.text());
            }
        }
        let bound = match (t.max, t.min) {
            (Some(max), None) => Bound::Max(self.finite(&field("max"), max)),
            (None, Some(min)) => Bound::Min(self.finite(&field("min"), min)),
            (Some(max), Some(min)) => {
                let shown = format!("max: {max}, min: {min}");
                self.errors.push(FieldError {
                    field: field("max/min"),
                    value: shown,
                    rule: "give exactly one of max and min, not both (a range is two thresholds)".into(),
                });
                Bound::Max(f64::NAN)
            }
            (None, None) => {
                self.errors.push(FieldError {
                    field: field("max/min"),
                    value: "neither".into(),
                    rule: "give exactly one of max and min".into(),
                });
                Bound::Max(f64::NAN)
            }
        };
        let confidence = t.confidence.map(|level| {
            let open_unit = |v: f64| v > 0.0 && v < 1.0;
            if !open_unit(level) {
                self.fail(&field("confidence"), level, "must be strictly between 0 and 1, e.g. 0.95");
            }
            if let Some(rule) = crate::gates::confidence_rule(&t.stat, bound) {
                self.fail(&field("confidence"), level, format!("does not apply to stat {}: {rule}", t.stat));
            }
            let fraction = t.stat == "settled_fraction" || t.stat == "clear_fraction";
            if let (true, Bound::Max(m) | Bound::Min(m)) = (fraction, bound)
                && !open_unit(m)
            {
                let key = if matches!(bound, Bound::Max(_)) { "max" } else { "min" };
                self.fail(
                    &field(key),
                    m,
                    "with confidence, a fraction's limit must be strictly between 0 and 1 (no number of runs shows a fraction of exactly 0 or 1)",
                );
            }
            if let Some(cov) = t.coverage {
                if !(t.stat == "max" || t.stat == "min") {
                    self.fail(&field("coverage"), cov, "applies only to stat max or min (a quantile's coverage is its p)");
                } else if !open_unit(cov) {
                    self.fail(&field("coverage"), cov, "must be strictly between 0 and 1, e.g. 0.99");
                }
            }
            GateConfidence {
                level,
                coverage: t.coverage,
                undecided_passes: t.undecided == Some(RawUndecided::Pass),
            }
        });
        if t.confidence.is_none() {
            if let Some(cov) = t.coverage {
                self.fail(
                    &field("coverage"),
                    cov,
                    "needs confidence: the coverage of a max or min is claimed at a confidence",
                );
            }
            if let Some(u) = t.undecided {
                self.fail(
                    &field("undecided"),
                    format!("{u:?}").to_lowercase(),
                    "needs confidence: a gate without one is never undecided",
                );
            }
        }
        (self.errors.len() == n).then(|| Threshold {
            controller,
            metric: t.metric.clone(),
            stat: t.stat.clone(),
            bound,
            confidence,
        })
    }
}

fn validate(raw: &RawCampaign) -> Result<CampaignFile, Vec<FieldError>> {
    let mut c = Checker::default();

    let name_ok = !raw.name.is_empty()
        && !raw.name.starts_with('.')
        && raw.name.chars().all(|ch| ch.is_ascii_alphanumeric() || "_-.".contains(ch));
    if !name_ok {
        c.fail("name", &raw.name, "must be non-empty, not start with '.', and use only letters, digits, '_', '-' and '.' (it names the output directory)");
    }
    match raw.runs {
        RawRuns::Fixed(n) if !(1..=MAX_RUNS).contains(&n) => {
            c.fail("runs", n, format!("must be between 1 and {MAX_RUNS}"));
        }
        RawRuns::Fixed(_) => {}
        RawRuns::Until(u) => match u.max {
            None => c.fail(
                "runs.max",
                "missing",
                "runs.until needs runs.max: the most runs to fly when the gates stay undecided",
            ),
            Some(m) if !(CHUNK_RUNS..=MAX_RUNS).contains(&m) => c.fail(
                "runs.max",
                m,
                format!(
                    "must be between {CHUNK_RUNS} and {MAX_RUNS}: the gates are looked at after each chunk of {CHUNK_RUNS} runs, so max must hold at least one"
                ),
            ),
            Some(_) => {}
        },
    }

    let ch = &raw.chaser;
    let chaser = c.body(
        "chaser",
        &ch.mass_kg,
        &ch.inertia_kgm2,
        [&ch.position_m, &ch.velocity_m_s, &ch.rate_rad_s],
        &ch.attitude_q,
    );
    let tg = &raw.target;
    let target = c.body(
        "target",
        &tg.mass_kg,
        &tg.inertia_kgm2,
        [&tg.position_m, &tg.velocity_m_s, &tg.rate_rad_s],
        &tg.attitude_q,
    );
    let docking_offset_m = c.vec3("target.docking_offset_m", &tg.docking_offset_m);

    let d = &raw.disturbance;
    let disturbance_model = match d.model {
        RawDisturbanceModel::StateDependent => DisturbanceModel::StateDependent,
        RawDisturbanceModel::Bounded => DisturbanceModel::Bounded,
    };
    let force = c.harmonic(
        "disturbance.force",
        "amplitude_n",
        &d.force.amplitude_n,
        &d.force.frequency_rad_s,
        &d.force.phase_rad,
    );
    let torque = c.harmonic(
        "disturbance.torque",
        "amplitude_nm",
        &d.torque.amplitude_nm,
        &d.torque.frequency_rad_s,
        &d.torque.phase_rad,
    );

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
        controllers.push(ControllerSpec::PdHinf { gains: PdHinfGains::from(&pd.gains) });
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
    let step = c.positive("sim.step_s", s.step_s.unwrap_or(DEFAULT_STEP_S));
    // A rule broken by the default step says so, since the file does not show it.
    let defaulted = match s.step_s {
        None => format!(" (sim.step_s is not set: the default {} ms)", DEFAULT_STEP_S * 1e3),
        Some(_) => String::new(),
    };
    let window = c.positive("sim.final_window_s", s.final_window_s);
    let default_trace = step * (0.01 / step).round().max(1.0);
    let trace_step = match s.trace_step_s {
        Some(t) => c.positive("sim.trace_step_s", t),
        None => default_trace,
    };
    if horizon > 0.0 && step > 0.0 && horizon.is_finite() && step.is_finite() {
        let n = horizon / step;
        if n > 1e9 {
            c.fail("sim.step_s", step, format!("gives {n:.3e} steps over the horizon; the limit is 1e9{defaulted}"));
        } else {
            let rule = format!("must divide sim.horizon_s = {horizon} s into a whole number of steps{defaulted}");
            c.whole_steps("sim.step_s", step, n, rule);
        }
        let rule = || format!("must be a whole multiple of sim.step_s = {step} s{defaulted}");
        c.whole_steps("sim.final_window_s", window, window / step, rule());
        c.whole_steps("sim.trace_step_s", trace_step, trace_step / step, rule());
        if trace_step > 0.0 && trace_step.is_finite() {
            let rows = (horizon / trace_step).floor() + 1.0;
            if rows > s.max_trace_rows as f64 {
                c.fail(
                    "sim.trace_step_s",
                    trace_step,
                    format!(
                        "gives {rows} trace rows per controller; the limit is sim.max_trace_rows = {}",
                        s.max_trace_rows
                    ),
                );
            }
        }
        // With flight software the adaptive laws are not RK4 states: their update is the
        // exact exponential one, stable at any period (sim::sampled).
        for spec in controllers.iter().filter(|_| raw.flight_software.is_none()) {
            if let Some((h_max, law)) = spec.max_stable_step()
                && step > h_max
            {
                c.fail(
                    "sim.step_s",
                    step,
                    format!(
                        "exceeds the RK4 stability limit {:.4} ms of the {} controller's stiffest adaptive law ({law}): RK4 is stable for a leakage rate lambda only when step * lambda <= 2.785{defaulted}",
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
    let traces = s.traces.as_ref().map(|t| c.traces(t, horizon, step, s.max_trace_rows, controllers.len()));
    let hardware = c.hardware(raw.flight_software.as_ref(), raw.actuators.as_ref(), raw.navigation.as_ref(), step);
    let safety = raw.safety.as_ref().map(|s| c.safety(s));
    if let Some(name) = &raw.success_parameter {
        let sections = crate::scenario::section_param_names(&hardware, safety.is_some());
        let known = crate::scenario::PARAM_NAMES.iter().chain(&sections).any(|p| p == name)
            || crate::sensitivity::DERIVED.iter().any(|(d, _)| d == name);
        if !known {
            c.fail(
                "success_parameter",
                name,
                "must be a p_* column of runs.parquet (e.g. p_target_mass_kg) or a derived parameter: target_rate_norm_rad_s, chaser_rate_norm_rad_s, separation0_m, attitude_offset0_deg",
            );
        }
    }
    let thresholds: Vec<Threshold> =
        raw.thresholds.iter().enumerate().filter_map(|(i, t)| c.threshold(i, t, &controllers)).collect();
    if raw.runs.until_decided() {
        if raw.thresholds.is_empty() {
            c.fail("runs.until", "decided", "needs thresholds to decide: the campaign has none");
        }
        for (i, t) in raw.thresholds.iter().enumerate() {
            if t.confidence.is_none() {
                c.fail(
                    &format!("thresholds[{i}].confidence"),
                    "missing",
                    "runs.until: decided needs a confidence on every threshold (a point estimate is never decided before the last run)",
                );
            }
        }
    }

    match (chaser, target) {
        (Some(chaser), Some(target)) if c.errors.is_empty() => Ok(CampaignFile {
            campaign: Campaign {
                name: raw.name.clone(),
                description: raw.description.clone(),
                runs: raw.runs.max(),
                until_decided: raw.runs.until_decided(),
                seed: raw.seed,
                spec: ScenarioSpec {
                    chaser,
                    target,
                    docking_offset_m,
                    disturbance_model,
                    force,
                    torque,
                    hardware,
                    safety,
                },
                controllers,
                sim: SimOptions { horizon_s: horizon, step_s: step, final_window_s: window, bands, divergence },
                trace_step_s: trace_step,
                traces,
                thresholds,
                success_parameter: raw.success_parameter.clone(),
            },
            resolved: {
                let mut resolved = raw.clone();
                resolved.sim.step_s = Some(step);
                resolved.sim.trace_step_s = Some(trace_step);
                if let (Some(t), Some(spec)) = (&mut resolved.sim.traces, traces) {
                    t.step_s = Some(spec.step_s);
                }
                resolved
            },
        }),
        _ => Err(c.errors),
    }
}

/// The JSON Schema of the campaign format, derived from the same serde structs that read it.
pub fn json_schema() -> String {
    schema::text(&schema::campaign())
}
