//! The search loop: every alive candidate of a rung flies the scenarios it has not flown
//! yet, in one parallel work list of lane groups, and the rung is scored and judged.

use super::score::{Entry, Score, judge, rungs, score};
use super::space::Candidate;
use super::spec::TuneSpec;
use crate::campaign::{RunRow, fly_one_group};
use crate::sim::LANE_GROUP;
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
    pub wall_s: f64,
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
}

/// The simulations a search of `candidates` will fly, rung by rung (for a progress bar).
pub fn planned_simulations(tune: &TuneSpec, candidates: &[Candidate]) -> u64 {
    let flyable = candidates.iter().filter(|c| c.skipped.is_none()).count();
    rungs(tune.base.runs, tune.halving, flyable)
        .iter()
        .scan(0, |prev, &(n, alive)| {
            let new = (n - *prev) * alive as u64;
            *prev = n;
            Some(new)
        })
        .sum()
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
        for chunk in items.chunks(CHUNK_ITEMS) {
            // Lane groups: up to four consecutive items of one candidate.
            let groups: Vec<&[(u32, u64)]> =
                chunk.chunk_by(|a, b| a.0 == b.0).flat_map(|same| same.chunks(LANE_GROUP)).collect();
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
        let scores: Vec<(u32, Score)> =
            alive.iter().map(|&c| (c, score(tune, &sides[c as usize][..n as usize]))).collect();
        let next = rungs.get(k + 1).map(|r| r.1).unwrap_or(0);
        let (rung, survivors) = judge(tune, k as u32, scores, next);
        entries.extend(rung);
        alive = survivors;
    }
    Ok(Searched { entries, rungs, simulations })
}
