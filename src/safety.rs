//! The safety of the approach (issue 22): the keep-out sphere about the target's mass
//! centre and the approach corridor, a cone about the docking axis, inside which alone the
//! sphere may be entered. `crate::metrics::SafetyObserver` scores every run against them
//! from the truth states; this module holds the `safety:` section's parameters.
//!
//! Like every scenario value, each parameter is drawn per run from its own keyed stream
//! (`safety.keep_out_radius_m`, `safety.corridor_half_angle_deg`) and, when the section is
//! given, written to runs.parquet as a `p_safety_*` column. Without the section the
//! defaults apply: a radius of [`DEFAULT_RADIUS_FRACTION`] `|p_t|`, just inside the
//! docking point, so that a chaser holding the docking point is outside the sphere, and a
//! half-angle of [`DEFAULT_HALF_ANGLE_DEG`].

use crate::sampling::Scalar;
use nalgebra::Vector3;

/// The default keep-out radius as a fraction of the run's `|p_t|`.
pub const DEFAULT_RADIUS_FRACTION: f64 = 0.9;

/// [deg] The default corridor half-angle.
pub const DEFAULT_HALF_ANGLE_DEG: f64 = 10.0;

/// `safety:` as distributions; a key left out takes its default.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SafetySpec {
    /// [m] keep-out radius about the target's mass centre, > 0 in every draw
    pub keep_out_radius_m: Option<Scalar>,
    /// [deg] half-angle of the approach corridor about the docking axis, in (0, 90] in
    /// every draw
    pub corridor_half_angle_deg: Option<Scalar>,
}

/// The safety parameters of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safety {
    /// [m] keep-out radius `R`
    pub keep_out_radius_m: f64,
    /// [deg] corridor half-angle `theta`
    pub corridor_half_angle_deg: f64,
}

impl Safety {
    /// The defaults for a docking offset `p_t_t` [m] (target frame).
    pub fn default_for(p_t_t: &Vector3<f64>) -> Self {
        Self {
            keep_out_radius_m: DEFAULT_RADIUS_FRACTION * p_t_t.norm(),
            corridor_half_angle_deg: DEFAULT_HALF_ANGLE_DEG,
        }
    }
}

/// The `p_*` columns of a `safety:` section, in the order of [`SafetySpec::values`].
pub const PARAM_NAMES: [&str; 2] = ["p_safety_keep_out_radius_m", "p_safety_corridor_half_angle_deg"];

impl SafetySpec {
    /// Run `run`'s parameters for docking offset `p_t_t` [m] (`nominal`: every
    /// distribution at its centre).
    pub fn draw(&self, seed: u64, run: u64, p_t_t: &Vector3<f64>, nominal: bool) -> Safety {
        let default = Safety::default_for(p_t_t);
        let value = |s: &Option<Scalar>, path: &str, default: f64| match s {
            None => default,
            Some(s) if nominal => s.center(),
            Some(s) => s.draw(seed, run, path),
        };
        Safety {
            keep_out_radius_m: value(&self.keep_out_radius_m, "safety.keep_out_radius_m", default.keep_out_radius_m),
            corridor_half_angle_deg: value(
                &self.corridor_half_angle_deg,
                "safety.corridor_half_angle_deg",
                default.corridor_half_angle_deg,
            ),
        }
    }

    /// The values a run applied, in the order of [`PARAM_NAMES`].
    pub fn values(s: &Safety) -> [f64; 2] {
        [s.keep_out_radius_m, s.corridor_half_angle_deg]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_keys_the_defaults_follow_the_docking_offset_and_a_key_is_drawn_from_its_stream() {
        let p_t = Vector3::new(0.0, 3.0, 4.0);
        let none = SafetySpec::default();
        assert_eq!(none.draw(1, 7, &p_t, false), Safety { keep_out_radius_m: 4.5, corridor_half_angle_deg: 10.0 });
        let spec = SafetySpec {
            keep_out_radius_m: Some(Scalar::Uniform { min: 3.0, max: 4.0 }),
            corridor_half_angle_deg: None,
        };
        let a = spec.draw(1, 7, &p_t, false);
        assert_eq!(a.keep_out_radius_m, Scalar::Uniform { min: 3.0, max: 4.0 }.draw(1, 7, "safety.keep_out_radius_m"));
        assert_eq!(a.corridor_half_angle_deg, 10.0);
        assert_ne!(spec.draw(1, 8, &p_t, false), a, "another run draws another radius");
        assert_eq!(spec.draw(1, 8, &p_t, true).keep_out_radius_m, 3.5);
    }
}
