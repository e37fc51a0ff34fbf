//! Gates a reviewer can sign (issue 18): confidence gates recomputed from runs.parquet by
//! an independent summation of the binomial mass, UNDECIDED and `undecided: pass`,
//! `check`'s sample-size planning, and `runs: {max, until: decided}` stopping at the first
//! chunk where every gate is decided, equal to the first runs of a fixed campaign, after a
//! `kill -9` and resume, and over shards merged.

use super::common::*;
use super::durable::{assert_same_results, bin, gated, run, wait_for_part};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// `P(B <= k)`, `B ~ Binomial(n, p)`, by summing the mass term by term (not the
/// incomplete beta function the tool uses).
fn cdf(k: i64, n: u64, p: f64) -> f64 {
    if k < 0 {
        return 0.0;
    }
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_pmf = n as f64 * lq;
    let mut sum = ln_pmf.exp();
    for j in 0..(k as u64).min(n) {
        ln_pmf += ((n - j) as f64).ln() - ((j + 1) as f64).ln() + lp - lq;
        sum += ln_pmf.exp();
    }
    sum.min(1.0)
}

/// The exact one-look verdict of `hits` of `n` against hit probability `p0` at `alpha`.
fn exact_verdict(n: u64, hits: u64, p0: f64, alpha: f64) -> &'static str {
    if 1.0 - cdf(hits as i64 - 1, n, p0) <= alpha {
        "pass"
    } else if cdf(hits as i64, n, p0) <= alpha {
        "fail"
    } else {
        "undecided"
    }
}

/// `ln M_n(p0)` of the beta-binomial mixture with the tool's prior (mean p0, one
/// pseudo-observation on the rarer side), by the integer recurrence of the beta function
/// rather than ln Gamma.
fn ln_mixture(n: u64, hits: u64, p0: f64) -> f64 {
    let (a, b) = if p0 >= 0.5 { (p0 / (1.0 - p0), 1.0) } else { (1.0, (1.0 - p0) / p0) };
    let fails = n - hits;
    let mut ln_ratio = 0.0; // ln B(a + hits, b + fails) - ln B(a, b)
    for i in 0..hits {
        ln_ratio += (a + i as f64).ln();
    }
    for j in 0..fails {
        ln_ratio += (b + j as f64).ln();
    }
    for k in 0..n {
        ln_ratio -= (a + b + k as f64).ln();
    }
    ln_ratio - hits as f64 * p0.ln() - fails as f64 * (1.0 - p0).ln()
}

fn sequential_decided(n: u64, hits: u64, p0: f64, alpha: f64) -> bool {
    ln_mixture(n, hits, p0) >= -alpha.ln()
}

/// ci_smoke with a 2 s horizon (about a millisecond per run) and `thresholds`, with
/// `runs` in place of its runs line.
fn campaign_with(dir: &Path, name: &str, runs: &str, thresholds: &str) -> PathBuf {
    let text = edit(&smoke_text(), "horizon_s: 40.0", "horizon_s: 2.0");
    let text = edit(&text, "final_window_s: 10.0", "final_window_s: 0.5");
    let text = edit(&text, "runs: 8 ", &format!("runs: {runs} #"));
    let text = text[..text.find("thresholds:").unwrap()].to_string() + "thresholds:\n" + thresholds;
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file
}

/// Gates of the sequential tests: a median 0.335 bound the true median (about 0.326)
/// decides only after a few chunks; a force limit far above every run decides once the
/// runs without a miss are enough for 99% coverage.
const SEQUENTIAL_GATES: &str = "  - {controller: aft, metric: q_e_steady_peak, stat: p50, max: 0.335, confidence: 0.95}\n  - {controller: aft, metric: force_peak_n, stat: max, max: 2.0e+4, confidence: 0.95, coverage: 0.99}\n";

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&read(path)).unwrap()
}

