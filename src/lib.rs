//! prox-mc: Monte Carlo robustness analysis and gain tuning of spacecraft 6-DOF proximity
//! control, after "Adaptive finite-time 6-DOF control of satellite proximation with
//! non-cooperative target" (see `../shared/paper/`).
//!
//! Layers, imports pointing downward only: physics and control (`dynamics`, `control`,
//! `integrate`, `lanes`, `transcendental`, `metrics`), scenario and sim (`scenario`, `sim`), orchestration
//! (`nominal`, `campaign`, `tune`, `summary`, `sensitivity`), edges (`config`, `sink`, `gates`,
//! `report`, `plots`; the CLI lives in `main.rs`).

/// `prox-mc run` and `check`: the parallel work list, progress, and the campaign outputs.
pub mod campaign;
/// Campaign files: raw YAML structs, their JSON Schema, and their validation.
pub mod config;
/// The AFT (eqs. 23-30) and PD-type H-infinity controllers and their gain validation.
pub mod control;
/// Rigid-body truth model (eqs. 1-8), relative errors (13-16), disturbances.
pub mod dynamics;
/// CI gates: thresholds, verdicts, thresholds.json and junit.xml.
pub mod gates;
/// Fixed-step RK4 over copyable states, one scenario or a lane group.
pub mod integrate;
/// The number type the physics is written over: `f64`, or four scenarios in SIMD lanes.
pub mod lanes;
/// Online settling, steady-state and effort metrics.
pub mod metrics;
/// `prox-mc sim`: the nominal scenario with every controller, and its outputs.
pub mod nominal;
/// Figures (PNG and SVG, embedded font, colour-blind-safe controller colours).
pub mod plots;
/// `prox-mc replay`: one run of a campaign re-flown from its keyed streams, with a trace.
pub mod replay;
/// Printed tables, the paper's published values, and report.html.
pub mod report;
/// Keyed random streams and the campaign distributions.
pub mod sampling;
/// The concrete inputs of one run and the simulation options.
pub mod scenario;
/// sensitivity.parquet: Spearman rank correlations of the sampled parameters with the key
/// metrics, and the per-run data the campaign figures draw.
pub mod sensitivity;
/// The closed loop: fly one scenario with one controller into a `RunRecord`.
pub mod sim;
/// Parquet and JSON output and the output directory.
pub mod sink;
/// summary.parquet and paired.parquet: exact statistics in bounded memory.
pub mod summary;
/// `sig^alpha`, `tanh`, `exp`, `ln` written once over the lane type (fdlibm's algorithms,
/// branch-free), checked against libm.
pub mod transcendental;
/// `prox-mc tune`: gain searches over shared scenarios, halving, Pareto front.
pub mod tune;

/// Every failure a command can end in, each with its documented exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    #[error(transparent)]
    Output(#[from] sink::OutputError),
    #[error("internal error: {0}")]
    Internal(String),
    #[error(
        "interrupted: {} of {} runs are complete and kept; resume with:\n  {}",
        .0.complete_runs, .0.total_runs, .0.resume
    )]
    Interrupted(campaign::Interrupted),
    /// `--resume` of a campaign that is already complete: nothing to do.
    #[error("{} already holds this campaign, complete; nothing to resume", .dir.display())]
    AlreadyComplete { dir: std::path::PathBuf, gates_passed: bool },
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
            Self::Config(_) => exit::INVALID,
            Self::Output(
                sink::OutputError::NotEmpty(_)
                | sink::OutputError::NotADirectory(_)
                | sink::OutputError::Interrupted(_)
                | sink::OutputError::Busy(_),
            ) => exit::INVALID,
            Self::Output(sink::OutputError::Io { .. }) => exit::IO,
            Self::Output(sink::OutputError::Parquet { .. }) | Self::Internal(_) => exit::INTERNAL,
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
