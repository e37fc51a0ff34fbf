//! summary.parquet and paired.parquet: exact statistics in memory that does not grow with
//! the number of runs.
//!
//! [`statistics`] takes the runs as a scan that it may repeat: once for counts, sums and
//! extremes, then eight times to find every order statistic a quantile needs by an exact
//! radix selection (8 bits of the order-preserving 64-bit key per pass, a 256-bin
//! histogram per wanted rank). Memory is a few hundred kilobytes of histograms whatever
//! the number of runs, and the results are exact, not sketches. A campaign's scan is
//! `output::Spool`, a fixed-width file of every run's metric values (362 bytes per run
//! with two controllers); a tune candidate's is its sides in memory ([`statistics_of`]).
//! This module owns the summary.parquet columns ([`STAT_NAMES`]) and the rule of which
//! statistic may be taken of which metric ([`stat_rules`]). The integration tests recompute every statistic independently from
//! runs.parquet (sort, type-7 quantiles, two-pass std, Wilson interval).
//!
//! How each statistic treats runs that did not complete (status `diverged`,
//! `sample_failed` or `panicked`, whose metrics are null) and errors that never settled:
//! - `count` is every row of the controller; `ok_count` the rows with status `ok`.
//! - `settled_fraction` = runs whose error settled / `count`: a run that did not complete
//!   counts as not settled. `settled_lo95`/`settled_hi95` are its Wilson 95% interval.
//!   These three are null for metrics that are not settling times.
//! - `clear_fraction` = runs with no violation (value 0) / `count`, for the violation
//!   times `keep_out_time_s` and `corridor_violation_time_s`: a run that did not complete
//!   counts as not clear. `clear_lo95`/`clear_hi95` are its Wilson 95% interval. Null for
//!   every other metric.
//! - The quantiles `p05..p99` and `max` are over all `count` rows, with a null (a run that
//!   did not complete, or a settling time that never settled) taken as `+inf`: a `p95` is
//!   finite only if at least 95% of the runs have a value, so no gate on it can pass by
//!   ignoring failures.
//! - `mean`, `std` and `min` are over the rows that have a value (the settled runs for a
//!   settling time, the `ok` runs otherwise). A gate on them fails whenever a run did not
//!   complete (see `gates`), and is refused for settling times.
//! - Quantiles interpolate linearly between order statistics (`h = (n - 1) p`, numpy's
//!   default); `std` is the sample standard deviation (ddof = 1, two-pass), null below two
//!   values; `mean` and `min` are null without values.

use crate::sim::{
    Better, METRIC_NAMES, N_METRICS, RunRecord, RunStatus, better, is_settle_metric, is_violation_metric,
};
use polars::prelude::*;

/// The statistics of summary.parquet, in column order after `controller` and `metric`:
/// what a gate or an objective can name.
pub const STAT_NAMES: [&str; 29] = [
    "count",
    "ok_count",
    "settled_fraction",
    "settled_lo95",
    "settled_hi95",
    "mean",
    "std",
    "min",
    "p05",
    "p50",
    "p90",
    "p95",
    "p99",
    "max",
    "clear_fraction",
    "clear_lo95",
    "clear_hi95",
    "p05_lo95",
    "p05_hi95",
    "p50_lo95",
    "p50_hi95",
    "p90_lo95",
    "p90_hi95",
    "p95_lo95",
    "p95_hi95",
    "p99_lo95",
    "p99_hi95",
    "settled_cp_lo95",
    "settled_cp_hi95",
];

/// Statistics computed over the existing values only, which a failed run does not reach.
pub const OVER_EXISTING_VALUES: [&str; 3] = ["mean", "std", "min"];

/// A rule that a (metric, statistic) pair breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatRule {
    /// the metric is not a runs.parquet metric
    UnknownMetric,
    /// the statistic is not a summary.parquet statistic
    UnknownStatistic,
    /// `settled_*` of a metric that is not a settling time
    SettledOfNonSettle,
    /// `mean`, `std` or `min` of a settling time
    ExistingValuesOfSettle,
    /// `clear_*` of a metric that is not a violation time
    ClearOfNonViolation,
}