/// Oracle: every confidence gate's runs, hits, verdict and bound in thresholds.json equal
/// a recount from runs.parquet with the binomial mass summed term by term; a quantile's
/// bound is the order statistic of the scanned rank, and the verdict is "bound within the
/// limit" (pass) or "the other bound beyond it" (fail). An undecided gate fails the
/// campaign (exit 1, a `<failure type="undecided">` in junit.xml) unless it says
/// `undecided: pass`; a tolerance bound on `max` below Wilks' number is undecided with
/// that number as the runs that would decide it.
#[test]
fn confidence_gates_equal_a_recount_from_runs_parquet() {
    let tmp = tempfile::tempdir().unwrap();
    let gates = concat!(
        "  - {controller: aft, metric: q_e_steady_peak, stat: p50, max: 0.335, confidence: 0.95}\n",
        "  - {controller: aft, metric: q_e_steady_peak, stat: p95, max: 0.30, confidence: 0.95}\n",
        "  - {controller: aft, metric: force_peak_n, stat: p05, min: 6500.0, confidence: 0.9}\n",
        "  - {controller: aft, metric: force_peak_n, stat: max, max: 2.0e+4, confidence: 0.95, coverage: 0.995}\n",
        "  - {controller: aft, metric: q_e_settle_s, stat: settled_fraction, max: 0.5, confidence: 0.95}\n",
        "  - {controller: pd_hinf, metric: q_e_steady_peak, stat: p50, max: 0.1328, confidence: 0.95, undecided: pass}\n",
    );
    let file = campaign_with(tmp.path(), "c.yaml", "300", gates);
    let out = tmp.path().join("out");
    let o = run(&file, &out, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(1), "an undecided gate fails by default\n{}", stdout(&o));
    let runs = read_parquet(&out.join("runs.parquet"));
    let (ctrl, status) = (texts(&runs, "controller"), texts(&runs, "status"));
    let t = json(&out.join("thresholds.json"));
    let gates = t["gates"].as_array().unwrap();
    let mut verdicts = Vec::new();
    for g in gates {
        let c = &g["confidence"];
        let (controller, metric, stat) =
            (g["controller"].as_str().unwrap(), g["metric"].as_str().unwrap(), g["stat"].as_str().unwrap());
        let level = c["level"].as_f64().unwrap();
        let alpha = 1.0 - level;
        let values: Vec<Option<f64>> = f64s(&runs, metric)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| ctrl[*i] == controller)
            .map(|(_, v)| v)
            .collect();
        let ok: Vec<bool> =
            status.iter().enumerate().filter(|(i, _)| ctrl[*i] == controller).map(|(_, s)| s == "ok").collect();
        let n = values.len() as u64;
        let inf = |v: &Option<f64>| v.unwrap_or(f64::INFINITY);
        let (hits, p0, quantile) =
            match (stat, g.get("max").and_then(|x| x.as_f64()), g.get("min").and_then(|x| x.as_f64())) {
                ("settled_fraction", Some(m), _) => (values.iter().filter(|v| v.is_none()).count(), 1.0 - m, None),
                ("max", Some(x), _) => (
                    values.iter().zip(&ok).filter(|(v, ok)| **ok && inf(v) <= x).count(),
                    c["coverage"].as_f64().unwrap(),
                    None,
                ),
                (q, Some(x), _) => {
                    let p: f64 = q[1..].parse::<f64>().unwrap() / 100.0;
                    (values.iter().filter(|v| inf(v) <= x).count(), p, Some((p, true)))
                }
                (q, None, Some(x)) => {
                    let p: f64 = q[1..].parse::<f64>().unwrap() / 100.0;
                    (values.iter().filter(|v| inf(v) >= x).count(), 1.0 - p, Some((p, false)))
                }
                _ => unreachable!("{g}"),
            };
        let hits = hits as u64;
        assert_eq!((c["runs"].as_u64(), c["hits"].as_u64()), (Some(n), Some(hits)), "{g}");
        assert!((c["required_hit_probability"].as_f64().unwrap() - p0).abs() < 1e-12, "{g}");
        let mut want = exact_verdict(n, hits, p0, alpha);
        if stat == "max" && hits < n {
            want = "fail";
        }
        assert_eq!(c["decision"], want, "{g}");
        if let Some((p, upper)) = quantile {
            let mut sorted: Vec<f64> = values.iter().map(inf).collect();
            sorted.sort_by(f64::total_cmp);
            // the bound by scanning every rank against the summed mass
            let bound = if upper {
                (1..=n).find(|&k| cdf(k as i64 - 1, n, p) >= level).map_or(f64::INFINITY, |k| sorted[k as usize - 1])
            } else {
                (1..=n)
                    .rev()
                    .find(|&k| cdf(k as i64 - 1, n, p) <= 1.0 - level)
                    .map_or(f64::NEG_INFINITY, |k| sorted[k as usize - 1])
            };
            let got = match &c["bound"] {
                serde_json::Value::String(s) if s == "inf" => f64::INFINITY,
                serde_json::Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
                v => v.as_f64().unwrap(),
            };
            assert_eq!(got, bound, "{g}");
            let limit = g.get("max").or(g.get("min")).and_then(|x| x.as_f64()).unwrap();
            // the verdict is the bound against the limit
            assert_eq!(want == "pass", if upper { bound <= limit } else { bound >= limit }, "{g}");
        }
        verdicts.push(want);
    }
    // the gates cover every verdict, so the recount was not vacuous
    for v in ["pass", "fail", "undecided"] {
        assert!(verdicts.contains(&v), "no gate was {v}: {verdicts:?}");
    }
    // max below Wilks' number: undecided, decided by 598 runs without a miss (99.5% at 95%)
    assert_eq!(gates[3]["confidence"]["decision"], "undecided");
    assert_eq!(gates[3]["confidence"]["runs_to_decide"], 598);
    assert_eq!(gates[3]["passed"], false);
    // undecided: pass
    assert_eq!(gates[5]["confidence"]["decision"], "undecided", "{}", gates[5]);
    assert_eq!(gates[5]["passed"], true);
    assert_eq!(gates[5]["verdict"], "UNDECIDED");
    let junit = read(&out.join("junit.xml"));
    assert_eq!(junit.matches("<failure type=\"undecided\"").count(), 1, "{junit}");
    let printed = stdout(&o);
    let line = printed.lines().find(|l| l.contains("aft force_peak_n max <= 20000 at 95% (coverage 0.995)")).unwrap();
    assert!(line.starts_with("UNDECIDED "), "{line}");
    assert!(printed.contains("about 598 runs would decide it"), "{printed}");
    assert!(printed.contains("(passes: undecided: pass)"), "{printed}");
}

