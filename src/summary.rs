//! summary.parquet and paired.parquet: statistics computed by polars over runs.parquet,
//! read back from disk, so the statistics see exactly the rows a user's tools see.
//!
//! How each statistic treats runs that did not complete (status `diverged` or
//! `sample_failed`, whose metrics are null) and errors that never settled:
//! - `count` is every row of the controller; `ok_count` the rows with status `ok`.
//! - `settled_fraction` = runs whose error settled / `count`: a run that did not complete
//!   counts as not settled. `settled_lo95`/`settled_hi95` are its Wilson 95% interval.
//!   These three are null for metrics that are not settling times.
//! - For a settling time (`*_settle_s`), the quantiles `p05..p99` and `max` are over all
//!   `count` rows, with a run that never settled or did not complete taken as settling at
//!   `+inf`: a `p95` is finite only if at least 95% of runs settled, so no gate on it can
//!   pass by ignoring the failures. `mean`, `std` and `min` are over the settled runs.
//! - For every other metric, every statistic is over the `ok` rows only.
//! - Quantiles interpolate linearly between order statistics (`h = (n - 1) p`, numpy's
//!   default); `std` is the sample standard deviation (ddof = 1).

use crate::gates::STAT_NAMES;
use crate::sim::{METRIC_NAMES, is_settle_metric};
use polars::prelude::*;
use std::path::Path;

/// The quantiles of summary.parquet, with their column names.
const QUANTILES: [(&str, f64); 5] = [("p05", 0.05), ("p50", 0.50), ("p90", 0.90), ("p95", 0.95), ("p99", 0.99)];

/// z of the two-sided 95% Wilson interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The named columns of runs.parquet, read eagerly (only those columns are decoded).
fn runs(path: &Path, columns: &[&str]) -> PolarsResult<LazyFrame> {
    let file = std::fs::File::open(path).map_err(|e| polars_err!(ComputeError: "{}: {e}", path.display()))?;
    let columns = columns.iter().map(|c| c.to_string()).collect();
    Ok(ParquetReader::new(file).with_columns(Some(columns)).finish()?.lazy())
}

fn clamp01(e: Expr) -> Expr {
    let upper = when(e.clone().gt(lit(1.0))).then(lit(1.0)).otherwise(e);
    when(upper.clone().lt(lit(0.0))).then(lit(0.0)).otherwise(upper)
}

/// summary.parquet: one row per (controller, metric), sorted by controller then metric in
/// runs.parquet column order.
pub fn summary_frame(runs_parquet: &Path) -> PolarsResult<DataFrame> {
    let mut parts = Vec::new();
    for (order, metric) in METRIC_NAMES.iter().enumerate() {
        let v = col(metric.as_str());
        let settle = is_settle_metric(metric);
        // A null is a run that did not complete (any metric) or never settled (settling
        // times): +inf for the quantiles and the max.
        let q = v.clone().fill_null(lit(f64::INFINITY));
        let n = len().cast(DataType::Float64);
        let mut aggs = vec![
            len().cast(DataType::UInt64).alias("count"),
            col("status").eq(lit("ok")).sum().cast(DataType::UInt64).alias("ok_count"),
        ];
        if settle {
            let k = v.clone().is_not_null().sum().cast(DataType::Float64);
            let p = k.clone() / n.clone();
            let z2n = lit(Z95 * Z95) / n.clone();
            let centre = (p.clone() + z2n.clone() / lit(2.0)) / (lit(1.0) + z2n.clone());
            let half = lit(Z95) / (lit(1.0) + z2n.clone())
                * (p.clone() * (lit(1.0) - p.clone()) / n.clone() + z2n.clone() / (lit(4.0) * n.clone())).sqrt();
            aggs.push(p.alias("settled_fraction"));
            // clipped: rounding can put a bound of an all-settled campaign a ulp past 1
            aggs.push(clamp01(centre.clone() - half.clone()).alias("settled_lo95"));
            aggs.push(clamp01(centre + half).alias("settled_hi95"));
        } else {
            for name in ["settled_fraction", "settled_lo95", "settled_hi95"] {
                aggs.push(lit(NULL).cast(DataType::Float64).alias(name));
            }
        }
        aggs.push(v.clone().mean().alias("mean"));
        aggs.push(v.clone().std(1).alias("std"));
        aggs.push(v.clone().min().alias("min"));
        for (name, p) in QUANTILES {
            aggs.push(q.clone().quantile(lit(p), QuantileMethod::Linear).alias(name));
        }
        aggs.push(q.max().alias("max"));
        // One metric at a time, collected before the next: only three columns of
        // runs.parquet are in memory at once, whatever the number of metrics.
        parts.push(
            runs(runs_parquet, &["controller", "status", metric])?
                .group_by([col("controller")])
                .agg(aggs)
                .with_columns([lit(metric.as_str()).alias("metric"), lit(order as u32).alias("order")])
                .collect()?
                .lazy(),
        );
    }
    let mut select = vec![col("controller"), col("metric")];
    select.extend(STAT_NAMES.iter().map(|s| col(*s)));
    concat(parts, UnionArgs::default())?
        .sort(["controller", "order"], SortMultipleOptions::default())
        .select(select)
        .collect()
}

