//! CI gates: thresholds on summary statistics and their verdicts. (thresholds.json and
//! junit.xml are written by `output::gates`, the printed table by `report`.)

use crate::confidence::{BinomialGate, Decision, Method};
use crate::control::ControllerKind;
use crate::sim::{METRIC_NAMES, N_METRICS};
use crate::summary::{OVER_EXISTING_VALUES, Side, SummaryTable};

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
    /// `confidence:` (and `coverage:`, `undecided:`); `None`: the point estimate is gated
    pub confidence: Option<GateConfidence>,
}

/// A gate's confidence level and what it does when undecided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateConfidence {
    /// in (0, 1), e.g. 0.95
    pub level: f64,
    /// for `max` and `min`: the fraction of runs the limit must cover (default: `level`,
    /// the 95/95 of Wilks' rule)
    pub coverage: Option<f64>,
    /// an undecided gate passes (`undecided: pass`); by default it fails
    pub undecided_passes: bool,
}

/// The statistics a confidence gate may take, with what it does for the others.
pub const CONFIDENCE_STATS: [&str; 9] =
    ["p05", "p50", "p90", "p95", "p99", "settled_fraction", "clear_fraction", "max", "min"];

/// Why `confidence` does not apply to statistic `stat` gated by `bound`; `None` when it
/// does.
pub fn confidence_rule(stat: &str, bound: Bound) -> Option<String> {
    match (stat, bound) {
        ("mean" | "std", _) => Some(
            "a confidence bound on a mean or a standard deviation needs a known bound on the metric: from a finite \
             sample no distribution-free one exists (Bahadur and Savage 1956), and an unsettled or diverged run \
             has no value at all; gate a quantile (p50, p95, ...) with confidence instead"
                .into(),
        ),
        ("max", Bound::Min(_)) | ("min", Bound::Max(_)) => Some(format!(
            "{stat} with confidence is a tolerance bound: give {}, the side Wilks' rule bounds",
            if stat == "max" { "max" } else { "min" }
        )),
        (s, _) if CONFIDENCE_STATS.contains(&s) => None,
        _ => Some(format!(
            "confidence applies to {}; the interval ends and counts are not estimates to bound again",
            CONFIDENCE_STATS.join(", ")
        )),
    }
}

/// How a confidence gate counts a run as a hit (see [`BinomialForm`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Hit {
    /// the value (a missing one as +inf) is at most this
    AtMost(f64),
    /// the value (a missing one as +inf) is at least this
    AtLeast(f64),
    /// the run completed with a value at least this (`min`)
    OkAtLeast(f64),
    /// the error settled (the value exists)
    Settled(bool),
    /// no violation (the value is 0)
    Clear(bool),
}

/// A confidence gate as a binomial requirement: every run is a hit or not, and the hit
/// probability must be at least `p0` (see `confidence::BinomialGate`).
/// - a quantile `p` with `max: x`: hit = value <= x, `p0 = p` (the p quantile is at most
///   x exactly when P(value <= x) >= p);
/// - a quantile with `min: x`: hit = value >= x, `p0 = 1 - p`;
/// - `settled_fraction` / `clear_fraction` with `min: m`: hit = settled / clear, `p0 = m`;
///   with `max: m`: hit = not settled / not clear, `p0 = 1 - m`;
/// - `max` with `max: x`: hit = value <= x, `p0 = coverage`; `min` with `min: x`: hit =
///   completed with value >= x. These are tolerance bounds: a single miss is a sample
///   maximum above the limit and fails the gate outright; without one, the gate passes
///   once the runs are enough for the confidence (Wilks' rule, success-run testing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinomialForm {
    hit: Hit,
    pub gate: BinomialGate,
    /// a `max` or `min`: any miss fails
    pub extreme: bool,
    /// the quantile's probability, for the bound's rank
    quantile: Option<f64>,
    /// the column of (controller, metric)
    metric: usize,
}

