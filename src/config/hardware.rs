//! The `flight_software:`, `actuators:` and `navigation:` sections (issue 16): their raw
//! YAML structs and their validation into `hardware::HardwareSpec`.

use super::Checker;
use super::raw::{RawActuators, RawFlightSoftware, RawNavigation, RawScalar, RawVec3};
use crate::hardware::{ActuatorSpec, CHANNELS, ChannelSpec, FlightSoftwareSpec, HardwareSpec, NavigationSpec};
use crate::sampling::{Scalar, Vec3Spec};

impl Checker {
    /// The values a schedule scalar can take: a fixed value or the listed choices (a
    /// continuous distribution cannot keep every draw on the step grid).
    fn schedule_values(&mut self, field: &str, raw: &RawScalar) -> Option<(Scalar, Vec<f64>)> {
        let n = self.errors.len();
        let s = self.scalar(field, raw);
        let values = match &s {
            Scalar::Fixed(v) => vec![*v],
            Scalar::Choice(v) => v.clone(),
            _ => {
                self.fail_value(
                    field,
                    raw,
                    "must be a number or a choice: a continuous distribution would draw values off the sim.step_s grid",
                );
                return None;
            }
        };
        (self.errors.len() == n).then_some((s, values))
    }

    fn flight_software(&mut self, raw: &RawFlightSoftware, step_s: f64) -> FlightSoftwareSpec {
        let whole = |v: f64| {
            let r = v / step_s;
            (r - r.round()).abs() <= 1e-6 * r.max(1.0)
        };
        let rate = self.schedule_values("flight_software.rate_hz", &raw.rate_hz);
        if let Some((_, values)) = &rate {
            for &hz in values {
                if !(hz.is_finite() && hz > 0.0) {
                    self.fail("flight_software.rate_hz", hz, "must be finite and > 0");
                } else if step_s.is_finite() && step_s > 0.0 && (!whole(1.0 / hz) || 1.0 / hz < step_s * (1.0 - 1e-9)) {
                    self.fail(
                        "flight_software.rate_hz",
                        hz,
                        format!(
                            "gives a control period of {} s, which must be a whole number (>= 1) of sim.step_s = {step_s} s",
                            1.0 / hz
                        ),
                    );
                }
            }
        }
        let latency = self.schedule_values("flight_software.latency_s", &raw.latency_s);
        if let Some((_, values)) = &latency {
            for &l in values {
                if !(l.is_finite() && l >= 0.0) {
                    self.fail("flight_software.latency_s", l, "must be finite and >= 0");
                } else if step_s.is_finite() && step_s > 0.0 && !whole(l) {
                    self.fail(
                        "flight_software.latency_s",
                        l,
                        format!("must be a whole multiple of sim.step_s = {step_s} s"),
                    );
                }
            }
        }
        FlightSoftwareSpec {
            rate_hz: rate.map_or(Scalar::Fixed(1.0), |r| r.0),
            latency_s: latency.map_or(Scalar::Fixed(0.0), |l| l.0),
        }
    }

    /// A vector whose every element is a scalar `> 0` (`strict`) or `>= 0` in every draw:
    /// per-element form only (a whole-vector normal can draw any sign).
    fn signed_vec3(&mut self, field: &str, raw: &RawVec3, strict: bool) -> Vec3Spec {
        match raw {
            RawVec3::Elements(e) => {
                Vec3Spec::Elements([0, 1, 2].map(|i| self.bounded_scalar(&format!("{field}[{i}]"), &e[i], strict)))
            }
            _ => {
                let op = if strict { "> 0" } else { ">= 0" };
                self.fail_value(
                    field,
                    raw,
                    format!("must be a per-element list [x, y, z] whose every element is {op} in every draw"),
                );
                Vec3Spec::Elements([Scalar::Fixed(1.0), Scalar::Fixed(1.0), Scalar::Fixed(1.0)])
            }
        }
    }

    /// A vector with a centre (no uniform direction: a hardware error has a nominal value).
    fn centred_vec3(&mut self, field: &str, raw: &RawVec3) -> Vec3Spec {
        let v = self.vec3(field, raw);
        if v.center().is_none() {
            self.fail_value(field, raw, "must have a nominal value: use a per-element list or normal_vector");
        }
        v
    }

    fn actuators(&mut self, raw: &RawActuators) -> ActuatorSpec {
        let norm =
            |c: &mut Self, field: &str, s: &Option<RawScalar>| s.as_ref().map(|s| c.bounded_scalar(field, s, true));
        ActuatorSpec {
            force_limit_n: self.signed_vec3("actuators.force_limit_n", &raw.force_limit_n, true),
            torque_limit_nm: self.signed_vec3("actuators.torque_limit_nm", &raw.torque_limit_nm, true),
            force_norm_limit_n: norm(self, "actuators.force_norm_limit_n", &raw.force_norm_limit_n),
            torque_norm_limit_nm: norm(self, "actuators.torque_norm_limit_nm", &raw.torque_norm_limit_nm),
            lag_s: self.bounded_scalar("actuators.lag_s", &raw.lag_s, false),
            force_scale_error: self.centred_vec3("actuators.force_scale_error", &raw.force_scale_error),
            torque_scale_error: self.centred_vec3("actuators.torque_scale_error", &raw.torque_scale_error),
            force_misalignment_deg: self.centred_vec3("actuators.force_misalignment_deg", &raw.force_misalignment_deg),
            torque_misalignment_deg: self
                .centred_vec3("actuators.torque_misalignment_deg", &raw.torque_misalignment_deg),
        }
    }

    fn navigation(&mut self, raw: &RawNavigation) -> NavigationSpec {
        let mut channels = Vec::new();
        for (c, ch) in raw.channels().into_iter().enumerate() {
            if let Some(ch) = ch {
                let field = |key: &str| format!("navigation.{}.{key}", CHANNELS[c].0);
                channels.push((
                    c,
                    ChannelSpec {
                        noise_std: self.signed_vec3(&field("noise_std"), &ch.noise_std, false),
                        bias: self.centred_vec3(&field("bias"), &ch.bias),
                    },
                ));
            }
        }
        NavigationSpec { channels, noise_run: raw.noise_run }
    }

    /// The three sections; actuators and navigation need the flight software that
    /// commands and reads them.
    pub(super) fn hardware(
        &mut self,
        fs: Option<&RawFlightSoftware>,
        actuators: Option<&RawActuators>,
        navigation: Option<&RawNavigation>,
        step_s: f64,
    ) -> HardwareSpec {
        if fs.is_none() {
            for (field, given) in [("actuators", actuators.is_some()), ("navigation", navigation.is_some())] {
                if given {
                    self.fail(
                        field,
                        "(given)",
                        "needs a flight_software section: the actuators act on, and the navigation feeds, the sampled-data flight software",
                    );
                }
            }
        }
        HardwareSpec {
            flight_software: fs.map(|f| self.flight_software(f, step_s)),
            actuators: actuators.map(|a| self.actuators(a)),
            navigation: navigation.map(|n| self.navigation(n)),
        }
    }
}
