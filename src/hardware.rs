//! The real vehicle around the controllers (issue 16): sampled-data flight software,
//! actuator limits and navigation errors. Each section is optional; with none of them the
//! loop is the paper's ideal one (`crate::sim`), and with `flight_software` it is the
//! sampled-data loop of `crate::sim::sampled`.
//!
//! Like the scenario, every number here is drawn per run from its own keyed stream, named
//! by its YAML path (`actuators.force_limit_n[0]`, `navigation.relative_position_m.bias`),
//! and written to runs.parquet as a `p_*` column of that path. The navigation noise is
//! drawn inside the flight, from the stream of (seed, run, channel path + `.noise`) at
//! ChaCha stream number = the control instant's index, so one sample never depends on
//! how many others were drawn, on the lane group, the thread or the shard.

use crate::sampling::{Scalar, Stream, Vec3Spec, stream};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand_distr::{Distribution, StandardNormal};

/// `flight_software:` as distributions.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightSoftwareSpec {
    /// [Hz] control rate; every value it can draw has a period that is a whole number of
    /// `sim.step_s` (validated)
    pub rate_hz: Scalar,
    /// [s] measurement-to-actuation latency, a whole number of `sim.step_s` in every draw
    pub latency_s: Scalar,
}

/// `actuators:` as distributions. Every vector is chaser-body components.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorSpec {
    /// [N] per-axis force limit, > 0 in every draw
    pub force_limit_n: Vec3Spec,
    /// [N m] per-axis torque limit, > 0 in every draw
    pub torque_limit_nm: Vec3Spec,
    /// [N] optional limit on `|f|`
    pub force_norm_limit_n: Option<Scalar>,
    /// [N m] optional limit on `|tau|`
    pub torque_norm_limit_nm: Option<Scalar>,
    /// [s] first-order lag time constant of the applied wrench (0: none)
    pub lag_s: Scalar,
    /// [-] per-axis scale-factor error `e`: the axis delivers `(1 + e)` times its command
    pub force_scale_error: Vec3Spec,
    /// [-] per-axis torque scale-factor error
    pub torque_scale_error: Vec3Spec,
    /// [deg] rotation vector of the force misalignment (commanded to delivered)
    pub force_misalignment_deg: Vec3Spec,
    /// [deg] rotation vector of the torque misalignment
    pub torque_misalignment_deg: Vec3Spec,
}

/// The six measured quantities of Assumption 2 that navigation corrupts, in the order of
/// [`Navigation::channels`]: `(YAML key, what it corrupts)`.
pub const CHANNELS: [(&str, &str); 6] = [
    ("relative_position_m", "r_e [m], chaser frame"),
    ("relative_velocity_m_s", "v_e [m/s], chaser frame"),
    ("relative_attitude_deg", "Q_e, by a small rotation whose rotation vector [deg] is the error"),
    ("relative_rate_rad_s", "w_e [rad/s], chaser frame"),
    ("chaser_rate_rad_s", "w [rad/s], chaser frame"),
    ("chaser_velocity_m_s", "v [m/s], chaser frame"),
];

/// One navigation channel as distributions: a white Gaussian noise of per-axis standard
/// deviation `noise_std` (drawn per run, then fixed) plus a constant bias drawn per run.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSpec {
    /// per-axis 1-sigma of the white noise, in the channel's unit, >= 0 in every draw
    pub noise_std: Vec3Spec,
    /// the constant bias, in the channel's unit
    pub bias: Vec3Spec,
}

/// `navigation:` as distributions: the channels given, by index into [`CHANNELS`].
#[derive(Debug, Clone, PartialEq)]
pub struct NavigationSpec {
    pub channels: Vec<(usize, ChannelSpec)>,
    /// the run whose noise streams every run draws from (`navigation.noise_run`);
    /// `None`: each run its own
    pub noise_run: Option<u64>,
}

/// The three optional sections.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HardwareSpec {
    pub flight_software: Option<FlightSoftwareSpec>,
    pub actuators: Option<ActuatorSpec>,
    pub navigation: Option<NavigationSpec>,
}

/// The flight software of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightSoftware {
    /// [Hz]
    pub rate_hz: f64,
    /// [s]
    pub latency_s: f64,
}

