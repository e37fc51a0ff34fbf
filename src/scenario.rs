//! The concrete inputs of one run: every value the truth model and the controllers apply,
//! the distributions it is drawn from, and the options of the simulation.

use crate::dynamics::{BodyState, Disturbance, DisturbanceModel, Harmonic, MassProperties};
use crate::hardware::{Hardware, HardwareSpec};
use crate::safety::{Safety, SafetySpec};
use crate::sampling::{AttitudeSpec, InertiaSpec, Scalar, Vec3Spec};
use nalgebra::Vector3;

/// Everything the truth model of one run applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// true chaser mass and inertia (hidden from the AFT controller)
    pub chaser: MassProperties,
    /// true target mass and inertia (hidden from both controllers)
    pub target: MassProperties,
    /// chaser state at t = 0
    pub chaser0: BodyState,
    /// target state at t = 0
    pub target0: BodyState,
    /// [m] docking offset `p_t`, target frame; known to the chaser
    pub docking_offset_t_m: Vector3<f64>,
    /// external disturbance on the chaser
    pub disturbance: Disturbance,
    /// flight software, actuators and navigation (all `None`: the paper's ideal loop)
    pub hardware: Hardware,
    /// the keep-out sphere and the approach corridor the run is scored against
    pub safety: Safety,
}

/// The settling bands, one per error, in that error's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bands {
    /// [-] attitude error, vector part of `Q_e`
    pub q_e: f64,
    /// [rad/s]
    pub w_e_rad_s: f64,
    /// [m]
    pub r_e_m: f64,
    /// [m/s]
    pub v_e_m_s: f64,
}

/// Sanity bounds past which a run is declared `diverged`: far outside anything a
/// proximity manoeuvre reaches, they only catch a loop that has gone unstable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DivergenceBounds {
    /// [m] bound on `|r_e|`
    pub r_e_m: f64,
    /// [m/s] bound on `|v_e|`
    pub v_e_m_s: f64,
    /// [rad/s] bound on `|w_e|`
    pub w_e_rad_s: f64,
}

impl Default for DivergenceBounds {
    fn default() -> Self {
        Self { r_e_m: 1.0e4, v_e_m_s: 1.0e3, w_e_rad_s: 50.0 }
    }
}

/// How a run is flown and scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// [s] simulated duration
    pub horizon_s: f64,
    /// [s] fixed RK4 step; `horizon_s / step_s` is a whole number
    pub step_s: f64,
    /// [s] length of the final window of the steady-state metrics
    pub final_window_s: f64,
    pub bands: Bands,
    pub divergence: DivergenceBounds,
}

impl SimOptions {
    /// Number of integration steps over the horizon.
    pub fn steps(&self) -> usize {
        (self.horizon_s / self.step_s).round() as usize
    }
}

/// The distributions of one rigid body's parameters and initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct BodySpec {
    /// [kg]
    pub mass_kg: Scalar,
    /// [kg m^2] about the mass centre, body frame
    pub inertia_kgm2: InertiaSpec,
    /// [m] inertial position, body-frame components
    pub position_m: Vec3Spec,
    /// [m/s] inertial velocity, body-frame components
    pub velocity_m_s: Vec3Spec,
    /// scalar-last, body to inertial
    pub attitude_q: AttitudeSpec,
    /// [rad/s] body rate, body frame
    pub rate_rad_s: Vec3Spec,
}

/// The distributions of one harmonic disturbance shape.
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicSpec {
    pub amplitude: Vec3Spec,
    pub frequency_rad_s: Scalar,
    pub phase_rad: Scalar,
}

/// Everything a campaign disperses: the distributions a [`Scenario`] is drawn from.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioSpec {
    pub chaser: BodySpec,
    pub target: BodySpec,
    /// [m] `p_t`, target frame
    pub docking_offset_m: Vec3Spec,
    pub disturbance_model: DisturbanceModel,
    /// [N] force harmonic
    pub force: HarmonicSpec,
    /// [N m] torque harmonic
    pub torque: HarmonicSpec,
    /// the optional `flight_software:`, `actuators:` and `navigation:` sections
    pub hardware: HardwareSpec,
    /// the optional `safety:` section (`None`: the defaults of `crate::safety`)
    pub safety: Option<SafetySpec>,
}

/// Why a run's scenario could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct SampleError {
    pub path: String,
    pub reason: String,
}

impl BodySpec {
    fn draw(&self, seed: u64, run: u64, body: &str) -> Result<(MassProperties, BodyState), SampleError> {
        let path = |key: &str| format!("{body}.{key}");
        // The mass is drawn before the inertia, whose `scale_with_mass` needs the ratio.
        let mass_kg = self.mass_kg.draw(seed, run, &path("mass_kg"));
        let ratio = mass_kg / self.mass_kg.center();
        let inertia = self
            .inertia_kgm2
            .draw(seed, run, &path("inertia_kgm2"), ratio)
            .map_err(|e| SampleError { path: path("inertia_kgm2"), reason: format!("drawn inertia {e}") })?;
        let state = BodyState {
            r_b: self.position_m.draw(seed, run, &path("position_m")),
            v_b: self.velocity_m_s.draw(seed, run, &path("velocity_m_s")),
            q_bi: self.attitude_q.draw(seed, run, &path("attitude_q")),
            w_b: self.rate_rad_s.draw(seed, run, &path("rate_rad_s")),
        };
        Ok((MassProperties { mass_kg, inertia }, state))
    }

