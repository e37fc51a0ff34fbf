//! Every failure a command can end in, and the exit code each maps to.

use crate::campaign::{Interrupted, NoNominal};
use crate::config::ConfigError;
use crate::output::OutputError;

/// Every failure a command can end in, each with its documented exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A command-line choice refused: `what` (a flag, or the command), the value given,
    /// and the rule it breaks.
    #[error("{what} {value}: {rule}")]
    Refused { what: &'static str, value: String, rule: String },
    #[error(transparent)]
    NoNominal(#[from] NoNominal),
    #[error("internal error: {0}")]
    Internal(String),
    #[error(
        "interrupted: {} of {} runs are complete and kept; resume with:\n  {}",
        .0.complete_runs, .0.total_runs, .0.resume
    )]
    Interrupted(Interrupted),
    /// `--resume` of a campaign that is already complete: nothing to do.
    #[error("{} already holds this campaign, complete; nothing to resume", .dir.display())]
    AlreadyComplete { dir: std::path::PathBuf, gates_passed: bool },
}

impl Error {
    /// A refusal of `what` (a flag or a command) with `value`, by `rule`.
    pub fn refused(what: &'static str, value: impl std::fmt::Display, rule: impl Into<String>) -> Self {
        Self::Refused { what, value: value.to_string(), rule: rule.into() }
    }
}

/// Exit codes, as documented in `--help` and the README.
pub mod exit {
    /// done, every gate passed
    pub const OK: u8 = 0;
    /// a gate failed
    pub const GATE_FAILED: u8 = 1;
    /// invalid input or usage
    pub const INVALID: u8 = 2;
    /// I/O failure
    pub const IO: u8 = 3;
    /// internal failure; also, from `main`'s start-up CPU check, a CPU without the
    /// instructions the build was compiled for
    pub const INTERNAL: u8 = 4;
    /// interrupted by SIGINT or SIGTERM; `--resume` continues
    pub const INTERRUPTED: u8 = 5;
}

impl Error {
    /// The exit code this failure maps to.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Config(_) | Self::Refused { .. } | Self::NoNominal(_) => exit::INVALID,
            Self::Output(
                OutputError::NotEmpty(_)
                | OutputError::NotADirectory(_)
                | OutputError::Interrupted(_)
                | OutputError::DanglingLink { .. }
                | OutputError::Busy { .. },
            ) => exit::INVALID,
            Self::Output(OutputError::Io { .. } | OutputError::Corrupt { .. }) => exit::IO,
            Self::Output(OutputError::Parquet { .. } | OutputError::Encode { .. }) | Self::Internal(_) => {
                exit::INTERNAL
            }
            Self::Interrupted(_) => exit::INTERRUPTED,
            Self::AlreadyComplete { gates_passed, .. } => {
                if *gates_passed {
                    exit::OK
                } else {
                    exit::GATE_FAILED
                }
            }
        }
    }
}
