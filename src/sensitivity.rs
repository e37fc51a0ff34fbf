//! sensitivity.parquet, and the per-run data the campaign figures draw: which sampled
//! parameter drives which metric.
//!
//! For every parameter that varies across the campaign's runs (the `p_*` columns of
//! runs.parquet, plus four derived quantities a GNC engineer reasons in: the target's and
//! the chaser's initial rate magnitudes, the initial separation of the mass centres and
//! the initial attitude offset), [`spearman`] gives its rank correlation with each key
//! metric ([`KEY_METRICS`]) of each controller, over the runs whose scenario was drawn.
//! A metric with no value (an error that never settled, a run that did not complete)
//! ranks as `+inf`, the worst, as in the summary's quantiles: so a parameter that makes
//! runs fail correlates positively with the metric. Ties share their mean rank.
//!
//! Memory: the key metrics of the runs stay in memory for the figures (8 bytes per run,
//! metric and controller: 160 bytes per run), with their ranks (4 bytes each); parameters
//! are read from runs.parquet one column at a time. So that memory does not grow with the
//! campaign, a campaign of more than [`MAX_RUNS`] runs is represented by its first
//! `MAX_RUNS` runs: the runs are independent draws, so these are a uniform random sample
//! (the standard error of a correlation is then about 0.007), and `n` in
//! sensitivity.parquet and the figure titles say how many were used. summary.parquet
//! stays exact over every run.

use crate::control::ControllerKind;
use crate::scenario::PARAM_NAMES;
use polars::prelude::*;

/// A table of runs in runs.parquet's layout (one row per run and controller, in (run,
/// controller) order), read a few columns at a time: `output::ParquetColumns` reads
/// them from the file.
pub trait RunColumns {
    /// Rows in the table.
    fn rows(&self) -> Result<usize, ColumnsError>;
    /// The first `rows` rows of columns `names`.
    fn read(&self, names: &[&str], rows: usize) -> Result<DataFrame, ColumnsError>;
}

/// Why the runs could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ColumnsError {
    /// the source could not be opened or read
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// the columns could not be decoded
    #[error(transparent)]
    Polars(#[from] PolarsError),
    /// the rows are not those of the campaign (a count or an order)
    #[error("{0}")]
    Invalid(String),
}

/// The metrics whose sensitivities are computed and drawn: each error's settling time and
/// steady-state peak, and the force and torque impulses.
pub const KEY_METRICS: [&str; 10] = [
    "q_e_settle_s",
    "w_e_settle_s",
    "r_e_settle_s",
    "v_e_settle_s",
    "q_e_steady_peak",
    "w_e_steady_peak",
    "r_e_steady_peak",
    "v_e_steady_peak",
    "force_impulse_ns",
    "torque_impulse_nms",
];

/// Short names of [`KEY_METRICS`] for figure columns.
pub const KEY_METRIC_SHORT: [&str; 10] =
    ["q settle", "w settle", "r settle", "v settle", "q peak", "w peak", "r peak", "v peak", "F impulse", "T impulse"];

/// The derived parameters: name, unit, and the runs.parquet columns they are computed from.
pub const DERIVED: [(&str, &str); 4] = [
    ("target_rate_norm_rad_s", "rad/s"),
    ("chaser_rate_norm_rad_s", "rad/s"),
    ("separation0_m", "m"),
    ("attitude_offset0_deg", "deg"),
];

/// Ranks 1..=n of `values` in increasing order (`+inf` last), ties sharing the mean of
/// their ranks. `values` must hold no NaN.
pub fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut out = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && values[order[j]] == values[order[i]] {
            j += 1;
        }
        // positions i..j (0-based) share ranks i+1..=j: their mean is (i + 1 + j) / 2
        let r = (i + 1 + j) as f64 / 2.0;
        for &k in &order[i..j] {
            out[k] = r;
        }
        i = j;
    }
    out
}