    fn nominal(&self, body: &str, missing: &mut Vec<String>) -> (MassProperties, BodyState) {
        let mut vec = |key: &str, v: &Vec3Spec| {
            v.center().unwrap_or_else(|| {
                missing.push(format!("{body}.{key}"));
                Vector3::zeros()
            })
        };
        let r_b = vec("position_m", &self.position_m);
        let v_b = vec("velocity_m_s", &self.velocity_m_s);
        let w_b = vec("rate_rad_s", &self.rate_rad_s);
        let q_bi = self.attitude_q.center().unwrap_or_else(|| {
            missing.push(format!("{body}.attitude_q"));
            nalgebra::Quaternion::identity()
        });
        (
            MassProperties { mass_kg: self.mass_kg.center(), inertia: self.inertia_kgm2.center() },
            BodyState { r_b, v_b, q_bi, w_b },
        )
    }
}

impl HarmonicSpec {
    /// `path` is `disturbance.force` or `disturbance.torque`; `amplitude_key` the unit-named key.
    fn draw(&self, seed: u64, run: u64, path: &str, amplitude_key: &str) -> Harmonic {
        Harmonic {
            amplitude: self.amplitude.draw(seed, run, &format!("{path}.{amplitude_key}")),
            frequency_rad_s: self.frequency_rad_s.draw(seed, run, &format!("{path}.frequency_rad_s")),
            phase_rad: self.phase_rad.draw(seed, run, &format!("{path}.phase_rad")),
        }
    }
}

impl ScenarioSpec {
    /// The scenario of run `run`. Each parameter is drawn from its own stream, keyed by
    /// (seed, run, YAML path), e.g. `chaser.mass_kg`, `chaser.position_m[2]`,
    /// `disturbance.force.amplitude_n[0]`; so no draw depends on which others exist.
    pub fn draw(&self, seed: u64, run: u64) -> Result<Scenario, SampleError> {
        let (chaser, chaser0) = self.chaser.draw(seed, run, "chaser")?;
        let (target, target0) = self.target.draw(seed, run, "target")?;
        let docking_offset_t_m = self.docking_offset_m.draw(seed, run, "target.docking_offset_m");
        let scenario = Scenario {
            chaser,
            target,
            chaser0,
            target0,
            docking_offset_t_m,
            disturbance: Disturbance {
                model: self.disturbance_model,
                force: self.force.draw(seed, run, "disturbance.force", "amplitude_n"),
                torque: self.torque.draw(seed, run, "disturbance.torque", "amplitude_nm"),
            },
            hardware: self.hardware.draw(seed, run, false),
            safety: self.safety(seed, run, &docking_offset_t_m, false),
        };
        // Validation keeps every distribution in its domain, but an extreme one can still
        // overflow (a log-normal with a huge sigma, say): such a run is not flown.
        let params = scenario.params();
        if let Some(k) = params.iter().position(|v| !v.is_finite()) {
            return Err(SampleError { path: PARAM_NAMES[k].clone(), reason: format!("drew {}", params[k]) });
        }
        let sections = self.section_values(&scenario);
        if let Some(k) = sections.iter().position(|v| v.is_nan()) {
            return Err(SampleError {
                path: self.section_param_names()[k].clone(),
                reason: format!("drew {}", sections[k]),
            });
        }
        for (body, mass) in
            [("p_chaser_mass_kg", scenario.chaser.mass_kg), ("p_target_mass_kg", scenario.target.mass_kg)]
        {
            if mass <= 0.0 {
                return Err(SampleError { path: body.into(), reason: format!("drew a mass of {mass} kg") });
            }
        }
        Ok(scenario)
    }

    /// The nominal scenario (every distribution at its centre, see
    /// [`Scalar::center`]; its navigation noise is run 0's of `seed`), or the paths of the parameters that have no nominal value
    /// (`uniform_so3` attitudes, `uniform_sphere` directions).
    pub fn nominal(&self, seed: u64) -> Result<Scenario, Vec<String>> {
        let mut missing = Vec::new();
        let (chaser, chaser0) = self.chaser.nominal("chaser", &mut missing);
        let (target, target0) = self.target.nominal("target", &mut missing);
        let docking = self.docking_offset_m.center().unwrap_or_else(|| {
            missing.push("target.docking_offset_m".into());
            Vector3::zeros()
        });
        let harmonic = |h: &HarmonicSpec, path: &str, missing: &mut Vec<String>| Harmonic {
            amplitude: h.amplitude.center().unwrap_or_else(|| {
                missing.push(path.to_string());
                Vector3::zeros()
            }),
            frequency_rad_s: h.frequency_rad_s.center(),
            phase_rad: h.phase_rad.center(),
        };
        let force = harmonic(&self.force, "disturbance.force.amplitude_n", &mut missing);
        let torque = harmonic(&self.torque, "disturbance.torque.amplitude_nm", &mut missing);
        if !missing.is_empty() {
            return Err(missing);
        }
        Ok(Scenario {
            chaser,
            target,
            chaser0,
            target0,
            docking_offset_t_m: docking,
            disturbance: Disturbance { model: self.disturbance_model, force, torque },
            hardware: self.hardware.draw(seed, 0, true),
            safety: self.safety(seed, 0, &docking, true),
        })
    }

