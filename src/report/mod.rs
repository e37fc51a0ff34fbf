//! Human-readable results: the Table 2/3-shaped comparison printed by `prox-mc sim`, the
//! printed campaign and tune tables, and (`html`, `pages`) each result directory's
//! report.html.

pub mod html;
pub mod pages;

use crate::campaign::{Campaign, RunOutcome};
use crate::control::ControllerKind;
use crate::dynamics::DisturbanceModel;
use crate::gates::Verdict;
use crate::metrics::{ErrorObserver, SafetySummary};
use crate::safety::Safety;
use crate::scenario::Scenario;
use crate::sim::{ERROR_NAMES, ERROR_UNITS, RunRecord, RunStatus, TraceRow};
use crate::tune::{Candidate, Entry, TuneOutcome, TuneSpec};
use std::fmt::Write as _;
use std::path::Path;

/// One published entry: convergence time [s] and precision, in the error's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    pub time_s: f64,
    pub precision: f64,
}

/// The paper's Table 2 (Case 1, state-dependent) or Table 3 (Case 2, bounded) for one
/// controller, in the order of [`ERROR_NAMES`].
pub fn published(model: DisturbanceModel, kind: ControllerKind) -> [Published; 4] {
    let p = |time_s, precision| Published { time_s, precision };
    match (model, kind) {
        (DisturbanceModel::StateDependent, ControllerKind::Aft) => {
            [p(11.0, 5e-3), p(16.0, 2e-3), p(12.0, 0.09), p(13.0, 0.05)]
        }
        (DisturbanceModel::StateDependent, ControllerKind::PdHinf) => {
            [p(23.0, 9e-3), p(18.0, 5e-3), p(15.0, 0.30), p(14.0, 0.20)]
        }
        (DisturbanceModel::Bounded, ControllerKind::Aft) => {
            [p(12.0, 5e-3), p(16.0, 2e-3), p(11.0, 0.09), p(13.0, 0.05)]
        }
        (DisturbanceModel::Bounded, ControllerKind::PdHinf) => {
            [p(22.0, 0.01), p(18.0, 9e-3), p(12.0, 0.30), p(18.0, 0.12)]
        }
    }
}

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (1e-2..1e3).contains(&x.abs()) {
        format!("{x:.3}")
    } else {
        format!("{x:.2e}")
    }
}

/// [s] When error `i` of `kind` last entered `max_i |e_i| < band`, read from the trace
/// (so resolved to the trace spacing); `None` if it is not below the band at the end.
pub fn time_to_band(trace: &[TraceRow], kind: ControllerKind, i: usize, band: f64) -> Option<f64> {
    let mut obs = ErrorObserver::new(band, f64::INFINITY);
    let mut seen = false;
    for r in trace.iter().filter(|r| r.controller == kind) {
        let e = [r.q_e, r.w_e, r.r_e, r.v_e][i];
        obs.sample(r.t_s, &e.into());
        seen = true;
    }
    if seen { obs.finish().settle_s } else { None }
}

/// Widest line `prox-mc sim` prints, in characters (a terminal or a README code column).
pub const SIM_TABLE_WIDTH: usize = 100;

/// `text` broken into lines of at most [`SIM_TABLE_WIDTH`] characters, each continuation
/// indented by two spaces. Breaks fall after a ", " or "; " (so that a value keeps its
/// unit), and inside a clause at a space only when the clause alone is too wide.
fn wrap(text: &str) -> String {
    let mut clauses: Vec<String> = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find(", ").into_iter().chain(rest.find("; ")).min() {
        clauses.push(rest[..at + 2].to_string());
        rest = &rest[at + 2..];
    }
    clauses.push(rest.to_string());
    let mut lines: Vec<String> = vec![String::new()];
    for clause in clauses {
        for word in split_to_fit(&clause) {
            let line = lines.last_mut().expect("one line at least");
            if !line.trim().is_empty()
                && line.trim_end().chars().count() + 1 + word.trim_end().chars().count() > SIM_TABLE_WIDTH
            {
                lines.push(format!("  {}", word.trim_start()));
            } else {
                *line += &word;
            }
        }
    }
    lines.iter().map(|l| l.trim_end().to_string() + "\n").collect()
}