impl FlightSoftware {
    /// The control period and the latency in whole steps of `step_s` [s] (validation
    /// guarantees both are whole).
    pub fn schedule(&self, step_s: f64) -> Schedule {
        Schedule {
            period_steps: ((1.0 / self.rate_hz) / step_s).round().max(1.0) as usize,
            latency_steps: (self.latency_s / step_s).round() as usize,
        }
    }
}

/// When the flight software acts, in integration steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// steps per control period `P`
    pub period_steps: usize,
    /// steps of latency `L`: the command of instant `t_k` uses the measurement of `t_k - L`
    pub latency_steps: usize,
}

/// The actuators of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuators {
    /// [N]
    pub force_limit_n: Vector3<f64>,
    /// [N m]
    pub torque_limit_nm: Vector3<f64>,
    /// [N] `inf` when there is none
    pub force_norm_limit_n: f64,
    /// [N m] `inf` when there is none
    pub torque_norm_limit_nm: f64,
    /// [s]
    pub lag_s: f64,
    pub force_scale_error: Vector3<f64>,
    pub torque_scale_error: Vector3<f64>,
    /// [deg]
    pub force_misalignment_deg: Vector3<f64>,
    /// [deg]
    pub torque_misalignment_deg: Vector3<f64>,
}

/// What one actuator set delivers of a command, and whether it saturated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delivered {
    /// the delivered vector, after misalignment, scale and saturation
    pub value: Vector3<f64>,
    /// true when an axis or the norm was at its limit
    pub saturated: bool,
}

/// One actuator set (the thrusters, or the torquers): misalignment, then scale, then
/// per-axis saturation, then the norm limit. The delivered vector never exceeds a limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorSet {
    /// commanded to delivered rotation, `None` for no misalignment (the exact identity)
    rotation: Option<Matrix3<f64>>,
    /// `1 + e` per axis, `None` for no scale error
    scale: Option<Vector3<f64>>,
    limit: Vector3<f64>,
    norm_limit: f64,
}

impl ActuatorSet {
    fn new(limit: Vector3<f64>, norm_limit: f64, scale_error: Vector3<f64>, misalignment_deg: Vector3<f64>) -> Self {
        let rotation = (misalignment_deg != Vector3::zeros()).then(|| {
            *UnitQuaternion::from_scaled_axis(misalignment_deg.map(f64::to_radians)).to_rotation_matrix().matrix()
        });
        let scale = (scale_error != Vector3::zeros()).then(|| scale_error.add_scalar(1.0));
        Self { rotation, scale, limit, norm_limit }
    }

    /// What the set delivers of `command` (chaser body frame).
    pub fn deliver(&self, command: &Vector3<f64>) -> Delivered {
        let mut v = *command;
        if let Some(r) = &self.rotation {
            v = r * v;
        }
        if let Some(s) = &self.scale {
            v.component_mul_assign(s);
        }
        let mut saturated = false;
        for i in 0..3 {
            if v[i].abs() > self.limit[i] {
                saturated = true;
                v[i] = self.limit[i].copysign(v[i]);
            }
        }
        let norm = v.norm();
        if norm > self.norm_limit {
            saturated = true;
            v *= self.norm_limit / norm;
        }
        Delivered { value: v, saturated }
    }
}

impl Actuators {
    /// The thrusters and the torquers.
    pub fn sets(&self) -> (ActuatorSet, ActuatorSet) {
        (
            ActuatorSet::new(
                self.force_limit_n,
                self.force_norm_limit_n,
                self.force_scale_error,
                self.force_misalignment_deg,
            ),
            ActuatorSet::new(
                self.torque_limit_nm,
                self.torque_norm_limit_nm,
                self.torque_scale_error,
                self.torque_misalignment_deg,
            ),
        )
    }
}

/// One navigation channel of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Channel {
    pub noise_std: Vector3<f64>,
    pub bias: Vector3<f64>,
}

impl Channel {
    /// A channel that changes nothing: it is skipped, so zero noise is bit for bit no
    /// navigation.
    pub fn is_null(&self) -> bool {
        self.noise_std == Vector3::zeros() && self.bias == Vector3::zeros()
    }
}

/// The navigation of one run: the six channels (null where not given) and the key of
/// the run's noise streams.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Navigation {
    pub channels: [Channel; 6],
    pub seed: u64,
    pub run: u64,
}

