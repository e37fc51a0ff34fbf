//! `prox-mc run` campaigns: determinism, keyed streams, the statistics of summary.parquet
//! and paired.parquet recomputed by hand, gates, divergence, invalid input and the output
//! directory.

use super::common::*;
use super::common::{mean, quantile, sorted};
use polars::prelude::*;
use prox_mc::scenario::PARAM_NAMES;
use prox_mc::sim::{METRIC_NAMES, is_settle_metric, is_violation_metric};
use prox_mc::summary::STAT_NAMES;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

// ---------------------------------------------------------------------------------------
// Helpers.

/// z of the two-sided 95% Wilson interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Run the binary from the repository root with extra environment variables.
fn prox_mc_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_prox-mc"));
    cmd.args(args).current_dir(repo());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

fn prox_mc(args: &[&str]) -> Output {
    prox_mc_env(args, &[])
}

/// `prox-mc run FILE --out OUT --quiet EXTRA..`, expecting exit code `code`.
fn run_campaign(file: &Path, out: &Path, extra: &[&str], code: i32) -> Output {
    let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = prox_mc(&args);
    assert_eq!(o.status.code(), Some(code), "prox-mc {args:?}\nstdout:\n{}\nstderr:\n{}", stdout(&o), stderr(&o));
    o
}

/// `run_campaign` for a campaign whose gates may pass or fail: exit code 0 or 1, whichever
/// thresholds.json says.
fn run_gated(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = prox_mc(&args);
    let passed = read_json(&out.join("thresholds.json"))["passed"].as_bool().unwrap();
    assert_eq!(o.status.code(), Some(if passed { 0 } else { 1 }), "prox-mc {args:?}\n{}", stderr(&o));
    o
}

/// ci_smoke, validated (it has no nominal scenario, so not `common::campaign`).
fn smoke() -> prox_mc::campaign::Campaign {
    prox_mc::config::load(&smoke_file()).unwrap()
}

fn write_campaign(dir: &Path, name: &str, text: &str) -> PathBuf {
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&read(path)).unwrap()
}

/// Every regular file in `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap())
        })
        .collect()
}

/// Equal, or both present and within a relative 1e-12 (`inf == inf`).
fn close(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
        _ => false,
    }
}

