//! The `prox-mc sim` figures: counterparts of the paper's Figs. 3-10 (each error with
//! the AFT and PD-H-infinity panels side by side and a log steady-state panel, the
//! control force and torque, the AFT adaptive estimates against the true m and J).

use super::draw::{AFT_COLOUR, DrawResult, Drawn, Figure, Line, colour, line_panel, shade, write_figure};
use crate::control::ControllerKind;
use crate::output::{OutputDir, OutputError};
use crate::scenario::Scenario;
use crate::sim::{ERROR_NAMES, RunRecord, TraceRow};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One error of the trace for one controller: (t, e) rows.
struct Series {
    kind: ControllerKind,
    rows: Vec<(f64, [f64; 3])>,
}

/// One error figure: the components over time for each controller side by side, the
/// band dashed; below, log10 of max_i |e_i| for both controllers, with the band.
struct ErrorFigure<'a> {
    label: &'a str,
    unit: &'a str,
    band: f64,
    horizon_s: f64,
    series: Vec<Series>,
}

impl Figure for ErrorFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let ErrorFigure { label, unit, band, horizon_s, ref series } = *self;
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(super::draw::FIGURE_PX.1 * 58 / 100);
        let panels = top.split_evenly((1, series.len().max(1)));
        let flat = |v: f64| vec![(0.0, v), (horizon_s, v)];
        let band_line = |label: String, v: f64| Line { label, colour: BLACK, points: flat(v), dashed: true };
        for (area, s) in panels.iter().zip(series) {
            let mut lines: Vec<Line> = (0..3)
                .map(|k| Line {
                    label: format!("{label}_{}", k + 1),
                    colour: shade(colour(s.kind), k),
                    points: s.rows.iter().map(|(t, e)| (*t, e[k])).collect(),
                    dashed: false,
                })
                .collect();
            lines.push(band_line(format!("band ±{band:.3e}"), band));
            lines.push(band_line(String::new(), -band));
            line_panel(area, &format!("{}: {label}", s.kind.label()), &format!("{label} [{unit}]"), horizon_s, &lines)?;
        }
        // steady state: log10 max_i |e_i| of both controllers, overlaid
        let norm = |e: &[f64; 3]| e.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12);
        let mut lines: Vec<Line> = series
            .iter()
            .map(|s| Line {
                label: s.kind.label().into(),
                colour: colour(s.kind),
                points: s.rows.iter().map(|(t, e)| (*t, norm(e).log10())).collect(),
                dashed: false,
            })
            .collect();
        lines.push(band_line("band".into(), band.log10()));
        let title = format!("steady state: max_i |{label}_i| (log scale)");
        line_panel(&bottom, &title, &format!("log10 max|{label}_i| [{unit}]"), horizon_s, &lines)
    }
}

/// Force and torque magnitudes against time, both controllers overlaid.
struct EffortFigure<'a> {
    trace: &'a [TraceRow],
    horizon_s: f64,
}

impl Figure for EffortFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let EffortFigure { trace, horizon_s } = *self;
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 1));
        let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let lines = |get: fn(&TraceRow) -> [f64; 3]| -> Vec<Line> {
            kinds(trace)
                .into_iter()
                .map(|k| Line {
                    label: k.label().into(),
                    colour: colour(k),
                    points: trace.iter().filter(|r| r.controller == k).map(|r| (r.t_s, norm(&get(r)))).collect(),
                    dashed: false,
                })
                .collect()
        };
        line_panel(&panels[0], "control force |f| (chaser body frame)", "|f| [N]", horizon_s, &lines(|r| r.f_b))?;
        line_panel(
            &panels[1],
            "control torque |tau| (chaser body frame)",
            "|tau| [N m]",
            horizon_s,
            &lines(|r| r.tau_b),
        )
    }
}

/// The AFT adaptive estimates against time with the true values where they are defined:
/// m_hat against the chaser's mass, theta_hat against the entries of J.
struct EstimatesFigure<'a> {
    trace: &'a [TraceRow],
    horizon_s: f64,
    scenario: &'a Scenario,
}

