//! `prox-mc tune`: grid, random and Latin-hypercube searches over one controller's gains,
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

use crate::Error;
use crate::campaign::{fly_one_group, progress_bar_of};
use crate::config::tune::{GainSpace, Search, StatRef, TuneSpec};
use crate::control::ControllerSpec;
use crate::gates::{self, OVER_EXISTING_VALUES, Verdict};
use crate::sampling::stream;
use crate::sim::LANE_GROUP;
use crate::sink::{OutputDir, RunRow, RunsWriter, runs_frame};
use crate::summary::{Side, SummaryTable, statistics_of};
use polars::prelude::*;
use rand::RngExt;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// (candidate, run) items per parallel chunk: one part of tune_runs.parquet.
pub const CHUNK_ITEMS: usize = 256;

/// The command-line choices of `prox-mc tune` (those of `prox-mc run`).
pub type TuneOptions = crate::campaign::RunOptions;

/// One point of the search.
#[derive(Debug, Clone)]
pub struct Candidate {
    pub id: u32,
    /// the searched gains' values, in the order of `TuneSpec::space`
    pub values: Vec<f64>,
    pub spec: ControllerSpec,
    /// whether these are the base campaign's gains
    pub is_base: bool,
    /// why the candidate is not flown (Theorem 1 without `allow_unproven`, RK4 step)
    pub skipped: Option<String>,
}

/// The candidates of a search, base first when `include_base` adds it; every candidate
/// is a distinct point.
pub fn candidates(t: &TuneSpec) -> Vec<Candidate> {
    let dims: Vec<&GainSpace> = t.space.iter().map(|(_, s)| s).collect();
    let points: Vec<Vec<f64>> = match t.search {
        Search::Grid => grid(&dims),
        Search::Random(n) => (0..n)
            .map(|i| {
                t.space
                    .iter()
                    .map(|(name, s)| s.at(stream(t.base.seed, i, &format!("tune.random.{name}")).random()))
                    .collect()
            })
            .collect(),
        Search::LatinHypercube(n) => latin_hypercube(t.search_seed, n, &t.space),
    };
    let base = t.base_controller();
    let base_values: Vec<f64> = t
        .space
        .iter()
        .map(|(name, _)| base.named_gains().iter().find(|(g, _)| g == name).expect("validated gain").1)
        .collect();
    let mut out: Vec<Vec<f64>> = Vec::new();
    if t.include_base {
        out.push(base_values.clone());
    }
    // A point drawn twice (a random search over lists, say) is flown once.
    for p in points {
        if !out.contains(&p) {
            out.push(p);
        }
    }
    out.into_iter()
        .enumerate()
        .map(|(id, values)| {
            let mut spec = base;
            for ((name, _), v) in t.space.iter().zip(&values) {
                assert!(spec.set_gain(name, *v), "validated gain {name}");
            }
            let violations = spec.violations();
            let mut reasons = Vec::new();
            if !violations.is_empty() && !t.allow_unproven {
                let list: Vec<String> = violations.iter().map(|v| v.to_string()).collect();
                let what = match spec.kind() {
                    crate::control::ControllerKind::Aft => "breaks Theorem 1",
                    crate::control::ControllerKind::PdHinf => "breaks the PD-H-infinity gain conditions",
                };
                reasons.push(format!("{what}: {} (allow_unproven: true flies it)", list.join("; ")));
            }
            if let Some((limit, law)) = spec.max_stable_step()
                && t.base.sim.step_s > limit
            {
                reasons.push(format!(
                    "the RK4 step {} ms exceeds the stability limit {:.3} ms of {law}",
                    t.base.sim.step_s * 1e3,
                    limit * 1e3
                ));
            }
            let skipped = (!reasons.is_empty()).then(|| reasons.join("; "));
            Candidate { id: id as u32, is_base: values == base_values, values, spec, skipped }
        })
        .collect()
}

/// The cartesian product of the dimensions' values, the last dimension varying fastest.
pub fn grid(dims: &[&GainSpace]) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new()];
    for d in dims {
        let GainSpace::Values(values) = d else { unreachable!("validated: a grid takes values") };
        out = out.iter().flat_map(|p| values.iter().map(move |v| [p.clone(), vec![*v]].concat())).collect();
    }
    out
}

