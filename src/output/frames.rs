//! The Parquet tables of flown runs: runs.parquet's columns and trace.parquet's.

use crate::campaign::{Campaign, RunRow};
use crate::control::N_ESTIMATES;
use crate::scenario::PARAM_NAMES;
use crate::sim::{METRIC_NAMES, N_METRICS, RunStatus, SATURATION_NAMES, TraceRow};

/// The columns of runs.parquet that depend on the campaign: the saturated fractions
/// (with `actuators:`) and the `p_*` columns of the optional sections. Empty for a
/// campaign without them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunsLayout {
    /// the `p_*` columns of `flight_software:`, `actuators:`, `navigation:` and `safety:`
    pub section_params: Vec<String>,
    /// the [`SATURATION_NAMES`] columns
    pub saturation: bool,
}

impl RunsLayout {
    /// The layout of `campaign`'s runs.parquet.
    pub fn of(campaign: &Campaign) -> Self {
        let spec = &campaign.spec;
        Self { section_params: spec.section_param_names(), saturation: spec.hardware.actuators.is_some() }
    }
}
use polars::prelude::*;

/// The runs.parquet columns, one row per record, in the given order: `run`, `controller`,
/// `status`, `diverged_at_s` [s], `message`, the metrics of [`METRIC_NAMES`], then the
/// applied scenario values of [`PARAM_NAMES`] (`p_*`); with `actuators:`, the
/// saturated fractions after the metrics, and the optional sections' `p_*` columns at the
/// end ([`RunsLayout`]).
pub fn runs_frame(rows: &[RunRow], layout: &RunsLayout) -> PolarsResult<DataFrame> {
    let mut cols: Vec<Column> = vec![
        Column::new("run".into(), rows.iter().map(|r| r.record.run).collect::<Vec<u64>>()),
        Column::new("controller".into(), rows.iter().map(|r| r.record.controller.name()).collect::<Vec<_>>()),
        Column::new("status".into(), rows.iter().map(|r| r.record.status.name()).collect::<Vec<_>>()),
        Column::new(
            "diverged_at_s".into(),
            rows.iter()
                .map(|r| match r.record.status {
                    RunStatus::Diverged { at_s, .. } => Some(at_s),
                    _ => None,
                })
                .collect::<Vec<Option<f64>>>(),
        ),
        Column::new("message".into(), rows.iter().map(|r| r.record.status.message()).collect::<Vec<Option<&str>>>()),
    ];
    let metrics: Vec<Option<[Option<f64>; N_METRICS]>> =
        rows.iter().map(|r| r.record.metrics.as_ref().map(|m| m.values())).collect();
    for (k, name) in METRIC_NAMES.iter().enumerate() {
        let v: Vec<Option<f64>> = metrics.iter().map(|m| m.and_then(|m| m[k])).collect();
        cols.push(Column::new(name.as_str().into(), v));
    }
    if layout.saturation {
        for (k, name) in SATURATION_NAMES.iter().enumerate() {
            let v: Vec<Option<f64>> =
                rows.iter().map(|r| r.record.metrics.as_ref().and_then(|m| m.saturation).map(|s| s[k])).collect();
            cols.push(Column::new((*name).into(), v));
        }
    }
    for (k, name) in PARAM_NAMES.iter().enumerate() {
        let v: Vec<Option<f64>> = rows.iter().map(|r| r.params.map(|p| p[k])).collect();
        cols.push(Column::new(name.as_str().into(), v));
    }
    for (k, name) in layout.section_params.iter().enumerate() {
        let v: Vec<Option<f64>> = rows.iter().map(|r| r.sections.get(k).copied()).collect();
        cols.push(Column::new(name.as_str().into(), v));
    }
    DataFrame::new(rows.len(), cols)
}

/// Names of the adaptive-estimate columns of trace.parquet.
pub const ESTIMATE_NAMES: [&str; N_ESTIMATES] = [
    "theta_hat_1",
    "theta_hat_2",
    "theta_hat_3",
    "theta_hat_4",
    "theta_hat_5",
    "theta_hat_6",
    "m_hat",
    "vartheta_hat",
    "eta_hat",
    "c1_hat",
    "c2_hat",
];