/// A clause as one piece, or at its spaces when it is wider than a line.
fn split_to_fit(clause: &str) -> Vec<String> {
    if clause.trim_end().chars().count() + 2 <= SIM_TABLE_WIDTH {
        return vec![clause.to_string()];
    }
    clause.split_inclusive(' ').map(str::to_string).collect()
}

/// The sim table: one row per error and controller, with the band, the settling time
/// against it, the steady-state peak over the final window, the time to reach the paper's
/// stated precision for that controller (from the trace), and the paper's published time
/// and precision; then the effort, the approach and the AFT estimates. Markdown, so that
/// the README can carry it verbatim, and no line wider than [`SIM_TABLE_WIDTH`].
pub fn sim_table(campaign: &Campaign, scenario: &Scenario, records: &[RunRecord], trace: &[TraceRow]) -> String {
    let model = scenario.disturbance.model;
    let table_no = match model {
        DisturbanceModel::StateDependent => "Table 2, Case 1",
        DisturbanceModel::Bounded => "Table 3, Case 2",
    };
    let b = &campaign.sim.bands;
    let bands = [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s];
    let mut out = String::from(
        "| error | controller | band | settle [s] | steady peak | to paper prec. [s] | paper [s, prec.] |\n\
         |---|---|---:|---:|---:|---:|---:|\n",
    );
    let fmt_settle = |s: Option<f64>| s.map_or("never".to_string(), |s| format!("{s:.2}"));
    for (i, name) in ERROR_NAMES.iter().enumerate() {
        for r in records {
            let p = published(model, r.controller)[i];
            let (settle, peak, to_paper) = match &r.metrics {
                Some(m) => (
                    fmt_settle(m.errors[i].settle_s),
                    sci(m.errors[i].steady_peak),
                    fmt_settle(time_to_band(trace, r.controller, i, p.precision)),
                ),
                None => ("diverged".to_string(), "-".to_string(), "-".to_string()),
            };
            out += &format!(
                "| {name} [{}] | {} | {} | {settle} | {peak} | {to_paper} | {}, {} |\n",
                ERROR_UNITS[i],
                r.controller.label(),
                sci(bands[i]),
                p.time_s,
                sci(p.precision)
            );
        }
    }
    out += "\n";
    out += &wrap(&format!(
        "settle: last entry into max_i |e_i| < band, to the end of the {} s horizon; steady peak: max_i |e_i| over the final {} s; to paper prec.: the same with the paper's precision for that controller as the band, read from the trace ({} s spacing). Paper columns: {table_no}.",
        campaign.sim.horizon_s, campaign.sim.final_window_s, campaign.trace_step_s
    ));
    for r in records {
        match (&r.status, &r.metrics) {
            (RunStatus::Diverged { at_s, reason }, _) => {
                out += &format!("{}: diverged at {at_s:.3} s: {reason}\n", r.controller.label());
            }
            (RunStatus::SampleFailed { reason }, _) => {
                out += &format!("{}: scenario could not be drawn: {reason}\n", r.controller.label());
            }
            (RunStatus::Panicked { reason }, _) => {
                out += &format!("{}: the run panicked: {reason}\n", r.controller.label());
            }
            (RunStatus::Ok, Some(m)) => {
                let e = &m.effort;
                out += &wrap(&format!(
                    "{}: force impulse {} N s, torque impulse {} N m s, peak |f| {} N, peak |tau| {} N m, delta-v {} m/s",
                    r.controller.label(),
                    sci(e.force_impulse_ns),
                    sci(e.torque_impulse_nms),
                    sci(e.force_peak_n),
                    sci(e.torque_peak_nm),
                    sci(e.delta_v_m_s)
                ));
                out += &wrap(approach_line(r.controller.label(), &m.safety, &scenario.safety).trim_end());
            }
            (RunStatus::Ok, None) => {}
        }
    }
    if let Some(line) = estimates_line(scenario, trace) {
        out += &line;
    }
    out
}