impl Navigation {
    /// The noise streams of the run, one per channel (keyed by its path; the sample index
    /// selects the ChaCha stream number, see [`NoiseStreams::sample`]).
    pub fn streams(&self) -> NoiseStreams {
        NoiseStreams {
            rngs: std::array::from_fn(|c| stream(self.seed, self.run, &format!("navigation.{}.noise", CHANNELS[c].0))),
        }
    }
}

/// The per-channel noise streams of one run.
pub struct NoiseStreams {
    rngs: [Stream; 6],
}

impl NoiseStreams {
    /// The standard-normal 3-vector of channel `c` at sample `index`: ChaCha stream
    /// number `index` of the channel's key, from its start. A pure function of (seed,
    /// run, channel, index).
    pub fn sample(&mut self, c: usize, index: u64) -> Vector3<f64> {
        let rng = &mut self.rngs[c];
        rng.set_stream(index);
        rng.set_word_pos(0);
        Vector3::from_fn(|_, _| <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng))
    }
}

/// The hardware of one run: what each given section applied.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Hardware {
    pub flight_software: Option<FlightSoftware>,
    pub actuators: Option<Actuators>,
    pub navigation: Option<Navigation>,
}

fn centre_vec(v: &Vec3Spec) -> Vector3<f64> {
    // validation refuses the forms without a centre (uniform directions) in these sections
    v.center().unwrap_or_else(Vector3::zeros)
}

impl HardwareSpec {
    /// True when the loop is the paper's ideal one.
    pub fn is_ideal(&self) -> bool {
        self.flight_software.is_none()
    }

    /// Draw run `run`'s hardware (`nominal`: every distribution at its centre).
    pub fn draw(&self, seed: u64, run: u64, nominal: bool) -> Hardware {
        let scalar = |s: &Scalar, path: &str| if nominal { s.center() } else { s.draw(seed, run, path) };
        let vec = |v: &Vec3Spec, path: &str| if nominal { centre_vec(v) } else { v.draw(seed, run, path) };
        Hardware {
            flight_software: self.flight_software.as_ref().map(|f| FlightSoftware {
                rate_hz: scalar(&f.rate_hz, "flight_software.rate_hz"),
                latency_s: scalar(&f.latency_s, "flight_software.latency_s"),
            }),
            actuators: self.actuators.as_ref().map(|a| Actuators {
                force_limit_n: vec(&a.force_limit_n, "actuators.force_limit_n"),
                torque_limit_nm: vec(&a.torque_limit_nm, "actuators.torque_limit_nm"),
                force_norm_limit_n: a
                    .force_norm_limit_n
                    .as_ref()
                    .map_or(f64::INFINITY, |s| scalar(s, "actuators.force_norm_limit_n")),
                torque_norm_limit_nm: a
                    .torque_norm_limit_nm
                    .as_ref()
                    .map_or(f64::INFINITY, |s| scalar(s, "actuators.torque_norm_limit_nm")),
                lag_s: scalar(&a.lag_s, "actuators.lag_s"),
                force_scale_error: vec(&a.force_scale_error, "actuators.force_scale_error"),
                torque_scale_error: vec(&a.torque_scale_error, "actuators.torque_scale_error"),
                force_misalignment_deg: vec(&a.force_misalignment_deg, "actuators.force_misalignment_deg"),
                torque_misalignment_deg: vec(&a.torque_misalignment_deg, "actuators.torque_misalignment_deg"),
            }),
            navigation: self.navigation.as_ref().map(|n| {
                let mut channels = [Channel::default(); 6];
                for (c, spec) in &n.channels {
                    let path = |key: &str| format!("navigation.{}.{key}", CHANNELS[*c].0);
                    channels[*c] = Channel {
                        noise_std: vec(&spec.noise_std, &path("noise_std")),
                        bias: vec(&spec.bias, &path("bias")),
                    };
                }
                Navigation { channels, seed, run: n.noise_run.unwrap_or(run) }
            }),
        }
    }