/// Sample standard deviation (ddof = 1), by the two-pass formula.
fn std_dev(v: &[f64]) -> Option<f64> {
    let m = mean(v)?;
    (v.len() >= 2).then(|| (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt())
}

/// The Wilson 95% interval of `k` successes in `n`, in its textbook form, clamped to
/// [0, k/n] and [k/n, 1] (where the exact interval lies; rounding can step a ulp out).
fn wilson(k: usize, n: usize) -> (f64, f64) {
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let centre = p + z2 / (2.0 * n);
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    (((centre - half) / (1.0 + z2 / n)).clamp(0.0, p), ((centre + half) / (1.0 + z2 / n)).clamp(p, 1.0))
}

/// The statistics of one (controller, metric), in the order of [`STAT_NAMES`], from the
/// metric's values and the statuses of that controller's rows, by the rules of the
/// `summary` module doc.
/// `P(B <= k)` for `B ~ Binomial(n, p)`, by summing the mass term by term (the recurrence
/// `P(j + 1) = P(j) (n - j) p / ((j + 1) (1 - p))` from `P(0) = (1 - p)^n`, in log space):
/// not the incomplete beta function `confidence` uses.
fn binom_cdf_by_sum(k: usize, n: usize, p: f64) -> f64 {
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_pmf = n as f64 * lq;
    let mut sum = ln_pmf.exp();
    for j in 0..k.min(n) {
        ln_pmf += ((n - j) as f64).ln() - ((j + 1) as f64).ln() + lp - lq;
        sum += ln_pmf.exp();
    }
    sum.min(1.0)
}

/// The equal-tailed 95% order-statistic interval of the `p` quantile of sorted `q`, by
/// scanning every rank against the summed binomial mass: the largest `X_(l)` with
/// `P(B <= l - 1) <= 0.025` and the smallest `X_(u)` with `P(B <= u - 1) >= 0.975`; -inf
/// and +inf where no rank qualifies.
fn order_interval(q: &[f64], p: f64) -> (Option<f64>, Option<f64>) {
    let n = q.len();
    if n == 0 {
        return (None, None);
    }
    let mut lo = f64::NEG_INFINITY;
    for l in 1..=n {
        if binom_cdf_by_sum(l - 1, n, p) <= 0.025 {
            lo = q[l - 1];
        } else {
            break;
        }
    }
    let hi = (1..=n).find(|&u| binom_cdf_by_sum(u - 1, n, p) >= 0.975).map_or(f64::INFINITY, |u| q[u - 1]);
    (Some(lo), Some(hi))
}

/// The Clopper-Pearson 95% interval of `k` of `n`, by bisection on the summed mass.
fn clopper_pearson_by_sum(k: usize, n: usize) -> (f64, f64) {
    let bisect = |f: &dyn Fn(f64) -> bool| {
        let (mut a, mut b) = (0.0f64, 1.0f64);
        for _ in 0..100 {
            let m = 0.5 * (a + b);
            if f(m) { b = m } else { a = m }
        }
        0.5 * (a + b)
    };
    let lo = if k == 0 { 0.0 } else { bisect(&|p| 1.0 - binom_cdf_by_sum(k - 1, n, p) > 0.025) };
    let hi = if k == n { 1.0 } else { bisect(&|p| binom_cdf_by_sum(k, n, p) < 0.025) };
    (lo, hi)
}

fn expected_stats(values: &[Option<f64>], status: &[&str], settle: bool, violation: bool) -> [Option<f64>; 29] {
    let count = values.len();
    let ok_count = status.iter().filter(|s| **s == "ok").count();
    let (over, quantiled, fraction): (Vec<f64>, Vec<f64>, Option<(usize, usize)>) = if settle {
        // mean/std/min over the settled runs; quantiles and max over every row, +inf for
        // a run that did not settle or did not complete.
        let settled: Vec<f64> = values.iter().flatten().copied().collect();
        let all: Vec<f64> = values.iter().map(|v| v.unwrap_or(f64::INFINITY)).collect();
        let k = settled.len();
        (settled, all, Some((k, count)))
    } else {
        let ok: Vec<f64> = values
            .iter()
            .zip(status)
            .filter(|(_, s)| **s == "ok")
            .map(|(v, _)| v.expect("an ok run has every non-settling metric"))
            .collect();
        for (v, s) in values.iter().zip(status) {
            assert!(*s == "ok" || v.is_none(), "a {s} row has a metric value");
        }
        // quantiles and max over every row, +inf for a run that did not complete
        let all: Vec<f64> = values.iter().map(|v| v.unwrap_or(f64::INFINITY)).collect();
        (ok, all, None)
    };
    let q = sorted(quantiled);
    let (fr, lo, hi) = match fraction {
        Some((k, n)) => {
            let (lo, hi) = wilson(k, n);
            (Some(k as f64 / n as f64), Some(lo), Some(hi))
        }
        None => (None, None, None),
    };
    // clear_*: the runs whose violation time is exactly 0, of every row
    let (cf, clo, chi) = if violation {
        let k = values.iter().filter(|v| **v == Some(0.0)).count();
        let (lo, hi) = wilson(k, count);
        (Some(k as f64 / count as f64), Some(lo), Some(hi))
    } else {
        (None, None, None)
    };
    [
        Some(count as f64),
        Some(ok_count as f64),
        fr,
        lo,
        hi,
        mean(&over),
        std_dev(&over),
        over.iter().copied().reduce(f64::min),
        quantile(&q, 0.05),
        quantile(&q, 0.50),
        quantile(&q, 0.90),
        quantile(&q, 0.95),
        quantile(&q, 0.99),
        q.last().copied(),
        cf,
        clo,
        chi,
        order_interval(&q, 0.05).0,
        order_interval(&q, 0.05).1,
        order_interval(&q, 0.50).0,
        order_interval(&q, 0.50).1,
        order_interval(&q, 0.90).0,
        order_interval(&q, 0.90).1,
        order_interval(&q, 0.95).0,
        order_interval(&q, 0.95).1,
        order_interval(&q, 0.99).0,
        order_interval(&q, 0.99).1,
        fraction.map(|(k, n)| clopper_pearson_by_sum(k, n).0),
        fraction.map(|(k, n)| clopper_pearson_by_sum(k, n).1),
    ]
}

/// summary.parquet equals the statistics recomputed here from runs.parquet.
fn assert_summary_matches(runs: &DataFrame, summary: &DataFrame, controllers: &[&str]) {
    let ctrl = texts(runs, "controller");
    let status = texts(runs, "status");
    let keys: Vec<(String, String)> = texts(summary, "controller").into_iter().zip(texts(summary, "metric")).collect();
    let expected_keys: Vec<(String, String)> =
        controllers.iter().flat_map(|c| METRIC_NAMES.iter().map(move |m| (c.to_string(), m.clone()))).collect();
    assert_eq!(keys, expected_keys, "summary.parquet rows: by controller, then metric in runs.parquet order");
    let stats: Vec<Vec<Option<f64>>> = STAT_NAMES.iter().map(|s| f64s(summary, s)).collect();
    for (row, (c, m)) in keys.iter().enumerate() {
        let mine: Vec<usize> = (0..ctrl.len()).filter(|&i| ctrl[i] == *c).collect();
        let all = f64s(runs, m);
        let values: Vec<Option<f64>> = mine.iter().map(|&i| all[i]).collect();
        let st: Vec<&str> = mine.iter().map(|&i| status[i].as_str()).collect();
        let want = expected_stats(&values, &st, is_settle_metric(m), is_violation_metric(m));
        for (k, stat) in STAT_NAMES.iter().enumerate() {
            let got = stats[k][row];
            assert!(close(got, want[k]), "{c} {m} {stat}: summary.parquet has {got:?}, recomputed {:?}", want[k]);
        }
    }
}

/// paired.parquet equals AFT minus PD-H-infinity recomputed here from runs.parquet.
fn assert_paired_matches(runs: &DataFrame, paired: &DataFrame) {
    let (run, ctrl, status) = (u64s(runs, "run"), texts(runs, "controller"), texts(runs, "status"));
    let row_of = |controller: &str| -> BTreeMap<u64, usize> {
        (0..run.len()).filter(|&i| ctrl[i] == controller).map(|i| (run[i], i)).collect()
    };
    let (aft, pd) = (row_of("aft"), row_of("pd_hinf"));
    // Runs where the first controller did not complete and the second did.
    let one_sided = |a: &BTreeMap<u64, usize>, b: &BTreeMap<u64, usize>| {
        a.iter().filter(|(r, i)| status[**i] != "ok" && b.get(r).is_some_and(|j| status[*j] == "ok")).count()
    };
    // Runs flown by both with status ok on both sides.
    let both_ok: Vec<(usize, usize)> = aft
        .iter()
        .filter_map(|(r, &a)| pd.get(r).map(|&b| (a, b)))
        .filter(|&(a, b)| status[a] == "ok" && status[b] == "ok")
        .collect();
    assert_eq!(texts(paired, "metric"), METRIC_NAMES.to_vec(), "paired.parquet: one row per metric, in order");
    let col = |name: &str| f64s(paired, name);
    let (n_compared, n_pairs) = (col("n_compared"), col("n_pairs"));
    let (diff_mean, diff_p50, diff_p95, better) =
        (col("diff_mean"), col("diff_p50"), col("diff_p95"), col("aft_better_fraction"));
    for (row, m) in METRIC_NAMES.iter().enumerate() {
        let values = f64s(runs, m);
        let settle = is_settle_metric(m);
        let diffs: Vec<f64> = both_ok.iter().filter_map(|&(a, b)| Some(values[a]? - values[b]?)).collect();
        let as_inf = |v: Option<f64>| {
            if settle { v.unwrap_or(f64::INFINITY) } else { v.expect("an ok run has every non-settling metric") }
        };
        // better: lower, but a larger closest approach; the time of the closest approach
        // is neither, and has no fraction
        let wins = both_ok
            .iter()
            .filter(|&&(a, b)| match m.as_str() {
                "min_separation_m" => as_inf(values[a]) > as_inf(values[b]),
                _ => as_inf(values[a]) < as_inf(values[b]),
            })
            .count();
        let ranked = m != "min_separation_t_s";
        let d = sorted(diffs.clone());
        let checks = [
            ("n_compared", n_compared[row], Some(both_ok.len() as f64)),
            ("n_aft_only_failed", col("n_aft_only_failed")[row], Some(one_sided(&aft, &pd) as f64)),
            ("n_pd_only_failed", col("n_pd_only_failed")[row], Some(one_sided(&pd, &aft) as f64)),
            ("n_pairs", n_pairs[row], Some(diffs.len() as f64)),
            ("diff_mean", diff_mean[row], mean(&diffs)),
            ("diff_p50", diff_p50[row], quantile(&d, 0.5)),
            ("diff_p95", diff_p95[row], quantile(&d, 0.95)),
            (
                "aft_better_fraction",
                better[row],
                (!both_ok.is_empty() && ranked).then(|| wins as f64 / both_ok.len() as f64),
            ),
            ("diff_p50_lo95", col("diff_p50_lo95")[row], order_interval(&d, 0.5).0),
            ("diff_p50_hi95", col("diff_p50_hi95")[row], order_interval(&d, 0.5).1),
            (
                "aft_better_lo95",
                col("aft_better_lo95")[row],
                (!both_ok.is_empty() && ranked).then(|| clopper_pearson_by_sum(wins, both_ok.len()).0),
            ),
            (
                "aft_better_hi95",
                col("aft_better_hi95")[row],
                (!both_ok.is_empty() && ranked).then(|| clopper_pearson_by_sum(wins, both_ok.len()).1),
            ),
        ];
        for (name, got, want) in checks {
            assert!(close(got, want), "{m} {name}: paired.parquet has {got:?}, recomputed {want:?}");
        }
    }
}

/// The p_* columns of runs.parquet, one vector of bit patterns per column.
fn param_bits(df: &DataFrame) -> Vec<Vec<Option<u64>>> {
    PARAM_NAMES.iter().map(|p| f64s(df, p).into_iter().map(|v| v.map(f64::to_bits)).collect()).collect()
}

/// ci_smoke with `--runs 40`, flown once and shared by the tests that only read it.
struct Smoke40 {
    runs: DataFrame,
    summary: DataFrame,
    paired: DataFrame,
}

fn smoke40() -> &'static Smoke40 {
    static CELL: OnceLock<Smoke40> = OnceLock::new();
    CELL.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        run_gated(&smoke_file(), &out, &["--runs", "40"]);
        Smoke40 {
            runs: read_parquet(&out.join("runs.parquet")),
            summary: read_parquet(&out.join("summary.parquet")),
            paired: read_parquet(&out.join("paired.parquet")),
        }
    })
}

