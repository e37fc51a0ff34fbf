//! Ensemble traces (`sim.traces`, issue 17): which runs are kept, that each kept trace is
//! the trace of the run that was scored (against `prox-mc replay`), that the traces and
//! the runs do not depend on the thread count, on sharding or on the trace settings, and
//! that the band's quantiles are the ones another implementation computes.

use super::common::*;
use polars::prelude::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn prox_mc(args: &[&str], threads: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prox-mc"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .current_dir(repo())
        .output()
        .unwrap()
}

/// ci_smoke with a 1 s horizon (so that many runs fail a band) and `traces`.
fn campaign_with(dir: &Path, traces: &str) -> PathBuf {
    let text = short_smoke(&smoke_text());
    let text = edit(&text, "\nsim:\n", &format!("\nsim:\n  traces: {traces}\n"));
    let file = dir.join("traced.yaml");
    std::fs::write(&file, text).unwrap();
    file
}

fn run(file: &Path, out: &Path, extra: &[&str], threads: &str) {
    let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = prox_mc(&args, threads);
    assert!(matches!(o.status.code(), Some(0 | 1)), "prox-mc {args:?}\n{}", stderr(&o));
}

fn u64_col(df: &DataFrame, name: &str) -> Vec<u64> {
    df.column(name).unwrap().u64().unwrap().iter().map(Option::unwrap).collect()
}

/// The runs in which some controller failed, recomputed from runs.parquet: a status
/// other than ok, or a null settling time.
fn failed_from_runs(runs: &DataFrame) -> Vec<u64> {
    let run = u64_col(runs, "run");
    let status = strs(runs, "status");
    let settle: Vec<Vec<Option<f64>>> =
        ["q_e", "w_e", "r_e", "v_e"].iter().map(|e| f64s(runs, &format!("{e}_settle_s"))).collect();
    let mut out: Vec<u64> = (0..runs.height())
        .filter(|&i| status[i].as_deref() != Some("ok") || settle.iter().any(|s| s[i].is_none()))
        .map(|i| run[i])
        .collect();
    out.dedup();
    out
}

/// `keep: failed` keeps the first `max_runs` failed runs, recomputed from runs.parquet;
/// every kept run's rows equal, bit for bit, the rows of `prox-mc replay` of that run at
/// the same times (replay writes a finer trace); runs.parquet is byte-identical to the
/// same campaign flown without traces.
#[test]
fn failed_runs_are_kept_and_each_trace_is_its_replay() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign_with(tmp.path(), "{keep: failed, max_runs: 3, step_s: 0.1}");
    let out = tmp.path().join("out");
    run(&file, &out, &["--runs", "12", "--no-plots"], "2");
    let runs = read_parquet(&out.join("runs.parquet"));
    let traces = read_parquet(&out.join("traces.parquet"));
    let failed = failed_from_runs(&runs);
    assert!(failed.len() > 3, "the test needs more failed runs than kept: {failed:?}");
    let mut kept = u64_col(&traces, "run");
    kept.dedup();
    assert_eq!(kept, failed[..3], "the first three failed runs, in run order");
    // Each controller's rows: t = 0, 0.1, ..., 1.0 s.
    assert_eq!(traces.height(), 3 * 2 * 11);

    let plain = tmp.path().join("plain.yaml");
    std::fs::write(&plain, short_smoke(&smoke_text())).unwrap();
    let out_plain = tmp.path().join("plain");
    run(&plain, &out_plain, &["--runs", "12", "--no-plots"], "2");
    assert!(
        std::fs::read(out.join("runs.parquet")).unwrap() == std::fs::read(out_plain.join("runs.parquet")).unwrap(),
        "sim.traces changed runs.parquet"
    );
    assert!(!out_plain.join("traces.parquet").exists());

    for &r in &kept {
        let rep = tmp.path().join(format!("replay-{r}"));
        let o = prox_mc(
            &[
                "replay",
                file.to_str().unwrap(),
                "--runs",
                "12",
                "--run",
                &r.to_string(),
                "--out",
                rep.to_str().unwrap(),
            ],
            "2",
        );
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let replay = read_parquet(&rep.join("trace.parquet"));
        let mine = traces.filter(&traces.column("run").unwrap().as_materialized_series().equal(r).unwrap()).unwrap();
        let mine = mine.drop("run").unwrap();
        // replay's trace is every 0.01 s: its rows at the kept times (every 10th).
        let every10 = replay.column("t_s").unwrap().f64().unwrap().iter().map(|t| {
            let k = (t.unwrap() / 0.1).round();
            (t.unwrap() - k * 0.1).abs() < 1e-9
        });
        let mask: BooleanChunked = every10.collect();
        let replay = replay.filter(&mask).unwrap();
        assert_eq!(mine.shape(), replay.shape(), "run {r}");
        for (a, b) in mine.columns().iter().zip(replay.columns()) {
            assert_eq!(a.name(), b.name());
            if let (Ok(x), Ok(y)) = (a.f64(), b.f64()) {
                let bits = |c: &Float64Chunked| c.iter().map(|v| v.map(f64::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(x), bits(y), "run {r}: column {}", a.name());
            } else {
                assert!(a.as_materialized_series().equals_missing(b.as_materialized_series()), "run {r}: {}", a.name());
            }
        }
    }
}