    /// Names of the `p_*` columns of the given sections, in the order of
    /// [`HardwareSpec::values`]: the YAML path with `.` as `_`, components numbered from 1.
    pub fn param_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        let vec = |names: &mut Vec<String>, path: &str| (1..=3).for_each(|i| names.push(format!("p_{path}_{i}")));
        if self.flight_software.is_some() {
            names.push("p_flight_software_rate_hz".into());
            names.push("p_flight_software_latency_s".into());
        }
        if let Some(a) = &self.actuators {
            vec(&mut names, "actuators_force_limit_n");
            vec(&mut names, "actuators_torque_limit_nm");
            if a.force_norm_limit_n.is_some() {
                names.push("p_actuators_force_norm_limit_n".into());
            }
            if a.torque_norm_limit_nm.is_some() {
                names.push("p_actuators_torque_norm_limit_nm".into());
            }
            names.push("p_actuators_lag_s".into());
            for key in ["force_scale_error", "torque_scale_error", "force_misalignment_deg", "torque_misalignment_deg"]
            {
                vec(&mut names, &format!("actuators_{key}"));
            }
        }
        if let Some(n) = &self.navigation {
            for (c, _) in &n.channels {
                for key in ["noise_std", "bias"] {
                    vec(&mut names, &format!("navigation_{}_{key}", CHANNELS[*c].0));
                }
            }
        }
        names
    }

    /// The values `hw` applied, in the order of [`HardwareSpec::param_names`].
    pub fn values(&self, hw: &Hardware) -> Vec<f64> {
        let mut out = Vec::new();
        if let Some(f) = &hw.flight_software {
            out.extend([f.rate_hz, f.latency_s]);
        }
        if let (Some(spec), Some(a)) = (&self.actuators, &hw.actuators) {
            out.extend(a.force_limit_n.iter().chain(a.torque_limit_nm.iter()));
            if spec.force_norm_limit_n.is_some() {
                out.push(a.force_norm_limit_n);
            }
            if spec.torque_norm_limit_nm.is_some() {
                out.push(a.torque_norm_limit_nm);
            }
            out.push(a.lag_s);
            for v in [a.force_scale_error, a.torque_scale_error, a.force_misalignment_deg, a.torque_misalignment_deg] {
                out.extend(v.iter());
            }
        }
        if let (Some(spec), Some(n)) = (&self.navigation, &hw.navigation) {
            for (c, _) in &spec.channels {
                out.extend(n.channels[*c].noise_std.iter().chain(n.channels[*c].bias.iter()));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_never_exceeds_a_limit_and_says_when_it_acted() {
        let set = ActuatorSet::new(
            Vector3::new(20.0, 30.0, 40.0),
            45.0,
            Vector3::new(0.02, -0.03, 0.0),
            Vector3::new(0.5, -0.2, 0.1),
        );
        for (k, cmd) in [Vector3::new(1.0, -2.0, 3.0), Vector3::new(500.0, -1e4, 3.0), Vector3::new(30.0, 30.0, 30.0)]
            .iter()
            .enumerate()
        {
            let d = set.deliver(cmd);
            assert!((0..3).all(|i| d.value[i].abs() <= set.limit[i]), "{k}: {:?}", d.value);
            assert!(d.value.norm() <= 45.0 * (1.0 + 1e-15));
            assert_eq!(d.saturated, k > 0, "{k}");
        }
    }

    #[test]
    fn no_misalignment_no_scale_and_no_limit_deliver_the_command_exactly() {
        let set = ActuatorSet::new(Vector3::repeat(1e300), f64::INFINITY, Vector3::zeros(), Vector3::zeros());
        let cmd = Vector3::new(1.234e3, -5.0e-7, 0.3);
        let d = set.deliver(&cmd);
        assert_eq!(d.value, cmd);
        assert!(!d.saturated);
    }

    #[test]
    fn a_noise_sample_depends_only_on_its_key() {
        let nav = Navigation { channels: [Channel::default(); 6], seed: 3, run: 11 };
        let (mut a, mut b) = (nav.streams(), nav.streams());
        let forward: Vec<_> = (0..5).map(|k| a.sample(2, k)).collect();
        let backward: Vec<_> = (0..5).rev().map(|k| b.sample(2, k)).collect();
        assert!(forward.iter().zip(backward.iter().rev()).all(|(x, y)| x == y));
        assert_ne!(a.sample(2, 0), a.sample(3, 0), "channels are independent streams");
        let other = Navigation { run: 12, ..nav };
        assert_ne!(other.streams().sample(2, 0), forward[0]);
    }
}