/// [largest eigenvalue] The spectral norm of a symmetric positive-definite matrix.
fn spectral(m: &nalgebra::Matrix3<f64>) -> f64 {
    m.symmetric_eigenvalues().max()
}

/// How far the AFT estimates got: the largest magnitude of each over the trace, beside the
/// constant it bounds (spectral norms): `theta` [kg m^2] the chaser inertia entries, `m`
/// [kg] the mass, `vartheta` [kg m^2] `|J| |J_t^-1| |J_t|`, and `eta` [kg] `m cond(J_t)`.
/// Under the corrected eq. (22) (NOTES.md, typo 3) the coupling `eta` bounds is
/// `m N p_t^x J_t^-1 w_t^x J_t w_t`, whose norm is at most
/// `m |J_t^-1| |J_t| |p_t| |w_t|^2`, so `m cond(J_t)` is the constant beside `|p_t| |w_t|^2`
/// (the printed paper's `m |J_t|` drops the `J_t^-1`). `c1` and `c2` are bounds with no
/// single true value.
fn estimates_line(sc: &Scenario, trace: &[TraceRow]) -> Option<String> {
    let rows: Vec<&[f64; crate::control::N_ESTIMATES]> =
        trace.iter().filter(|r| r.controller == ControllerKind::Aft).filter_map(|r| r.estimates.as_ref()).collect();
    if rows.is_empty() {
        return None;
    }
    let peak = |range: std::ops::Range<usize>| {
        rows.iter().flat_map(|e| e[range.clone()].iter()).fold(0.0f64, |a, x| a.max(x.abs()))
    };
    let (j, jt) = (sc.chaser.inertia.matrix(), sc.target.inertia.matrix());
    let theta_true = sc.chaser.inertia.theta().amax();
    let vartheta_true = spectral(j) * spectral(sc.target.inertia.inverse()) * spectral(jt);
    let eta_true = sc.chaser.mass_kg * spectral(jt) * spectral(sc.target.inertia.inverse());
    Some(wrap(&format!(
        "AFT estimates (largest |value| over the run; in brackets the constant each bounds): theta_hat {} kg m^2 ({}), m_hat {} kg ({}), vartheta_hat {} kg m^2 ({}), eta_hat {} kg (m cond(J_t) = {}), c1_hat {} N m, c2_hat {} N",
        sci(peak(0..6)),
        sci(theta_true),
        sci(peak(6..7)),
        sci(sc.chaser.mass_kg),
        sci(peak(7..8)),
        sci(vartheta_true),
        sci(peak(8..9)),
        sci(eta_true),
        sci(peak(9..10)),
        sci(peak(10..11)),
    )))
}