/// `check` prints the fewest runs with which each confidence gate can pass: Wilks' 299
/// for a p99 at 95% and 59 for a settled fraction of 0.95, with a note when the campaign
/// has fewer runs; with `until: decided` the confidence sequence needs more.
#[test]
fn check_plans_the_sample_size_of_every_gate() {
    let tmp = tempfile::tempdir().unwrap();
    let gates = concat!(
        "  - {controller: aft, metric: q_e_steady_peak, stat: p99, max: 0.5, confidence: 0.95}\n",
        "  - {controller: aft, metric: q_e_settle_s, stat: settled_fraction, min: 0.95, confidence: 0.95}\n",
    );
    let file = campaign_with(tmp.path(), "c.yaml", "200", gates);
    let o = bin().args(["check", file.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("# plan: thresholds[0] aft q_e_steady_peak p99 <= 0.5 at 95%: can pass from 299 runs"),
        "{text}"
    );
    assert!(text.contains("# note: runs = 200 is below that: thresholds[0] cannot pass"), "{text}");
    assert!(
        text.contains("# plan: thresholds[1] aft q_e_settle_s settled_fraction >= 0.95 at 95%: can pass from 59 runs"),
        "{text}"
    );
    assert!(!text.contains("thresholds[1] cannot pass"), "{text}");
    let o = bin().args(["check", file.to_str().unwrap(), "--runs", "300"]).output().unwrap();
    assert!(!stdout(&o).contains("cannot pass"), "{}", stdout(&o));
    // the sequence: more runs than one look, and the one-look number beside it
    let file = campaign_with(tmp.path(), "d.yaml", "{max: 300, until: decided}", gates);
    let o = bin().args(["check", file.to_str().unwrap()]).output().unwrap();
    let text = stdout(&o);
    assert!(text.contains("can pass from 473 runs; 299 at one look"), "{text}");
    assert!(text.contains("# note: runs.max = 300 is below that: thresholds[0] cannot pass"), "{text}");
}

/// `until: decided` stops at the first chunk boundary where every gate is decided (each
/// look recomputed here from runs.parquet with an independent mixture), its runs.parquet
/// is byte for byte the first runs of a fixed-size campaign, and the manifest says why it
/// stopped. The flag `--until-decided` does the same from a fixed `runs`.
#[test]
fn until_decided_stops_at_the_first_decided_chunk_and_equals_the_fixed_prefix() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign_with(tmp.path(), "c.yaml", "{max: 3000, until: decided}", SEQUENTIAL_GATES);
    let out = tmp.path().join("decided");
    let o = run(&file, &out, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{}\n{}", stdout(&o), stderr(&o));
    let m = json(&out.join("manifest.json"));
    let stop = &m["stopping"];
    let n = stop["runs"].as_u64().unwrap();
    assert_eq!(stop["reason"], "decided");
    assert!(n.is_multiple_of(256) && (512..3000).contains(&n), "stopped at {n}");
    assert_eq!(m["runs"], n);
    assert_eq!(stop["looks"], n / 256);
    // every look again, from runs.parquet
    let runs = read_parquet(&out.join("runs.parquet"));
    let ctrl = texts(&runs, "controller");
    let aft = |m: &str| -> Vec<f64> {
        f64s(&runs, m)
            .into_iter()
            .zip(&ctrl)
            .filter(|(_, c)| *c == "aft")
            .map(|(v, _)| v.unwrap_or(f64::INFINITY))
            .collect()
    };
    let (peak, force) = (aft("q_e_steady_peak"), aft("force_peak_n"));
    assert_eq!(peak.len() as u64, n);
    let mut first_decided = [None, None];
    for look in 1..=n / 256 {
        let k = (look * 256) as usize;
        let median_hits = peak[..k].iter().filter(|v| **v <= 0.335).count() as u64;
        let force_hits = force[..k].iter().filter(|v| **v <= 2.0e4).count() as u64;
        let decided = [
            sequential_decided(k as u64, median_hits, 0.5, 0.05),
            force_hits == k as u64 && sequential_decided(k as u64, k as u64, 0.99, 0.05),
        ];
        for (f, d) in first_decided.iter_mut().zip(decided) {
            if d && f.is_none() {
                *f = Some(k as u64);
            }
        }
        assert_eq!(decided.iter().all(|d| *d), look == n / 256, "look {look}: {decided:?}");
    }
    assert_eq!(stop["gates_decided_at_runs"], serde_json::json!(first_decided));
    // the first n runs of the same keyed sequence
    let fixed = tmp.path().join("fixed");
    let plain = campaign_with(tmp.path(), "f.yaml", &n.to_string(), SEQUENTIAL_GATES);
    gated(&run(&plain, &fixed, &["--no-plots"]));
    assert!(
        std::fs::read(out.join("runs.parquet")).unwrap() == std::fs::read(fixed.join("runs.parquet")).unwrap(),
        "runs.parquet is not the fixed campaign's first {n} runs"
    );
    assert_eq!(read_parquet(&out.join("summary.parquet")), read_parquet(&fixed.join("summary.parquet")));
    // the flag
    let flagged = tmp.path().join("flag");
    let wide = campaign_with(tmp.path(), "g.yaml", "3000", SEQUENTIAL_GATES);
    let o = run(&wide, &flagged, &["--no-plots", "--until-decided"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json(&flagged.join("manifest.json"))["stopping"]["runs"], n);
    assert!(std::fs::read(flagged.join("runs.parquet")).unwrap() == std::fs::read(out.join("runs.parquet")).unwrap());
}

/// A gate at its boundary is never decided: the campaign flies to `max` and says so.
#[test]
fn an_undecidable_gate_flies_to_max_and_says_why() {
    let tmp = tempfile::tempdir().unwrap();
    let gates = "  - {controller: aft, metric: q_e_steady_peak, stat: p50, max: 0.3266, confidence: 0.95}\n";
    let file = campaign_with(tmp.path(), "c.yaml", "{max: 512, until: decided}", gates);
    let out = tmp.path().join("out");
    let o = run(&file, &out, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let stop = &json(&out.join("manifest.json"))["stopping"];
    assert_eq!(
        (stop["reason"].as_str(), stop["runs"].as_u64(), stop["undecided_gates"].as_u64()),
        (Some("max_runs"), Some(512), Some(1))
    );
    assert!(stdout(&o).contains("UNDECIDED"), "{}", stdout(&o));
}

/// Killed with SIGKILL part-way through an `until: decided` campaign and resumed, it stops
/// at the same run count with the same results as an uninterrupted one.
#[test]
fn until_decided_killed_and_resumed_stops_at_the_same_count() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign_with(tmp.path(), "c.yaml", "{max: 3000, until: decided}", SEQUENTIAL_GATES);
    let (killed, whole) = (tmp.path().join("killed"), tmp.path().join("whole"));
    let mut child = bin()
        .args(["run", file.to_str().unwrap(), "--out", killed.to_str().unwrap(), "--quiet", "--no-plots"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_part(&killed, 1, &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(json(&killed.join("manifest.json"))["state"], "in_progress");
    gated(&run(&file, &killed, &["--resume", "--no-plots"]));
    gated(&run(&file, &whole, &["--no-plots"]));
    let (a, b) = (json(&killed.join("manifest.json")), json(&whole.join("manifest.json")));
    assert_eq!(a["stopping"], b["stopping"]);
    assert!(a["resumed_runs"].as_u64().unwrap() >= 256, "{}", a["resumed_runs"]);
    assert_same_results(&killed, &whole);
}

/// Three shards fly every chunk of `max`; `merge` looks at the gates chunk by chunk and
/// keeps the runs up to the same stop as one machine.
#[test]
fn until_decided_over_merged_shards_equals_one_machine() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign_with(tmp.path(), "c.yaml", "{max: 2048, until: decided}", SEQUENTIAL_GATES);
    let whole = tmp.path().join("whole");
    gated(&run(&file, &whole, &["--no-plots"]));
    let mut dirs = Vec::new();
    for k in 0..3 {
        let d = tmp.path().join(format!("s{k}"));
        gated(&run(&file, &d, &["--no-plots", "--shard", &format!("{k}/3")]));
        dirs.push(d);
    }
    let merged = tmp.path().join("merged");
    let mut args: Vec<String> = vec!["merge".into()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend(["--out".into(), merged.display().to_string(), "--no-plots".into()]);
    let o = Command::new(env!("CARGO_BIN_EXE_prox-mc")).args(&args).output().unwrap();
    gated(&o);
    assert_eq!(json(&merged.join("manifest.json"))["stopping"], json(&whole.join("manifest.json"))["stopping"]);
    assert!(std::fs::read(merged.join("runs.parquet")).unwrap() == std::fs::read(whole.join("runs.parquet")).unwrap());
}