impl Figure for EstimatesFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let EstimatesFigure { trace, horizon_s, scenario } = *self;
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 1));
        let aft: Vec<&TraceRow> = trace.iter().filter(|r| r.controller == ControllerKind::Aft).collect();
        let est = |k: usize| -> Vec<(f64, f64)> { aft.iter().filter_map(|r| Some((r.t_s, r.estimates?[k]))).collect() };
        let flat = |v: f64| vec![(0.0, v), (horizon_s, v)];
        let m = scenario.chaser.mass_kg;
        let mass = [
            Line { label: "m_hat".into(), colour: AFT_COLOUR, points: est(6), dashed: false },
            Line { label: format!("true m = {m} kg"), colour: BLACK, points: flat(m), dashed: true },
        ];
        line_panel(&panels[0], "AFT: mass estimate m_hat (eq. 26)", "m [kg]", horizon_s, &mass)?;
        let theta = scenario.chaser.inertia.theta();
        let names = ["J11", "J22", "J33", "J23", "J13", "J12"];
        let mut lines: Vec<Line> = (0..6)
            .map(|k| Line {
                label: format!("theta_hat_{} ({})", k + 1, names[k]),
                colour: shade(AFT_COLOUR, k / 2),
                points: est(k),
                dashed: false,
            })
            .collect();
        lines.push(Line { label: "true J entries".into(), colour: BLACK, points: flat(theta[0]), dashed: true });
        for k in 1..6 {
            lines.push(Line { label: String::new(), colour: BLACK, points: flat(theta[k]), dashed: true });
        }
        line_panel(&panels[1], "AFT: inertia estimates theta_hat (eq. 25)", "J [kg m^2]", horizon_s, &lines)
    }
}

/// The controllers of a trace, in order.
fn kinds(trace: &[TraceRow]) -> Vec<ControllerKind> {
    let mut k: Vec<ControllerKind> = trace.iter().map(|r| r.controller).collect();
    k.dedup();
    k
}

/// The figure file names `sim_figures` writes (each as .png and .svg).
pub const SIM_FIGURES: [&str; 7] =
    ["fig_q_e", "fig_w_e", "fig_r_e", "fig_v_e", "fig_effort", "fig_estimates", super::safety::SEPARATION_FIGURE];

/// Draw the sim figures from a trace into `dir`: for each error, for the effort, for
/// the AFT estimates and for the separation (with `records`' safety verdicts) a PNG and
/// an SVG (written atomically).
pub fn sim_figures(
    dir: &OutputDir,
    trace: &[TraceRow],
    horizon_s: f64,
    bands: [f64; 4],
    scenario: &Scenario,
    records: &[RunRecord],
) -> Result<Vec<Drawn>, OutputError> {
    let units = crate::sim::ERROR_UNITS;
    let mut drawn = Vec::new();
    for (i, e) in ERROR_NAMES.iter().enumerate() {
        let series: Vec<Series> = kinds(trace)
            .into_iter()
            .map(|kind| Series {
                kind,
                rows: trace
                    .iter()
                    .filter(|r| r.controller == kind)
                    .map(|r| (r.t_s, [r.q_e, r.w_e, r.r_e, r.v_e][i]))
                    .collect(),
            })
            .collect();
        let fig = ErrorFigure { label: e, unit: units[i], band: bands[i], horizon_s, series };
        let caption = format!(
            "{e} [{}]: the three components against time for each controller, the band ±{} dashed; below, log10 of max_i |{e}_i| for both.",
            units[i], bands[i]
        );
        drawn.push(write_figure(dir, SIM_FIGURES[i], caption, &fig)?);
    }
    let caption = "Control force |f| [N] and torque |tau| [N m] in the chaser body frame against time.".to_string();
    drawn.push(write_figure(dir, SIM_FIGURES[4], caption, &EffortFigure { trace, horizon_s })?);
    if trace.iter().any(|r| r.estimates.is_some()) {
        let caption =
            "AFT adaptive estimates m_hat (eq. 26) and theta_hat (eq. 25) against time, the true m and J entries dashed."
                .to_string();
        drawn.push(write_figure(dir, SIM_FIGURES[5], caption, &EstimatesFigure { trace, horizon_s, scenario })?);
    }
    drawn.push(super::safety::separation_figure(dir, trace, horizon_s, scenario, records)?);
    Ok(drawn)
}
