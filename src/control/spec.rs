//! Which controller a run flies, with its gains.

use super::aft::{AftGains, AftInitialEstimates};
use super::law::GainViolation;
use super::pd_hinf::PdHinfGains;

/// Which controller, with its gains: the controller-side input of one run.
// Plain gain sets copied into each run; boxing the larger one would allocate per run.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerSpec {
    Aft { gains: AftGains, initial: AftInitialEstimates },
    PdHinf { gains: PdHinfGains },
}

/// The two controller kinds, as named in files and in runs.parquet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControllerKind {
    Aft,
    PdHinf,
}

impl ControllerKind {
    /// The name used in campaign files and in the `controller` column.
    pub fn name(self) -> &'static str {
        match self {
            Self::Aft => "aft",
            Self::PdHinf => "pd_hinf",
        }
    }
    /// The name used in tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Aft => "AFT",
            Self::PdHinf => "PD-H∞",
        }
    }
}

impl ControllerSpec {
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::Aft { .. } => ControllerKind::Aft,
            Self::PdHinf { .. } => ControllerKind::PdHinf,
        }
    }

    /// The gains by name, in declaration order.
    pub fn named_gains(&self) -> Vec<(&'static str, f64)> {
        match self {
            Self::Aft { gains, .. } => gains.named().to_vec(),
            Self::PdHinf { gains } => gains.named().to_vec(),
        }
    }

    /// Set gain `name`; `false` if this controller has no such gain.
    pub fn set_gain(&mut self, name: &str, value: f64) -> bool {
        match self {
            Self::Aft { gains, .. } => gains.set(name, value),
            Self::PdHinf { gains } => gains.set(name, value),
        }
    }

    /// Every condition of Theorem 1 (AFT) or of positivity (PD-H∞) that the gains break.
    pub fn violations(&self) -> Vec<GainViolation> {
        match self {
            Self::Aft { gains, .. } => gains.violations(),
            Self::PdHinf { gains } => gains.violations(),
        }
    }

    /// [s] The largest RK4 step that is stable for the stiffest linear leakage term of
    /// the adaptive laws, with the law it comes from; `None` for a static controller.
    pub fn max_stable_step(&self) -> Option<(f64, String)> {
        match self {
            Self::Aft { gains, .. } => Some(gains.max_stable_step()),
            Self::PdHinf { .. } => None,
        }
    }
}
