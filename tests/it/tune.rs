//! `prox-mc tune`: common random numbers against `prox-mc run`, halving, constraints,
//! Theorem 1 skipping, best.yaml, and invalid tune files.

use super::common::*;
use prox_mc::gates::{Threshold, Verdict};
use prox_mc::summary::{OVER_EXISTING_VALUES, SummaryTable};
use prox_mc::tune::{Score, TuneSpec, judge, objective, rungs};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn prox_mc(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prox-mc")).args(args).current_dir(cwd).output().unwrap()
}

/// A temporary directory holding `base.yaml` (ci_smoke with a 1 s horizon) and
/// `tune.yaml` with the given body after the common header.
fn setup(body: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("base.yaml"), short_smoke(&smoke_text())).unwrap();
    let tune = tmp.path().join("tune.yaml");
    std::fs::write(&tune, format!("name: t\nbase: base.yaml\ncontroller: aft\n{body}")).unwrap();
    (tmp, tune)
}

/// `prox-mc tune tune.yaml --out out --quiet`, expecting `code`.
fn tune(tmp: &Path, file: &Path, code: i32) -> (Output, PathBuf) {
    let out = tmp.join("out");
    let o = prox_mc(&["tune", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], tmp);
    assert_eq!(o.status.code(), Some(code), "stdout:\n{}\nstderr:\n{}", stdout(&o), stderr(&o));
    (o, out)
}

const GRID: &str = "search: grid\ngains:\n  k2: [150.0, 300.0]\n  alpha: [0.6, 0.7]\nobjective: {r_e_steady_peak.p95: 1.0, force_impulse_ns.mean: 0.001}\npareto: [r_e_steady_peak.p95, force_impulse_ns.mean]\n";

fn u32s(df: &polars::prelude::DataFrame, name: &str) -> Vec<Option<u32>> {
    df.column(name).unwrap().u32().unwrap().iter().collect()
}

fn bools(df: &polars::prelude::DataFrame, name: &str) -> Vec<Option<bool>> {
    df.column(name).unwrap().bool().unwrap().iter().collect()
}

/// Oracle: common random numbers. The candidate with the base gains flies exactly the
/// base campaign's AFT runs: every column of its tune_runs.parquet rows equals, bit for
/// bit, the AFT rows of `prox-mc run` on the base campaign.
#[test]
fn a_candidate_with_the_base_gains_reproduces_prox_mc_run_bit_for_bit() {
    let (tmp, file) = setup(GRID);
    let (_, out) = tune(tmp.path(), &file, 0);
    let run_out = tmp.path().join("run");
    let o = prox_mc(&["run", "base.yaml", "--out", run_out.to_str().unwrap(), "--quiet"], tmp.path());
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));

    let table = read_parquet(&out.join("tune.parquet"));
    let base: Vec<u32> = u32s(&table, "candidate")
        .into_iter()
        .zip(bools(&table, "is_base"))
        .filter(|(_, b)| *b == Some(true))
        .map(|(c, _)| c.unwrap())
        .collect();
    // include_base puts the base first; the grid's own copy of it is not flown twice
    assert_eq!(base, [0], "the base gains are candidate 0, once");
    assert_eq!(table.height(), 4, "2 x 2 grid, base not added twice");

    let tuned = read_parquet(&out.join("tune_runs.parquet"));
    let runs = read_parquet(&run_out.join("runs.parquet"));
    let mine: Vec<usize> = (0..tuned.height()).filter(|&i| u32s(&tuned, "candidate")[i] == Some(0)).collect();
    let aft: Vec<usize> = (0..runs.height()).filter(|&i| texts(&runs, "controller")[i] == "aft").collect();
    assert_eq!(mine.len(), 8);
    assert_eq!(mine.len(), aft.len());
    let names: Vec<&str> = runs.get_column_names().into_iter().map(|n| n.as_str()).collect();
    assert_rows_bit_equal(&tuned, &mine, &runs, &aft, &names);
}

