//! The outputs of a gain search: tune.parquet, tune_runs.parquet and best.yaml.

use super::frames::{RunsLayout, runs_frame};
use crate::campaign::RunRow;
use crate::control::ControllerSpec;
use crate::tune::{Candidate, Entry, TuneOutcome};
use polars::prelude::*;
use std::path::Path;

/// The tune_runs.parquet schema: `candidate`, then the runs.parquet columns.
pub fn tune_runs_schema(layout: &RunsLayout) -> PolarsResult<Schema> {
    Ok(tune_runs_frame(&[], layout)?.schema().as_ref().clone())
}

/// The best feasible candidate of the tune.parquet at `path` among its rows scored on
/// `runs` scenarios: (candidate, objective, the values of the columns `gains`), the lowest
/// finite objective, ties to the lower candidate id; `None` when no row qualifies.
pub fn best_on(path: &Path, runs: u64, gains: &[String]) -> PolarsResult<Option<(u32, f64, Vec<f64>)>> {
    let df = ParquetReader::new(std::fs::File::open(path)?).finish()?;
    let candidate = df.column("candidate")?.u32()?.clone();
    let scored = df.column("runs")?.u64()?.clone();
    let objective = df.column("objective")?.f64()?.clone();
    let feasible = df.column("feasible")?.bool()?.clone();
    let values: Vec<Float64Chunked> =
        gains.iter().map(|g| Ok(df.column(g)?.f64()?.clone())).collect::<PolarsResult<_>>()?;
    let mut best: Option<(u32, f64, usize)> = None;
    for i in 0..df.height() {
        let (Some(c), Some(v)) = (candidate.get(i), objective.get(i)) else { continue };
        if scored.get(i) != Some(runs) || feasible.get(i) != Some(true) || !v.is_finite() {
            continue;
        }
        if best.is_none_or(|(bc, bv, _)| v < bv || (v == bv && c < bc)) {
            best = Some((c, v, i));
        }
    }
    Ok(best.map(|(c, v, i)| (c, v, values.iter().map(|g| g.get(i).unwrap_or(f64::NAN)).collect())))
}

/// tune_runs.parquet rows: `candidate`, then the runs.parquet columns.
pub fn tune_runs_frame(rows: &[(u32, RunRow)], layout: &RunsLayout) -> PolarsResult<DataFrame> {
    let ids: Vec<u32> = rows.iter().map(|(c, _)| *c).collect();
    let rows: Vec<RunRow> = rows.iter().map(|(_, r)| r.clone()).collect();
    let mut df = runs_frame(&rows, layout)?;
    df.insert_column(0, Column::new("candidate".into(), ids))?;
    Ok(df)
}