    /// Run `run`'s safety parameters for docking offset `p_t_t` [m].
    fn safety(&self, seed: u64, run: u64, p_t_t: &Vector3<f64>, nominal: bool) -> Safety {
        self.safety.as_ref().map_or_else(|| Safety::default_for(p_t_t), |s| s.draw(seed, run, p_t_t, nominal))
    }

    /// The `p_*` columns of the optional sections, after those of [`PARAM_NAMES`]: the
    /// hardware's ([`HardwareSpec::param_names`]), then `safety:`'s when it is given
    /// (`crate::safety::PARAM_NAMES`). Empty for a campaign with none of them.
    pub fn section_param_names(&self) -> Vec<String> {
        section_param_names(&self.hardware, self.safety.is_some())
    }

    /// The values `scenario` applied, in the order of [`ScenarioSpec::section_param_names`].
    pub fn section_values(&self, scenario: &Scenario) -> Vec<f64> {
        let mut values = self.hardware.values(&scenario.hardware);
        if self.safety.is_some() {
            values.extend(SafetySpec::values(&scenario.safety));
        }
        values
    }
}

/// [`ScenarioSpec::section_param_names`] of the given hardware, with or without `safety:`.
pub fn section_param_names(hardware: &HardwareSpec, safety: bool) -> Vec<String> {
    let mut names = hardware.param_names();
    if safety {
        names.extend(crate::safety::PARAM_NAMES.map(String::from));
    }
    names
}

/// Number of applied values of a scenario written as `p_*` columns.
pub const N_PARAMS: usize = 2 * 20 + 3 + 2 * 5;

/// Names of the `p_*` columns: the YAML path with `.` as `_`, and vector components
/// numbered from 1 (`p_chaser_position_m_1`); quaternions are `_1.._4` scalar-last, and
/// inertia components `_11, _22, _33, _23, _13, _12` (the order of `theta`).
pub static PARAM_NAMES: std::sync::LazyLock<[String; N_PARAMS]> = std::sync::LazyLock::new(|| {
    let mut names = Vec::with_capacity(N_PARAMS);
    for body in ["chaser", "target"] {
        names.push(format!("p_{body}_mass_kg"));
        for c in ["11", "22", "33", "23", "13", "12"] {
            names.push(format!("p_{body}_inertia_kgm2_{c}"));
        }
        for (key, n) in [("position_m", 3), ("velocity_m_s", 3), ("attitude_q", 4), ("rate_rad_s", 3)] {
            for i in 1..=n {
                names.push(format!("p_{body}_{key}_{i}"));
            }
        }
    }
    for i in 1..=3 {
        names.push(format!("p_target_docking_offset_m_{i}"));
    }
    for (part, unit) in [("force", "amplitude_n"), ("torque", "amplitude_nm")] {
        for i in 1..=3 {
            names.push(format!("p_disturbance_{part}_{unit}_{i}"));
        }
        names.push(format!("p_disturbance_{part}_frequency_rad_s"));
        names.push(format!("p_disturbance_{part}_phase_rad"));
    }
    names.try_into().expect("N_PARAMS matches the names")
});

impl Scenario {
    /// Every value this scenario applies, in the order of [`PARAM_NAMES`].
    pub fn params(&self) -> [f64; N_PARAMS] {
        let mut out = [0.0; N_PARAMS];
        let mut i = 0;
        let mut push = |v: f64| {
            out[i] = v;
            i += 1;
        };
        for (mp, x) in [(&self.chaser, &self.chaser0), (&self.target, &self.target0)] {
            push(mp.mass_kg);
            mp.inertia.theta().iter().for_each(|&v| push(v));
            x.r_b.iter().chain(x.v_b.iter()).for_each(|&v| push(v));
            x.q_bi.coords.iter().for_each(|&v| push(v));
            x.w_b.iter().for_each(|&v| push(v));
        }
        self.docking_offset_t_m.iter().for_each(|&v| push(v));
        for h in [&self.disturbance.force, &self.disturbance.torque] {
            h.amplitude.iter().for_each(|&v| push(v));
            push(h.frequency_rad_s);
            push(h.phase_rad);
        }
        out
    }
}