/// Successive halving: rungs of 2, 4 and 8 scenarios for 4, 2 and 1 candidates; each
/// survivor flies only its new scenarios; the lower rungs are the first scenarios of the
/// full grid's runs (same metrics), and the winner is promoted by rank.
#[test]
fn halving_spends_fewer_simulations_on_the_same_first_scenarios() {
    let (tmp, file) = setup(&format!("runs: 8\n{GRID}halving: {{initial_runs: 2, eta: 2}}\n"));
    let (o, out) = tune(tmp.path(), &file, 0);
    let manifest: serde_json::Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    assert_eq!(manifest["simulations"], 4 * 2 + 2 * 2 + 4, "{manifest}");
    assert_eq!(manifest["simulations_without_halving"], 4 * 8);
    assert!(stdout(&o).contains("4 x 2, 2 x 4, 1 x 8"), "{}", stdout(&o));

    let table = read_parquet(&out.join("tune.parquet"));
    let (cand, rung, rank) = (u32s(&table, "candidate"), u32s(&table, "rung"), u32s(&table, "rank"));
    let promoted = bools(&table, "promoted");
    for k in 0..2u32 {
        let here: Vec<usize> = (0..table.height()).filter(|&i| rung[i] == Some(k)).collect();
        let next: Vec<u32> =
            (0..table.height()).filter(|&i| rung[i] == Some(k + 1)).map(|i| cand[i].unwrap()).collect();
        let best: Vec<u32> =
            here.iter().filter(|&&i| rank[i].unwrap() as usize <= next.len()).map(|&i| cand[i].unwrap()).collect();
        let mut sorted = next.clone();
        sorted.sort();
        let mut best_sorted = best.clone();
        best_sorted.sort();
        assert_eq!(sorted, best_sorted, "rung {k}: the best {} by rank fly rung {}", next.len(), k + 1);
        for &i in &here {
            assert_eq!(promoted[i], Some(next.contains(&cand[i].unwrap())));
        }
    }

    // The same grid without halving: every candidate's first scenarios have the same metrics.
    let (full_tmp, full_file) = setup(&format!("runs: 8\n{GRID}"));
    let (_, full_out) = tune(full_tmp.path(), &full_file, 0);
    let (h, f) = (read_parquet(&out.join("tune_runs.parquet")), read_parquet(&full_out.join("tune_runs.parquet")));
    let key = |df: &polars::prelude::DataFrame, i: usize| (u32s(df, "candidate")[i], u64s(df, "run")[i]);
    let peak = |df: &polars::prelude::DataFrame| f64s(df, "r_e_steady_peak");
    let (hp, fp) = (peak(&h), peak(&f));
    for (i, peak) in hp.iter().enumerate() {
        let j = (0..f.height()).find(|&j| key(&f, j) == key(&h, i)).expect("flown in the full grid too");
        assert_eq!(peak.map(f64::to_bits), fp[j].map(f64::to_bits), "{:?}", key(&h, i));
    }
}

/// A constraint nobody meets: every candidate is infeasible, named with the broken
/// constraint; the command exits 1 and writes no best.yaml.
#[test]
fn constraints_make_candidates_infeasible_and_none_feasible_exits_1() {
    let (tmp, file) = setup(&format!("{GRID}constraints:\n  - {{metric: force_peak_n, stat: max, max: 0.0}}\n"));
    let (o, out) = tune(tmp.path(), &file, 1);
    assert!(stdout(&o).contains("no feasible candidate"), "{}", stdout(&o));
    assert!(!out.join("best.yaml").exists());
    let table = read_parquet(&out.join("tune.parquet"));
    assert!(bools(&table, "feasible").iter().all(|f| *f == Some(false)));
    assert!(strs(&table, "violated").iter().all(|v| v.as_deref().is_some_and(|v| v.contains("force_peak_n max <= 0"))));
    assert!(
        bools(&table, "pareto_optimal").iter().all(|p| *p == Some(false)),
        "infeasible points are not on the front"
    );

    // A constraint everybody meets changes nothing but the column.
    let (tmp, file) = setup(&format!("{GRID}constraints:\n  - {{metric: force_peak_n, stat: max, max: 1.0e12}}\n"));
    let (_, out) = tune(tmp.path(), &file, 0);
    let table = read_parquet(&out.join("tune.parquet"));
    assert!(bools(&table, "feasible").iter().all(|f| *f == Some(true)));
    assert!(table.column("force_peak_n.max").is_ok());
}

/// Candidates that break Theorem 1 are skipped, listed with the reason, unless
/// `allow_unproven: true`.
#[test]
fn theorem_1_violations_are_skipped_unless_allowed() {
    let body = "search: grid\ngains:\n  alpha: [0.6, 1.2]\nobjective: {r_e_steady_peak.p95: 1.0}\n";
    let (tmp, file) = setup(body);
    let (o, out) = tune(tmp.path(), &file, 0);
    assert!(stdout(&o).contains("skipped 1 candidate"), "{}", stdout(&o));
    let table = read_parquet(&out.join("tune.parquet"));
    let skipped = strs(&table, "skipped");
    assert_eq!(skipped.iter().filter(|s| s.is_some()).count(), 1);
    assert!(skipped.iter().flatten().all(|s| s.contains("alpha = 1.2 must be < 1")), "{skipped:?}");
    let flown: usize = read_parquet(&out.join("tune_runs.parquet")).height();
    assert_eq!(flown, 8, "only alpha = 0.6 flies");

    let (tmp, file) = setup(&format!("allow_unproven: true\n{body}"));
    let (_, out) = tune(tmp.path(), &file, 0);
    assert_eq!(read_parquet(&out.join("tune_runs.parquet")).height(), 16);
}