impl BinomialForm {
    /// The form of `t` (which must carry a confidence) when looked at by `method`.
    pub fn of(t: &Threshold, method: Method) -> Option<Self> {
        let c = t.confidence?;
        let alpha = 1.0 - c.level;
        let metric = METRIC_NAMES.iter().position(|m| *m == t.metric)?;
        let quantile = t.stat.strip_prefix('p').and_then(|p| p.parse::<f64>().ok()).map(|p| p / 100.0);
        let coverage = c.coverage.unwrap_or(c.level);
        let (hit, p0, extreme) = match (t.stat.as_str(), t.bound) {
            (_, Bound::Max(x)) if quantile.is_some() => (Hit::AtMost(x), quantile?, false),
            (_, Bound::Min(x)) if quantile.is_some() => (Hit::AtLeast(x), 1.0 - quantile?, false),
            ("settled_fraction", Bound::Min(m)) => (Hit::Settled(true), m, false),
            ("settled_fraction", Bound::Max(m)) => (Hit::Settled(false), 1.0 - m, false),
            ("clear_fraction", Bound::Min(m)) => (Hit::Clear(true), m, false),
            ("clear_fraction", Bound::Max(m)) => (Hit::Clear(false), 1.0 - m, false),
            ("max", Bound::Max(x)) => (Hit::AtMost(x), coverage, true),
            ("min", Bound::Min(x)) => (Hit::OkAtLeast(x), coverage, true),
            _ => return None,
        };
        Some(Self { hit, gate: BinomialGate { p0, alpha, method }, extreme, quantile, metric })
    }

    /// Whether the run's side is a hit.
    pub fn hit(&self, side: &Side) -> bool {
        let v = side.values[self.metric];
        match self.hit {
            Hit::AtMost(x) => v.unwrap_or(f64::INFINITY) <= x,
            Hit::AtLeast(x) => v.unwrap_or(f64::INFINITY) >= x,
            Hit::OkAtLeast(x) => side.ok && v.is_some_and(|v| v >= x),
            Hit::Settled(want) => v.is_some() == want,
            Hit::Clear(want) => (v == Some(0.0)) == want,
        }
    }

    /// The verdict on `tally`.
    pub fn decide(&self, tally: Tally) -> Decision {
        if self.extreme && tally.hits < tally.n { Decision::Fail } else { self.gate.decide(tally.n, tally.hits) }
    }

    /// For a quantile: the 0-based rank, among the `n` values in ascending order (a
    /// missing value as +inf), of the order statistic that is the quantile's one-sided
    /// bound on the gate's side (upper for `max`, lower for `min`) at the gate's method;
    /// `None` when the bound is infinite or the statistic is not a quantile. The gate
    /// passes exactly when this value is within the limit.
    pub fn bound_rank(&self, n: u64) -> Option<u64> {
        self.quantile?;
        // the fewest hits that pass
        let k = crate::confidence::first_true(n, |k| self.gate.decide(n, k) == Decision::Pass)?;
        if k == 0 {
            return None;
        }
        Some(match self.hit {
            Hit::AtMost(_) => k - 1,
            _ => n - k,
        })
    }

    /// For a fraction: its one-sided bound on the gate's side (lower for `min`, upper for
    /// `max`): the `p0` at which the hits of `tally` would just pass, found by bisection.
    pub fn fraction_bound(&self, tally: Tally) -> Option<f64> {
        if !matches!(self.hit, Hit::Settled(_) | Hit::Clear(_)) || tally.n == 0 {
            return None;
        }
        let passes = |p0: f64| BinomialGate { p0, ..self.gate }.decide(tally.n, tally.hits) == Decision::Pass;
        // passes(p0) is true below the bound and false above it
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if passes(mid) { lo = mid } else { hi = mid }
        }
        let b = lo;
        Some(match self.hit {
            Hit::Settled(true) | Hit::Clear(true) => b,
            _ => 1.0 - b,
        })
    }

    /// The (controller, metric) column of `controllers` the gate reads.
    pub fn column(&self, t: &Threshold, controllers: &[&str]) -> Option<usize> {
        controllers.iter().position(|c| *c == t.controller.name()).map(|c| c * N_METRICS + self.metric)
    }
}

/// Runs seen and hits among them, for one confidence gate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    pub n: u64,
    pub hits: u64,
}