/// Pearson's correlation of two equally long samples; `None` when either is constant or
/// there are fewer than two values.
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    assert_eq!(x.len(), y.len());
    let n = x.len() as f64;
    if x.len() < 2 {
        return None;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    (sxx > 0.0 && syy > 0.0).then(|| (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// Spearman's rank correlation: Pearson's over [`ranks`].
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    pearson(&ranks(x), &ranks(y))
}

/// Pearson's correlation of two rank vectors stored as `f32` (ranks and half ranks are
/// exact in `f32` below 2^23 runs), accumulated in `f64`.
fn pearson_ranks(x: &[f32], y: &[f32]) -> Option<f64> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let m = (n as f64 + 1.0) / 2.0; // the mean of any ranking of n values, ties or not
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (f64::from(*a) - m, f64::from(*b) - m);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    (sxx > 0.0 && syy > 0.0).then(|| (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// The most runs the figures and sensitivity.parquet read (the first ones).
pub const MAX_RUNS: usize = 20_000;

/// The key metrics of the runs of a campaign (the first [`MAX_RUNS`]), read back from its
/// runs.parquet.
pub struct CampaignData {
    pub controllers: Vec<ControllerKind>,
    /// runs read: the first `n` of `total`
    pub n: usize,
    /// runs in runs.parquet
    pub total: usize,
    /// `completed[c][i]`: controller c's run i ended `ok`
    pub completed: Vec<Vec<bool>>,
    /// `values[c][k][i]`: [`KEY_METRICS`]`[k]` of controller c in run i; NaN when null
    pub values: Vec<Vec<Vec<f64>>>,
    /// run i's scenario was drawn (not `sample_failed`), so it has parameters
    pub drawn: Vec<bool>,
}

/// Column `name` of `df` as f64, nulls as NaN, every `nc`-th row from row `c`.
fn f64_rows(df: &DataFrame, name: &str, c: usize, nc: usize) -> Result<Vec<f64>, ColumnsError> {
    let col = df.column(name)?.f64()?;
    Ok(col.iter().skip(c).step_by(nc).map(|v| v.unwrap_or(f64::NAN)).collect())
}

impl CampaignData {
    /// Read the key metrics of the runs of `source`, flown with `controllers` (rows in
    /// (run, controller) order, as `output::RunsWriter` writes them; checked).
    pub fn read(source: &dyn RunColumns, controllers: &[ControllerKind]) -> Result<Self, ColumnsError> {
        Self::read_first(source, controllers, MAX_RUNS)
    }

    /// [`CampaignData::read`] of the first `max_runs` runs.
    pub fn read_first(
        source: &dyn RunColumns,
        controllers: &[ControllerKind],
        max_runs: usize,
    ) -> Result<Self, ColumnsError> {
        let nc = controllers.len();
        let rows = source.rows()?;
        if nc == 0 || !rows.is_multiple_of(nc) {
            return Err(ColumnsError::Invalid(format!(
                "{rows} rows is not a whole number of runs of {nc} controllers"
            )));
        }
        let (total, n) = (rows / nc, (rows / nc).min(max_runs));
        let head = source.read(&["controller", "status"], n * nc)?;
        let column = |name: &str| head.column(name).and_then(|s| s.str().cloned());
        for (i, name) in column("controller")?.iter().enumerate() {
            let want = controllers[i % nc].name();
            if name != Some(want) {
                return Err(ColumnsError::Invalid(format!("row {i} is controller {name:?}, not {want}")));
            }
        }
        let statuses = column("status")?;
        let completed: Vec<Vec<bool>> =
            (0..nc).map(|c| statuses.iter().skip(c).step_by(nc).map(|s| s == Some("ok")).collect()).collect();
        let drawn = statuses.iter().step_by(nc).map(|s| s != Some("sample_failed")).collect();
        drop(head);
        let mut values = vec![Vec::with_capacity(KEY_METRICS.len()); nc];
        for m in KEY_METRICS {
            let df = source.read(&[m], n * nc)?;
            for (c, v) in values.iter_mut().enumerate() {
                v.push(f64_rows(&df, m, c, nc)?);
            }
        }
        Ok(Self { controllers: controllers.to_vec(), n, total, completed, values, drawn })
    }

    /// " (the first 20000 of 100000 runs)" when the campaign has more than [`MAX_RUNS`]
    /// runs, for figure titles.
    pub fn scope(&self) -> String {
        if self.n < self.total { format!(" (the first {} of {} runs)", self.n, self.total) } else { String::new() }
    }

    /// Values of metric `k` of controller `c` over the drawn runs, null as `+inf`.
    fn ranked_metric(&self, c: usize, k: usize) -> Vec<f32> {
        let v: Vec<f64> = self.values[c][k]
            .iter()
            .zip(&self.drawn)
            .filter(|(_, d)| **d)
            .map(|(x, _)| if x.is_nan() { f64::INFINITY } else { *x })
            .collect();
        ranks(&v).into_iter().map(|r| r as f32).collect()
    }

    /// Parameter `name` (a `p_*` column or a [`DERIVED`] one) of every run, NaN where the
    /// scenario was not drawn.
    pub fn parameter(&self, source: &dyn RunColumns, name: &str) -> Result<Vec<f64>, ColumnsError> {
        let nc = self.controllers.len();
        let cols = |body: &str, key: &str, k: usize| -> Vec<String> {
            (1..=k).map(|i| format!("p_{body}_{key}_{i}")).collect()
        };
        let norm = |names: &[String], other: Option<&[String]>| -> Result<Vec<f64>, ColumnsError> {
            let mut all: Vec<&str> = names.iter().map(String::as_str).collect();
            all.extend(other.unwrap_or_default().iter().map(String::as_str));
            let df = source.read(&all, self.n * nc)?;
            let a: Vec<Vec<f64>> = names.iter().map(|m| f64_rows(&df, m, 0, nc)).collect::<Result<_, _>>()?;
            let b: Vec<Vec<f64>> =
                other.unwrap_or_default().iter().map(|m| f64_rows(&df, m, 0, nc)).collect::<Result<_, _>>()?;
            Ok((0..self.n)
                .map(|i| {
                    let d = |k: usize| a[k][i] - b.get(k).map_or(0.0, |b| b[i]);
                    (0..a.len()).map(|k| d(k) * d(k)).sum::<f64>().sqrt()
                })
                .collect())
        };
        match name {
            "target_rate_norm_rad_s" => norm(&cols("target", "rate_rad_s", 3), None),
            "chaser_rate_norm_rad_s" => norm(&cols("chaser", "rate_rad_s", 3), None),
            "separation0_m" => norm(&cols("chaser", "position_m", 3), Some(&cols("target", "position_m", 3))),
            "attitude_offset0_deg" => {
                let (qc, qt) = (cols("chaser", "attitude_q", 4), cols("target", "attitude_q", 4));
                let all: Vec<&str> = qc.iter().chain(&qt).map(String::as_str).collect();
                let df = source.read(&all, self.n * nc)?;
                let q: Vec<Vec<f64>> = all.iter().map(|m| f64_rows(&df, m, 0, nc)).collect::<Result<_, _>>()?;
                Ok((0..self.n)
                    .map(|i| {
                        let dot: f64 = (0..4).map(|k| q[k][i] * q[4 + k][i]).sum();
                        2.0 * dot.abs().min(1.0).acos().to_degrees()
                    })
                    .collect())
            }
            _ => {
                let df = source.read(&[name], self.n * nc)?;
                f64_rows(&df, name, 0, nc)
            }
        }
    }
}

/// One parameter's correlations.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterRow {
    pub name: String,
    pub unit: &'static str,
    /// one of [`DERIVED`], not a runs.parquet column
    pub derived: bool,
    /// per (controller, key metric) in [`Sensitivity::columns`] order; `None` when the
    /// metric does not vary
    pub rho: Vec<Option<f64>>,
}

impl ParameterRow {
    /// The largest |rho| over every metric and controller (what the ranking sorts by).
    pub fn importance(&self) -> f64 {
        self.rho.iter().flatten().fold(0.0f64, |m, r| m.max(r.abs()))
    }
}

/// Every varying parameter's rank correlation with every key metric.
pub struct Sensitivity {
    /// (controller, index into [`KEY_METRICS`]), controller-major
    pub columns: Vec<(ControllerKind, usize)>,
    /// runs whose scenario was drawn: the sample size of every correlation
    pub n: usize,
    /// sorted by [`ParameterRow::importance`], largest first
    pub rows: Vec<ParameterRow>,
}

impl Sensitivity {
    /// Compute it from the runs of `source` and their key metrics in `data`.
    pub fn compute(source: &dyn RunColumns, data: &CampaignData) -> Result<Self, ColumnsError> {
        let columns: Vec<(ControllerKind, usize)> =
            data.controllers.iter().flat_map(|&c| (0..KEY_METRICS.len()).map(move |k| (c, k))).collect();
        let metric_ranks: Vec<Vec<f32>> = (0..data.controllers.len())
            .flat_map(|c| (0..KEY_METRICS.len()).map(move |k| (c, k)))
            .map(|(c, k)| data.ranked_metric(c, k))
            .collect();
        let n = data.drawn.iter().filter(|d| **d).count();
        let mut rows = Vec::new();
        let names =
            PARAM_NAMES.iter().map(|p| (p.as_str(), "", false)).chain(DERIVED.iter().map(|(d, u)| (*d, *u, true)));
        for (name, unit, derived) in names {
            let x: Vec<f64> = data
                .parameter(source, name)?
                .into_iter()
                .zip(&data.drawn)
                .filter(|(_, d)| **d)
                .map(|(x, _)| x)
                .collect();
            let varies = x.iter().all(|v| v.is_finite()) && x.windows(2).any(|w| w[0] != w[1]);
            if !varies {
                continue;
            }
            let rx: Vec<f32> = ranks(&x).into_iter().map(|r| r as f32).collect();
            let rho = metric_ranks.iter().map(|ry| pearson_ranks(&rx, ry)).collect();
            let unit = if derived { unit } else { param_unit(name) };
            rows.push(ParameterRow { name: name.to_string(), unit, derived, rho });
        }
        rows.sort_by(|a, b| b.importance().total_cmp(&a.importance()).then_with(|| a.name.cmp(&b.name)));
        Ok(Self { columns, n, rows })
    }

    /// |rho| below this is indistinguishable from zero at the 5% level (two-sided, the
    /// large-sample normal approximation 1.96 / sqrt(n - 1)).
    pub fn noise_level(&self) -> f64 {
        1.959_963_984_540_054 / ((self.n as f64 - 1.0).max(1.0)).sqrt()
    }

    /// sensitivity.parquet: one row per (parameter, controller, metric), parameters in
    /// importance order (`importance_rank` 1 = the strongest).
    pub fn frame(&self) -> PolarsResult<DataFrame> {
        let (mut parameter, mut derived, mut rank, mut controller, mut metric, mut rho) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        for (r, row) in self.rows.iter().enumerate() {
            for (&(c, k), v) in self.columns.iter().zip(&row.rho) {
                parameter.push(row.name.as_str());
                derived.push(row.derived);
                rank.push(r as u32 + 1);
                controller.push(c.name());
                metric.push(KEY_METRICS[k]);
                rho.push(*v);
            }
        }
        let n = vec![self.n as u64; rho.len()];
        let height = rho.len();
        DataFrame::new(
            height,
            vec![
                Column::new("parameter".into(), parameter),
                Column::new("derived".into(), derived),
                Column::new("importance_rank".into(), rank),
                Column::new("controller".into(), controller),
                Column::new("metric".into(), metric),
                Column::new("spearman".into(), rho),
                Column::new("n".into(), n),
            ],
        )
    }
}

/// The unit in a `p_*` column name (its last unit token), for axis labels.
pub fn param_unit(name: &str) -> &'static str {
    // "_amplitude_nm" before "_amplitude_n", which it contains
    const UNITS: [(&str, &str); 11] = [
        ("_mass_kg", "kg"),
        ("_inertia_kgm2", "kg m^2"),
        ("_position_m", "m"),
        ("_velocity_m_s", "m/s"),
        ("_attitude_q", "-"),
        ("_rate_rad_s", "rad/s"),
        ("_docking_offset_m", "m"),
        ("_amplitude_nm", "N m"),
        ("_amplitude_n", "N"),
        ("_frequency_rad_s", "rad/s"),
        ("_phase_rad", "rad"),
    ];
    UNITS.iter().find(|(k, _)| name.contains(k)).map_or("", |(_, u)| u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_matches_the_textbook_case() {
        // IQ against hours of television per week, ten people, no ties: by hand,
        // sum d^2 = 194, rho = 1 - 6 * 194 / (10 * 99) = -29/165.
        let iq = [106.0, 100.0, 86.0, 101.0, 99.0, 103.0, 97.0, 113.0, 112.0, 110.0];
        let tv = [7.0, 27.0, 2.0, 50.0, 28.0, 29.0, 20.0, 12.0, 6.0, 17.0];
        let rho = spearman(&iq, &tv).unwrap();
        assert!((rho - (-29.0 / 165.0)).abs() < 1e-15, "{rho}");
    }

    #[test]
    fn ties_share_their_mean_rank_and_infinity_ranks_last() {
        assert_eq!(ranks(&[1.0, 2.0, 2.0, 3.0]), [1.0, 2.5, 2.5, 4.0]);
        assert_eq!(ranks(&[1.0, f64::INFINITY, f64::INFINITY, 2.0]), [1.0, 3.5, 3.5, 2.0]);
        // by hand: ranks x 1, 2.5, 2.5, 4 and y 1, 3, 2, 4 (means 2.5): sxy = 4.5,
        // sxx = 4.5, syy = 5, so rho = 4.5 / sqrt(22.5) = 3 / sqrt(10)
        let rho = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 3.0, 2.0, 4.0]).unwrap();
        assert!((rho - 3.0 / 10f64.sqrt()).abs() < 1e-15, "{rho}");
    }

    #[test]
    fn constant_samples_have_no_correlation_and_monotone_maps_have_one() {
        assert_eq!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(spearman(&[1.0], &[2.0]), None);
        let x = [0.3, -1.0, 2.0, 5.0, 0.0];
        let y: Vec<f64> = x.iter().map(|v: &f64| v.exp()).collect();
        assert_eq!(spearman(&x, &y), Some(1.0));
        let z: Vec<f64> = x.iter().map(|v| -v * v * v).collect();
        assert_eq!(spearman(&x, &z), Some(-1.0));
    }

    #[test]
    fn f32_rank_correlation_equals_the_f64_one() {
        let x = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0, 3.0, 5.0];
        let y = [2.0, 7.0, 1.0, 8.0, 2.0, 8.0, 1.0, 8.0, 2.0, 8.0, f64::INFINITY];
        let f = |v: &[f64]| ranks(v).into_iter().map(|r| r as f32).collect::<Vec<_>>();
        let a = pearson_ranks(&f(&x), &f(&y)).unwrap();
        let b = spearman(&x, &y).unwrap();
        assert!((a - b).abs() < 1e-14, "{a} {b}");
    }

    #[test]
    fn units_come_from_the_column_names() {
        assert_eq!(param_unit("p_chaser_mass_kg"), "kg");
        assert_eq!(param_unit("p_disturbance_torque_amplitude_nm_2"), "N m");
        assert_eq!(param_unit("p_disturbance_force_amplitude_n_1"), "N");
        assert_eq!(param_unit("p_target_rate_rad_s_3"), "rad/s");
        assert_eq!(param_unit("p_disturbance_force_phase_rad"), "rad");
    }
}
