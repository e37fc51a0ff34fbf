//! prox-mc: Monte Carlo robustness analysis and gain tuning of spacecraft 6-DOF proximity
//! control, after "Adaptive finite-time 6-DOF control of satellite proximation with
//! non-cooperative target" (see `../shared/paper/`).
//!
//! The modules, by layer, lowest first. A module imports only from its own layer or the
//! layers listed before it, and no file imports itself through others:
//! `tests/it/layers.rs` reads every `crate::` and `super::` path under `src/` and fails
//! on an upward import or an import circle (README, "Architecture").
//! The binary is `main.rs` (clap, dispatch, exit codes) and `cpu_guard.rs` (its start-up
//! CPU check).

// 1. Physics and control: pure numerics, no I/O, no serde, no rayon, no polars.
/// The AFT (eqs. 23-30) and PD-type H-infinity controllers and their gain validation.
pub mod control;
/// Rigid-body truth model (eqs. 1-8), relative errors (13-16), disturbances.
pub mod dynamics;
/// Fixed-step RK4 over copyable states, one scenario or a lane group.
pub mod integrate;
/// `f64`, or four scenarios in SIMD lanes: the number type the physics is written over.
pub mod lanes;
/// Online settling, steady-state, effort and approach-safety metrics.
pub mod metrics;
/// `sig^alpha`, `tanh`, `exp`, `ln` written once over the lane type (fdlibm, lanes select).
pub mod transcendental;

// 2. Flight: the inputs of one run and its closed loop.
/// Flight software, actuators and navigation: the optional real-vehicle sections.
pub mod hardware;
/// The keep-out sphere and approach corridor of the `safety:` section.
pub mod safety;
/// Keyed random streams and the campaign distributions.
pub mod sampling;
/// The concrete inputs of one run and the simulation options.
pub mod scenario;
/// The closed loop: fly one scenario with one controller into a `RunRecord`.
pub mod sim;

// 3. Engine: work lists over rayon and statistics; rows leave through closures.
/// The validated campaign, chunks and shards, and the parallel flight of its runs.
pub mod campaign;
/// Distribution-free confidence bounds: order-statistic quantile intervals,
/// Clopper-Pearson, Wilks' rule (issue 18).
pub mod confidence;
/// CI gates: thresholds on summary statistics and their verdicts.
pub mod gates;
/// Spearman rank correlations of the sampled parameters with the key metrics.
pub mod sensitivity;
/// summary.parquet and paired.parquet statistics, exact in bounded memory; the stat rules.
pub mod summary;
/// Gain searches over shared scenarios: candidates, halving, ranking, Pareto front.
pub mod tune;

// 4. Edges: files in, files out, figures and pages.
/// Campaign and tune files: raw YAML structs, their JSON Schema, validation.
pub mod config;
/// Output files: the directory, Parquet parts, the spool, gate files, manifests.
pub mod output;
/// Figures (PNG and SVG, embedded font, colour-blind-safe controller colours).
pub mod plots;
/// Printed tables, the paper's published values, and report.html.
pub mod report;

// 5. Commands: one file per verb.
/// `sim`, `run`, `merge`, `check`, `tune`, `replay`, `schema`; errors and exit codes.
pub mod cmd;

pub use cmd::error::{Error, exit};