impl StatRule {
    /// Whether the rule is about the statistic (rather than the metric).
    pub fn on_statistic(self) -> bool {
        !matches!(self, Self::UnknownMetric)
    }

    /// The rule, as a refusal states it.
    pub fn text(self) -> String {
        match self {
            Self::UnknownMetric => format!("must be one of {}", METRIC_NAMES.join(", ")),
            Self::UnknownStatistic => format!("must be one of {}", STAT_NAMES.join(", ")),
            Self::SettledOfNonSettle => {
                "settled_fraction, settled_lo95 and settled_hi95 apply only to *_settle_s metrics".into()
            }
            Self::ClearOfNonViolation => {
                "clear_fraction, clear_lo95 and clear_hi95 apply only to keep_out_time_s and corridor_violation_time_s".into()
            }
            Self::ExistingValuesOfSettle => "mean, std and min of a settling time ignore the runs that never settled; gate a quantile (p50, p95, ...) or max, which count them as +inf, or settled_fraction".into(),
        }
    }
}

/// The rules that statistic `stat` of metric `metric` breaks (none: it may be gated,
/// constrained or minimised). Campaign gates and tune objectives and constraints are
/// checked by this one function.
pub fn stat_rules(metric: &str, stat: &str) -> Vec<StatRule> {
    let mut out = Vec::new();
    let known_metric = METRIC_NAMES.iter().any(|m| m == metric);
    if !known_metric {
        out.push(StatRule::UnknownMetric);
    }
    if !STAT_NAMES.contains(&stat) {
        out.push(StatRule::UnknownStatistic);
    } else if known_metric && stat.starts_with("settled_") && !is_settle_metric(metric) {
        out.push(StatRule::SettledOfNonSettle);
    } else if known_metric && stat.starts_with("clear_") && !is_violation_metric(metric) {
        out.push(StatRule::ClearOfNonViolation);
    } else if known_metric && OVER_EXISTING_VALUES.contains(&stat) && is_settle_metric(metric) {
        out.push(StatRule::ExistingValuesOfSettle);
    }
    out
}

/// The quantiles of summary.parquet, with their column names.
const QUANTILES: [(&str, f64); 5] = [("p05", 0.05), ("p50", 0.50), ("p90", 0.90), ("p95", 0.95), ("p99", 0.99)];

/// The quantiles of paired.parquet's differences.
const DIFF_QUANTILES: [f64; 2] = [0.5, 0.95];

/// alpha of the two-sided 95% intervals.
const ALPHA95: f64 = 0.05;

/// z of the two-sided 95% Wilson interval.
const Z95: f64 = 1.959_963_984_540_054;

/// One controller's side of a run: whether it completed, and its metric values.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Side {
    pub ok: bool,
    /// in the order of `METRIC_NAMES`; `None` is a null in runs.parquet
    pub values: [Option<f64>; N_METRICS],
}

impl Side {
    pub fn of(record: &RunRecord) -> Self {
        Self {
            ok: matches!(record.status, RunStatus::Ok),
            values: record.metrics.as_ref().map(|m| m.values()).unwrap_or([None; N_METRICS]),
        }
    }
}

/// The statistics of runs in memory (`sides`: each run's sides in controller order, run
/// after run), as [`statistics`] computes them from any scan.
pub fn statistics_of(controllers: &[&str], sides: &[Side]) -> PolarsResult<Statistics> {
    statistics(controllers, &mut |f: &mut dyn FnMut(&[Side])| {
        sides.chunks(controllers.len()).for_each(&mut *f);
        Ok(())
    })
}

/// Calls its argument once per run, with the run's sides in controller order.
pub type Scan<'a, E> = dyn FnMut(&mut dyn FnMut(&[Side])) -> Result<(), E> + 'a;