/// traces.parquet is the same with one thread, with two, and merged from two shards
/// (merge flies the kept runs again over the whole range).
#[test]
fn traces_do_not_depend_on_threads_or_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign_with(tmp.path(), "{keep: sample, max_runs: 5, step_s: 0.05}");
    let runs = (prox_mc::campaign::CHUNK_RUNS + 30).to_string();
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    run(&file, &one, &["--runs", &runs, "--no-plots"], "1");
    run(&file, &two, &["--runs", &runs, "--no-plots"], "2");
    let bytes = |d: &Path| std::fs::read(d.join("traces.parquet")).unwrap();
    assert!(bytes(&one) == bytes(&two), "the thread count changed traces.parquet");
    let kept = u64_col(&read_parquet(&one.join("traces.parquet")), "run");
    let mut kept = kept;
    kept.dedup();
    let n: u64 = runs.parse().unwrap();
    assert_eq!(kept, prox_mc::campaign::evenly_spaced(&(0..n), 5));

    let shards: Vec<PathBuf> = (0..2).map(|k| tmp.path().join(format!("shard{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        run(&file, dir, &["--runs", &runs, "--no-plots", "--shard", &format!("{k}/2")], "2");
    }
    let merged = tmp.path().join("merged");
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(|s| s.to_str().unwrap()));
    args.extend(["--out", merged.to_str().unwrap(), "--no-plots"]);
    let o = prox_mc(&args, "2");
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    assert!(bytes(&merged) == bytes(&one), "merged traces differ from the single-machine run's");
}

/// The band of the figures against polars: at each trace time, p05, p50 and p95 of
/// max_i |e_i| over the sample (here every kept run, `keep: sample`) equal polars'
/// linear-interpolation quantiles of the same values read back from traces.parquet.
#[test]
fn the_band_is_the_quantiles_of_the_sample() {
    let text =
        edit(&short_smoke(&smoke_text()), "\nsim:\n", "\nsim:\n  traces: {keep: sample, max_runs: 7, step_s: 0.1}\n");
    let c = prox_mc::config::parse(&text).unwrap();
    let spec = c.traces.unwrap();
    let range = 0..20;
    let failed = vec![vec![false; c.controllers.len()]; 20];
    let traced = prox_mc::campaign::fly_traces(&c, &spec, &range, &failed);
    assert_eq!(traced.iter().filter(|t| t.in_band && t.kept).count(), 7);
    let df = prox_mc::output::traces_frame(&traced).unwrap();
    for kind in [prox_mc::control::ControllerKind::Aft, prox_mc::control::ControllerKind::PdHinf] {
        for (i, e) in ["q_e", "w_e", "r_e", "v_e"].iter().enumerate() {
            let b = prox_mc::campaign::band(&traced, kind, i);
            // max_i |e_i| per row, then polars' own quantile of each time's values
            let mask = df.column("controller").unwrap().str().unwrap().equal(kind.name());
            let rows = df.filter(&mask).unwrap();
            let ts: Vec<f64> = rows.column("t_s").unwrap().f64().unwrap().iter().map(Option::unwrap).collect();
            let comp: Vec<Vec<f64>> = (1..=3)
                .map(|k| rows.column(&format!("{e}_{k}")).unwrap().f64().unwrap().iter().map(Option::unwrap).collect())
                .collect();
            let norm: Vec<f64> =
                (0..rows.height()).map(|r| comp.iter().fold(0.0f64, |m, c| m.max(c[r].abs()))).collect();
            let mut times: Vec<f64> = ts.clone();
            times.sort_by(f64::total_cmp);
            times.dedup();
            let quant = |p: f64| -> Vec<f64> {
                times
                    .iter()
                    .map(|t| {
                        let v: Float64Chunked =
                            ts.iter().zip(&norm).filter(|(x, _)| *x == t).map(|(_, n)| Some(*n)).collect();
                        v.quantile(p, QuantileMethod::Linear).unwrap().unwrap()
                    })
                    .collect()
            };
            let q = [("p05", quant(0.05)), ("p50", quant(0.5)), ("p95", quant(0.95))];
            for ((name, theirs), mine) in q.iter().zip([&b.p05, &b.p50, &b.p95]) {
                assert_eq!(theirs.len(), mine.len());
                for (k, (a, b)) in mine.iter().zip(theirs).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-12 * b.abs().max(1e-300),
                        "{} {e} {name} at row {k}: {a} vs {b}",
                        kind.name()
                    );
                }
            }
        }
    }
}