// ---------------------------------------------------------------------------------------
// Tests.

/// Oracle: identity; the outputs must not depend on the number of rayon threads.
#[test]
fn outputs_do_not_depend_on_the_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = tmp.path().join(format!("threads{threads}"));
        let args = ["run", "campaigns/ci_smoke.yaml", "--out", out.to_str().unwrap(), "--quiet"];
        let o = prox_mc_env(&args, &[("RAYON_NUM_THREADS", threads)]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let manifest = read_json(&out.join("manifest.json"));
        assert_eq!(manifest["threads"].as_u64(), Some(threads.parse().unwrap()), "RAYON_NUM_THREADS was not applied");
        outs.push(out);
    }
    for file in ["runs.parquet", "summary.parquet", "paired.parquet"] {
        let (a, b) = (read_parquet(&outs[0].join(file)), read_parquet(&outs[1].join(file)));
        assert!(a.height() > 0);
        assert!(a.equals_missing(&b), "{file} differs between 1 and 2 threads:\n{a}\n{b}");
    }
    // The module doc of `campaign` promises the very bytes of runs.parquet.
    let bytes = |d: &Path| std::fs::read(d.join("runs.parquet")).unwrap();
    assert!(bytes(&outs[0]) == bytes(&outs[1]), "runs.parquet bytes differ between 1 and 2 threads");
}