/// The statistics of the runs that `scan` streams (it is called nine times, and must
/// stream the same runs in the same order each time).
pub fn statistics<E: From<PolarsError>>(controllers: &[&str], scan: &mut Scan<E>) -> Result<Statistics, E> {
    {
        let nc = controllers.len();
        let pair = controllers.iter().position(|c| *c == "aft").zip(controllers.iter().position(|c| *c == "pd_hinf"));
        // Columns: (controller c, metric m) at c * N_METRICS + m, then the paired
        // difference of metric m at nc * N_METRICS + m.
        let n_columns = (nc + usize::from(pair.is_some())) * N_METRICS;
        let mut acc = vec![Accumulator::default(); n_columns];
        let mut ok_count = vec![0u64; nc];
        // per (controller, metric): the runs whose value is exactly 0 (`clear_fraction`)
        let mut zero_count = vec![0u64; nc * N_METRICS];
        let mut pairs = vec![PairCounts::default(); N_METRICS];
        // For each column and run: the value its quantiles see and the value its moments
        // see (`None`: the run does not enter that column).
        let mut sel = vec![None; n_columns];
        let mut mom = vec![None; n_columns];
        let fill = |s: &[Side], sel: &mut [Option<f64>], mom: &mut [Option<f64>]| {
            for (c, side) in s.iter().enumerate() {
                for m in 0..N_METRICS {
                    let v = side.values[m];
                    sel[c * N_METRICS + m] = Some(v.unwrap_or(f64::INFINITY));
                    mom[c * N_METRICS + m] = v;
                }
            }
            if let Some((a, b)) = pair {
                let (a, b) = (&s[a], &s[b]);
                for m in 0..N_METRICS {
                    let d = if a.ok && b.ok { a.values[m].zip(b.values[m]).map(|(x, y)| x - y) } else { None };
                    sel[nc * N_METRICS + m] = d;
                    mom[nc * N_METRICS + m] = d;
                }
            }
        };

        // Pass 1: counts, sums, extremes, paired counts.
        scan(&mut |s| {
            fill(s, &mut sel, &mut mom);
            for (c, side) in s.iter().enumerate() {
                ok_count[c] += u64::from(side.ok);
                for (z, v) in zero_count[c * N_METRICS..(c + 1) * N_METRICS].iter_mut().zip(&side.values) {
                    *z += u64::from(*v == Some(0.0));
                }
            }
            for ((a, x), y) in acc.iter_mut().zip(&sel).zip(&mom) {
                a.first(*x, *y);
            }
            if let Some((ia, ib)) = pair {
                let (a, b) = (&s[ia], &s[ib]);
                for (m, p) in pairs.iter_mut().enumerate() {
                    p.add(a, b, m);
                }
            }
        })?;
        let summary_ps = QUANTILES.map(|(_, p)| p);
        for (k, a) in acc.iter_mut().enumerate() {
            a.plan(if k < nc * N_METRICS { &summary_ps } else { &DIFF_QUANTILES });
        }
        // Passes 2..9: squared deviations (first of them) and the radix selection.
        for pass in 0..8 {
            scan(&mut |s| {
                fill(s, &mut sel, &mut mom);
                for ((a, x), y) in acc.iter_mut().zip(&sel).zip(&mom) {
                    if pass == 0 {
                        a.deviation(*y);
                    }
                    if let Some(x) = x {
                        a.observe(key(*x));
                    }
                }
            })?;
            for a in &mut acc {
                a.narrow();
            }
        }

        let metric_col = |n: usize| -> Vec<&str> { (0..n).map(|k| METRIC_NAMES[k % N_METRICS].as_str()).collect() };
        let rows = nc * N_METRICS;
        let mut cols = vec![
            Column::new("controller".into(), (0..rows).map(|k| controllers[k / N_METRICS]).collect::<Vec<_>>()),
            Column::new("metric".into(), metric_col(rows)),
            Column::new("count".into(), acc[..rows].iter().map(|a| a.n_sel).collect::<Vec<u64>>()),
            Column::new("ok_count".into(), (0..rows).map(|k| ok_count[k / N_METRICS]).collect::<Vec<u64>>()),
        ];
        // `<prefix>_fraction`, `_lo95`, `_hi95`: the Wilson interval of `hits(k)` runs of
        // row k's count, on the rows of the metrics `applies` to (null elsewhere)
        let fraction =
            |cols: &mut Vec<Column>, prefix: &str, applies: fn(&str) -> bool, hits: &dyn Fn(usize) -> u64| {
                let w: Vec<Option<(f64, f64, f64)>> = (0..rows)
                    .map(|k| applies(&METRIC_NAMES[k % N_METRICS]).then(|| wilson(hits(k) as f64, acc[k].n_sel as f64)))
                    .collect();
                for (suffix, i) in [("fraction", 0), ("lo95", 1), ("hi95", 2)] {
                    let v: Vec<Option<f64>> = w.iter().map(|w| w.map(|w| [w.0, w.1, w.2][i])).collect();
                    cols.push(Column::new(format!("{prefix}_{suffix}").into(), v));
                }
            };
        fraction(&mut cols, "settled", is_settle_metric, &|k| acc[k].n_mom);
        let f = |g: &dyn Fn(&Accumulator) -> Option<f64>| -> Vec<Option<f64>> { acc[..rows].iter().map(g).collect() };
        cols.push(Column::new("mean".into(), f(&|a| a.mean())));
        cols.push(Column::new("std".into(), f(&|a| a.std())));
        cols.push(Column::new("min".into(), f(&|a| a.min())));
        for (k, (name, _)) in QUANTILES.iter().enumerate() {
            cols.push(Column::new((*name).into(), f(&|a| a.quantile(k))));
        }
        cols.push(Column::new("max".into(), f(&|a| (a.n_sel > 0).then_some(a.max))));
        fraction(&mut cols, "clear", is_violation_metric, &|k| zero_count[k]);
        for (k, (name, _)) in QUANTILES.iter().enumerate() {
            for (end, suffix) in [(0, "lo95"), (1, "hi95")] {
                let v = f(&|a| a.interval(k).map(|i| [i.0, i.1][end]));
                cols.push(Column::new(format!("{name}_{suffix}").into(), v));
            }
        }
        // The Clopper-Pearson interval of the settled fraction, beside Wilson's.
        let cp: Vec<Option<(f64, f64)>> = (0..rows)
            .map(|k| {
                (is_settle_metric(&METRIC_NAMES[k % N_METRICS]) && acc[k].n_sel > 0)
                    .then(|| crate::confidence::clopper_pearson(acc[k].n_mom, acc[k].n_sel, ALPHA95))
            })
            .collect();
        cols.push(Column::new("settled_cp_lo95".into(), cp.iter().map(|c| c.map(|c| c.0)).collect::<Vec<_>>()));
        cols.push(Column::new("settled_cp_hi95".into(), cp.iter().map(|c| c.map(|c| c.1)).collect::<Vec<_>>()));
        debug_assert!(cols.iter().skip(2).map(|c| c.name().as_str()).eq(STAT_NAMES));
        let summary = DataFrame::new(rows, cols)?;

        let paired = match pair {
            None => None,
            Some(_) => {
                let d = &acc[rows..];
                let count = |g: fn(&PairCounts) -> u64| pairs.iter().map(g).collect::<Vec<u64>>();
                let cols = vec![
                    Column::new("metric".into(), metric_col(N_METRICS)),
                    Column::new("n_compared".into(), count(|p| p.compared)),
                    Column::new("n_aft_only_failed".into(), count(|p| p.aft_only_failed)),
                    Column::new("n_pd_only_failed".into(), count(|p| p.pd_only_failed)),
                    Column::new("n_pairs".into(), d.iter().map(|a| a.n_sel).collect::<Vec<u64>>()),
                    Column::new("diff_mean".into(), d.iter().map(Accumulator::mean).collect::<Vec<_>>()),
                    Column::new("diff_p50".into(), d.iter().map(|a| a.quantile(0)).collect::<Vec<_>>()),
                    Column::new("diff_p95".into(), d.iter().map(|a| a.quantile(1)).collect::<Vec<_>>()),
                    Column::new(
                        "aft_better_fraction".into(),
                        pairs
                            .iter()
                            .zip(METRIC_NAMES.iter())
                            .map(|(p, m)| {
                                (p.compared > 0 && better(m) != Better::Neither)
                                    .then(|| p.aft_better as f64 / p.compared as f64)
                            })
                            .collect::<Vec<_>>(),
                    ),
                    Column::new(
                        "diff_p50_lo95".into(),
                        d.iter().map(|a| a.interval(0).map(|i| i.0)).collect::<Vec<_>>(),
                    ),
                    Column::new(
                        "diff_p50_hi95".into(),
                        d.iter().map(|a| a.interval(0).map(|i| i.1)).collect::<Vec<_>>(),
                    ),
                ];
                // the Clopper-Pearson 95% interval of aft_better_fraction
                let cp: Vec<Option<(f64, f64)>> = pairs
                    .iter()
                    .zip(METRIC_NAMES.iter())
                    .map(|(p, m)| {
                        (p.compared > 0 && better(m) != Better::Neither)
                            .then(|| crate::confidence::clopper_pearson(p.aft_better, p.compared, ALPHA95))
                    })
                    .collect();
                let mut cols = cols;
                cols.push(Column::new("aft_better_lo95".into(), cp.iter().map(|c| c.map(|c| c.0)).collect::<Vec<_>>()));
                cols.push(Column::new("aft_better_hi95".into(), cp.iter().map(|c| c.map(|c| c.1)).collect::<Vec<_>>()));
                Some(DataFrame::new(N_METRICS, cols)?)
            }
        };
        let table = SummaryTable::from_frame(&summary)?;
        Ok(Statistics { summary, paired, table })
    }
}