/// The printed result of `prox-mc run`: per controller and error, the settled fraction
/// with its Wilson interval and the settling-time and steady-peak quantiles, each with its
/// exact 95% order-statistic interval; the effort;
/// the run statuses.
pub fn run_table(campaign: &Campaign, summary: &crate::summary::SummaryTable) -> String {
    let mut out = String::from(
        "| controller | error | band | settled [95% CI] | settle p50 [95% CI] [s] | settle p95 [95% CI] [s] | settle max [s] | steady peak p50 [95% CI] | steady peak p95 [95% CI] |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let b = &campaign.sim.bands;
    let bands = [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s];
    let time = |v: Option<f64>| match v {
        Some(v) if v.is_infinite() => "never".to_string(),
        Some(v) => format!("{v:.2}"),
        None => "-".to_string(),
    };
    let val = |v: Option<f64>| match v {
        Some(v) if v.is_infinite() => if v > 0.0 { "inf" } else { "-inf" }.to_string(),
        Some(v) => sci(v),
        None => "-".into(),
    };
    // a quantile with its exact 95% order-statistic interval (summary.parquet's
    // `<stat>_lo95`, `<stat>_hi95`), each number written by `form`
    let ci = |c: &str, m: &str, stat: &str, form: &dyn Fn(Option<f64>) -> String| -> String {
        let g = |s: &str| summary.get(c, m, s);
        match g(stat) {
            None => "-".into(),
            v => format!("{} [{}, {}]", form(v), form(g(&format!("{stat}_lo95"))), form(g(&format!("{stat}_hi95")))),
        }
    };
    for spec in &campaign.controllers {
        let c = spec.kind().name();
        for (i, e) in crate::sim::ERROR_NAMES.iter().enumerate() {
            let settle = format!("{e}_settle_s");
            let peak = format!("{e}_steady_peak");
            let g = |m: &str, s: &str| summary.get(c, m, s);
            out += &format!(
                "| {} | {e} | {} | {:.1}% [{:.1}, {:.1}] | {} | {} | {} | {} | {} |\n",
                spec.kind().label(),
                sci(bands[i]),
                100.0 * g(&settle, "settled_fraction").unwrap_or(0.0),
                100.0 * g(&settle, "settled_lo95").unwrap_or(0.0),
                100.0 * g(&settle, "settled_hi95").unwrap_or(0.0),
                ci(c, &settle, "p50", &time),
                ci(c, &settle, "p95", &time),
                time(g(&settle, "max")),
                ci(c, &peak, "p50", &val),
                ci(c, &peak, "p95", &val),
            );
        }
    }
    for spec in &campaign.controllers {
        let c = spec.kind().name();
        let g = |m: &str, s: &str| ci(c, m, s, &val);
        let ok = summary.get(c, "force_peak_n", "ok_count").unwrap_or(0.0);
        let n = summary.get(c, "force_peak_n", "count").unwrap_or(0.0);
        out += &format!(
            "\n{}: {ok} of {n} runs completed; force impulse p50 {} N s, peak |f| p95 {} N, torque impulse p50 {} N m s, peak |tau| p95 {} N m, delta-v p50 {} m/s",
            spec.kind().label(),
            g("force_impulse_ns", "p50"),
            g("force_peak_n", "p95"),
            g("torque_impulse_nms", "p50"),
            g("torque_peak_nm", "p95"),
            g("delta_v_m_s", "p50"),
        );
        let pct = |m: &str| -> String {
            let f = |s: &str| summary.get(c, m, s).map_or(f64::NAN, |v| 100.0 * v);
            format!("{:.1}% [{:.1}, {:.1}]", f("clear_fraction"), f("clear_lo95"), f("clear_hi95"))
        };
        let metres = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
        out += &format!(
            "\n{} approach: never inside the keep-out sphere in {} of runs, never outside the corridor there in {}; closest approach p05 {} m, p50 {} m",
            spec.kind().label(),
            pct("keep_out_time_s"),
            pct("corridor_violation_time_s"),
            ci(c, "min_separation_m", "p05", &metres),
            ci(c, "min_separation_m", "p50", &metres),
        );
    }
    out += "\n";
    out
}

/// The safety of one flown run, as `sim` prints it.
fn approach_line(label: &str, s: &SafetySummary, limits: &Safety) -> String {
    let inside = if s.keep_out_time_s == 0.0 {
        format!("never inside the keep-out sphere (R {:.3} m)", limits.keep_out_radius_m)
    } else {
        format!(
            "inside the keep-out sphere (R {:.3} m) for {:.3} s, {:.3} s of it outside the {} deg corridor, closing at up to {:.3} m/s",
            limits.keep_out_radius_m,
            s.keep_out_time_s,
            s.corridor_violation_time_s,
            limits.corridor_half_angle_deg,
            s.max_closing_speed_m_s
        )
    };
    format!("{label} approach: closest {:.3} m at {:.2} s; {inside}\n", s.min_separation_m, s.min_separation_t_s)
}

/// Everything `prox-mc run` prints: header, summary table, gates, where the files are.
pub fn run_outcome(o: &RunOutcome, out_dir: &Path) -> String {
    let c = &o.campaign;
    let mut out = format!(
        "{}: {} runs x {} controller(s), seed {}, {:.1} s wall ({:.1} runs/s)\n\n",
        c.name,
        c.runs,
        c.controllers.len(),
        c.seed,
        o.wall_s,
        c.runs as f64 / o.wall_s
    );
    out += &run_table(c, &o.summary);
    for (name, n) in &o.flown.counts {
        if n.diverged + n.sample_failed + n.panicked > 0 {
            out += &format!(
                "{name}: {} diverged, {} sample_failed, {} panicked (see runs.parquet `message`)\n",
                n.diverged, n.sample_failed, n.panicked
            );
        }
    }
    if !o.verdicts.is_empty() {
        out += "\n";
        out += &gates_table(&o.verdicts);
        out += &crate::gates::tally_line(&o.verdicts);
        out += "\n";
    }
    out += &format!("\nwrote {}/\n", out_dir.display());
    out
}

/// Everything `prox-mc tune` prints: header, skipped candidates, the final rung's top 10,
/// its Pareto front, the best gains and where the files are.
pub fn tune_outcome(o: &TuneOutcome, out_dir: &Path) -> String {
    let t = &o.tune;
    let flown = o.candidates.iter().filter(|c| c.skipped.is_none()).count();
    let mut out = format!(
        "{}: {} candidates ({} flown) of {} gains, seed {}, {} simulations in {:.1} s\n",
        t.name,
        o.candidates.len(),
        flown,
        t.controller.label(),
        t.base.seed,
        o.simulations,
        o.wall_s
    );
    if let crate::tune::Search::Cmaes(c) = t.search {
        out += &format!(
            "CMA-ES: {} generations of {} candidates{}, every one on the same {} scenarios; {} points drawn again (outside the ranges or breaking a gain condition)\n",
            c.generations,
            c.population,
            if t.include_base { " and the base gains" } else { "" },
            t.base.runs,
            o.redraws
        );
        if let Some(&(n, k)) = o.rungs.get(1) {
            out += &format!("re-scored: the best {k} on {n} scenarios (the final rung)\n");
        }
        if let Some(r) = &o.reference {
            let ours = o
                .entries
                .iter()
                .filter(|e| e.rung == 0 && e.score.feasible() && e.score.objective.is_finite())
                .map(|e| e.score.objective)
                .min_by(f64::total_cmp);
            out += &format!(
                "compared with {} ({} search, {} simulations): its best, candidate {} {}, scores {} on the same {} scenarios; this search's best there {}\n",
                r.dir.display(),
                r.search,
                r.simulations,
                r.candidate,
                r.gains.iter().map(|(g, v)| format!("{g}={}", sci(*v))).collect::<Vec<_>>().join(" "),
                sci(r.objective),
                r.runs,
                ours.map_or("none (no feasible candidate)".to_string(), sci)
            );
        }
    } else if o.rungs.len() > 1 {
        let r: Vec<String> = o.rungs.iter().map(|(n, c)| format!("{c} x {n}")).collect();
        out += &format!("successive halving, candidates x scenarios per rung: {}\n", r.join(", "));
    }
    let skipped: Vec<&Candidate> = o.candidates.iter().filter(|c| c.skipped.is_some()).collect();
    if !skipped.is_empty() {
        out += &format!("\nskipped {} candidate(s):\n", skipped.len());
        for c in skipped {
            out += &format!("  {} {}: {}\n", c.id, gains_text(t, &c.values), c.skipped.as_deref().unwrap_or(""));
        }
    }
    let used = t.stats_used();
    let ranking = o.final_ranking();
    let scenarios = o.rungs.last().map(|r| r.0).unwrap_or(0);
    out += &format!(
        "\ntop {} of the final rung ({scenarios} scenarios each; objective minimised):\n\n",
        ranking.len().min(10)
    );
    let mut head = String::from("| rank | candidate | gains | objective | feasible |");
    let mut rule = String::from("|---|---|---|---|---|");
    for s in &used {
        head += &format!(" {s} |");
        rule += "---|";
    }
    out += &format!("{head}\n{rule}\n");
    let line = |e: &Entry| {
        let c = &o.candidates[e.candidate as usize];
        let mut l = format!(
            "| {} | {}{} | {} | {} | {} |",
            e.rank,
            c.id,
            if c.is_base { " (base)" } else { "" },
            gains_text(t, &c.values),
            sci(e.score.objective),
            if e.score.feasible() { "yes" } else { "no" }
        );
        for v in &e.score.stats {
            l += &format!(" {} |", v.map(sci).unwrap_or_else(|| "-".into()));
        }
        l + "\n"
    };
    for e in ranking.iter().take(10) {
        out += &line(e);
    }
    if let Some(base) = ranking.iter().find(|e| o.candidates[e.candidate as usize].is_base)
        && base.rank > 10
    {
        out += &line(base);
    }
    for e in ranking.iter().filter(|e| !e.score.feasible()).take(3) {
        if let Some(v) = e.score.violated() {
            out += &format!("candidate {} is infeasible: {v}\n", e.candidate);
        }
    }
    if let Some([a, b]) = &t.pareto {
        let front: Vec<&&Entry> = ranking.iter().filter(|e| e.pareto_optimal).collect();
        out += &format!("\nPareto front of the final rung ({a} vs {b}, both minimised): {} point(s)\n", front.len());
        let (ia, ib) = (used.iter().position(|u| u == a), used.iter().position(|u| u == b));
        for e in front {
            let v = |i: Option<usize>| i.and_then(|i| e.score.stats[i]).map(sci).unwrap_or_default();
            out += &format!(
                "  candidate {} {}: {a} = {}, {b} = {}\n",
                e.candidate,
                gains_text(t, &o.candidates[e.candidate as usize].values),
                v(ia),
                v(ib)
            );
        }
    }
    match o.best() {
        Some(b) => {
            let c = &o.candidates[b.candidate as usize];
            out += &format!(
                "\nbest: candidate {} {}, objective {}",
                c.id,
                gains_text(t, &c.values),
                sci(b.score.objective)
            );
            if let Some(base) = ranking.iter().find(|e| o.candidates[e.candidate as usize].is_base) {
                out += &format!(" (base gains: {}, rank {})", sci(base.score.objective), base.rank);
            }
            out += &format!("\nwrote {}/ (best.yaml holds the gains)\n", out_dir.display());
        }
        None => out += &format!("\nno feasible candidate; wrote {}/\n", out_dir.display()),
    }
    out
}

fn gains_text(t: &TuneSpec, values: &[f64]) -> String {
    t.space.iter().zip(values).map(|((n, _), v)| format!("{n}={}", sci(*v))).collect::<Vec<_>>().join(" ")
}

/// The printed pass/fail table.
pub fn gates_table(verdicts: &[Verdict]) -> String {
    let mut out = String::new();
    let width = verdicts.iter().map(|v| v.threshold.label().len()).max().unwrap_or(4).max(4);
    let mw = verdicts.iter().map(|v| v.mark().len() + 1).max().unwrap_or(6).max(6);
    let _ = writeln!(out, "{:<mw$} {:<width$} value", "gate", "rule");
    for v in verdicts {
        let _ = writeln!(out, "{:<mw$} {:<width$} {}", v.mark(), v.threshold.label(), crate::gates::show(v));
    }
    out
}