/// Oracle: keyed streams; dispersing one more parameter changes only that parameter's draws.
#[test]
fn dispersing_another_parameter_leaves_the_other_draws_unchanged() {
    let base = short_smoke(&smoke_text());
    let fixed = "  position_m: [3.0, 3.0, 3.0]         # fixed";
    let variants = [
        ("  position_m: {normal_vector: {mean: [3.0, 3.0, 3.0], std: [0.2, 0.2, 0.2]}}", &[1, 2, 3][..]),
        ("  position_m: [3.0, 3.0, {uniform: {min: 2.0, max: 4.0}}]", &[3][..]),
    ];
    let original = prox_mc::config::parse(&base).unwrap();
    assert_eq!(original.runs, 8);
    let rows = |c: &prox_mc::campaign::Campaign| -> Vec<prox_mc::campaign::RunRow> {
        (0..c.runs).flat_map(|run| prox_mc::campaign::fly_run(c, run)).collect()
    };
    let before = rows(&original);
    assert_eq!(before.len(), 16);
    for (replacement, components) in variants {
        let changed: Vec<String> = components.iter().map(|i| format!("p_target_position_m_{i}")).collect();
        let variant = prox_mc::config::parse(&edit(&base, fixed, replacement)).unwrap();
        let after = rows(&variant);
        assert_eq!(after.len(), before.len());
        for (b, a) in before.iter().zip(&after) {
            assert_eq!((b.record.run, b.record.controller), (a.record.run, a.record.controller));
            let (pb, pa) = (b.params.expect("drawn"), a.params.expect("drawn"));
            for (k, name) in PARAM_NAMES.iter().enumerate() {
                if changed.contains(name) {
                    assert_eq!(pb[k], 3.0, "{name} is fixed at 3 in ci_smoke");
                    assert_ne!(pb[k].to_bits(), pa[k].to_bits(), "run {}: {name} was dispersed", a.record.run);
                } else {
                    assert_eq!(
                        pb[k].to_bits(),
                        pa[k].to_bits(),
                        "run {}: {name} moved when target.position_m was dispersed ({replacement})",
                        a.record.run
                    );
                }
            }
        }
    }
}

/// Oracle: summary.parquet recomputed by hand from runs.parquet (sort, type-7 quantiles,
/// two-pass std, Wilson interval), by the null/inf rules of the `summary` module doc.
#[test]
fn summary_statistics_match_a_recomputation_from_runs_parquet() {
    let s = smoke40();
    assert_eq!(s.runs.height(), 80);
    assert_summary_matches(&s.runs, &s.summary, &["aft", "pd_hinf"]);
    // The data exercise the +inf rule: some settling time never settles.
    let unsettled =
        METRIC_NAMES.iter().filter(|m| is_settle_metric(m)).any(|m| s.runs.column(m).unwrap().null_count() > 0);
    assert!(unsettled, "ci_smoke x 40 was expected to contain an unsettled error; the +inf rule is untested");
}

/// Oracle: paired.parquet recomputed by hand from runs.parquet, by the `paired_frame` doc.
#[test]
fn paired_statistics_match_a_recomputation_from_runs_parquet() {
    let s = smoke40();
    assert_paired_matches(&s.runs, &s.paired);
}

/// Oracle: the gate's verdict follows from the statistic; a failed gate is exit code 1,
/// `"passed": false` and a `<failure` per failed gate in junit.xml.
#[test]
fn a_failing_gate_exits_1_and_is_reported_in_junit() {
    let tmp = tempfile::tempdir().unwrap();
    let gate = "  - {controller: aft, metric: q_e_settle_s, stat: p95, max: 30.0}";
    let impossible = format!("{gate}\n  - {{controller: aft, metric: q_e_settle_s, stat: p50, max: 0.001}}");
    let file = write_campaign(tmp.path(), "failing.yaml", &edit(&smoke_text(), gate, &impossible));
    let out = tmp.path().join("failing");
    let o = run_campaign(&file, &out, &["--runs", "2"], 1);
    assert!(stdout(&o).contains("FAIL"), "{}", stdout(&o));
    for f in ["runs.parquet", "summary.parquet", "paired.parquet", "manifest.json"] {
        assert!(out.join(f).exists(), "a failed gate still writes {f}");
    }
    let json = read_json(&out.join("thresholds.json"));
    assert_eq!(json["passed"], false);
    let gates = json["gates"].as_array().unwrap();
    assert_eq!(gates.len(), 3);
    let summary = prox_mc::summary::SummaryTable::from_frame(&read_parquet(&out.join("summary.parquet"))).unwrap();
    let p50 = summary.get("aft", "q_e_settle_s", "p50").unwrap();
    assert_eq!(gates[2]["stat"], "p50");
    // thresholds.json carries the exact value (ryu's shortest round-trip digits, which are
    // Rust's too); serde_json's default parser is not correctly rounded (off by an ulp
    // for some inputs, which a different p50 once hit), so the text is compared.
    let text = read(&out.join("thresholds.json"));
    let values: Vec<f64> = text
        .split("\"value\": ")
        .skip(1)
        .map(|rest| rest[..rest.find([',', '\n', '}']).unwrap()].trim().parse().unwrap())
        .collect();
    assert_eq!(values.len(), 3, "{text}");
    assert_eq!(values[2].to_bits(), p50.to_bits(), "gate 2's value {} is not p50 = {p50}", values[2]);
    assert_eq!(gates[2]["passed"], false, "p50 = {p50} cannot be <= 0.001 s");
    let failed = gates.iter().filter(|g| g["passed"] == false).count();
    let junit = read(&out.join("junit.xml"));
    assert_eq!(junit.matches("<failure").count(), failed, "{junit}");
    assert_eq!(junit.matches("<testcase").count(), 3, "{junit}");
    assert_eq!(read_json(&out.join("manifest.json"))["gates_passed"], false);

    // The shipped smoke campaign passes: exit 0, no failure.
    let out = tmp.path().join("passing");
    run_campaign(&smoke_file(), &out, &[], 0);
    assert_eq!(read_json(&out.join("thresholds.json"))["passed"], true);
    let junit = read(&out.join("junit.xml"));
    assert!(!junit.contains("<failure"), "{junit}");
    assert_eq!(junit.matches("<testcase").count(), 2, "{junit}");
    assert_eq!(read_json(&out.join("manifest.json"))["gates_passed"], true);
}