/// The order statistics `requests` asks for, each a (column, 0-based rank) with the
/// column `c * N_METRICS + m` of controller `c` and metric `m`, over the values the
/// quantiles see (a missing value as `+inf`), of the runs `scan` streams (called eight
/// times): the same exact radix selection as [`statistics`], in the same bounded memory.
pub fn order_statistics<E>(requests: &[(usize, u64)], scan: &mut Scan<E>) -> Result<Vec<f64>, E> {
    let mut selects: Vec<Select> = requests.iter().map(|&(_, rank)| Select::new(rank)).collect();
    for _ in 0..8 {
        scan(&mut |s: &[Side]| {
            for (sel, &(column, _)) in selects.iter_mut().zip(requests) {
                let (c, m) = (column / N_METRICS, column % N_METRICS);
                sel.observe(key(s[c].values[m].unwrap_or(f64::INFINITY)));
            }
        })?;
        selects.iter_mut().for_each(Select::narrow);
    }
    Ok(selects.iter().map(Select::value).collect())
}

/// The statistics of a campaign.
pub struct Statistics {
    /// summary.parquet: one row per (controller, metric), by controller in campaign
    /// order, then metric in runs.parquet column order.
    pub summary: DataFrame,
    /// paired.parquet: per metric, AFT minus PD-H-infinity on the same scenario (common
    /// random numbers); `None` unless both controllers flew. `n_pairs` counts runs where
    /// both completed (and, for a settling time, both settled); `diff_mean`, `diff_p50`,
    /// `diff_p95` are over those. `aft_better_fraction` is the fraction of runs where both
    /// completed (`n_compared`) in which the AFT value is better (lower; higher for
    /// `min_separation_m`; null for `min_separation_t_s`, a time of an event), a never-settled error
    /// counting as `+inf` (so a tie of two unsettled runs is not a win). Runs where only
    /// one controller failed to complete are not compared; they are counted in
    /// `n_aft_only_failed` and `n_pd_only_failed`. `diff_p50_lo95`/`diff_p50_hi95` are the
    /// exact 95% order-statistic interval of the median difference (an end beyond the
    /// sample is +-inf), `aft_better_lo95`/`aft_better_hi95` the Clopper-Pearson 95%
    /// interval of `aft_better_fraction`.
    pub paired: Option<DataFrame>,
    /// `summary` for gates and printing
    pub table: SummaryTable,
}

