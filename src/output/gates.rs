//! thresholds.json and junit.xml: the gate verdicts for scripts and CI servers.

use super::dir::{OutputDir, OutputError};
use crate::gates::{Bound, Verdict, show};
use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};

/// The files [`write`] writes.
pub const GATE_FILES: [&str; 2] = ["thresholds.json", "junit.xml"];

/// Write thresholds.json and junit.xml of campaign `campaign` into `dir`.
pub fn write(dir: &OutputDir, campaign: &str, verdicts: &[Verdict]) -> Result<(), OutputError> {
    let json = serde_json::to_string_pretty(&to_json(verdicts)).expect("JSON values serialise");
    dir.write_text(GATE_FILES[0], &json)?;
    let xml = junit(campaign, verdicts)
        .map_err(|e| OutputError::Encode { path: dir.path().join(GATE_FILES[1]), message: e.to_string() })?;
    dir.write_text(GATE_FILES[1], &xml)?;
    Ok(())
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
