//! The search loop: every alive candidate of a rung flies the scenarios it has not flown
//! yet, in one parallel work list of lane groups, and the rung is scored and judged.

use super::cmaes::CmaEs;
use super::score::{Entry, Score, judge, rank, rungs, score};
use super::space::{Candidate, base_values, candidate};
use super::spec::{CmaesSearch, Search, TuneSpec};
use crate::campaign::{RunRow, fly_one_group};
use crate::sim::{LANE_GROUP, lane_width};
use crate::summary::Side;
use rayon::prelude::*;

/// (candidate, run) items per parallel chunk: one part of tune_runs.parquet.
pub const CHUNK_ITEMS: usize = 256;

/// What `prox-mc tune` produced.
pub struct TuneOutcome {
    pub tune: TuneSpec,
    pub candidates: Vec<Candidate>,
    pub entries: Vec<Entry>,
    /// (scenarios, candidates) of each rung
    pub rungs: Vec<(u64, usize)>,
    /// simulations flown (one candidate on one scenario)
    pub simulations: u64,
    /// CMA-ES: points drawn again (outside the ranges, or breaking a gain condition)
    pub redraws: u64,
    pub wall_s: f64,
    /// `tune --compare DIR`: another search's best on the same scenarios, drawn as a line
    pub reference: Option<Reference>,
}

/// The best candidate of another search (`tune --compare DIR`), read from its tune.parquet
/// and checked to score on the same scenarios (base campaign, seed, controller, objective
/// and constraints), so that its objective is comparable with this search's.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// the other search's output directory
    pub dir: std::path::PathBuf,
    /// its search: `grid`, `random`, `latin_hypercube` or `cmaes`
    pub search: String,
    /// its best feasible candidate on `runs` scenarios
    pub candidate: u32,
    /// that candidate's gains, by name
    pub gains: Vec<(String, f64)>,
    /// [-] its objective on runs `0..runs`
    pub objective: f64,
    /// scenarios it was scored on (this search's first rung)
    pub runs: u64,
    /// simulations the other search flew in all
    pub simulations: u64,
}

impl TuneOutcome {
    /// The final rung's entries in rank order.
    pub fn final_ranking(&self) -> Vec<&Entry> {
        let last = self.rungs.len() as u32 - 1;
        let mut e: Vec<&Entry> = self.entries.iter().filter(|e| e.rung == last).collect();
        e.sort_by_key(|e| e.rank);
        e
    }

    /// The best candidate, if the final rung has a feasible one.
    pub fn best(&self) -> Option<&Entry> {
        self.final_ranking().into_iter().next().filter(|e| e.score.feasible())
    }
}

/// What the search flew and how it judged it.
pub struct Searched {
    /// every evaluated (candidate, rung)
    pub entries: Vec<Entry>,
    /// (scenarios, candidates) of each rung
    pub rungs: Vec<(u64, usize)>,
    /// simulations flown (one candidate on one scenario)
    pub simulations: u64,
    /// CMA-ES: points drawn again because they fell outside the ranges or broke Theorem 1
    /// (or the RK4 step limit)
    pub redraws: u64,
}

/// Most times CMA-ES draws one point again before it is repaired: clamped into the ranges,
/// and ranked last if it still breaks a gain condition.
pub const MAX_REDRAWS: u32 = 100;

/// The simulations a search of `candidates` will fly, rung by rung (for a progress bar).
pub fn planned_simulations(tune: &TuneSpec, candidates: &[Candidate]) -> u64 {
    let flyable = candidates.iter().filter(|c| c.skipped.is_none()).count();
    if let Search::Cmaes(c) = tune.search {
        let searched = (flyable as u64 + c.population as u64 * c.generations) * tune.base.runs;
        return searched + c.rescore.map_or(0, |(top, runs)| top as u64 * (runs - tune.base.runs));
    }
    rungs(tune.base.runs, tune.halving, flyable)
        .iter()
        .scan(0, |prev, &(n, alive)| {
            let new = (n - *prev) * alive as u64;
            *prev = n;
            Some(new)
        })
        .sum()
}

