//! The validated campaign: what `config` builds from a campaign file and the engine flies.

use crate::control::ControllerSpec;
use crate::gates::Threshold;
use crate::scenario::{Scenario, ScenarioSpec, SimOptions};

/// A validated campaign, ready to fly (built from a campaign file by `config`).
#[derive(Debug, Clone)]
pub struct Campaign {
    /// name of the campaign; also the default output directory `results/<name>/`
    pub name: String,
    pub description: Option<String>,
    /// number of runs (scenarios), each flown by every controller
    pub runs: u64,
    /// campaign seed of the keyed streams
    pub seed: u64,
    /// the distributions every run's scenario is drawn from
    pub spec: ScenarioSpec,
    /// the controllers to fly, AFT first
    pub controllers: Vec<ControllerSpec>,
    pub sim: SimOptions,
    /// [s] spacing of trace rows (a multiple of the step)
    pub trace_step_s: f64,
    /// CI gates
    pub thresholds: Vec<Threshold>,
    /// the parameter of `fig_success_vs_parameter` (a `p_*` column or a derived
    /// parameter of `sensitivity`); `None`: the one with the strongest rank correlation
    pub success_parameter: Option<String>,
}

impl Campaign {
    /// Trace decimation in steps.
    pub fn trace_every(&self) -> usize {
        (self.trace_step_s / self.sim.step_s).round() as usize
    }

    /// The nominal scenario (every distribution at its centre, see `Scalar::center`).
    pub fn nominal(&self) -> Result<Scenario, NoNominal> {
        self.spec.nominal(self.seed).map_err(|paths| NoNominal { paths })
    }

    /// The names of the controllers, in campaign order.
    pub fn controller_names(&self) -> Vec<&'static str> {
        self.controllers.iter().map(|c| c.kind().name()).collect()
    }
}

/// A campaign whose distributions have no centre to fly as its nominal scenario.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "the campaign has no nominal scenario: {} {} no nominal value (uniform_so3 attitude or uniform_sphere direction); fly it with `prox-mc run` instead",
    .paths.join(", "), if .paths.len() == 1 { "has" } else { "have" }
)]
pub struct NoNominal {
    /// the parameters without a nominal value
    pub paths: Vec<String>,
}
