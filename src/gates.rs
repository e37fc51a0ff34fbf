//! CI gates: thresholds on summary statistics and their verdicts. (thresholds.json and
//! junit.xml are written by `output::gates`, the printed table by `report`.)

use crate::control::ControllerKind;
use crate::summary::{OVER_EXISTING_VALUES, SummaryTable};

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