/// Apply `edit` to ci_smoke, `run` it (with `extra` arguments) and expect exit code 2, a
/// message containing every `needle`, and no output directory.
fn rejects(edit: impl Fn(&str) -> String, extra: &[&str], needles: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_campaign(tmp.path(), "bad.yaml", &edit(&smoke_text()));
    let out = tmp.path().join("out");
    let o = run_campaign(&file, &out, extra, 2);
    let err = stderr(&o);
    for needle in needles {
        assert!(err.contains(needle), "message lacks {needle:?}:\n{err}");
    }
    assert!(!out.exists(), "invalid input must write nothing");
}

/// Oracle: the validation rules; invalid input is exit code 2, names the field, writes nothing.
#[test]
fn invalid_campaigns_exit_2_name_the_field_and_write_nothing() {
    let velocity = "{normal: {mean: 0.0, std: 0.01}}";
    rejects(
        |t| edit(t, velocity, "{normal: {mean: 0.0, std: -0.01}}"),
        &[],
        &["chaser.velocity_m_s[1]", "std = -0.01 must be >= 0"],
    );
    rejects(
        |t| edit(t, "{uniform: {min: 0.2, max: 0.4}}", "{uniform: {min: 0.4, max: 0.2}}"),
        &[],
        &["target.rate_rad_s.magnitude", "min = 0.4 must be < max = 0.2"],
    );
    rejects(|t| edit(t, "min: 170.0, max: 230.0", "min: 230.0, max: 230.0"), &[], &["chaser.mass_kg", "must be < max"]);
    rejects(|t| edit(t, "runs: 8 ", "runs: 0 "), &[], &["runs = 0", "between 1 and"]);
    rejects(
        |t| edit(t, "  docking_offset_m:", "  docking_ofset_m: [0.0, 0.0, 0.0]\n  docking_offset_m:"),
        &[],
        &["docking_ofset_m"],
    );
    rejects(
        |t| edit(t, "metric: q_e_settle_s, stat: p95", "metric: q_e_settling_s, stat: p95"),
        &[],
        &["thresholds[1].metric", "q_e_settling_s"],
    );
    rejects(
        |t| edit(t, "stat: p95, max: 30.0", "stat: p95, max: 30.0, min: 1.0"),
        &[],
        &["thresholds[1].max", "exactly one of max and min"],
    );
    rejects(
        |t| edit(t, "{log_normal: {median: 300.0, sigma: 0.1}}", "{normal: {mean: 300.0, std: 10.0}}"),
        &[],
        &["target.mass_kg", "a normal can draw any value"],
    );
    rejects(|t| t.to_string(), &["--runs", "0"], &["--runs", "between 1 and"]);
}

/// Oracle: the status of every row; a diverged run has no metrics, a message and a time,
/// does not stop the campaign, and is counted as such in summary.parquet and manifest.json.
#[test]
fn diverged_runs_are_recorded_and_counted_and_the_campaign_completes() {
    // Positive gains pass validation, but 1/a2 = 1111 puts the PD translational loop's fast
    // pole (kd1 / (a2 m) ~ 2800 /s) at the edge of RK4's stability at 1 ms: the runs of a
    // light chaser blow up, the others are flown to the end. AFT is untouched.
    let tmp = tempfile::tempdir().unwrap();
    let text = edit(&smoke_text(), "  pd_hinf: {}", "  pd_hinf: {gains: {a2: 9.0e-4}}");
    let gate = "  - {controller: aft, metric: q_e_settle_s, stat: p95, max: 30.0}";
    let text = edit(
        &text,
        gate,
        &format!("{gate}\n  - {{controller: pd_hinf, metric: force_peak_n, stat: ok_count, min: 8}}"),
    );
    let file = write_campaign(tmp.path(), "diverging.yaml", &text);
    let out = tmp.path().join("out");
    let o = prox_mc(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);

    let runs = read_parquet(&out.join("runs.parquet"));
    assert_eq!(runs.height(), 16, "every (run, controller) has a row");
    let (ctrl, status, message, at) =
        (texts(&runs, "controller"), texts(&runs, "status"), strs(&runs, "message"), f64s(&runs, "diverged_at_s"));
    let diverged: Vec<usize> = (0..runs.height()).filter(|&i| status[i] == "diverged").collect();
    assert!(!diverged.is_empty(), "the campaign was built to make PD-H-infinity diverge");
    for i in 0..runs.height() {
        assert!(["ok", "diverged"].contains(&status[i].as_str()), "row {i}: status {}", status[i]);
        let is_div = status[i] == "diverged";
        assert_eq!(message[i].is_some(), is_div, "row {i}: a message exactly when diverged: {:?}", message[i]);
        assert_eq!(at[i].is_some(), is_div, "row {i}: diverged_at_s exactly when diverged");
        if is_div {
            assert!(message[i].as_ref().is_some_and(|m| !m.is_empty()));
            assert!((0.0..=40.0).contains(&at[i].unwrap()), "row {i}: diverged at {:?}", at[i]);
            for m in METRIC_NAMES.iter() {
                assert_eq!(f64s(&runs, m)[i], None, "row {i}: a diverged run has no {m}");
            }
        }
    }
    // The p_* values of a diverged row are still those of its drawn scenario.
    let bits = param_bits(&runs);
    for column in &bits {
        for pair in column.chunks(2) {
            assert!(pair[0].is_some() && pair[0] == pair[1]);
        }
    }
    assert_summary_matches(&runs, &read_parquet(&out.join("summary.parquet")), &["aft", "pd_hinf"]);
    assert_paired_matches(&runs, &read_parquet(&out.join("paired.parquet")));

    // The manifest counts what runs.parquet holds.
    let manifest = read_json(&out.join("manifest.json"));
    for c in ["aft", "pd_hinf"] {
        let count = |s: &str| (0..runs.height()).filter(|&i| ctrl[i] == c && status[i] == s).count() as u64;
        let counts = &manifest["status_counts"][c];
        assert_eq!(counts["ok"].as_u64(), Some(count("ok")), "{c}: {counts}");
        assert_eq!(counts["diverged"].as_u64(), Some(count("diverged")), "{c}: {counts}");
        assert_eq!(counts["sample_failed"].as_u64(), Some(0), "{c}: {counts}");
    }
    // The pd_hinf ok_count gate passes exactly when no PD run diverged; the exit code follows.
    let pd_ok = (0..runs.height()).filter(|&i| ctrl[i] == "pd_hinf" && status[i] == "ok").count();
    let json = read_json(&out.join("thresholds.json"));
    assert_eq!(json["gates"][2]["value"].as_f64(), Some(pd_ok as f64));
    assert_eq!(json["gates"][2]["passed"], pd_ok >= 8);
    let passed = json["passed"].as_bool().unwrap();
    assert_eq!(o.status.code(), Some(if passed { 0 } else { 1 }), "{}", stderr(&o));
}