/// The running tallies of every confidence gate of a campaign, updated run by run.
#[derive(Debug, Clone)]
pub struct Tallies {
    /// per threshold: its form and the index of its controller in the run's sides
    forms: Vec<Option<(BinomialForm, usize)>>,
    pub tallies: Vec<Tally>,
}

impl Tallies {
    pub fn new(thresholds: &[Threshold], controllers: &[&str], method: Method) -> Self {
        let forms: Vec<_> = thresholds
            .iter()
            .map(|t| {
                let c = controllers.iter().position(|c| *c == t.controller.name())?;
                Some((BinomialForm::of(t, method)?, c))
            })
            .collect();
        Self { tallies: vec![Tally::default(); forms.len()], forms }
    }

    /// Count one run (its sides in controller order).
    pub fn add(&mut self, sides: &[Side]) {
        for (t, f) in self.tallies.iter_mut().zip(&self.forms) {
            if let Some((form, c)) = f {
                t.n += 1;
                t.hits += u64::from(form.hit(&sides[*c]));
            }
        }
    }

    /// Whether every gate carries a confidence and is decided.
    pub fn all_decided(&self) -> bool {
        self.forms
            .iter()
            .zip(&self.tallies)
            .all(|(f, t)| f.is_some_and(|(form, _)| form.decide(*t) != Decision::Undecided))
    }

    /// Per gate: whether it carries a confidence and is decided.
    pub fn decided(&self) -> Vec<bool> {
        self.forms
            .iter()
            .zip(&self.tallies)
            .map(|(f, t)| f.is_some_and(|(form, _)| form.decide(*t) != Decision::Undecided))
            .collect()
    }

    /// How many gates are still undecided.
    pub fn undecided(&self) -> usize {
        self.forms
            .iter()
            .zip(&self.tallies)
            .filter(|(f, t)| f.is_none_or(|(form, _)| form.decide(**t) == Decision::Undecided))
            .count()
    }
}

/// What a confidence gate concluded, beside the point estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Confident {
    pub level: f64,
    pub method: Method,
    pub decision: Decision,
    /// runs and hits
    pub tally: Tally,
    /// the hit probability required
    pub p0: f64,
    /// the statistic's one-sided bound on the gate's side (a quantile's order statistic,
    /// a fraction's bound); `None` for `max`/`min`, whose evidence is the runs without a
    /// miss
    pub bound: Option<f64>,
    /// an undecided gate: the runs that would decide it if the observed rate held
    /// (`None`: none up to the run limit, e.g. a rate at the boundary)
    pub runs_to_decide: Option<u64>,
    /// the fewest runs with which the gate can pass at all
    pub fewest_runs_to_pass: Option<u64>,
}

impl Threshold {
    /// e.g. `aft q_e_settle_s p95 <= 15`
    pub fn label(&self) -> String {
        let (op, v) = match self.bound {
            Bound::Max(v) => ("<=", v),
            Bound::Min(v) => (">=", v),
        };
        let at = match self.confidence {
            Some(c) => match c.coverage {
                Some(cov) => format!(" at {}% (coverage {cov})", c.level * 100.0),
                None => format!(" at {}%", c.level * 100.0),
            },
            None => String::new(),
        };
        format!("{} {} {} {op} {v}{at}", self.controller.name(), self.metric, self.stat)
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
    /// a gate with `confidence`: its verdict with the bound
    pub confident: Option<Confident>,
}

impl Verdict {
    /// PASS, FAIL or UNDECIDED (an undecided gate may still count as passed).
    pub fn mark(&self) -> &'static str {
        match &self.confident {
            Some(c) if c.decision == Decision::Undecided => "UNDECIDED",
            _ if self.passed => "PASS",
            _ => "FAIL",
        }
    }

    pub fn undecided(&self) -> bool {
        self.confident.as_ref().is_some_and(|c| c.decision == Decision::Undecided)
    }
}

/// The line under a gate table: all passed, or how many failed (and how many of the
/// gates were undecided).
pub fn tally_line(verdicts: &[Verdict]) -> String {
    let failed = verdicts.iter().filter(|v| !v.passed).count();
    let undecided = verdicts.iter().filter(|v| v.undecided()).count();
    let n = verdicts.len();
    let mut line = if failed == 0 { format!("all {n} gates passed") } else { format!("{failed} of {n} gates FAILED") };
    if undecided > 0 {
        line += &format!(" ({undecided} UNDECIDED)");
    }
    line
}

