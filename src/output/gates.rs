//! thresholds.json and junit.xml: the gate verdicts for scripts and CI servers.

use super::dir::{OutputDir, OutputError};
use crate::confidence::Decision;
use crate::gates::{Bound, Verdict, show};

/// The files [`write`] writes.
pub const GATE_FILES: [&str; 2] = ["thresholds.json", "junit.xml"];

/// Write thresholds.json and junit.xml of the campaign `info` names into `dir`.
pub fn write(dir: &OutputDir, info: &SuiteInfo<'_>, verdicts: &[Verdict]) -> Result<(), OutputError> {
    let json = serde_json::to_string_pretty(&to_json(verdicts)).expect("JSON values serialise");
    dir.write_text(GATE_FILES[0], &json)?;
    dir.write_text(GATE_FILES[1], &junit(info, verdicts))?;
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
            let value = v.value.map_or(serde_json::Value::Null, number);
            let mut gate = serde_json::json!({
                "controller": t.controller.name(),
                "metric": t.metric,
                "stat": t.stat,
                kind: limit,
                "value": value,
                "passed": v.passed,
                "note": v.note,
            });
            if let Some(c) = &v.confident {
                let decision = match c.decision {
                    Decision::Pass => "pass",
                    Decision::Fail => "fail",
                    Decision::Undecided => "undecided",
                };
                gate["verdict"] = serde_json::json!(decision.to_uppercase());
                gate["confidence"] = serde_json::json!({
                    "level": c.level,
                    "coverage": t.confidence.and_then(|g| g.coverage),
                    "method": c.method.name(),
                    "decision": decision,
                    "undecided_passes": t.confidence.is_some_and(|g| g.undecided_passes),
                    "runs": c.tally.n,
                    "hits": c.tally.hits,
                    "required_hit_probability": c.p0,
                    "bound": c.bound.map(number),
                    "bound_side": match t.bound { Bound::Max(_) => "upper", Bound::Min(_) => "lower" },
                    "runs_to_decide": c.runs_to_decide,
                    "fewest_runs_to_pass": c.fewest_runs_to_pass,
                });
            }
            gate
        })
        .collect();
    serde_json::json!({ "passed": verdicts.iter().all(|v| v.passed), "gates": gates })
}

/// A number as JSON: itself, or the string "inf", "-inf" or "nan".
fn number(x: f64) -> serde_json::Value {
    match x {
        x if x.is_finite() => serde_json::json!(x),
        x if x.is_nan() => serde_json::json!("nan"),
        x => serde_json::json!(if x > 0.0 { "inf" } else { "-inf" }),
    }
}

/// What junit.xml says of the campaign besides its gates.
#[derive(Debug, Clone, Copy)]
pub struct SuiteInfo<'a> {
    pub campaign: &'a str,
    /// [s] wall time from the command's start to the gates' verdicts
    pub time_s: f64,
    pub seed: u64,
    pub runs: u64,
}

/// `text` with the five XML special characters escaped, for an attribute or element text.
fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => out.push_str(&format!("&#x{:x};", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// junit.xml: one `<testsuite>` named after the campaign, one `<testcase>` per gate, in
/// the form of the common JUnit schema (Jenkins xunit's `junit-10.xsd`, shipped in
/// `tests/readers/` and checked in CI): the suite carries the campaign's wall time, seed
/// and runs; every case its measured value in `<system-out>` (`value = 0.922 (rule:
/// passed)`, the value in full precision as in thresholds.json), a failed one a
/// `<failure>` with the rule and the value. A gate is decided on finished statistics and costs no time
/// of its own (`time="0.000"`); the suite's `time` is the campaign's.
pub fn junit(info: &SuiteInfo<'_>, verdicts: &[Verdict]) -> String {
    let failures = verdicts.iter().filter(|v| !v.passed).count();
    let (n, time) = (verdicts.len(), format!("{:.3}", info.time_s.max(0.0)));
    let suite = xml_escape(&format!("prox-mc.{}", info.campaign));
    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    xml +=
        &format!("<testsuites name=\"prox-mc\" tests=\"{n}\" failures=\"{failures}\" errors=\"0\" time=\"{time}\">\n");
    xml += &format!(
        "    <testsuite name=\"{suite}\" tests=\"{n}\" failures=\"{failures}\" errors=\"0\" skipped=\"0\" time=\"{time}\">\n"
    );
    xml += "        <properties>\n";
    for (name, value) in [
        ("prox-mc", env!("CARGO_PKG_VERSION").to_string()),
        ("seed", info.seed.to_string()),
        ("runs", info.runs.to_string()),
    ] {
        xml += &format!("            <property name=\"{name}\" value=\"{}\"/>\n", xml_escape(&value));
    }
    xml += "        </properties>\n";
    for v in verdicts {
        let label = xml_escape(&v.threshold.label());
        let classname = xml_escape(&format!("{}.{}", info.campaign, v.threshold.controller.name()));
        let value = match v.value {
            Some(x) => format!("{x:?}"),
            None => "none".into(),
        };
        let verdict = match (v.undecided(), v.passed) {
            (true, true) => "UNDECIDED, passes",
            (true, false) => "UNDECIDED",
            (false, true) => "passed",
            (false, false) => "FAILED",
        };
        let note = v.note.as_ref().map(|n| format!("; {n}")).unwrap_or_default();
        let out = xml_escape(&format!("value = {value} ({}: {verdict}{note})", v.threshold.label()));
        let message = xml_escape(&format!("{} is {}", v.threshold.label(), show(v)));
        xml += &format!("        <testcase name=\"{label}\" classname=\"{classname}\" time=\"0.000\">\n");
        if !v.passed {
            let kind = if v.undecided() { "undecided" } else { "threshold" };
            xml += &format!("            <failure type=\"{kind}\" message=\"{message}\"/>\n");
        }
        xml += &format!("            <system-out>{out}</system-out>\n");
        xml += "        </testcase>\n";
    }
    xml += "    </testsuite>\n</testsuites>\n";
    xml
}