/// Oracle: identity; a refused second run leaves every file byte-identical.
#[test]
fn a_non_empty_output_directory_is_refused_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    run_gated(&smoke_file(), &out, &["--runs", "2"]);
    let before = snapshot(&out);
    assert!(before.contains_key("runs.parquet") && before.contains_key("manifest.json"), "{:?}", before.keys());

    let again = run_campaign(&smoke_file(), &out, &["--runs", "2"], 2);
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
    assert!(snapshot(&out) == before, "a refused run changed the output directory");

    run_gated(&smoke_file(), &out, &["--runs", "2", "--force"]);
    let after = snapshot(&out);
    assert_eq!(after.keys().collect::<Vec<_>>(), before.keys().collect::<Vec<_>>(), "no temporaries left behind");
    assert!(after["runs.parquet"] == before["runs.parquet"], "the same campaign rewrites the same runs.parquet");
}

/// Oracle: identities of the keyed streams (same seed, same data; a run does not depend on
/// how many runs there are) and the manifest recording the overrides.
#[test]
fn seeds_and_overrides_determine_the_draws_and_are_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let seed = smoke().seed;
    let (file_seed, other_seed) = (seed.to_string(), (seed + 1).to_string());
    let mut frames = Vec::new();
    for (name, extra) in [
        ("default", vec!["--runs", "3"]),
        ("same", vec!["--runs", "3", "--seed", file_seed.as_str()]),
        ("other", vec!["--runs", "3", "--seed", other_seed.as_str()]),
    ] {
        let out = tmp.path().join(name);
        run_gated(&smoke_file(), &out, &extra);
        let manifest = read_json(&out.join("manifest.json"));
        let seed: u64 = extra.get(3).map_or(file_seed.as_str(), |s| s).parse().unwrap();
        assert_eq!(manifest["runs"].as_u64(), Some(3), "{name}");
        assert_eq!(manifest["campaign"]["runs"].as_u64(), Some(3), "{name}");
        assert_eq!(manifest["seed"].as_u64(), Some(seed), "{name}");
        assert_eq!(manifest["campaign"]["seed"].as_u64(), Some(seed), "{name}");
        frames.push(read_parquet(&out.join("runs.parquet")));
    }
    let (default, same, other) = (&frames[0], &frames[1], &frames[2]);
    assert_eq!(default.height(), 6);
    assert!(default.equals_missing(same), "the file's seed given explicitly changed the data");
    // Runs 0..3 of a 40-run campaign are the 3-run campaign.
    assert!(smoke40().runs.slice(0, 6).equals_missing(default), "a run's result depends on the number of runs");

    // Another seed: every continuously dispersed parameter moves in every run, fixed ones stay.
    for p in ["p_chaser_mass_kg", "p_target_mass_kg", "p_chaser_position_m_1", "p_disturbance_force_phase_rad"] {
        for (a, b) in f64s(default, p).iter().zip(f64s(other, p)) {
            assert_ne!(*a, b, "{p} did not change with the seed");
        }
    }
    for p in ["p_target_position_m_1", "p_target_docking_offset_m_2", "p_disturbance_torque_frequency_rad_s"] {
        assert_eq!(f64s(default, p), f64s(other, p), "fixed {p} changed with the seed");
    }
}

/// Oracle: the layout contract; one row per (run, controller) in that order, with the
/// same applied scenario on both rows of a run, across more than one chunk (part file).
#[test]
fn rows_are_sorted_by_run_and_controller_and_share_the_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let runs_n = prox_mc::campaign::CHUNK_RUNS + 44; // two chunks
    let text = short_smoke(&smoke_text());
    let file = write_campaign(tmp.path(), "short.yaml", &text);
    let out = tmp.path().join("out");
    run_gated(&file, &out, &["--runs", &runs_n.to_string()]);
    let runs = read_parquet(&out.join("runs.parquet"));
    let c = prox_mc::config::parse(&text).unwrap();
    let names: Vec<&str> = c.controllers.iter().map(|s| s.kind().name()).collect();
    assert_eq!(names, ["aft", "pd_hinf"]);
    assert_eq!(runs.height() as u64, runs_n * names.len() as u64);
    let (run, ctrl) = (u64s(&runs, "run"), texts(&runs, "controller"));
    for i in 0..runs.height() {
        assert_eq!((run[i], ctrl[i].as_str()), ((i / 2) as u64, names[i % 2]), "row {i}");
    }
    let bits = param_bits(&runs);
    for r in 0..runs_n as usize {
        let drawn = c.spec.draw(c.seed, r as u64).unwrap().params();
        for (k, name) in PARAM_NAMES.iter().enumerate() {
            let want = Some(drawn[k].to_bits());
            assert_eq!((bits[k][2 * r], bits[k][2 * r + 1]), (want, want), "run {r}: {name}");
        }
    }
}

