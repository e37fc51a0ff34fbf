//! The gain-search engine behind `prox-mc tune`: grid, random and Latin-hypercube searches over one controller's gains,
//! every candidate flown on the same scenarios as `prox-mc run` (common random numbers),
//! with successive halving and a Pareto front.
//!
//! Every candidate flies runs `0..n` of the base campaign, drawn from the same keyed
//! streams as `prox-mc run`, so a candidate with the base gains reproduces the base
//! campaign's metrics bit for bit. Candidates and runs are flattened into one parallel
//! work list (chunks of [`CHUNK_ITEMS`] (candidate, run) items), so both cores stay busy
//! even with few candidates. With halving, rung `k` flies `n_k` scenarios; a survivor
//! keeps its runs of the earlier rungs and flies only the new ones, so lower rungs are
//! exactly the first scenarios of higher ones.
//!
//! Scoring, per candidate and rung, from its summary statistics (the `summary` rules):
//! - the objective is the weighted sum of the named statistics, to be minimised. It is
//!   `+inf` when a term is missing or not finite (a `p95` beyond the settled fraction, for
//!   example), and when a `mean`, `std` or `min` is used while some run did not complete,
//!   so no candidate scores by ignoring failures;
//! - the constraints are gates on the tuned controller: a candidate that fails one is
//!   infeasible;
//! - rank 1 is best: feasible before infeasible, then by objective, then by candidate id;
//! - `pareto_optimal`: among the feasible candidates of the rung with finite values of
//!   both Pareto statistics, those no other candidate matches or beats in both and beats
//!   in one (both are minimised).

mod cmaes;
mod score;
mod search;
mod space;
mod spec;

pub use cmaes::CmaEs;
pub use score::{Entry, Score, judge, objective, pareto_front, rank, rungs, score};
pub use search::{
    CHUNK_ITEMS, MAX_REDRAWS, Reference, Searched, TuneOutcome, planned_simulations, search, search_cmaes,
};
pub use space::{Candidate, base_values, candidate, candidates, grid, latin_hypercube, linspace, logspace};
pub use spec::{CmaesSearch, GainSpace, Search, StatRef, TuneSpec};