/// The order-preserving map of an `f64` to a `u64`: `a < b` exactly when
/// `key(a) < key(b)` (with `-0 < +0`), for every non-NaN value.
fn key(x: f64) -> u64 {
    debug_assert!(!x.is_nan(), "metrics are never NaN");
    let b = x.to_bits();
    if b >> 63 == 0 { b | 1 << 63 } else { !b }
}

/// The inverse of [`key`].
fn unkey(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// The Wilson 95% interval of `k` successes in `n`: (k/n, lower, upper). The interval
/// always holds k/n and lies in [0, 1]; the bounds are clamped to that, because rounding
/// can put the bound of an all-settled (or none-settled) campaign a ulp past it. `n` must
/// be positive (summary.parquet's settled fractions and `fig_success_vs_parameter`'s bins).
pub fn wilson(k: f64, n: f64) -> (f64, f64, f64) {
    let p = k / n;
    let z2n = Z95 * Z95 / n;
    let centre = (p + z2n / 2.0) / (1.0 + z2n);
    let half = Z95 / (1.0 + z2n) * (p * (1.0 - p) / n + z2n / (4.0 * n)).sqrt();
    (p, (centre - half).clamp(0.0, p), (centre + half).clamp(p, 1.0))
}

/// Exact selection of the order statistic of 0-based `rank`, 8 key bits per pass.
#[derive(Debug, Clone)]
struct Select {
    /// the rank, within the values whose key starts with `prefix`
    rank: u64,
    /// the key bits fixed by the passes so far
    prefix: u64,
    /// passes done
    passes: u32,
    hist: Box<[u64; 256]>,
}

impl Select {
    fn new(rank: u64) -> Self {
        Self { rank, prefix: 0, passes: 0, hist: Box::new([0; 256]) }
    }

    fn observe(&mut self, key: u64) {
        let fixed = 8 * self.passes;
        if fixed == 0 || key >> (64 - fixed) == self.prefix {
            self.hist[(key >> (56 - fixed) & 0xff) as usize] += 1;
        }
    }

    /// Fix the next 8 bits: the bin that holds the rank.
    fn narrow(&mut self) {
        let mut below = 0;
        for (bin, &n) in self.hist.iter().enumerate() {
            if self.rank < below + n {
                self.prefix = self.prefix << 8 | bin as u64;
                self.rank -= below;
                break;
            }
            below += n;
        }
        self.passes += 1;
        self.hist.fill(0);
    }

    fn value(&self) -> f64 {
        debug_assert_eq!(self.passes, 8);
        unkey(self.prefix)
    }
}

/// The statistics of one column (a (controller, metric) or a paired difference).
#[derive(Debug, Clone)]
struct Accumulator {
    /// values the quantiles and max see
    n_sel: u64,
    max: f64,
    /// values the moments and min see
    n_mom: u64,
    sum: f64,
    min_mom: f64,
    /// sum of squared deviations from the mean
    ss: f64,
    /// per planned quantile: (interpolation fraction, selection of h's floor, of its ceiling)
    quantiles: Vec<(f64, usize, Option<usize>)>,
    /// per planned quantile: the selections of the order statistics that bound it (95%,
    /// two-sided, `confidence::quantile_interval`); `None`: that end is infinite
    intervals: Vec<(Option<usize>, Option<usize>)>,
    selects: Vec<Select>,
}

impl Default for Accumulator {
    fn default() -> Self {
        Self {
            n_sel: 0,
            max: f64::NEG_INFINITY,
            n_mom: 0,
            sum: 0.0,
            min_mom: f64::INFINITY,
            ss: 0.0,
            quantiles: Vec::new(),
            intervals: Vec::new(),
            selects: Vec::new(),
        }
    }
}

impl Accumulator {
    fn first(&mut self, sel: Option<f64>, mom: Option<f64>) {
        if let Some(x) = sel {
            self.n_sel += 1;
            self.max = self.max.max(x);
        }
        if let Some(x) = mom {
            self.n_mom += 1;
            self.sum += x;
            self.min_mom = self.min_mom.min(x);
        }
    }

    fn mean(&self) -> Option<f64> {
        (self.n_mom > 0).then(|| self.sum / self.n_mom as f64)
    }

    fn min(&self) -> Option<f64> {
        (self.n_mom > 0).then_some(self.min_mom)
    }

    fn deviation(&mut self, mom: Option<f64>) {
        if let (Some(x), Some(m)) = (mom, self.mean()) {
            self.ss += (x - m) * (x - m);
        }
    }

    fn std(&self) -> Option<f64> {
        (self.n_mom >= 2).then(|| (self.ss / (self.n_mom - 1) as f64).sqrt())
    }

    /// Plan the selections of the quantiles `ps` (type 7: `h = (n - 1) p`), once
    /// `n_sel` is known; each distinct rank is selected once.
    fn plan(&mut self, ps: &[f64]) {
        self.quantiles.clear();
        self.intervals.clear();
        self.selects.clear();
        if self.n_sel == 0 {
            return;
        }
        let slot = |rank: u64, selects: &mut Vec<Select>| -> usize {
            selects.iter().position(|s| s.rank == rank).unwrap_or_else(|| {
                selects.push(Select::new(rank));
                selects.len() - 1
            })
        };
        for &p in ps {
            let h = (self.n_sel - 1) as f64 * p;
            let i = h.floor();
            let frac = h - i;
            let lo = slot(i as u64, &mut self.selects);
            let hi = (frac != 0.0 && (i as u64) + 1 < self.n_sel).then(|| slot(i as u64 + 1, &mut self.selects));
            self.quantiles.push((frac, lo, hi));
            let (l, u) = crate::confidence::quantile_interval(self.n_sel, p, ALPHA95);
            let l = l.map(|r| slot(r - 1, &mut self.selects));
            let u = u.map(|r| slot(r - 1, &mut self.selects));
            self.intervals.push((l, u));
        }
    }

    /// The 95% interval of the `k`-th planned quantile: exact order statistics, -inf or
    /// +inf at an end that no order statistic reaches with n_sel values.
    fn interval(&self, k: usize) -> Option<(f64, f64)> {
        let &(l, u) = self.intervals.get(k)?;
        Some((
            l.map_or(f64::NEG_INFINITY, |s| self.selects[s].value()),
            u.map_or(f64::INFINITY, |s| self.selects[s].value()),
        ))
    }

    fn observe(&mut self, key: u64) {
        for s in &mut self.selects {
            s.observe(key);
        }
    }

    fn narrow(&mut self) {
        for s in &mut self.selects {
            s.narrow();
        }
    }

    /// The `k`-th planned quantile; a value next to `+inf` interpolates to `+inf`.
    fn quantile(&self, k: usize) -> Option<f64> {
        let &(frac, lo, hi) = self.quantiles.get(k)?;
        let lo = self.selects[lo].value();
        Some(match hi {
            None => lo,
            Some(hi) => {
                let hi = self.selects[hi].value();
                if hi == lo { lo } else { lo + frac * (hi - lo) }
            }
        })
    }
}

/// Paired counts of one metric.
#[derive(Debug, Clone, Copy, Default)]
struct PairCounts {
    compared: u64,
    aft_only_failed: u64,
    pd_only_failed: u64,
    aft_better: u64,
}

impl PairCounts {
    fn add(&mut self, aft: &Side, pd: &Side, m: usize) {
        match (aft.ok, pd.ok) {
            (true, true) => {
                self.compared += 1;
                let inf = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
                let (a, p) = (inf(aft.values[m]), inf(pd.values[m]));
                let aft_better = match better(&METRIC_NAMES[m]) {
                    Better::Lower => a < p,
                    Better::Higher => a > p,
                    Better::Neither => false,
                };
                self.aft_better += u64::from(aft_better);
            }
            (false, true) => self.aft_only_failed += 1,
            (true, false) => self.pd_only_failed += 1,
            (false, false) => {}
        }
    }
}
/// summary.parquet in memory, for gates and printing.
#[derive(Debug, Clone, Default)]
pub struct SummaryTable {
    /// (controller, metric, statistics in the order of [`STAT_NAMES`])
    pub rows: Vec<(String, String, [Option<f64>; STAT_NAMES.len()])>,
}

impl SummaryTable {
    pub fn from_frame(df: &DataFrame) -> PolarsResult<Self> {
        let text = |name: &str| -> PolarsResult<Vec<String>> {
            Ok(df.column(name)?.str()?.iter().map(|s| s.unwrap_or_default().to_string()).collect())
        };
        let (controllers, metrics) = (text("controller")?, text("metric")?);
        let mut stats = Vec::new();
        for s in STAT_NAMES {
            let c = df.column(s)?.cast(&DataType::Float64)?;
            stats.push(c.f64()?.iter().collect::<Vec<_>>());
        }
        let rows = (0..df.height())
            .map(|i| (controllers[i].clone(), metrics[i].clone(), std::array::from_fn(|k| stats[k][i])))
            .collect();
        Ok(Self { rows })
    }

    /// One statistic; `None` when absent or null.
    pub fn get(&self, controller: &str, metric: &str, stat: &str) -> Option<f64> {
        let k = STAT_NAMES.iter().position(|s| *s == stat)?;
        self.rows.iter().find(|(c, m, _)| c == controller && m == metric).and_then(|(_, _, v)| v[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Select every rank of `values` by the radix passes, as [`statistics`] does.
    fn select_all(values: &[f64]) -> Vec<f64> {
        let mut selects: Vec<Select> = (0..values.len() as u64).map(Select::new).collect();
        for _ in 0..8 {
            for s in &mut selects {
                for &x in values {
                    s.observe(key(x));
                }
                s.narrow();
            }
        }
        selects.iter().map(Select::value).collect()
    }

    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>().prop_filter("not NaN", |x| !x.is_nan()),
            (-3i32..3).prop_map(f64::from),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(-0.0),
            Just(f64::MIN_POSITIVE / 4.0),
        ]
    }

    #[test]
    fn key_is_order_preserving_and_invertible() {
        let xs =
            [f64::NEG_INFINITY, -1e300, -1.0, -f64::MIN_POSITIVE / 2.0, -0.0, 0.0, 5e-324, 1.0, 1e300, f64::INFINITY];
        for w in xs.windows(2) {
            assert!(key(w[0]) < key(w[1]), "{} < {}", w[0], w[1]);
        }
        for x in xs {
            assert_eq!(unkey(key(x)).to_bits(), x.to_bits());
        }
    }

    proptest! {
        /// Oracle: the radix selection of every rank equals the values sorted by
        /// `total_cmp`, bit for bit (-0 before +0, as the key orders them).
        #[test]
        fn radix_selection_equals_sorting(values in proptest::collection::vec(value(), 1..60)) {
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            let selected = select_all(&values);
            for (s, x) in selected.iter().zip(&sorted) {
                prop_assert!(s.to_bits() == x.to_bits(), "{s} != {x}");
            }
        }

        /// Oracle: the planned type-7 quantiles equal interpolation over the sorted values.
        #[test]
        fn planned_quantiles_interpolate_the_sorted_values(values in proptest::collection::vec(-1e3f64..1e3, 1..80)) {
            let mut a = Accumulator::default();
            for &x in &values {
                a.first(Some(x), Some(x));
            }
            let ps = [0.0, 0.05, 0.5, 0.95, 0.99, 1.0];
            a.plan(&ps);
            for _ in 0..8 {
                for &x in &values {
                    a.observe(key(x));
                }
                a.narrow();
            }
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            for (k, p) in ps.iter().enumerate() {
                let h = (sorted.len() - 1) as f64 * p;
                let (i, frac) = (h.floor() as usize, h - h.floor());
                let want = if frac == 0.0 { sorted[i] } else { sorted[i] + frac * (sorted[i + 1] - sorted[i]) };
                prop_assert_eq!(a.quantile(k), Some(want));
            }
        }
    }

    #[test]
    fn a_quantile_next_to_infinity_is_infinite_and_an_exact_rank_is_not() {
        let mut a = Accumulator::default();
        let values = [1.0, 2.0, f64::INFINITY];
        for x in values {
            a.first(Some(x), None);
        }
        a.plan(&[0.5, 0.6, 1.0]);
        for _ in 0..8 {
            for x in values {
                a.observe(key(x));
            }
            a.narrow();
        }
        assert_eq!(a.quantile(0), Some(2.0));
        assert_eq!(a.quantile(1), Some(f64::INFINITY));
        assert_eq!(a.quantile(2), Some(f64::INFINITY));
        assert_eq!((a.mean(), a.std(), a.min()), (None, None, None));
    }

    #[test]
    fn wilson_bounds_stay_in_the_unit_interval_and_bracket_the_fraction() {
        for (k, n) in [(0.0, 1.0), (1.0, 1.0), (1000.0, 1000.0), (0.0, 1000.0), (37.0, 100.0)] {
            let (p, lo, hi) = wilson(k, n);
            assert!((0.0..=p).contains(&lo) && (p..=1.0).contains(&hi), "{k}/{n}: {lo} {p} {hi}");
        }
    }
}
