//! Ensemble traces (`sim.traces`, issue 17): the decimated time histories of chosen runs
//! of a campaign, and the quantile band of the errors over time.
//!
//! A campaign flies without traces (its hot loop keeps O(1) state per run). Once the
//! runs are flown, the runs whose traces are kept are chosen from their rows, and only
//! they are flown again, with a trace observer, in lane groups as the campaign flies
//! (`fly::fly_replay_group`; any runs may share a group, since lanes never mix): a
//! re-flown run equals its runs.parquet rows bit for bit, so its trace is the trace of the
//! run that was scored, and [`fly_replay`](super::fly_replay) gives the same trace. The choice and the flights depend only on the runs' rows and indices, never on
//! the thread count or the order in which chunks finished.
//!
//! The band (p05, p50, p95 of max_i |e_i| at each trace time) is exact over a
//! deterministic sample: `max_runs` runs evenly spaced over the directory's run range
//! (every run when there are fewer). Memory is bounded by the cap: at most `2 max_runs`
//! runs' traces are held (the sample and the kept runs).

use super::fly::fly_replay_group;
use super::spec::{Campaign, Keep, TraceSpec};
use crate::control::ControllerKind;
use crate::sim::{LANE_GROUP, Trace, TraceRow, lane_width};
use rayon::prelude::*;
use std::ops::Range;

/// `n` runs evenly spaced over `range` (every run when it has `n` or fewer): run
/// `start + floor(i len / n)` for i in 0..n.
pub fn evenly_spaced(range: &Range<u64>, n: u64) -> Vec<u64> {
    let len = range.end - range.start;
    let n = n.min(len);
    (0..n).map(|i| range.start + (u128::from(i) * u128::from(len) / u128::from(n)) as u64).collect()
}

/// The runs whose traces are kept: from `failed` (in run order, one entry per run of the
/// range: did each controller fail), by `spec.keep`, at most `spec.max_runs`. A run is
/// failed when some controller failed in it.
pub fn kept_runs(spec: &TraceSpec, range: &Range<u64>, failed: &[Vec<bool>]) -> Vec<u64> {
    let cap = spec.max_runs as usize;
    match spec.keep {
        Keep::Failed => {
            range.clone().zip(failed).filter(|(_, f)| f.iter().any(|x| *x)).map(|(r, _)| r).take(cap).collect()
        }
        Keep::All => range.clone().take(cap).collect(),
        Keep::Sample => evenly_spaced(range, spec.max_runs),
    }
}

/// One traced run: its index, whether it is kept (written to traces.parquet), whether
/// it is in the band's sample, which controllers failed in it, and its trace rows (every
/// controller).
#[derive(Debug, Clone)]
pub struct TracedRun {
    pub run: u64,
    pub kept: bool,
    pub in_band: bool,
    /// the controllers that failed in this run
    pub failed: Vec<ControllerKind>,
    pub rows: Vec<TraceRow>,
}

/// Fly the kept runs and the band's sample (each once), in parallel lane groups, in run
/// order.
pub fn fly_traces(campaign: &Campaign, spec: &TraceSpec, range: &Range<u64>, failed: &[Vec<bool>]) -> Vec<TracedRun> {
    let kept = kept_runs(spec, range, failed);
    let band = evenly_spaced(range, spec.max_runs);
    let mut runs: Vec<u64> = kept.iter().chain(&band).copied().collect();
    runs.sort_unstable();
    runs.dedup();
    let every = (spec.step_s / campaign.sim.step_s).round() as usize;
    let traces: Vec<Trace> = runs
        .par_chunks(lane_width().unwrap_or(LANE_GROUP))
        .flat_map_iter(|group| fly_replay_group(campaign, group, &campaign.controllers, every))
        .collect();
    runs.iter()
        .zip(traces)
        .map(|(&run, trace)| TracedRun {
            run,
            kept: kept.binary_search(&run).is_ok(),
            in_band: band.binary_search(&run).is_ok(),
            failed: campaign
                .controllers
                .iter()
                .zip(&failed[(run - range.start) as usize])
                .filter(|(_, f)| **f)
                .map(|(c, _)| c.kind())
                .collect(),
            rows: trace.rows,
        })
        .collect()
}

/// The band of one error of one controller: at each trace time, p05, p50 and p95 of
/// max_i |e_i| over the sample's runs that are still flying at that time (a diverged run
/// stops), and how many that is.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub t_s: Vec<f64>,
    pub p05: Vec<f64>,
    pub p50: Vec<f64>,
    pub p95: Vec<f64>,
    pub runs: Vec<usize>,
}

/// max_i |e_i| of error `i` (0 q_e, 1 w_e, 2 r_e, 3 v_e) of a trace row.
pub fn error_norm(row: &TraceRow, i: usize) -> f64 {
    let e = [row.q_e, row.w_e, row.r_e, row.v_e][i];
    e.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The type-7 quantile (linear between order statistics, numpy's default) of sorted `x`.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The band of error `i` of `kind` over the runs of `traced` in the band's sample.
pub fn band(traced: &[TracedRun], kind: ControllerKind, i: usize) -> Band {
    let series: Vec<Vec<(f64, f64)>> = traced
        .iter()
        .filter(|t| t.in_band)
        .map(|t| t.rows.iter().filter(|r| r.controller == kind).map(|r| (r.t_s, error_norm(r, i))).collect())
        .collect();
    let n_t = series.iter().map(Vec::len).max().unwrap_or(0);
    let mut b = Band { t_s: Vec::new(), p05: Vec::new(), p50: Vec::new(), p95: Vec::new(), runs: Vec::new() };
    let mut at = Vec::with_capacity(series.len());
    for k in 0..n_t {
        at.clear();
        let mut t = f64::NAN;
        for s in &series {
            if let Some(&(ts, v)) = s.get(k) {
                t = ts;
                at.push(v);
            }
        }
        at.sort_by(f64::total_cmp);
        b.t_s.push(t);
        b.p05.push(quantile(&at, 0.05));
        b.p50.push(quantile(&at, 0.50));
        b.p95.push(quantile(&at, 0.95));
        b.runs.push(at.len());
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evenly_spaced_runs_cover_the_range_without_repeats() {
        assert_eq!(evenly_spaced(&(0..10), 4), [0, 2, 5, 7]);
        assert_eq!(evenly_spaced(&(100..103), 50), [100, 101, 102]);
        let r = evenly_spaced(&(256..1000), 100);
        assert_eq!(r.len(), 100);
        assert!(r.windows(2).all(|w| w[1] > w[0]) && r[0] == 256 && *r.last().unwrap() < 1000);
    }

    #[test]
    fn kept_runs_follow_the_rule_and_the_cap() {
        let failed: Vec<Vec<bool>> = [false, true, true, false, true, true].iter().map(|&f| vec![false, f]).collect();
        let spec = |keep| TraceSpec { keep, max_runs: 3, step_s: 0.1 };
        assert_eq!(kept_runs(&spec(Keep::Failed), &(10..16), &failed), [11, 12, 14]);
        assert_eq!(kept_runs(&spec(Keep::All), &(10..16), &failed), [10, 11, 12]);
        assert_eq!(kept_runs(&spec(Keep::Sample), &(10..16), &failed), [10, 12, 14]);
    }

    /// The type-7 quantile against numpy's values for 1..=5 and a single value.
    #[test]
    fn quantiles_are_numpys_default() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&x, 0.05), 1.2);
        assert_eq!(quantile(&x, 0.5), 3.0);
        assert!((quantile(&x, 0.95) - 4.8).abs() < 1e-15);
        assert_eq!(quantile(&[7.0], 0.95), 7.0);
    }
}