/// traces.parquet (`sim.traces`): trace.parquet's columns after a `run` column, the kept
/// runs in run order, each run's rows as `prox-mc replay` writes them.
pub fn traces_frame(traced: &[crate::campaign::TracedRun]) -> PolarsResult<DataFrame> {
    let kept: Vec<&crate::campaign::TracedRun> = traced.iter().filter(|t| t.kept).collect();
    let rows: Vec<TraceRow> = kept.iter().flat_map(|t| t.rows.iter().cloned()).collect();
    let runs: Vec<u64> = kept.iter().flat_map(|t| std::iter::repeat_n(t.run, t.rows.len())).collect();
    let mut df = trace_frame(&rows)?;
    df.insert_column(0, Column::new("run".into(), runs))?;
    Ok(df)
}

/// trace.parquet: `t_s`, `controller`, the 12 error components, `f_1..3` [N] and
/// `tau_1..3` [N m] (chaser frame), the approach geometry (`separation_m`, `off_axis_deg`,
/// `closing_speed_m_s`, `relative_speed_m_s`), `chi` and the AFT estimates (null for PD-H-infinity).
pub fn trace_frame(rows: &[TraceRow]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("t_s".into(), rows.iter().map(|r| r.t_s).collect::<Vec<_>>()),
        Column::new("controller".into(), rows.iter().map(|r| r.controller.name()).collect::<Vec<_>>()),
    ];
    type Field = (&'static str, fn(&TraceRow) -> [f64; 3]);
    let vectors: [Field; 6] = [
        ("q_e", |r| r.q_e),
        ("w_e", |r| r.w_e),
        ("r_e", |r| r.r_e),
        ("v_e", |r| r.v_e),
        ("f", |r| r.f_b),
        ("tau", |r| r.tau_b),
    ];
    for (name, get) in vectors {
        for k in 0..3 {
            cols.push(Column::new(
                format!("{name}_{}", k + 1).into(),
                rows.iter().map(|r| get(r)[k]).collect::<Vec<_>>(),
            ));
        }
    }
    type Scalar = (&'static str, fn(&TraceRow) -> f64);
    let geometry: [Scalar; 4] = [
        ("separation_m", |r| r.geometry.separation_m),
        ("off_axis_deg", |r| r.geometry.off_axis_deg),
        ("closing_speed_m_s", |r| r.geometry.closing_speed_m_s),
        ("relative_speed_m_s", |r| r.geometry.relative_speed_m_s),
    ];
    for (name, get) in geometry {
        cols.push(Column::new(name.into(), rows.iter().map(get).collect::<Vec<_>>()));
    }
    cols.push(Column::new("chi".into(), rows.iter().map(|r| r.chi).collect::<Vec<_>>()));
    if rows.first().is_some_and(|r| r.hardware.is_some()) {
        // the sampled-data loop: the command before the actuators (f, tau are applied)
        // and what the controller measured
        let hw = |r: &TraceRow| r.hardware.clone().expect("every row of a sampled-data trace has it");
        for (name, get) in [("f_cmd", 0usize), ("tau_cmd", 1)] {
            for k in 0..3 {
                let v: Vec<f64> =
                    rows.iter().map(|r| if get == 0 { hw(r).f_cmd[k] } else { hw(r).tau_cmd[k] }).collect();
                cols.push(Column::new(format!("{name}_{}", k + 1).into(), v));
            }
        }
        for (q, name) in ["meas_r_e", "meas_v_e", "meas_q_e", "meas_w_e", "meas_w", "meas_v"].iter().enumerate() {
            for k in 0..3 {
                let v: Vec<f64> = rows.iter().map(|r| hw(r).measured[q][k]).collect();
                cols.push(Column::new(format!("{name}_{}", k + 1).into(), v));
            }
        }
    }
    for (k, name) in ESTIMATE_NAMES.iter().enumerate() {
        cols.push(Column::new((*name).into(), rows.iter().map(|r| r.estimates.map(|e| e[k])).collect::<Vec<_>>()));
    }
    DataFrame::new(rows.len(), cols)
}
