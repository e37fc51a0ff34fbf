//! The validated tune file: what `config::tune` builds and the search flies.

use crate::campaign::Campaign;
use crate::control::{ControllerKind, ControllerSpec};
use crate::gates::Threshold;
use std::fmt;
use std::path::PathBuf;

/// One summary statistic of the tuned controller, `metric.stat`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct StatRef {
    pub metric: String,
    pub stat: String,
}

impl fmt::Display for StatRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.metric, self.stat)
    }
}

/// A validated tune file: the search of one controller's gains over a base campaign.
#[derive(Debug, Clone)]
pub struct TuneSpec {
    pub name: String,
    pub description: Option<String>,
    /// the base campaign file, resolved against the tune file's directory
    pub base_path: PathBuf,
    /// the base campaign, with `runs` set to the scenarios per candidate
    pub base: Campaign,
    pub controller: ControllerKind,
    pub search: Search,
    /// seed of the candidate draws
    pub search_seed: u64,
    /// the searched gains, in the controller's declaration order
    pub space: Vec<(String, GainSpace)>,
    pub allow_unproven: bool,
    pub include_base: bool,
    pub objective: Vec<(StatRef, f64)>,
    /// constraints, as gates on the tuned controller
    pub constraints: Vec<Threshold>,
    pub pareto: Option<[StatRef; 2]>,
    /// (initial_runs, eta)
    pub halving: Option<(u64, u64)>,
}

impl TuneSpec {
    /// The base campaign's spec of the tuned controller.
    pub fn base_controller(&self) -> ControllerSpec {
        *self.base.controllers.iter().find(|c| c.kind() == self.controller).expect("validated: the base flies it")
    }

    /// Every statistic the objective, the constraints and the Pareto front use, once each,
    /// in that order.
    pub fn stats_used(&self) -> Vec<StatRef> {
        let mut out: Vec<StatRef> = Vec::new();
        let constraints = self.constraints.iter().map(|t| StatRef { metric: t.metric.clone(), stat: t.stat.clone() });
        let all = self
            .objective
            .iter()
            .map(|(s, _)| s.clone())
            .chain(constraints)
            .chain(self.pareto.iter().flatten().cloned());
        for s in all {
            if !out.contains(&s) {
                out.push(s);
            }
        }
        out
    }
}

/// The values one gain may take, validated.
#[derive(Debug, Clone, PartialEq)]
pub enum GainSpace {
    Values(Vec<f64>),
    Uniform { min: f64, max: f64 },
    LogUniform { min: f64, max: f64 },
}

impl GainSpace {
    /// The normalised coordinate in [0, 1] of `x` in a range (log for `LogUniform`),
    /// clamped to it; `None` for a list.
    pub fn unit(&self, x: f64) -> Option<f64> {
        let u = match self {
            Self::Values(_) => return None,
            Self::Uniform { min, max } => (x - min) / (max - min),
            Self::LogUniform { min, max } => (x.ln() - min.ln()) / (max.ln() - min.ln()),
        };
        Some(if u.is_nan() { 0.5 } else { u.clamp(0.0, 1.0) })
    }

    /// The value at `u` in [0, 1): a list by index `floor(u n)`, a range by its
    /// (log-)uniform quantile.
    pub fn at(&self, u: f64) -> f64 {
        match self {
            Self::Values(v) => v[((u * v.len() as f64) as usize).min(v.len() - 1)],
            Self::Uniform { min, max } => min + u * (max - min),
            Self::LogUniform { min, max } => (min.ln() + u * (max.ln() - min.ln())).exp(),
        }
    }
}

/// How candidates are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    Grid,
    Random(u64),
    LatinHypercube(u64),
    /// CMA-ES, generation after generation (`tune::search_cmaes`)
    Cmaes(CmaesSearch),
}

/// A validated `search: {cmaes: ...}`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmaesSearch {
    /// candidates per generation (lambda)
    pub population: usize,
    pub generations: u64,
    /// initial step size in the normalised coordinates
    pub sigma0: f64,
    /// (top k, runs): re-score the k best on more scenarios
    pub rescore: Option<(usize, u64)>,
}