/// best.yaml pasted under a campaign's `controllers:` gives the controller that was
/// scored: the winner's searched gains, the base's other gains and its initial estimates.
#[test]
fn best_yaml_pastes_into_a_campaign() {
    let (tmp, file) = setup(GRID);
    let base_aft = "  aft: {gains: {k3: 450.0}, initial_estimates: {m_hat_kg: 5.0}}";
    let base = edit(&short_smoke(&smoke_text()), "  aft: {}", base_aft);
    std::fs::write(tmp.path().join("base.yaml"), &base).unwrap();
    let (_, out) = tune(tmp.path(), &file, 0);
    let mut names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "best.yaml",
            "fig_tune_objective.png",
            "fig_tune_objective.svg",
            "fig_tune_pareto.png",
            "fig_tune_pareto.svg",
            "manifest.json",
            "report.html",
            "tune.parquet",
            "tune_runs.parquet"
        ],
        "no parts or temporary files left"
    );
    let best = read(&out.join("best.yaml"));
    assert!(best.starts_with("# prox-mc tune t: best of 4 candidates"), "{best}");
    let table = read_parquet(&out.join("tune.parquet"));
    let rank = u32s(&table, "rank");
    let i = (0..table.height()).find(|&i| rank[i] == Some(1)).unwrap();
    let (k2, alpha) = (f64s(&table, "k2")[i].unwrap(), f64s(&table, "alpha")[i].unwrap());
    let indented: String = best.lines().filter(|l| !l.starts_with('#')).map(|l| format!("  {l}\n")).collect();
    let text = edit(&base, base_aft, indented.trim_end());
    let campaign = prox_mc::config::parse(&text).unwrap_or_else(|e| panic!("{e:?}\n{text}"));
    let mut want = prox_mc::config::parse(&base).unwrap().controllers[0];
    assert!(want.set_gain("k2", k2) && want.set_gain("alpha", alpha));
    assert_eq!(campaign.controllers[0], want, "the pasted controller is the scored one");
}

/// Invalid tune files: exit code 2, every problem named, nothing written.
#[test]
fn invalid_tune_files_exit_2_and_write_nothing() {
    let cases: [(&str, &[&str]); 8] = [
        (&format!("{GRID}colour: blue\n"), &["unknown field `colour`", "line"]),
        (
            "search: grid\ngains:\n  k9: [1.0]\nobjective: {r_e_steady_peak.p95: 1.0}\n",
            &["gains.k9", "is not a aft gain"],
        ),
        (
            "search: grid\ngains:\n  k2: {uniform: {min: 1.0, max: 2.0}}\nobjective: {r_e_steady_peak.p95: 1.0}\n",
            &["gains.k2", "a grid search takes lists"],
        ),
        (
            "search: grid\ngains:\n  k2: [1.0]\nobjective: {r_e_settle_s.mean: 1.0, nope.p95: 2.0}\nhalving: {initial_runs: 0, eta: 1}\n",
            &["objective.r_e_settle_s.mean", "unknown metric nope", "halving.initial_runs", "halving.eta"],
        ),
        (
            "search: {random: 0}\ngains:\n  k2: {log_uniform: {min: 0.0, max: 2.0}}\nobjective: {}\n",
            &["search", "log_uniform needs min > 0", "objective"],
        ),
        // CMA-ES (issue 19): bounds inverted, a population below 2, a budget of no generation
        (
            "search: {cmaes: {generations: 2}}\ngains:\n  k2: {uniform: {min: 2.0, max: 1.0}}\nobjective: {r_e_steady_peak.p95: 1.0}\n",
            &["gains.k2", "needs finite min < max"],
        ),
        (
            "search: {cmaes: {population: 1, generations: 2}}\ngains:\n  k2: {uniform: {min: 1.0, max: 2.0}}\nobjective: {r_e_steady_peak.p95: 1.0}\n",
            &["search.cmaes.population", "must be between 2 and 10000"],
        ),
        (
            "search: {cmaes: {population: 4, budget: 0}}\ngains:\n  k2: {uniform: {min: 1.0, max: 2.0}}\n  k1: 3.0\nobjective: {r_e_steady_peak.p95: 1.0}\nhalving: {initial_runs: 1, eta: 2}\n",
            &[
                "search.cmaes.budget",
                "holds no whole generation",
                "gains.k1",
                "a cmaes search takes a range",
                "halving",
            ],
        ),
    ];
    for (body, needles) in cases {
        let (tmp, file) = setup(body);
        let out = tmp.path().join("out");
        let o = prox_mc(&["tune", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], tmp.path());
        assert_eq!(o.status.code(), Some(2), "{body}\n{}", stderr(&o));
        for n in needles {
            assert!(stderr(&o).contains(n), "{body}: {n:?} not in\n{}", stderr(&o));
        }
        assert!(!out.exists(), "nothing is written for an invalid file");
    }
}