/// Bad `sim.traces` values are refused by `check` (exit 2), naming the field and rule.
#[test]
fn bad_trace_settings_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for (traces, want) in [
        ("{keep: failed, max_runs: 0}", "sim.traces.max_runs = 0: must be between 1 and 1000"),
        ("{keep: all, step_s: 0.0123}", "sim.traces.step_s = 0.0123: must be a whole multiple of sim.step_s"),
        ("{keep: some}", "unknown variant `some`"),
        ("{keep: all, max_runs: 1000, step_s: 0.0005}", "the limit is sim.max_trace_rows"),
    ] {
        let file = campaign_with(tmp.path(), traces);
        let o = prox_mc(&["check", file.to_str().unwrap()], "1");
        assert_eq!(o.status.code(), Some(2), "{traces}: {}", stdout(&o));
        assert!(stderr(&o).contains(want), "{traces}: {}", stderr(&o));
    }
}

/// `replay --as-yaml` (issue 17) writes the run's drawn scenario as a fixed campaign
/// file, and `prox-mc sim` of that file flies the run to the same bits: every column of
/// sim's runs.parquet but `run` equals replay's, for a campaign with every distribution
/// form (ci_smoke) and one with flight software, actuators and navigation noise
/// (flight_hardware, whose noise streams are keyed by the run: `navigation.noise_run`).
#[test]
fn replay_as_yaml_is_a_fixed_campaign_that_sim_flies_to_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let hardware = edit(&read(&repo().join("campaigns/flight_hardware.yaml")), "horizon_s: 40.0", "horizon_s: 2.0");
    let hardware = edit(&hardware, "final_window_s: 10.0", "final_window_s: 1.0");
    for (name, text, run) in [("smoke", short_smoke(&smoke_text()), "5"), ("hardware", hardware, "3")] {
        let file = tmp.path().join(format!("{name}.yaml"));
        std::fs::write(&file, text).unwrap();
        let rep = tmp.path().join(format!("{name}-replay"));
        let o = prox_mc(
            &["replay", file.to_str().unwrap(), "--run", run, "--as-yaml", "--out", rep.to_str().unwrap()],
            "2",
        );
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let fixed = rep.join("scenario.yaml");
        let text = read(&fixed);
        assert!(text.starts_with(prox_mc::output::SCENARIO_YAML_HEADER), "{text}");
        assert!(!text.contains("normal") && !text.contains("uniform") && !text.contains("choice"), "{text}");
        let sim = tmp.path().join(format!("{name}-sim"));
        let o = prox_mc(&["sim", fixed.to_str().unwrap(), "--out", sim.to_str().unwrap(), "--no-plots"], "2");
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let (a, b) = (read_parquet(&rep.join("runs.parquet")), read_parquet(&sim.join("runs.parquet")));
        assert_eq!(a.get_column_names(), b.get_column_names(), "{name}");
        assert_eq!(a.height(), b.height());
        for (x, y) in a.columns().iter().zip(b.columns()).filter(|(x, _)| x.name() != "run") {
            if let (Ok(p), Ok(q)) = (x.f64(), y.f64()) {
                let bits = |c: &Float64Chunked| c.iter().map(|v| v.map(f64::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(p), bits(q), "{name}: column {}", x.name());
            } else {
                assert!(x.as_materialized_series().equals_missing(y.as_materialized_series()), "{name}: {}", x.name());
            }
        }
    }
}