/// Oracle: round trip; `check` prints a campaign that re-parses to the same resolved file.
#[test]
fn check_prints_a_resolved_campaign_that_reparses_and_writes_nothing() {
    let cwd = tempfile::tempdir().unwrap();
    let file = smoke_file();
    let original = prox_mc::config::load_file(&smoke_file()).unwrap();
    let (runs0, seed0) = (original.campaign.runs, original.campaign.seed);
    for (extra, runs, seed) in [(vec![], runs0, seed0), (vec!["--runs", "5", "--seed", "3"], 5, 3)] {
        let mut args = vec!["check", file.to_str().unwrap()];
        args.extend(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_prox-mc")).args(&args).current_dir(cwd.path()).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let text = stdout(&o);
        assert!(text.trim_end().lines().last().unwrap().starts_with('#'), "{text}");
        let parsed = prox_mc::config::parse_file(&text).unwrap_or_else(|e| panic!("{e:?}\n{text}"));
        assert_eq!((parsed.campaign.runs, parsed.campaign.seed), (runs, seed));
        let mut want = original.resolved.clone();
        want.runs = prox_mc::config::raw::RawRuns::Fixed(runs);
        want.seed = seed;
        assert_eq!(serde_json::to_value(&parsed.resolved).unwrap(), serde_json::to_value(&want).unwrap());
        assert_eq!(
            parsed.campaign.spec, original.campaign.spec,
            "the re-parsed campaign draws from the same distributions"
        );
    }
    assert_eq!(std::fs::read_dir(cwd.path()).unwrap().count(), 0, "check wrote into its working directory");
}

/// Oracle: the JSON Schema is JSON and describes the top-level keys.
#[test]
fn schema_is_json_describing_the_campaign_keys() {
    let o = prox_mc(&["schema"]);
    assert_eq!(o.status.code(), Some(0));
    let schema: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(schema["$schema"].is_string(), "{schema}");
    for key in ["runs", "seed", "thresholds", "chaser", "target", "sim", "bands"] {
        assert!(schema["properties"].get(key).is_some(), "the schema lacks {key}");
    }
}

/// Under `--force`, a run removes the prox-mc outputs an earlier command left that it did
/// not write itself (a stale junit.xml would mislead CI), and never touches other files.
#[test]
fn force_removes_stale_outputs_and_keeps_user_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let failing = edit(&short_smoke(&smoke_text()), "stat: p95, max: 30.0}", "stat: p50, max: 0.0001}");
    run_campaign(&write_campaign(tmp.path(), "fail.yaml", &failing), &out, &["--runs", "2"], 1);
    assert!(out.join("junit.xml").exists() && out.join("paired.parquet").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();

    let text = short_smoke(&smoke_text());
    let no_gates = edit(&text[..text.find("thresholds:").unwrap()], "  pd_hinf: {}", "");
    assert!(out.join("fig_paired_settle.png").exists() && out.join("report.html").exists());
    let args = ["--runs", "2", "--force", "--no-plots"];
    run_campaign(&write_campaign(tmp.path(), "nogates.yaml", &no_gates), &out, &args, 0);
    let names: Vec<String> = snapshot(&out).into_keys().collect();
    assert_eq!(
        names,
        ["manifest.json", "notes.txt", "report.html", "runs.parquet", "sensitivity.parquet", "summary.parquet"],
        "the earlier figures, junit.xml and paired.parquet are gone"
    );
    assert_eq!(read(&out.join("notes.txt")), "mine");
    let files = read_json(&out.join("manifest.json"))["files"].clone();
    assert_eq!(
        files,
        serde_json::json!(["runs.parquet", "summary.parquet", "sensitivity.parquet", "report.html", "manifest.json"])
    );
}

/// Failure isolation: a run that panics (fault injected with `PROX_MC_FAULT_PANIC_RUN`)
/// is recorded as `panicked` with its message and null metrics for every controller; the
/// other runs fly; the summary counts it as not completed; the manifest counts it.
#[test]
fn a_panicking_run_is_recorded_and_the_campaign_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_campaign(tmp.path(), "short.yaml", &short_smoke(&smoke_text()));
    let out = tmp.path().join("out");
    let o = prox_mc_env(
        &["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"],
        &[("PROX_MC_FAULT_PANIC_RUN", "2")],
    );
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    let runs = read_parquet(&out.join("runs.parquet"));
    let (run, status, message) = (u64s(&runs, "run"), texts(&runs, "status"), strs(&runs, "message"));
    for i in 0..runs.height() {
        if run[i] == 2 {
            assert_eq!(status[i], "panicked");
            assert!(message[i].as_deref().is_some_and(|m| m.contains("fault injected")), "{:?}", message[i]);
            assert_eq!(f64s(&runs, "force_peak_n")[i], None);
        } else {
            assert_eq!(status[i], "ok", "row {i}");
        }
    }
    let summary = read_parquet(&out.join("summary.parquet"));
    assert!(u64s(&summary, "ok_count").iter().all(|&k| k == 7));
    assert!(u64s(&summary, "count").iter().all(|&k| k == 8));
    assert_summary_matches(&runs, &summary, &["aft", "pd_hinf"]);
    let manifest = read_json(&out.join("manifest.json"));
    assert_eq!(manifest["status_counts"]["aft"]["panicked"], 1);
    assert_eq!(manifest["status_counts"]["pd_hinf"]["ok"], 7);
    assert!(stdout(&o).contains("1 panicked"), "{}", stdout(&o));
    // Printed once per panicked record (one per controller), not again for the lane
    // group whose panic sent its runs to be flown one by one.
    assert_eq!(stderr(&o).matches("fault injected").count(), 2, "{}", stderr(&o));
}