/// Oracle: tune.parquet's statistics and objective recomputed by hand from
/// tune_runs.parquet (type-7 quantile, mean, weighted sum), candidate by candidate.
#[test]
fn tune_statistics_match_a_recomputation_from_tune_runs() {
    let (tmp, file) = setup(GRID);
    let (_, out) = tune(tmp.path(), &file, 0);
    let (table, runs) = (read_parquet(&out.join("tune.parquet")), read_parquet(&out.join("tune_runs.parquet")));
    let cands = u32s(&runs, "candidate");
    let (peak, impulse) = (f64s(&runs, "r_e_steady_peak"), f64s(&runs, "force_impulse_ns"));
    let (p95, imp_mean, objective) =
        (f64s(&table, "r_e_steady_peak.p95"), f64s(&table, "force_impulse_ns.mean"), f64s(&table, "objective"));
    for (row, c) in u32s(&table, "candidate").into_iter().enumerate() {
        let mine: Vec<usize> = (0..runs.height()).filter(|&i| cands[i] == c).collect();
        let p: Vec<f64> = mine.iter().map(|&i| peak[i].unwrap_or(f64::INFINITY)).collect();
        let f: Vec<f64> = mine.iter().map(|&i| impulse[i].unwrap()).collect();
        let want_p95 = quantile(&sorted(p), 0.95).unwrap();
        let want_mean = mean(&f).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
        assert!(close(p95[row].unwrap(), want_p95), "candidate {c:?}: {p95:?} vs {want_p95}");
        assert!(close(imp_mean[row].unwrap(), want_mean), "candidate {c:?}");
        assert!(close(objective[row].unwrap(), want_p95 + 0.001 * want_mean), "candidate {c:?}");
    }
}

/// Random and Latin-hypercube searches fly n candidates (plus the base) drawn inside
/// their ranges, reproducibly.
#[test]
fn random_and_latin_hypercube_searches_draw_inside_their_ranges() {
    for search in ["{random: 3}", "{latin_hypercube: 3}"] {
        let body = format!(
            "runs: 2\nsearch: {search}\ngains:\n  k2: {{uniform: {{min: 200.0, max: 400.0}}}}\n  alpha: {{log_uniform: {{min: 0.55, max: 0.75}}}}\nobjective: {{r_e_steady_peak.p95: 1.0}}\n"
        );
        let (tmp, file) = setup(&body);
        let (_, out) = tune(tmp.path(), &file, 0);
        let table = read_parquet(&out.join("tune.parquet"));
        assert_eq!(table.height(), 4, "{search}: three drawn candidates and the base");
        let (k2, alpha, base) = (f64s(&table, "k2"), f64s(&table, "alpha"), bools(&table, "is_base"));
        for i in 0..table.height() {
            if base[i] == Some(false) {
                assert!(
                    (200.0..400.0).contains(&k2[i].unwrap()) && (0.55..0.75).contains(&alpha[i].unwrap()),
                    "{search}"
                );
            }
        }
        let (_, again) = tune(tmp.path(), &file, 2); // the output exists: refused without --force
        assert!(again.exists());
        let out2 = tmp.path().join("out2");
        let o = prox_mc(&["tune", file.to_str().unwrap(), "--out", out2.to_str().unwrap(), "--quiet"], tmp.path());
        assert_eq!(o.status.code(), Some(0));
        assert_eq!(f64s(&read_parquet(&out2.join("tune.parquet")), "k2"), k2, "{search}: keyed draws are reproducible");
    }
}

// The scoring of a search, on constructed scores (moved from src/tune, whose unit tests
// may not load the config layer's files).

fn shipped(name: &str) -> TuneSpec {
    prox_mc::config::tune::load(&repo().join("campaigns").join(name)).unwrap().tune
}

fn scored(objective: f64, feasible: bool, n_stats: usize) -> Score {
    let t = Threshold {
        controller: prox_mc::control::ControllerKind::Aft,
        metric: "force_peak_n".into(),
        stat: "max".into(),
        bound: prox_mc::gates::Bound::Max(1.0),
        confidence: None,
    };
    let verdicts = vec![Verdict { threshold: t, value: Some(0.0), passed: feasible, note: None, confident: None }];
    Score { runs: 1, stats: vec![Some(objective); n_stats], objective, finite_terms: (1, objective), verdicts }
}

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
        let mut s = [Some(v); prox_mc::summary::STAT_NAMES.len()];
        s[0] = Some(count);
        s[1] = Some(ok);
        s
    };
    for m in prox_mc::sim::METRIC_NAMES.iter() {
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
        r.2 = [None; prox_mc::summary::STAT_NAMES.len()];
    }
    assert_eq!(objective(&t, &missing), f64::INFINITY);
}