/// Fly the (candidate, run) `items` in chunks of [`CHUNK_ITEMS`], each one parallel work
/// list of lane groups (up to `sim::lane_width` consecutive items of one candidate), appending each
/// run's side to its candidate's `sides` (items must continue each candidate's runs in
/// order) and handing each chunk's rows to `sink`. Returns the simulations flown.
fn fly_items<E>(
    tune: &TuneSpec,
    candidates: &[Candidate],
    items: &[(u32, u64)],
    sides: &mut [Vec<Side>],
    on_simulations: &(dyn Fn(u64) + Sync),
    sink: &mut impl FnMut(&[(u32, RunRow)]) -> Result<(), E>,
) -> Result<u64, E> {
    let mut simulations = 0;
    for chunk in items.chunks(CHUNK_ITEMS) {
        let width = lane_width().unwrap_or(LANE_GROUP);
        let groups: Vec<&[(u32, u64)]> =
            chunk.chunk_by(|a, b| a.0 == b.0).flat_map(|same| same.chunks(width)).collect();
        let rows: Vec<(u32, RunRow)> = groups
            .par_iter()
            .flat_map_iter(|group| {
                let c = group[0].0;
                let runs: Vec<u64> = group.iter().map(|item| item.1).collect();
                let rows = fly_one_group(&tune.base, &runs, &candidates[c as usize].spec);
                on_simulations(group.len() as u64);
                rows.into_iter().map(move |row| (c, row))
            })
            .collect();
        for (c, row) in &rows {
            debug_assert_eq!(sides[*c as usize].len() as u64, row.record.run);
            sides[*c as usize].push(Side::of(&row.record));
        }
        simulations += rows.len() as u64;
        sink(&rows)?;
    }
    Ok(simulations)
}

/// Fly every flyable candidate (with halving, rung by rung), score, rank and promote.
/// Each chunk of [`CHUNK_ITEMS`] (candidate, run) rows goes to `sink` as it is flown, in
/// work-list order; `on_simulations` is told of every lane group flown, from any thread.
pub fn search<E>(
    tune: &TuneSpec,
    candidates: &[Candidate],
    on_simulations: &(dyn Fn(u64) + Sync),
    mut sink: impl FnMut(&[(u32, RunRow)]) -> Result<(), E>,
) -> Result<Searched, E> {
    let flyable: Vec<u32> = candidates.iter().filter(|c| c.skipped.is_none()).map(|c| c.id).collect();
    let rungs = rungs(tune.base.runs, tune.halving, flyable.len());
    let mut sides: Vec<Vec<Side>> = vec![Vec::new(); candidates.len()];
    let mut alive = flyable;
    let mut entries = Vec::new();
    let mut simulations = 0;
    for (k, &(n, _)) in rungs.iter().enumerate() {
        // Every alive candidate flies the scenarios it has not flown yet, in one work list.
        let items: Vec<(u32, u64)> =
            alive.iter().flat_map(|&c| (sides[c as usize].len() as u64..n).map(move |r| (c, r))).collect();
        simulations += fly_items(tune, candidates, &items, &mut sides, on_simulations, &mut sink)?;
        let scores: Vec<(u32, Score)> =
            alive.iter().map(|&c| (c, score(tune, &sides[c as usize][..n as usize]))).collect();
        let next = rungs.get(k + 1).map(|r| r.1).unwrap_or(0);
        let (rung, survivors) = judge(tune, k as u32, scores, next);
        entries.extend(rung);
        alive = survivors;
    }
    Ok(Searched { entries, rungs, simulations, redraws: 0 })
}