/// Evaluate every gate: the point estimates of `summary`, and for a gate with a
/// confidence its tally (`tallies`, from [`Tallies`] over the same runs) and, for a
/// quantile, its bound's order statistic (`bounds`, by threshold: the value at
/// [`BinomialForm::bound_rank`]). A missing or NaN statistic fails; `+inf` (a quantile beyond the
/// completed or settled fraction) fails any `max`. A gate on `mean`, `std` or `min`, which
/// are computed over the completed runs only, fails whenever a run did not complete, so
/// no gate passes by ignoring failures.
pub fn evaluate(
    thresholds: &[Threshold],
    summary: &SummaryTable,
    tallies: Option<&Tallies>,
    bounds: &[Option<f64>],
    method: Method,
) -> Vec<Verdict> {
    thresholds
        .iter()
        .enumerate()
        .map(|(i, t)| {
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
            let confident = match (BinomialForm::of(t, method), tallies) {
                (Some(form), Some(tallies)) => {
                    let tally = tallies.tallies[i];
                    let decision = form.decide(tally);
                    let limit = crate::confidence::MAX_RUNS;
                    let fewest = form.gate.fewest_runs_to_pass(limit);
                    let bound = if form.quantile.is_some() {
                        Some(bounds.get(i).copied().flatten().unwrap_or(match t.bound {
                            Bound::Max(_) => f64::INFINITY,
                            Bound::Min(_) => f64::NEG_INFINITY,
                        }))
                    } else {
                        form.fraction_bound(tally)
                    };
                    let runs_to_decide = match decision {
                        Decision::Undecided if form.extreme => fewest,
                        Decision::Undecided => form.gate.runs_to_decide(tally.n, tally.hits, limit),
                        _ => None,
                    };
                    passed = match decision {
                        Decision::Pass => true,
                        Decision::Fail => false,
                        Decision::Undecided => t.confidence.is_some_and(|c| c.undecided_passes),
                    };
                    Some(Confident {
                        level: 1.0 - form.gate.alpha,
                        method,
                        decision,
                        tally,
                        p0: form.gate.p0,
                        bound,
                        runs_to_decide,
                        fewest_runs_to_pass: fewest,
                    })
                }
                _ => None,
            };
            Verdict { threshold: t.clone(), value, passed, note, confident }
        })
        .collect()
}

/// A verdict's value as printed, with its note and, for a gate with a confidence, its
/// bound and what would decide it.
pub fn show(v: &Verdict) -> String {
    let num =
        |x: f64| if x.is_infinite() { format!("{}inf", if x < 0.0 { "-" } else { "" }) } else { format!("{x:.6}") };
    let mut out = match v.value {
        Some(x) if x.is_infinite() => "inf (not reached)".into(),
        Some(x) => num(x),
        None => "none (no value to summarise)".into(),
    };
    if let Some(c) = &v.confident {
        let level = format!("{}%", c.level * 100.0);
        let side = match v.threshold.bound {
            Bound::Max(_) => "upper",
            Bound::Min(_) => "lower",
        };
        out += &match c.bound {
            Some(b) => format!("; one-sided {level} {side} bound {}", num(b)),
            None => format!(
                "; {} of {} runs within the limit, {} without a miss show {} of runs within it at {level}",
                c.tally.hits,
                c.tally.n,
                c.fewest_runs_to_pass.map_or("more than 1e9".to_string(), |n| n.to_string()),
                c.p0
            ),
        };
        if c.decision == Decision::Undecided {
            out += &match c.runs_to_decide {
                Some(n) => format!("; UNDECIDED: about {n} runs would decide it at the observed rate"),
                None => "; UNDECIDED: no number of runs decides it at the observed rate".into(),
            };
            if v.passed {
                out += " (passes: undecided: pass)";
            }
        }
    }
    match &v.note {
        Some(note) => format!("{out}; {note}"),
        None => out,
    }
}