/// `prox-mc check` takes tune files (issue 17): it validates the tune file and its base
/// campaign, prints the resolved tune file (which reads back as a tune file) and the size
/// of the search, writes nothing, and refuses an invalid one with exit 2 naming the field.
#[test]
fn check_validates_a_tune_file_and_writes_nothing() {
    let (tmp, file) = setup(GRID);
    let before: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    let o = prox_mc(&["check", file.to_str().unwrap()], tmp.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    // The 2 x 2 grid (the base gains are one of its points), each on the base campaign's
    // 8 scenarios.
    assert!(text.contains("# valid. 4 candidate(s), 0 skipped") && text.contains(" 32 simulations"), "{text}");
    let resolved = tmp.path().join("resolved.yaml");
    std::fs::write(&resolved, &text).unwrap();
    let again = prox_mc(&["check", resolved.to_str().unwrap()], tmp.path());
    assert_eq!(again.status.code(), Some(0), "{}", stderr(&again));
    std::fs::remove_file(&resolved).unwrap();
    let after: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(before, after, "check wrote a file");

    let bad = GRID.replace("alpha: [0.6, 0.7]", "alpha: [0.6, 1.7]").replace("search: grid", "search: grid\nruns: 0");
    std::fs::write(&file, format!("name: t\nbase: base.yaml\ncontroller: aft\n{bad}")).unwrap();
    let o = prox_mc(&["check", file.to_str().unwrap()], tmp.path());
    assert_eq!(o.status.code(), Some(2), "{}", stdout(&o));
    assert!(stderr(&o).contains("runs = 0: must be between 1 and"), "{}", stderr(&o));
}

/// A CMA-ES search of two gains, two generations of four on 8 scenarios, the best
/// re-scored on 12.
const CMAES: &str = "runs: 8\nsearch: {cmaes: {population: 4, generations: 2, rescore: {top: 1, runs: 12}}}\ngains:\n  k2: {log_uniform: {min: 150.0, max: 600.0}}\n  alpha: {uniform: {min: 0.5, max: 0.7}}\nobjective: {r_e_steady_peak.p95: 1.0, force_impulse_ns.mean: 0.001}\n";

/// CMA-ES (issue 19): the same `search_seed` gives the same search bit for bit and
/// another seed another one; every generation flies the same scenarios; tune.parquet has
/// one row per candidate with its generation, plus the re-scored best on 12 scenarios;
/// and best.yaml pasted into the base campaign flies, under `prox-mc run`, exactly the
/// rows the search scored (common random numbers).
#[test]
fn cmaes_is_fixed_by_its_seed_and_its_best_reproduces_under_run() {
    let (tmp, file) = setup(CMAES);
    let (o, out) = tune(tmp.path(), &file, 0);
    assert!(stdout(&o).contains("CMA-ES: 2 generations of 4 candidates and the base gains"), "{}", stdout(&o));
    let again = tmp.path().join("again");
    let o2 = prox_mc(&["tune", file.to_str().unwrap(), "--out", again.to_str().unwrap(), "--quiet"], tmp.path());
    assert_eq!(o2.status.code(), Some(0));
    for f in ["tune.parquet", "tune_runs.parquet", "best.yaml"] {
        assert!(read_bytes(&out.join(f)) == read_bytes(&again.join(f)), "{f} differs between two runs of one seed");
    }
    let other = tmp.path().join("other.yaml");
    std::fs::write(&other, read(&file) + "search_seed: 9\n").unwrap();
    let out9 = tmp.path().join("out9");
    let o9 = prox_mc(&["tune", other.to_str().unwrap(), "--out", out9.to_str().unwrap(), "--quiet"], tmp.path());
    assert_eq!(o9.status.code(), Some(0), "{}", stderr(&o9));
    let k2 = |dir: &Path| f64s(&read_parquet(&dir.join("tune.parquet")), "k2");
    assert_ne!(k2(&out), k2(&out9), "another search_seed draws other candidates");

    let table = read_parquet(&out.join("tune.parquet"));
    let (cand, rung, generation) = (u32s(&table, "candidate"), u32s(&table, "rung"), u32s(&table, "generation"));
    let rung0: Vec<usize> = (0..table.height()).filter(|&i| rung[i] == Some(0)).collect();
    assert_eq!(rung0.len(), 1 + 2 * 4, "the base and two generations of four, one row each");
    for g in 0..2u32 {
        assert_eq!(rung0.iter().filter(|&&i| generation[i] == Some(g)).count(), 4, "generation {g}");
    }
    assert_eq!(generation[rung0[0]], None, "the base gains have no generation");
    let runs = u64s_opt(&table, "runs");
    assert!(rung0.iter().all(|&i| runs[i] == Some(8)), "every generation on the same 8 scenarios");
    let best: Vec<usize> = (0..table.height()).filter(|&i| rung[i] == Some(1)).collect();
    assert_eq!((best.len(), runs[best[0]]), (1, Some(12)), "the best re-scored on 12");
    let best_id = cand[best[0]].unwrap();

    // best.yaml in the base campaign, flown by `prox-mc run` on 12 runs
    let base = read(&tmp.path().join("base.yaml"));
    let best_yaml = read(&out.join("best.yaml"));
    let indented: String = best_yaml.lines().filter(|l| !l.starts_with('#')).map(|l| format!("  {l}\n")).collect();
    let start = base.find("  aft:").expect("the base flies aft");
    let end = start + base[start..].find('\n').unwrap();
    let campaign = format!("{}{}{}", &base[..start], indented.trim_end(), &base[end..]);
    std::fs::write(tmp.path().join("best_campaign.yaml"), campaign).unwrap();
    let run_out = tmp.path().join("run");
    let o = prox_mc(
        &["run", "best_campaign.yaml", "--runs", "12", "--out", run_out.to_str().unwrap(), "--quiet", "--no-plots"],
        tmp.path(),
    );
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    let tuned = read_parquet(&out.join("tune_runs.parquet"));
    let flown = read_parquet(&run_out.join("runs.parquet"));
    let mut mine: Vec<usize> = (0..tuned.height()).filter(|&i| u32s(&tuned, "candidate")[i] == Some(best_id)).collect();
    mine.sort_by_key(|&i| u64s(&tuned, "run")[i]);
    let aft: Vec<usize> = (0..flown.height()).filter(|&i| texts(&flown, "controller")[i] == "aft").collect();
    assert_eq!(mine.len(), 12);
    assert_eq!(aft.len(), 12);
    let names = ["run", "status", "q_e_settle_s", "r_e_steady_peak", "force_impulse_ns", "force_peak_n"];
    assert_rows_bit_equal(&tuned, &mine, &flown, &aft, &names);
}

/// CMA-ES draws again a point that breaks Theorem 1 (alpha >= 1 here, half the range), as
/// the grid skips one: no flown candidate breaks it, and the redraws are counted.
#[test]
fn cmaes_draws_again_the_points_that_break_theorem_1() {
    let body = CMAES.replace("alpha: {uniform: {min: 0.5, max: 0.7}}", "alpha: {uniform: {min: 0.8, max: 1.2}}");
    let (tmp, file) = setup(&body);
    let (o, out) = tune(tmp.path(), &file, 0);
    let text = stdout(&o);
    let redraws: u64 = text
        .split("; ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(redraws > 0, "{text}");
    let table = read_parquet(&out.join("tune.parquet"));
    let (alpha, skipped) = (f64s(&table, "alpha"), texts_opt(&table, "skipped"));
    for (a, s) in alpha.iter().zip(&skipped) {
        assert!(a.unwrap() < 1.0 || s.is_some(), "a flown candidate has alpha {a:?}");
    }
}

fn read_bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap()
}

fn u64s_opt(df: &polars::prelude::DataFrame, name: &str) -> Vec<Option<u64>> {
    df.column(name).unwrap().u64().unwrap().iter().collect()
}

fn texts_opt(df: &polars::prelude::DataFrame, name: &str) -> Vec<Option<String>> {
    df.column(name).unwrap().str().unwrap().iter().map(|s| s.map(String::from)).collect()
}

/// Rows `mine` of tune_runs.parquet `tuned` equal rows `theirs` of runs.parquet `runs` in
/// the columns `names`, floats bit for bit.
fn assert_rows_bit_equal(
    tuned: &polars::prelude::DataFrame,
    mine: &[usize],
    runs: &polars::prelude::DataFrame,
    theirs: &[usize],
    names: &[&str],
) {
    for name in names {
        let (a, b) = (tuned.column(name).unwrap(), runs.column(name).unwrap());
        for (&i, &j) in mine.iter().zip(theirs) {
            let (x, y) = (a.get(i).unwrap(), b.get(j).unwrap());
            let same = match (x.extract::<f64>(), y.extract::<f64>()) {
                (Some(x), Some(y)) => x.to_bits() == y.to_bits(),
                _ => x == y,
            };
            assert!(same, "{name}, run row {j}: tune {x:?}, run {y:?}");
        }
    }
}

/// CMA-ES points that break Theorem 1 however often they are drawn (alpha >= 1 over the
/// whole range) are drawn again MAX_REDRAWS times each, then clamped into the ranges and,
/// still breaking it, recorded as skipped (as the grid skips) and ranked last: nothing of
/// them is flown, and the base gains stay the best.
#[test]
fn cmaes_skips_points_that_break_theorem_1_after_every_redraw() {
    let body = CMAES.replace("alpha: {uniform: {min: 0.5, max: 0.7}}", "alpha: {uniform: {min: 1.0, max: 1.2}}");
    let (tmp, file) = setup(&body);
    let (o, out) = tune(tmp.path(), &file, 0);
    let text = stdout(&o);
    let points = 2 * 4;
    let expected = format!("; {} points drawn again", points * prox_mc::tune::MAX_REDRAWS);
    assert!(text.contains(&expected), "every point drawn again {} times:\n{text}", prox_mc::tune::MAX_REDRAWS);
    let table = read_parquet(&out.join("tune.parquet"));
    let (generation, skipped, alpha) =
        (u32s(&table, "generation"), texts_opt(&table, "skipped"), f64s(&table, "alpha"));
    let drawn: Vec<usize> = (0..table.height()).filter(|&i| generation[i].is_some()).collect();
    assert_eq!(drawn.len(), points as usize, "one row per drawn point");
    for &i in &drawn {
        let a = alpha[i].unwrap();
        assert!((1.0..=1.2).contains(&a), "a repaired point is clamped into the range: alpha {a}");
        let reason = skipped[i].as_deref().unwrap_or_else(|| panic!("candidate row {i} flown with alpha {a}"));
        assert!(reason.contains("alpha"), "{reason}");
        assert_eq!(u32s(&table, "rank")[i], None, "a skipped point has no rank");
    }
    let runs = read_parquet(&out.join("tune_runs.parquet"));
    assert!(u32s(&runs, "candidate").iter().all(|c| *c == Some(0)), "only the base gains flew");
    assert!(text.contains("best: candidate 0 "), "{text}");
}

/// `tune --compare DIR` (issue 19): the CMA-ES progress figure and the printed result
/// carry the best of a grid search on the same scenarios, recomputed here from the grid's
/// own tune.parquet; the search's outputs are those of the same search without it; and a
/// reference that is not on the same scenarios, or was altered, is refused with exit 2
/// before anything is written.
#[test]
fn cmaes_compares_with_a_grid_search_on_the_same_scenarios() {
    let grid = format!("runs: 8\n{}", GRID.replace("  alpha: [0.6, 0.7]\n", "  alpha: [0.5, 0.6, 0.7]\n"));
    let grid = grid.replace("  k2: [150.0, 300.0]\n", "  k2: [150.0, 300.0, 600.0]\n");
    let (tmp, grid_file) = setup(&grid);
    let (_, grid_out) = tune(tmp.path(), &grid_file, 0);
    let cm_file = tmp.path().join("cmaes.yaml");
    let header = "name: c\nbase: base.yaml\ncontroller: aft\n";
    std::fs::write(&cm_file, format!("{header}{CMAES}")).unwrap();
    let plain = tmp.path().join("plain");
    let o = prox_mc(&["tune", "cmaes.yaml", "--out", "plain", "--quiet"], tmp.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = prox_mc(&["tune", "cmaes.yaml", "--out", "cmp", "--quiet", "--compare", "out"], tmp.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let cmp = tmp.path().join("cmp");
    for f in ["tune.parquet", "tune_runs.parquet", "best.yaml"] {
        assert!(read_bytes(&plain.join(f)) == read_bytes(&cmp.join(f)), "--compare changed {f}");
    }

    // the grid's best on its 8 scenarios, from its tune.parquet
    let g = read_parquet(&grid_out.join("tune.parquet"));
    let (obj, feasible, cand) = (f64s(&g, "objective"), bools(&g, "feasible"), u32s(&g, "candidate"));
    let best = (0..g.height())
        .filter(|&i| feasible[i] == Some(true))
        .min_by(|&a, &b| obj[a].unwrap().total_cmp(&obj[b].unwrap()))
        .unwrap();
    let text = stdout(&o);
    let line = text
        .lines()
        .find(|l| l.starts_with("compared with out (grid search, 72 simulations)"))
        .unwrap_or_else(|| panic!("{text}"));
    let want = format!("its best, candidate {} ", cand[best].unwrap());
    assert!(line.contains(&want), "{line}");
    assert!(line.contains(&format!("scores {:.3} on the same 8 scenarios", obj[best].unwrap())), "{line}");
    let svg = read(&cmp.join("fig_tune_progress.svg"));
    assert!(svg.contains("grid search best, same scenarios (72 simulations)"), "the figure draws the grid's line");
    let report = read(&cmp.join("report.html"));
    assert!(report.contains("the best of the grid search in out"), "the caption names the reference");

    // refusals: exit 2, the flag and the rule, nothing written
    let tampered = tmp.path().join("tampered");
    std::fs::create_dir(&tampered).unwrap();
    for f in ["tune.parquet", "manifest.json"] {
        std::fs::copy(grid_out.join(f), tampered.join(f)).unwrap();
    }
    let mut bytes = read_bytes(&tampered.join("tune.parquet"));
    bytes.push(0);
    std::fs::write(tampered.join("tune.parquet"), bytes).unwrap();
    std::fs::write(tmp.path().join("other_objective.yaml"), format!("{header}{}", CMAES.replace("0.001", "0.002")))
        .unwrap();
    std::fs::write(tmp.path().join("other_runs.yaml"), format!("{header}{}", CMAES.replace("runs: 8\n", "runs: 6\n")))
        .unwrap();
    std::fs::write(tmp.path().join("other_seed.yaml"), format!("{header}seed: 9\n{CMAES}")).unwrap();
    let constrained = format!("{header}{CMAES}constraints:\n  - {{metric: force_peak_n, stat: p95, max: 1.0e9}}\n");
    std::fs::write(tmp.path().join("other_constraints.yaml"), constrained).unwrap();
    let base = read(&tmp.path().join("base.yaml"));
    std::fs::write(tmp.path().join("base2.yaml"), base.replace("horizon_s: 1.0", "horizon_s: 1.5")).unwrap();
    let other_base = format!("{header}{CMAES}").replace("base: base.yaml", "base: base2.yaml");
    std::fs::write(tmp.path().join("other_base.yaml"), other_base).unwrap();
    for (file, dir, rule) in [
        ("tune.yaml", "out", "only a cmaes search draws the progress figure"),
        ("cmaes.yaml", "refused", "holds no manifest.json"),
        ("other_seed.yaml", "out", "it tuned another seed"),
        ("other_constraints.yaml", "out", "it tuned another set of constraints"),
        ("other_base.yaml", "out", "base.yaml) is not this search's (base2.yaml) as resolved"),
        ("cmaes.yaml", "tampered", "its tune.parquet is not the one its manifest.json recorded"),
        ("cmaes.yaml", ".", "holds no manifest.json"),
        ("other_objective.yaml", "out", "it tuned another objective"),
        ("other_runs.yaml", "out", "no feasible candidate with a finite objective on 6 scenarios"),
    ] {
        let o = prox_mc(&["tune", file, "--out", "refused", "--quiet", "--compare", dir], tmp.path());
        assert_eq!(o.status.code(), Some(2), "{file} --compare {dir}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("--compare {dir}: ")), "{}", stderr(&o));
        assert!(stderr(&o).contains(rule), "{file} --compare {dir}: {}", stderr(&o));
        assert!(!tmp.path().join("refused").exists(), "{file} --compare {dir} wrote output");
    }
    let before = read_bytes(&grid_out.join("tune.parquet"));
    let o = prox_mc(&["tune", "cmaes.yaml", "--out", "out", "--force", "--quiet", "--compare", "out"], tmp.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is also the output directory"), "{}", stderr(&o));
    assert!(read_bytes(&grid_out.join("tune.parquet")) == before, "the reference is untouched");

    // accepted: a halving grid whose first rung is on these 8 scenarios, on a base campaign
    // that differs only in its name and gates
    let renamed = base.replacen("name: ", "name: renamed_", 1);
    std::fs::write(tmp.path().join("base_renamed.yaml"), renamed).unwrap();
    let halving = format!("name: h\nbase: base_renamed.yaml\ncontroller: aft\n{grid}")
        .replace("runs: 8\n", "runs: 16\nhalving: {initial_runs: 8, eta: 3}\n");
    std::fs::write(tmp.path().join("halving.yaml"), halving).unwrap();
    let o = prox_mc(&["tune", "halving.yaml", "--out", "halved", "--quiet", "--no-plots"], tmp.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let h = read_parquet(&tmp.path().join("halved/tune.parquet"));
    let (obj, feasible, runs) = (f64s(&h, "objective"), bools(&h, "feasible"), u64s_opt(&h, "runs"));
    assert!(runs.contains(&Some(16)), "the halving reference has a rung on 16 scenarios");
    let best8 = (0..h.height())
        .filter(|&i| feasible[i] == Some(true) && runs[i] == Some(8))
        .map(|i| obj[i].unwrap())
        .min_by(f64::total_cmp)
        .unwrap();
    let o =
        prox_mc(&["tune", "cmaes.yaml", "--out", "cmp2", "--quiet", "--no-plots", "--compare", "halved"], tmp.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains(&format!("scores {best8:.3} on the same 8 scenarios")), "{}", stdout(&o));
}
