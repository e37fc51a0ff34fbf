//! CI gates: thresholds on summary statistics, their verdicts, thresholds.json and a JUnit
//! XML report (quick-junit) in which every gate is one test case.

use crate::control::ControllerKind;
use crate::summary::SummaryTable;
use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
use std::fmt::Write as _;

/// The statistics a gate can name: the summary.parquet columns.
pub const STAT_NAMES: [&str; 14] = [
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
];

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// the statistic must be at most this
    Max(f64),
    /// the statistic must be at least this
    Min(f64),
}

/// One validated gate.
#[derive(Debug, Clone, PartialEq)]
pub struct Threshold {
    pub controller: ControllerKind,
    pub metric: String,
    pub stat: String,
    pub bound: Bound,
}

impl Threshold {
    /// e.g. `aft q_e_settle_s p95 <= 15`
    pub fn label(&self) -> String {
        let (op, v) = match self.bound {
            Bound::Max(v) => ("<=", v),
            Bound::Min(v) => (">=", v),
        };
        format!("{} {} {} {op} {v}", self.controller.name(), self.metric, self.stat)
    }
}

/// Statistics computed over the existing values only, which a failed run does not reach.
pub const OVER_EXISTING_VALUES: [&str; 3] = ["mean", "std", "min"];

/// A gate and what the campaign made of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub threshold: Threshold,
    /// the statistic; `None` when there is none (no value to summarise)
    pub value: Option<f64>,
    pub passed: bool,
    /// why a gate failed other than by its value
    pub note: Option<String>,
}

/// Evaluate every gate. A missing or NaN statistic fails; `+inf` (a quantile beyond the
/// completed or settled fraction) fails any `max`. A gate on `mean`, `std` or `min`, which
/// are computed over the completed runs only, fails whenever a run did not complete, so
/// no gate passes by ignoring failures.
pub fn evaluate(thresholds: &[Threshold], summary: &SummaryTable) -> Vec<Verdict> {
    thresholds
        .iter()
        .map(|t| {
            let c = t.controller.name();
            let value = summary.get(c, &t.metric, &t.stat);
            let mut passed = match (value, t.bound) {
                (Some(v), Bound::Max(max)) => v <= max,
                (Some(v), Bound::Min(min)) => v >= min,
                (None, _) => false,
            };
            let mut note = None;
            let (count, ok) = (summary.get(c, &t.metric, "count"), summary.get(c, &t.metric, "ok_count"));
            if OVER_EXISTING_VALUES.contains(&t.stat.as_str())
                && let (Some(count), Some(ok)) = (count, ok)
                && ok < count
            {
                passed = false;
                note = Some(format!("{} of {count} runs did not complete", count - ok));
            }
            Verdict { threshold: t.clone(), value, passed, note }
        })
        .collect()
}

/// A verdict's value as printed, with its note.
pub fn show(v: &Verdict) -> String {
    let value = match v.value {
        Some(x) if x.is_infinite() => "inf (not reached)".into(),
        Some(x) => format!("{x:.6}"),
        None => "none (no value to summarise)".into(),
    };
    match &v.note {
        Some(note) => format!("{value}; {note}"),
        None => value,
    }
}

/// The printed pass/fail table.
pub fn table(verdicts: &[Verdict]) -> String {
    let mut out = String::new();
    let width = verdicts.iter().map(|v| v.threshold.label().len()).max().unwrap_or(4).max(4);
    let _ = writeln!(out, "{:<6} {:<width$} value", "gate", "rule");
    for v in verdicts {
        let mark = if v.passed { "PASS" } else { "FAIL" };
        let _ = writeln!(out, "{mark:<6} {:<width$} {}", v.threshold.label(), show(v));
    }
    out
}

/// thresholds.json: every gate with its value, verdict and note. `value` is a number, the
/// string "inf", "-inf" or "nan" (which JSON numbers cannot hold), or null when there is
/// no value.
pub fn to_json(verdicts: &[Verdict]) -> serde_json::Value {
    let gates: Vec<serde_json::Value> = verdicts
        .iter()
        .map(|v| {
            let t = &v.threshold;
            let (kind, limit) = match t.bound {
                Bound::Max(x) => ("max", x),
                Bound::Min(x) => ("min", x),
            };
            let value = match v.value {
                Some(x) if x.is_finite() => serde_json::json!(x),
                Some(x) if x.is_nan() => serde_json::json!("nan"),
                Some(x) => serde_json::json!(if x > 0.0 { "inf" } else { "-inf" }),
                None => serde_json::Value::Null,
            };
            serde_json::json!({
                "controller": t.controller.name(),
                "metric": t.metric,
                "stat": t.stat,
                kind: limit,
                "value": value,
                "passed": v.passed,
                "note": v.note,
            })
        })
        .collect();
    serde_json::json!({ "passed": verdicts.iter().all(|v| v.passed), "gates": gates })
}

/// junit.xml: one test suite named after the campaign, one test case per gate.
pub fn junit(campaign: &str, verdicts: &[Verdict]) -> Result<String, quick_junit::SerializeError> {
    let mut suite = TestSuite::new(format!("prox-mc.{campaign}"));
    for v in verdicts {
        let status = if v.passed {
            TestCaseStatus::success()
        } else {
            let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
            s.set_message(format!("{} is {}", v.threshold.label(), show(v)));
            s.set_type("threshold");
            s
        };
        let mut case = TestCase::new(v.threshold.label(), status);
        case.set_classname(format!("{campaign}.{}", v.threshold.controller.name()));
        suite.add_test_case(case);
    }
    let mut report = Report::new("prox-mc");
    report.add_test_suite(suite);
    report.to_string()
}
