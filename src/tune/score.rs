//! Scoring a gain search: the objective and constraints of each candidate from its
//! summary statistics, the ranking, the Pareto front, and the rungs of successive halving.

use super::spec::{StatRef, TuneSpec};
use crate::gates::{self, Verdict};
use crate::summary::{OVER_EXISTING_VALUES, Side, SummaryTable, statistics_of};

/// The rungs: (scenarios, candidates flown) of each, from `n` flyable candidates. Without
/// halving, one rung of `runs`. With `(initial_runs, eta)`: `initial_runs`, then `eta`
/// times as many (at most `runs`) for the best `ceil(alive / eta)`, until `runs`.
pub fn rungs(runs: u64, halving: Option<(u64, u64)>, n: usize) -> Vec<(u64, usize)> {
    let Some((initial, eta)) = halving.filter(|_| n > 0) else { return vec![(runs, n)] };
    let mut out = vec![(initial.min(runs), n)];
    while out.last().expect("one rung").0 < runs {
        let &(r, alive) = out.last().expect("one rung");
        out.push(((r.saturating_mul(eta)).min(runs), alive.div_ceil(eta as usize).max(1)));
    }
    out
}

/// Which points are Pareto-optimal (both coordinates minimised). A point with a
/// non-finite coordinate is never optimal and never dominates.
pub fn pareto_front(points: &[Option<(f64, f64)>]) -> Vec<bool> {
    let finite = |p: &Option<(f64, f64)>| p.filter(|(a, b)| a.is_finite() && b.is_finite());
    points
        .iter()
        .map(|p| {
            let Some((a, b)) = finite(p) else { return false };
            !points.iter().filter_map(finite).any(|(x, y)| x <= a && y <= b && (x < a || y < b))
        })
        .collect()
}

/// A candidate's score on the first `runs` scenarios.
#[derive(Debug, Clone)]
pub struct Score {
    pub runs: u64,
    /// the statistics of `TuneSpec::stats_used`, in that order
    pub stats: Vec<Option<f64>>,
    pub objective: f64,
    /// objective terms that are finite, and their sum: the tie-break among candidates
    /// whose objective is `+inf` (more finite terms first, then the lower sum)
    pub finite_terms: (usize, f64),
    pub verdicts: Vec<Verdict>,
}

impl Score {
    pub fn feasible(&self) -> bool {
        self.verdicts.iter().all(|v| v.passed)
    }

    /// The constraints it breaks, e.g. `q_e_settle_s settled_fraction >= 0.99 (0.97)`.
    pub fn violated(&self) -> Option<String> {
        let v: Vec<String> = self
            .verdicts
            .iter()
            .filter(|v| !v.passed)
            .map(|v| {
                let got = v.value.map(|x| format!("{x:.6}")).unwrap_or_else(|| "none".into());
                let note = v.note.as_deref().map(|n| format!("; {n}")).unwrap_or_default();
                format!("{} ({got}{note})", v.threshold.label())
            })
            .collect();
        (!v.is_empty()).then(|| v.join(", "))
    }
}

/// Score one candidate's runs (its sides in run order).
pub fn score(t: &TuneSpec, sides: &[Side]) -> Score {
    let name = t.controller.name();
    // The frames are built from columns of one length each, so building them cannot fail.
    let table = statistics_of(&[name], sides).expect("in-memory statistics build").table;
    let used = t.stats_used();
    let stats: Vec<Option<f64>> = used.iter().map(|s| table.get(name, &s.metric, &s.stat)).collect();
    let (objective, finite_terms) = objective_terms(t, &table);
    // constraints carry no confidence: their point estimates are gated
    let verdicts = gates::evaluate(&t.constraints, &table, None, &[], crate::confidence::Method::Exact);
    Score { runs: sides.len() as u64, stats, objective, finite_terms, verdicts }
}

/// The weighted sum of the objective's statistics; `+inf` when a term is missing or not
/// finite, or uses a mean/std/min while a run did not complete.
pub fn objective(t: &TuneSpec, table: &SummaryTable) -> f64 {
    objective_terms(t, table).0
}

/// The objective, and the count and sum of its finite terms.
fn objective_terms(t: &TuneSpec, table: &SummaryTable) -> (f64, (usize, f64)) {
    let name = t.controller.name();
    let (mut sum, mut n, mut all) = (0.0, 0, true);
    for (StatRef { metric, stat }, w) in &t.objective {
        let failed = table.get(name, metric, "ok_count") < table.get(name, metric, "count");
        let term = table.get(name, metric, stat).map(|v| w * v);
        match term {
            Some(x) if x.is_finite() && !(OVER_EXISTING_VALUES.contains(&stat.as_str()) && failed) => {
                sum += x;
                n += 1;
            }
            _ => all = false,
        }
    }
    (if all { sum } else { f64::INFINITY }, (n, sum))
}

