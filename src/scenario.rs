//! The concrete inputs of one run: every value the truth model and the controllers apply,
//! and the options of the simulation.

use crate::dynamics::{BodyState, Disturbance, MassProperties};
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