/// tune.parquet: one row per (candidate, rung) flown, then one per skipped candidate.
pub fn tune_frame(o: &TuneOutcome) -> PolarsResult<DataFrame> {
    let t = &o.tune;
    let used = t.stats_used();
    let skipped: Vec<&Candidate> = o.candidates.iter().filter(|c| c.skipped.is_some()).collect();
    let n = o.entries.len() + skipped.len();
    let cand = |id: u32| &o.candidates[id as usize];
    let ids: Vec<u32> = o.entries.iter().map(|e| e.candidate).chain(skipped.iter().map(|c| c.id)).collect();
    let opt = |f: &dyn Fn(&Entry) -> Option<f64>| -> Vec<Option<f64>> {
        o.entries.iter().map(f).chain(skipped.iter().map(|_| None)).collect()
    };
    let mut cols = vec![
        Column::new("candidate".into(), ids.clone()),
        Column::new("is_base".into(), ids.iter().map(|&c| cand(c).is_base).collect::<Vec<_>>()),
        Column::new(
            "rung".into(),
            o.entries.iter().map(|e| Some(e.rung)).chain(skipped.iter().map(|_| None)).collect::<Vec<Option<u32>>>(),
        ),
        Column::new(
            "runs".into(),
            o.entries
                .iter()
                .map(|e| Some(e.score.runs))
                .chain(skipped.iter().map(|_| None))
                .collect::<Vec<Option<u64>>>(),
        ),
    ];
    if matches!(t.search, crate::tune::Search::Cmaes(_)) {
        // the CMA-ES generation that drew the candidate (null: the base campaign's gains)
        cols.push(Column::new(
            "generation".into(),
            ids.iter().map(|&c| cand(c).generation).collect::<Vec<Option<u32>>>(),
        ));
    }
    for (k, (name, _)) in t.space.iter().enumerate() {
        cols.push(Column::new(name.as_str().into(), ids.iter().map(|&c| cand(c).values[k]).collect::<Vec<f64>>()));
    }
    for (k, s) in used.iter().enumerate() {
        cols.push(Column::new(s.to_string().into(), opt(&|e| e.score.stats[k])));
    }
    cols.push(Column::new("objective".into(), opt(&|e| Some(e.score.objective))));
    let flag = |f: &dyn Fn(&Entry) -> bool| -> Vec<Option<bool>> {
        o.entries.iter().map(|e| Some(f(e))).chain(skipped.iter().map(|_| None)).collect()
    };
    cols.push(Column::new("feasible".into(), flag(&|e| e.score.feasible())));
    cols.push(Column::new(
        "violated".into(),
        o.entries
            .iter()
            .map(|e| e.score.violated())
            .chain(skipped.iter().map(|_| None))
            .collect::<Vec<Option<String>>>(),
    ));
    cols.push(Column::new("pareto_optimal".into(), flag(&|e| e.pareto_optimal)));
    cols.push(Column::new(
        "rank".into(),
        o.entries.iter().map(|e| Some(e.rank)).chain(skipped.iter().map(|_| None)).collect::<Vec<Option<u32>>>(),
    ));
    cols.push(Column::new("promoted".into(), flag(&|e| e.promoted)));
    cols.push(Column::new(
        "skipped".into(),
        o.entries
            .iter()
            .map(|_| None)
            .chain(skipped.iter().map(|c| c.skipped.clone()))
            .collect::<Vec<Option<String>>>(),
    ));
    DataFrame::new(n, cols)
}

/// How every best.yaml starts (so that `--force` removes only one prox-mc wrote).
pub const BEST_YAML_HEADER: &str = "# prox-mc tune ";

/// best.yaml: the best candidate's full gains block, ready to paste under `controllers:`.
pub fn best_yaml(o: &TuneOutcome, best: &Entry) -> String {
    let t = &o.tune;
    let c = &o.candidates[best.candidate as usize];
    let mut out = format!(
        "{BEST_YAML_HEADER}{}: best of {} candidates (candidate {}{}), rank 1 of the final rung\n# objective {} = {} over {} scenarios (seed {}) of {}\n# paste under a campaign's `controllers:`\n{}:\n  gains:\n",
        t.name,
        o.candidates.len(),
        c.id,
        if c.is_base { ", the base gains" } else { "" },
        t.objective.iter().map(|(s, w)| format!("{w} * {s}")).collect::<Vec<_>>().join(" + "),
        best.score.objective,
        best.score.runs,
        t.base.seed,
        t.base_path.display(),
        t.controller.name(),
    );
    for (name, v) in c.spec.named_gains() {
        out += &format!("    {name}: {v:?}\n");
    }
    if let ControllerSpec::Aft { initial, .. } = c.spec {
        // the estimates the candidate flew with (the base campaign's)
        out += &format!(
            "  initial_estimates:\n    theta_hat_kgm2: {:?}\n    m_hat_kg: {:?}\n    vartheta_hat: {:?}\n    eta_hat: {:?}\n    c1_hat: {:?}\n    c2_hat: {:?}\n",
            initial.theta_hat, initial.m_hat, initial.vartheta_hat, initial.eta_hat, initial.c1_hat, initial.c2_hat
        );
    }
    out
}