/// paired.parquet: per metric, AFT minus PD-H-infinity on the same scenario (common random
/// numbers). `n_pairs` counts runs where both completed (and, for a settling time, both
/// settled); `diff_mean`, `diff_p50`, `diff_p95` are over those. `aft_better_fraction` is
/// the fraction of runs where both completed (`n_compared`) in which the AFT value is
/// lower, a never-settled error counting as `+inf` (so a tie of two unsettled runs is not
/// a win). Runs where only one controller failed to complete are not compared; they are
/// counted in `n_aft_only_failed` and `n_pd_only_failed`. `None` unless both controllers
/// were flown.
pub fn paired_frame(runs_parquet: &Path, controllers: &[&str]) -> PolarsResult<Option<DataFrame>> {
    if !(controllers.contains(&"aft") && controllers.contains(&"pd_hinf")) {
        return Ok(None);
    }
    let side = |name: &str, metric: &str| -> PolarsResult<LazyFrame> {
        let cols =
            [col("run"), col("status").alias(format!("status_{name}")), col(metric).alias(format!("{metric}_{name}"))];
        Ok(runs(runs_parquet, &["run", "controller", "status", metric])?
            .filter(col("controller").eq(lit(name)))
            .select(cols))
    };
    let both_ok = col("status_aft").eq(lit("ok")).and(col("status_pd_hinf").eq(lit("ok")));
    let mut parts = Vec::new();
    for metric in METRIC_NAMES.iter() {
        // One metric at a time, collected before the next (bounded memory, as above).
        let joined = side("aft", metric)?.join(
            side("pd_hinf", metric)?,
            [col("run")],
            [col("run")],
            JoinArgs::new(JoinType::Inner),
        );
        let (a, b) = (col(format!("{metric}_aft")), col(format!("{metric}_pd_hinf")));
        let d = (a.clone() - b.clone()).filter(both_ok.clone());
        let (ai, bi) = if is_settle_metric(metric) {
            (a.fill_null(lit(f64::INFINITY)), b.fill_null(lit(f64::INFINITY)))
        } else {
            (a, b)
        };
        let better = ai.lt(bi).filter(both_ok.clone()).cast(DataType::Float64);
        parts.push(
            joined
                .clone()
                .select([
                    lit(metric.as_str()).alias("metric"),
                    both_ok.clone().sum().cast(DataType::UInt64).alias("n_compared"),
                    col("status_aft")
                        .neq(lit("ok"))
                        .and(col("status_pd_hinf").eq(lit("ok")))
                        .sum()
                        .cast(DataType::UInt64)
                        .alias("n_aft_only_failed"),
                    col("status_pd_hinf")
                        .neq(lit("ok"))
                        .and(col("status_aft").eq(lit("ok")))
                        .sum()
                        .cast(DataType::UInt64)
                        .alias("n_pd_only_failed"),
                    d.clone().is_not_null().sum().cast(DataType::UInt64).alias("n_pairs"),
                    d.clone().mean().alias("diff_mean"),
                    d.clone().quantile(lit(0.5), QuantileMethod::Linear).alias("diff_p50"),
                    d.quantile(lit(0.95), QuantileMethod::Linear).alias("diff_p95"),
                    better.mean().alias("aft_better_fraction"),
                ])
                .collect()?
                .lazy(),
        );
    }
    concat(parts, UnionArgs::default())?.collect().map(Some)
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