/// `n` Latin-hypercube points: each dimension's unit interval is cut into `n` strata, a
/// keyed permutation assigns one stratum to each point, and the point sits at a keyed
/// uniform position inside it. So every stratum of every dimension is hit exactly once.
pub fn latin_hypercube(seed: u64, n: u64, space: &[(String, GainSpace)]) -> Vec<Vec<f64>> {
    let strata: Vec<Vec<u64>> = space
        .iter()
        .map(|(name, _)| {
            let mut rng = stream(seed, 0, &format!("tune.latin_hypercube.{name}.strata"));
            let mut p: Vec<u64> = (0..n).collect();
            for i in (1..p.len()).rev() {
                p.swap(i, rng.random_range(0..=i));
            }
            p
        })
        .collect();
    (0..n)
        .map(|i| {
            space
                .iter()
                .zip(&strata)
                .map(|((name, s), p)| {
                    let jitter: f64 = stream(seed, i, &format!("tune.latin_hypercube.{name}")).random();
                    s.at((p[i as usize] as f64 + jitter) / n as f64)
                })
                .collect()
        })
        .collect()
}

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
pub fn score(t: &TuneSpec, sides: &[Side]) -> Result<Score, Error> {
    let name = t.controller.name();
    let table = statistics_of(&[name], sides)?.table;
    let used = t.stats_used();
    let stats: Vec<Option<f64>> = used.iter().map(|s| table.get(name, &s.metric, &s.stat)).collect();
    let (objective, finite_terms) = objective_terms(t, &table);
    let verdicts = gates::evaluate(&t.constraints, &table);
    Ok(Score { runs: sides.len() as u64, stats, objective, finite_terms, verdicts })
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

/// What `prox-mc tune` produced.
pub struct TuneOutcome {
    pub tune: TuneSpec,
    pub candidates: Vec<Candidate>,
    pub entries: Vec<Entry>,
    /// (scenarios, candidates) of each rung
    pub rungs: Vec<(u64, usize)>,
    /// simulations flown (one candidate on one scenario)
    pub simulations: u64,
    pub out_dir: PathBuf,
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

/// Validate, fly every candidate (with halving, rung by rung), score, rank, and write
/// tune.parquet, tune_runs.parquet, best.yaml and manifest.json.
pub fn run(file: &Path, opts: &TuneOptions) -> Result<TuneOutcome, Error> {
    let mut tune = crate::config::tune::load(file)?;
    tune.override_with(opts.runs, opts.seed)?;
    let out_dir = opts.out.clone().unwrap_or_else(|| Path::new("results").join(&tune.name));
    let dir = OutputDir::prepare(&out_dir, opts.force)?;
    let t0 = Instant::now();
    let started = chrono::Utc::now();

    let candidates = candidates(&tune);
    let flyable: Vec<u32> = candidates.iter().filter(|c| c.skipped.is_none()).map(|c| c.id).collect();
    let rungs = rungs(tune.base.runs, tune.halving, flyable.len());
    let planned: u64 = rungs
        .iter()
        .scan(0, |prev, &(n, alive)| {
            let new = (n - *prev) * alive as u64;
            *prev = n;
            Some(new)
        })
        .sum();
    let progress = progress_bar_of(planned, "simulations", opts.quiet);

    let mut schema = runs_frame(&[]).map_err(|e| Error::Internal(format!("tune_runs.parquet schema: {e}")))?;
    schema
        .insert_column(0, Column::new("candidate".into(), Vec::<u32>::new()))
        .map_err(|e| Error::Internal(format!("tune_runs.parquet schema: {e}")))?;
    let mut writer =
        RunsWriter::create_with_schema(&dir, "tune_runs.parquet", schema.schema().as_ref().clone())?.discard_on_drop();
    let mut sides: Vec<Vec<Side>> = vec![Vec::new(); candidates.len()];
    let mut alive = flyable.clone();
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
                    progress.inc(group.len() as u64);
                    rows.into_iter().map(move |row| (c, row))
                })
                .collect();
            for (c, row) in &rows {
                debug_assert_eq!(sides[*c as usize].len() as u64, row.record.run);
                sides[*c as usize].push(Side::of(row));
            }
            simulations += rows.len() as u64;
            writer
                .write_frame(tune_runs_frame(&rows).map_err(|e| Error::Internal(format!("tune_runs.parquet: {e}")))?)?;
        }
        let scores: Vec<(u32, Score)> = alive
            .iter()
            .map(|&c| Ok((c, score(&tune, &sides[c as usize][..n as usize])?)))
            .collect::<Result<_, Error>>()?;
        let next = rungs.get(k + 1).map(|r| r.1).unwrap_or(0);
        let (rung, survivors) = judge(&tune, k as u32, scores, next);
        entries.extend(rung);
        alive = survivors;
    }
    progress.finish_and_clear();
    let wall_s = t0.elapsed().as_secs_f64();
    dir.remove_stale(&[])?;
    writer.finish()?;

    let outcome =
        TuneOutcome { tune, candidates, entries, rungs, simulations, out_dir: dir.path().to_path_buf(), wall_s };
    let mut files = vec!["tune_runs.parquet", "tune.parquet"];
    dir.write_frame("tune.parquet", tune_frame(&outcome))?;
    if let Some(best) = outcome.best() {
        dir.write_text("best.yaml", &best_yaml(&outcome, best))?;
        files.push("best.yaml");
    }
    let drawn = if opts.no_plots { Vec::new() } else { crate::plots::tune_figures(&dir, &outcome)? };
    let figure_files: Vec<String> = drawn.iter().flat_map(|d| d.files()).collect();
    files.extend(figure_files.iter().map(String::as_str));
    let t = &outcome.tune;
    let ran = crate::report::pages::Ran {
        command: "prox-mc tune",
        file: file.display().to_string(),
        seed: Some(t.base.seed),
        wall_s: t0.elapsed().as_secs_f64(),
        extra: vec![
            ("description", t.description.clone().unwrap_or_default()),
            ("base campaign", t.base_path.display().to_string()),
            ("controller", t.controller.label().to_string()),
            ("scenarios per candidate", t.base.runs.to_string()),
            ("simulations", outcome.simulations.to_string()),
            ("threads", rayon::current_num_threads().to_string()),
            ("flight wall time", format!("{:.2} s", outcome.wall_s)),
        ],
        no_figures: opts.no_plots.then_some("Figures were not drawn (--no-plots)."),
    };
    crate::report::pages::tune(&dir, &ran, &t.name, &crate::report::tune_outcome(&outcome), &drawn)?;
    files.push(crate::report::html::REPORT);
    files.push("manifest.json");
    let manifest = serde_json::json!({
        "prox_mc_version": env!("CARGO_PKG_VERSION"),
        "tune_file": file.display().to_string(),
        "tune": &t.resolved,
        "base_file": t.base_path.display().to_string(),
        "base_campaign": &t.base.resolved,
        "seed": t.base.seed,
        "runs_per_candidate": t.base.runs,
        "controller": t.controller.name(),
        "candidates": outcome.candidates.len(),
        "skipped": outcome.candidates.iter().filter(|c| c.skipped.is_some()).count(),
        "rungs": outcome.rungs.iter().map(|(n, c)| serde_json::json!({"runs": n, "candidates": c})).collect::<Vec<_>>(),
        "simulations": outcome.simulations,
        "simulations_without_halving": flyable.len() as u64 * t.base.runs,
        "best_candidate": outcome.best().map(|b| b.candidate),
        "started_utc": started.to_rfc3339_opts(chrono::SecondsFormat::Millis, true),
        "wall_s": outcome.wall_s,
        "threads": rayon::current_num_threads(),
        "files": files,
    });
    dir.write_text("manifest.json", &serde_json::to_string_pretty(&manifest).expect("JSON values serialise"))?;
    dir.remove_stale(&files)?;
    writer.remove_parts()?;
    Ok(outcome)
}