/// A lane group that panics while none of its runs panics alone (fault injected with
/// `PROX_MC_FAULT_PANIC_GROUP`) is not lost in silence: its runs' rows are the one-by-one
/// flights' (the same runs.parquet as an undisturbed campaign), and stderr says so once
/// per controller with the group's panic message.
#[test]
fn a_lane_group_panic_that_no_run_repeats_alone_is_reported_and_its_rows_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_campaign(tmp.path(), "short.yaml", &short_smoke(&smoke_text()));
    let (plain, faulty) = (tmp.path().join("plain"), tmp.path().join("faulty"));
    let args = |out: &Path| {
        [
            "run".to_string(),
            file.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--quiet".into(),
            "--no-plots".into(),
        ]
    };
    let a = prox_mc_env(&args(&plain).iter().map(String::as_str).collect::<Vec<_>>(), &[]);
    let b = prox_mc_env(
        &args(&faulty).iter().map(String::as_str).collect::<Vec<_>>(),
        &[("PROX_MC_FAULT_PANIC_GROUP", "5")],
    );
    assert_eq!(a.status.code(), b.status.code(), "{}", stderr(&b));
    let err = stderr(&b);
    // the group that holds run 5: 4-7 with four lanes, 0-7 with eight (a build for AVX-512)
    let width = prox_mc::sim::lane_width().unwrap() as u64;
    let group: Vec<String> = (5 / width * width..(5 / width + 1) * width).map(|r| r.to_string()).collect();
    let group = format!("warning: the lane group of runs {} (", group.join(", "));
    assert_eq!(err.matches(&group).count(), 2, "{err}");
    assert!(err.contains("fault injected by PROX_MC_FAULT_PANIC_GROUP=5"), "{err}");
    assert!(!stderr(&a).contains("warning"), "{}", stderr(&a));
    let (ra, rb) = (read_parquet(&plain.join("runs.parquet")), read_parquet(&faulty.join("runs.parquet")));
    assert!(ra.equals_missing(&rb), "rows differ");
    assert!(texts(&rb, "status").iter().all(|s| s == "ok"));
}

/// Oracle: replay. Re-flying run 5 of a campaign from its keyed streams gives, bit for
/// bit, that run's rows of the campaign's runs.parquet (every column), prints the same
/// metric values, and writes its trace.
#[test]
fn replay_reproduces_a_run_of_the_campaign_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let file = write_campaign(tmp.path(), "short.yaml", &short_smoke(&smoke_text()));
    let out = tmp.path().join("out");
    run_gated(&file, &out, &[]);
    let runs = read_parquet(&out.join("runs.parquet"));
    for (controller, rows) in [(None, 2usize), (Some("pd_hinf"), 1)] {
        let rep = tmp.path().join(format!("replay-{rows}"));
        let mut args = vec!["replay", file.to_str().unwrap(), "--run", "5", "--out", rep.to_str().unwrap()];
        if let Some(c) = controller {
            args.extend(["--controller", c]);
        }
        let o = prox_mc(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let one = read_parquet(&rep.join("runs.parquet"));
        assert_eq!(one.height(), rows);
        assert!(rep.join("trace.parquet").exists());
        let ctrl = texts(&one, "controller");
        for (i, c) in ctrl.iter().enumerate() {
            let j = (0..runs.height())
                .find(|&j| u64s(&runs, "run")[j] == 5 && texts(&runs, "controller")[j] == *c)
                .unwrap();
            for name in runs.get_column_names() {
                let (x, y) = (one.column(name).unwrap().get(i).unwrap(), runs.column(name).unwrap().get(j).unwrap());
                let same = match (x.extract::<f64>(), y.extract::<f64>()) {
                    (Some(a), Some(b)) => a.to_bits() == b.to_bits(),
                    _ => x == y,
                };
                assert!(same, "{c} {name}: replay {x:?}, campaign {y:?}");
            }
            let peak = f64s(&runs, "r_e_steady_peak")[j].unwrap();
            assert!(stdout(&o).contains(&format!("r_e_steady_peak: {peak:?}")), "{}", stdout(&o));
        }
    }
    let o = prox_mc(&["replay", file.to_str().unwrap(), "--run", "3", "--controller", "lqr"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("invalid value 'lqr' for '--controller <CONTROLLER>'")
            && stderr(&o).contains("[possible values: aft, pd_hinf]"),
        "{}",
        stderr(&o)
    );
    // a controller the campaign does not fly
    let aft_only = tmp.path().join("aft_only.yaml");
    let text = read(&file);
    let pd = text.find("\n  pd_hinf:").expect("the smoke campaign flies pd_hinf");
    let end = pd + 1 + text[pd + 1..].find("\nsim:").expect("sim follows the controllers");
    std::fs::write(&aft_only, format!("{}{}", &text[..pd], &text[end..])).unwrap();
    let o = prox_mc(&["replay", aft_only.to_str().unwrap(), "--run", "3", "--controller", "pd_hinf"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--controller pd_hinf: must be a controller the campaign flies: aft"),
        "{}",
        stderr(&o)
    );
}