/// Candidate ids in rank order: feasible first, then by objective; among equal
/// objectives (all `+inf`, say, on a small rung) more finite terms first, then their
/// lower sum; then by id.
pub fn rank(scored: &[(u32, &Score)]) -> Vec<u32> {
    let mut order: Vec<&(u32, &Score)> = scored.iter().collect();
    order.sort_by(|(a, x), (b, y)| {
        (!x.feasible())
            .cmp(&!y.feasible())
            .then(x.objective.total_cmp(&y.objective))
            .then(y.finite_terms.0.cmp(&x.finite_terms.0))
            .then(x.finite_terms.1.total_cmp(&y.finite_terms.1))
            .then(a.cmp(b))
    });
    order.into_iter().map(|(id, _)| *id).collect()
}

/// Rank, Pareto-flag and promote the scores of rung `k`: the entries, and the best `next`
/// candidates, which fly the next rung.
pub fn judge(t: &TuneSpec, k: u32, scores: Vec<(u32, Score)>, next: usize) -> (Vec<Entry>, Vec<u32>) {
    let view: Vec<(u32, &Score)> = scores.iter().map(|(c, s)| (*c, s)).collect();
    let order = rank(&view);
    let pareto = match &t.pareto {
        Some([a, b]) => {
            let used = t.stats_used();
            let pos = |s: &StatRef| used.iter().position(|u| u == s).expect("the Pareto statistics are used");
            let (ia, ib) = (pos(a), pos(b));
            let points: Vec<Option<(f64, f64)>> =
                scores.iter().map(|(_, s)| if s.feasible() { s.stats[ia].zip(s.stats[ib]) } else { None }).collect();
            pareto_front(&points)
        }
        None => vec![false; scores.len()],
    };
    let survivors: Vec<u32> = order.iter().take(next).copied().collect();
    let entries = scores
        .into_iter()
        .zip(pareto)
        .map(|((c, score), pareto_optimal)| Entry {
            candidate: c,
            rung: k,
            score,
            rank: order.iter().position(|&o| o == c).expect("ranked") as u32 + 1,
            pareto_optimal,
            promoted: survivors.contains(&c),
        })
        .collect();
    (entries, survivors)
}

/// One evaluated (candidate, rung).
#[derive(Debug, Clone)]
pub struct Entry {
    pub candidate: u32,
    pub rung: u32,
    pub score: Score,
    /// 1 = best of the rung
    pub rank: u32,
    pub pareto_optimal: bool,
    /// flown on the next rung
    pub promoted: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn halving_rungs_grow_by_eta_up_to_the_full_runs() {
        assert_eq!(rungs(200, None, 54), [(200, 54)]);
        assert_eq!(rungs(200, Some((25, 3)), 54), [(25, 54), (75, 18), (200, 6)]);
        assert_eq!(rungs(8, Some((2, 2)), 4), [(2, 4), (4, 2), (8, 1)]);
        assert_eq!(rungs(8, Some((8, 3)), 5), [(8, 5)]);
        assert_eq!(rungs(10, Some((1, 10)), 3), [(1, 3), (10, 1)]);
    }

    proptest! {
        /// Oracle: the front by definition, checked from the other side. No optimal point
        /// is dominated by any point, and every other finite point is dominated by an
        /// optimal one.
        #[test]
        fn pareto_front_matches_brute_force(points in proptest::collection::vec(
            proptest::option::of((0u8..6, 0u8..6).prop_map(|(a, b)| (f64::from(a), f64::from(b)))), 0..12)) {
            let front = pareto_front(&points);
            let dominates = |p: (f64, f64), q: (f64, f64)| p.0 <= q.0 && p.1 <= q.1 && (p.0 < q.0 || p.1 < q.1);
            for (i, p) in points.iter().enumerate() {
                match p {
                    None => prop_assert!(!front[i]),
                    Some(p) if front[i] => prop_assert!(points.iter().flatten().all(|q| !dominates(*q, *p))),
                    Some(p) => prop_assert!(points.iter().zip(&front).any(|(q, f)| *f && q.is_some_and(|q| dominates(q, *p)))),
                }
            }
        }
    }
}