/// CMA-ES over the normalised gains (`GainSpace::unit`, log-scaled for log ranges),
/// started at the base gains (clamped into the ranges) with step `sigma0`, its draws
/// seeded by `search_seed`. Generation after generation, every point is a candidate flown
/// on runs `0..runs` of the base campaign (the same scenarios for every generation:
/// common random numbers), as one parallel work list; the generation is ranked as
/// `score::rank` ranks (feasible first, then by objective) and the ranks are told to
/// CMA-ES. A point outside the ranges or breaking Theorem 1 (or the RK4 step limit) is
/// drawn again, up to [`MAX_REDRAWS`] times; then it is clamped into the ranges, and if it
/// still breaks a condition it is recorded as skipped, as the grid search skips, and
/// ranked last. Rung 0 ranks every candidate flown (all on the same runs); with
/// `rescore: (top, runs)` the `top` best fly runs up to `runs` and rung 1 ranks them, so
/// the best reported is the best on the largest shared scenario set. `base` holds the
/// base candidate (`include_base`), flown first; the candidates are returned.
pub fn search_cmaes<E>(
    tune: &TuneSpec,
    cm: CmaesSearch,
    base: Vec<Candidate>,
    on_simulations: &(dyn Fn(u64) + Sync),
    mut sink: impl FnMut(&[(u32, RunRow)]) -> Result<(), E>,
) -> Result<(Vec<Candidate>, Searched), E> {
    let n = tune.base.runs;
    let base_gains = base_values(tune);
    let to_gains = |u: &[f64]| -> Vec<f64> { tune.space.iter().zip(u).map(|((_, s), u)| s.at(*u)).collect() };
    let start: Vec<f64> =
        tune.space.iter().zip(&base_gains).map(|((_, s), x)| s.unit(*x).expect("validated: ranges")).collect();
    let mut es = CmaEs::new(&start, cm.sigma0, cm.population, tune.search_seed);
    let mut candidates = base;
    let mut sides: Vec<Vec<Side>> = vec![Vec::new(); candidates.len()];
    let mut simulations = 0;
    let mut redraws = 0;
    let first: Vec<(u32, u64)> =
        candidates.iter().filter(|c| c.skipped.is_none()).flat_map(|c| (0..n).map(move |r| (c.id, r))).collect();
    simulations += fly_items(tune, &candidates, &first, &mut sides, on_simulations, &mut sink)?;
    let inside = |u: &[f64]| u.iter().all(|v| (0.0..=1.0).contains(v));
    for g in 0..cm.generations {
        let mut points = es.ask();
        let mut ids = Vec::with_capacity(points.len());
        for (k, point) in points.iter_mut().enumerate() {
            let id = candidates.len() as u32;
            let mut c = None;
            for tries in 0..=MAX_REDRAWS {
                if inside(point) {
                    let cand = candidate(tune, id, to_gains(point), &base_gains, Some(g as u32));
                    if cand.skipped.is_none() {
                        c = Some(cand);
                        break;
                    }
                }
                if tries < MAX_REDRAWS {
                    *point = es.redraw(k);
                    redraws += 1;
                }
            }
            let c = c.unwrap_or_else(|| {
                let repaired: Vec<f64> = point.iter().map(|v| v.clamp(0.0, 1.0)).collect();
                es.set_point(k, &repaired);
                candidate(tune, id, to_gains(&repaired), &base_gains, Some(g as u32))
            });
            candidates.push(c);
            sides.push(Vec::new());
            ids.push(id);
        }
        let items: Vec<(u32, u64)> = ids
            .iter()
            .filter(|&&id| candidates[id as usize].skipped.is_none())
            .flat_map(|&id| (0..n).map(move |r| (id, r)))
            .collect();
        simulations += fly_items(tune, &candidates, &items, &mut sides, on_simulations, &mut sink)?;
        let scores: Vec<(u32, Score)> = ids
            .iter()
            .filter(|&&id| candidates[id as usize].skipped.is_none())
            .map(|&id| (id, score(tune, &sides[id as usize])))
            .collect();
        let view: Vec<(u32, &Score)> = scores.iter().map(|(c, s)| (*c, s)).collect();
        let order = rank(&view);
        let values: Vec<f64> =
            ids.iter().map(|id| order.iter().position(|o| o == id).map_or(f64::INFINITY, |p| p as f64)).collect();
        es.tell(&values);
    }
    // Rung 0: every candidate flown, on the same runs.
    let flown: Vec<u32> = candidates.iter().filter(|c| c.skipped.is_none()).map(|c| c.id).collect();
    let scores: Vec<(u32, Score)> = flown.iter().map(|&c| (c, score(tune, &sides[c as usize]))).collect();
    let top = cm.rescore.map_or(0, |(top, _)| top.min(flown.len()));
    let (mut entries, survivors) = judge(tune, 0, scores, top);
    let mut rungs = vec![(n, flown.len())];
    if let Some((_, more)) = cm.rescore.filter(|_| top > 0) {
        let items: Vec<(u32, u64)> = survivors.iter().flat_map(|&c| (n..more).map(move |r| (c, r))).collect();
        simulations += fly_items(tune, &candidates, &items, &mut sides, on_simulations, &mut sink)?;
        let scores: Vec<(u32, Score)> = survivors.iter().map(|&c| (c, score(tune, &sides[c as usize]))).collect();
        let (rescored, _) = judge(tune, 1, scores, 0);
        entries.extend(rescored);
        rungs.push((more, survivors.len()));
    }
    Ok((candidates, Searched { entries, rungs, simulations, redraws }))
}
