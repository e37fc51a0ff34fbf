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
    /// number of runs (scenarios), each flown by every controller; with `until_decided`
    /// the most runs flown
    pub runs: u64,
    /// `runs: {max, until: decided}`: stop at the first chunk boundary where every gate is
    /// decided (the gates then use the confidence sequence, `confidence::Method::Sequential`)
    pub until_decided: bool,
    /// campaign seed of the keyed streams
    pub seed: u64,
    /// the distributions every run's scenario is drawn from
    pub spec: ScenarioSpec,
    /// the controllers to fly, AFT first
    pub controllers: Vec<ControllerSpec>,
    pub sim: SimOptions,
    /// [s] spacing of trace rows (a multiple of the step)
    pub trace_step_s: f64,
    /// the ensemble traces a campaign keeps (`sim.traces`); `None`: none
    pub traces: Option<TraceSpec>,
    /// CI gates
    pub thresholds: Vec<Threshold>,
    /// the parameter of `fig_success_vs_parameter` (a `p_*` column or a derived
    /// parameter of `sensitivity`); `None`: the one with the strongest rank correlation
    pub success_parameter: Option<String>,
}

impl Campaign {
    /// How the gates look at the runs: once (fixed runs) or after every chunk.
    pub fn method(&self) -> crate::confidence::Method {
        if self.until_decided { crate::confidence::Method::Sequential } else { crate::confidence::Method::Exact }
    }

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

/// Most runs `sim.traces.max_runs` may keep.
pub const MAX_TRACED_RUNS: u64 = 1000;

/// Which runs' traces a campaign keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// the runs in which some controller did not settle an error by the end of the
    /// horizon, diverged, panicked or could not be drawn; the first `max_runs` of them
    Failed,
    /// the first `max_runs` runs
    All,
    /// `max_runs` runs evenly spaced over the run range
    Sample,
}

impl Keep {
    pub fn name(self) -> &'static str {
        match self {
            Self::Failed => "failed",
            Self::All => "all",
            Self::Sample => "sample",
        }
    }
}

/// A validated `sim.traces` section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSpec {
    pub keep: Keep,
    /// most runs kept, and the size of the band's sample
    pub max_runs: u64,
    /// [s] spacing of the kept rows, a whole multiple of the RK4 step
    pub step_s: f64,
}