/// tune_runs.parquet rows: `candidate`, then the runs.parquet columns.
fn tune_runs_frame(rows: &[(u32, RunRow)]) -> PolarsResult<DataFrame> {
    let ids: Vec<u32> = rows.iter().map(|(c, _)| *c).collect();
    let rows: Vec<RunRow> = rows.iter().map(|(_, r)| r.clone()).collect();
    let mut df = runs_frame(&rows)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shipped(name: &str) -> TuneSpec {
        crate::config::tune::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns").join(name)).unwrap()
    }

    #[test]
    fn grid_is_the_cartesian_product_last_gain_fastest() {
        let a = GainSpace::Values(vec![1.0, 2.0]);
        let b = GainSpace::Values(vec![10.0, 20.0, 30.0]);
        let g = grid(&[&a, &b]);
        assert_eq!(g.len(), 6);
        assert_eq!(g[0], [1.0, 10.0]);
        assert_eq!(g[1], [1.0, 20.0]);
        assert_eq!(g[5], [2.0, 30.0]);
        let mut unique = g.clone();
        unique.dedup();
        assert_eq!(unique.len(), 6);
    }

    /// Oracle: Latin-hypercube stratification; in every dimension each of the n strata
    /// holds exactly one point.
    #[test]
    fn latin_hypercube_hits_every_stratum_exactly_once() {
        let space = vec![
            ("k1".to_string(), GainSpace::Uniform { min: 100.0, max: 1000.0 }),
            ("k2".to_string(), GainSpace::LogUniform { min: 10.0, max: 1000.0 }),
        ];
        for n in [1u64, 7, 50] {
            let points = latin_hypercube(42, n, &space);
            assert_eq!(points.len() as u64, n);
            for (d, (_, s)) in space.iter().enumerate() {
                let mut hits = vec![0; n as usize];
                for p in &points {
                    let u = match s {
                        GainSpace::Uniform { min, max } => (p[d] - min) / (max - min),
                        GainSpace::LogUniform { min, max } => (p[d].ln() - min.ln()) / (max.ln() - min.ln()),
                        GainSpace::Values(_) => unreachable!(),
                    };
                    hits[((u * n as f64) as usize).min(n as usize - 1)] += 1;
                }
                assert!(hits.iter().all(|&h| h == 1), "n = {n}, dimension {d}: {hits:?}");
            }
        }
        assert_eq!(latin_hypercube(42, 7, &space), latin_hypercube(42, 7, &space), "keyed, so reproducible");
        assert_ne!(latin_hypercube(42, 7, &space), latin_hypercube(43, 7, &space));
    }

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

    fn scored(objective: f64, feasible: bool, n_stats: usize) -> Score {
        let t = Threshold {
            controller: crate::control::ControllerKind::Aft,
            metric: "force_peak_n".into(),
            stat: "max".into(),
            bound: crate::gates::Bound::Max(1.0),
        };
        let verdicts = vec![Verdict { threshold: t, value: Some(0.0), passed: feasible, note: None }];
        Score { runs: 1, stats: vec![Some(objective); n_stats], objective, finite_terms: (1, objective), verdicts }
    }

    use crate::gates::Threshold;

    /// A constructed case with a known ranking: survivors of each rung are the best
    /// 1/eta by objective, feasible before infeasible, and the winner is the true best.
    #[test]
    fn halving_keeps_the_right_survivors() {
        let t = shipped("tune_aft_halving.yaml");
        let n_stats = t.stats_used().len();
        // true objective of candidate c; c = 3 is best but infeasible, so 5 wins
        let truth = [9.0, 4.0, 7.0, 0.5, 6.0, 1.0, 8.0, 3.0, 2.0];
        let feasible = |c: u32| c != 3;
        let rungs = rungs(27, Some((3, 3)), truth.len());
        let mut alive: Vec<u32> = (0..truth.len() as u32).collect();
        let mut kept = Vec::new();
        for (k, &(n, _)) in rungs.iter().enumerate() {
            // a noisy estimate that shrinks with the scenarios but keeps the order
            let scores =
                alive.iter().map(|&c| (c, scored(truth[c as usize] + 0.1 / n as f64, feasible(c), n_stats))).collect();
            let next = rungs.get(k + 1).map(|r| r.1).unwrap_or(0);
            let (entries, survivors) = judge(&t, k as u32, scores, next);
            assert_eq!(entries.len(), alive.len());
            assert!(entries.iter().all(|e| e.promoted == survivors.contains(&e.candidate)));
            kept.push(survivors.clone());
            if survivors.is_empty() {
                let best = entries.iter().find(|e| e.rank == 1).unwrap();
                assert_eq!(best.candidate, 5);
            }
            alive = survivors;
        }
        assert_eq!(kept[0], [5, 8, 7], "the three best feasible of nine, in rank order");
        assert_eq!(kept[1], [5]);
    }

    #[test]
    fn objective_is_infinite_when_a_term_is_missing_or_failures_are_hidden() {
        let t = shipped("tune_aft.yaml");
        let name = t.controller.name();
        let mut table = SummaryTable::default();
        let stats = |count: f64, ok: f64, v: f64| {
            let mut s = [Some(v); crate::gates::STAT_NAMES.len()];
            s[0] = Some(count);
            s[1] = Some(ok);
            s
        };
        for m in crate::sim::METRIC_NAMES.iter() {
            table.rows.push((name.into(), m.clone(), stats(10.0, 10.0, 2.0)));
        }
        let expected: f64 = t.objective.iter().map(|(_, w)| w * 2.0).sum();
        assert_eq!(objective(&t, &table), expected);
        let mut failed = table.clone();
        for r in &mut failed.rows {
            r.2 = stats(10.0, 9.0, 2.0);
        }
        let uses_mean = t.objective.iter().any(|(s, _)| OVER_EXISTING_VALUES.contains(&s.stat.as_str()));
        assert_eq!(objective(&t, &failed).is_infinite(), uses_mean);
        let mut missing = table.clone();
        for r in &mut missing.rows {
            r.2 = [None; crate::gates::STAT_NAMES.len()];
        }
        assert_eq!(objective(&t, &missing), f64::INFINITY);
    }
}
