//! The `prox-mc tune` figures: the objective over the searched gains (a heatmap for two
//! gains on a grid, parallel coordinates otherwise) and the Pareto front with the paper's
//! gains marked.
//!
//! Both are drawn from the first rung, where every flown candidate has flown the same
//! scenarios (with successive halving, later rungs hold only the survivors).

use super::draw::{DrawResult, Drawn, Figure, colour, legend, write_figure};
use crate::control::{AftGains, ControllerKind, PdHinfGains};
use crate::output::{OutputDir, OutputError};
use crate::tune::{Entry, TuneOutcome};
use crate::tune::{GainSpace, Search, StatRef};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The figure stems of `prox-mc tune` (each as .png and .svg).
pub const TUNE_FIGURES: [&str; 3] = ["fig_tune_objective", "fig_tune_pareto", "fig_tune_progress"];

/// Viridis (perceptually uniform, colour-blind safe), by linear interpolation of nine
/// of its stops; `t` in [0, 1], 0 dark purple (the lowest objective) to 1 yellow.
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let u = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let m = |p: u8, q: u8| (f64::from(p) + (f64::from(q) - f64::from(p)) * u).round() as u8;
    RGBColor(m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

/// The paper's values of the searched gains (the controllers' defaults).
fn paper_values(o: &TuneOutcome) -> Vec<f64> {
    let named: Vec<(&str, f64)> = match o.tune.controller {
        ControllerKind::Aft => AftGains::default().named().to_vec(),
        ControllerKind::PdHinf => PdHinfGains::default().named().to_vec(),
    };
    o.tune.space.iter().map(|(n, _)| named.iter().find(|(m, _)| m == n).map_or(f64::NAN, |g| g.1)).collect()
}

fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()))
}

/// One rung's entries, and which of them are the best candidate and the paper's gains.
struct Rung<'a> {
    entries: Vec<&'a Entry>,
    best: Option<u32>,
    paper: Option<u32>,
    scenarios: u64,
}

impl<'a> Rung<'a> {
    /// Rung `k` (0 the first; with halving, the last holds the survivors).
    fn of(o: &'a TuneOutcome, k: usize) -> Self {
        let entries: Vec<&Entry> = o.entries.iter().filter(|e| e.rung as usize == k).collect();
        let paper = paper_values(o);
        let paper = entries.iter().map(|e| e.candidate).find(|&c| same(&o.candidates[c as usize].values, &paper));
        Self { entries, best: o.best().map(|b| b.candidate), paper, scenarios: o.rungs.get(k).map_or(0, |r| r.0) }
    }

    /// The finite objectives' range.
    fn objective_range(&self) -> (f64, f64) {
        let f = self.entries.iter().map(|e| e.score.objective).filter(|v| v.is_finite());
        let (lo, hi) = f.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if lo.is_finite() { (lo, if hi > lo { hi } else { lo + 1.0 }) } else { (0.0, 1.0) }
    }
}

fn fmt(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        format!("{v:.4}").trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

/// The colour bar of the objective, at the right edge of `area`.
fn colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, lo: f64, hi: f64) -> DrawResult<(), DB> {
    let (w, h) = area.dim_in_pixel();
    let (x0, y0, y1) = (w as i32 - 110, 80, h as i32 - 90);
    for p in y0..y1 {
        let t = 1.0 - f64::from(p - y0) / f64::from(y1 - y0);
        area.draw(&Rectangle::new([(x0, p), (x0 + 24, p + 1)], viridis(t).filled()))?;
    }
    let font = ("sans-serif", 16).into_font();
    area.draw(&Text::new(fmt(hi), (x0 + 28, y0 - 8), font.clone()))?;
    area.draw(&Text::new(fmt(lo), (x0 + 28, y1 - 8), font.clone()))?;
    area.draw(&Text::new("objective", (x0 - 10, y0 - 40), font.clone()))?;
    area.draw(&Text::new("grey: +inf", (x0 - 10, y1 + 14), font.clone()))?;
    area.draw(&Text::new("or infeasible", (x0 - 10, y1 + 34), font))
}

/// The objective of every candidate over two grid gains, as coloured cells.
struct Heatmap<'a> {
    o: &'a TuneOutcome,
    rung: Rung<'a>,
    xs: Vec<f64>,
    ys: Vec<f64>,
}

impl Figure for Heatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (o, r) = (self.o, &self.rung);
        root.fill(&WHITE)?;
        let (lo, hi) = r.objective_range();
        let (gx, gy) = (&o.tune.space[0].0, &o.tune.space[1].0);
        let (plot, bar) = root.split_horizontally(root.dim_in_pixel().0 - 180);
        let (nx, ny) = (self.xs.len() as i32, self.ys.len() as i32);
        // a candidate off the grid (the base gains, with `include_base`) is stated, not drawn
        let off_grid: Vec<String> = r
            .entries
            .iter()
            .filter(|e| self.cell(&o.candidates[e.candidate as usize].values).is_none())
            .map(|e| {
                let c = &o.candidates[e.candidate as usize];
                let what = if r.paper == Some(e.candidate) { "paper gains" } else { "base gains" };
                format!("{what} {}: objective {}", gains_text(o, &c.values), fmt(e.score.objective))
            })
            .collect();
        let mut title = format!(
            "{} objective over {gx} and {gy} ({} scenarios per candidate; lower is better)",
            o.tune.controller.label(),
            r.scenarios
        );
        if !off_grid.is_empty() {
            title += &format!("; off the grid: {}", off_grid.join(", "));
        }
        let mut chart = ChartBuilder::on(&plot)
            .caption(title, ("sans-serif", 22))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(100)
            .build_cartesian_2d((0..nx - 1).into_segmented(), (0..ny - 1).into_segmented())?; // a..b holds b
        let label = |axis: &[f64], v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => axis.get(*i as usize).map(|x| fmt(*x)).unwrap_or_default(),
            _ => String::new(),
        };
        let (xl, yl) = (|v: &SegmentValue<i32>| label(&self.xs, v), |v: &SegmentValue<i32>| label(&self.ys, v));
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(self.xs.len() + 1)
            .y_labels(self.ys.len() + 1)
            .x_label_formatter(&xl)
            .y_label_formatter(&yl)
            .x_desc(gx.as_str())
            .y_desc(gy.as_str())
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 22))
            .draw()?;
        let centre = Pos::new(HPos::Center, VPos::Center);
        for (i, x) in self.xs.iter().enumerate() {
            for (j, y) in self.ys.iter().enumerate() {
                let (i, j) = (i as i32, j as i32);
                let point = [*x, *y];
                let entry = r.entries.iter().find(|e| same(&o.candidates[e.candidate as usize].values, &point));
                let skipped = o.candidates.iter().any(|c| c.skipped.is_some() && same(&c.values, &point));
                let ok = entry.is_some_and(|e| e.score.objective.is_finite() && e.score.feasible());
                let t = entry.map_or(0.0, |e| (e.score.objective - lo) / (hi - lo));
                let fill = if ok { viridis(t) } else { RGBColor(200, 200, 200) };
                let corners = [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ];
                chart.draw_series([Rectangle::new(corners.clone(), fill.filled())])?;
                let text = match entry {
                    Some(e) if ok => fmt(e.score.objective),
                    Some(e) if !e.score.feasible() => "infeasible".into(),
                    Some(_) => "+inf".into(),
                    None if skipped => "skipped".into(),
                    None => "not flown".into(),
                };
                let ink = if ok && t <= 0.6 { WHITE } else { BLACK };
                let at = (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j));
                let style = ("sans-serif", 20).into_font().color(&ink).pos(centre);
                let mut lines = vec![text];
                let id = entry.map(|e| e.candidate);
                if id.is_some() && r.paper == id {
                    lines.push("paper gains".into());
                    chart.draw_series([Rectangle::new(corners.clone(), BLACK.stroke_width(4))])?;
                }
                if id.is_some() && r.best == id {
                    lines.push("best".into());
                    chart.draw_series([Rectangle::new(corners, WHITE.stroke_width(6))])?;
                }
                let first = -12 * (lines.len() as i32 - 1);
                let texts = lines.into_iter().enumerate().map(|(k, l)| {
                    EmptyElement::at(at.clone()) + Text::new(l, (0, first + 24 * k as i32), style.clone())
                });
                chart.draw_series(texts)?;
            }
        }
        colour_bar(&bar, lo, hi)
    }
}

impl Heatmap<'_> {
    /// The grid cell of a point, if it is on the grid.
    fn cell(&self, v: &[f64]) -> Option<(usize, usize)> {
        let i = self.xs.iter().position(|x| same(&[*x], &v[..1]))?;
        let j = self.ys.iter().position(|y| same(&[*y], &v[1..2]))?;
        Some((i, j))
    }
}

/// The searched gains of a candidate, e.g. `k2=300 alpha=0.6`.
fn gains_text(o: &TuneOutcome, values: &[f64]) -> String {
    o.tune.space.iter().zip(values).map(|((n, _), v)| format!("{n}={}", fmt(*v))).collect::<Vec<_>>().join(" ")
}

/// Parallel coordinates: one polyline per candidate across every searched gain and the
/// objective, coloured by the objective.
struct Parallel<'a> {
    o: &'a TuneOutcome,
    rung: Rung<'a>,
}

impl Figure for Parallel<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (o, r) = (self.o, &self.rung);
        root.fill(&WHITE)?;
        let (lo, hi) = r.objective_range();
        let d = o.tune.space.len();
        let (plot, bar) = root.split_horizontally(root.dim_in_pixel().0 - 180);
        let title = format!(
            "{} objective over {d} gains, parallel coordinates ({} scenarios per candidate; lower is better)",
            o.tune.controller.label(),
            r.scenarios
        );
        // each gain axis spans its candidates' values, on a log scale when they are
        // positive and span a decade or more
        let axes: Vec<(f64, f64, bool)> = (0..d)
            .map(|k| {
                let v = r.entries.iter().map(|e| o.candidates[e.candidate as usize].values[k]);
                let (a, b) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
                (a, b, a > 0.0 && b / a >= 10.0)
            })
            .collect();
        let norm = |k: usize, x: f64| -> f64 {
            let (a, b, log) = axes[k];
            if b <= a {
                0.5
            } else if log {
                (x / a).ln() / (b / a).ln()
            } else {
                (x - a) / (b - a)
            }
        };
        let inf_y = 1.08;
        let mut chart = ChartBuilder::on(&plot)
            .caption(title, ("sans-serif", 24))
            .margin(30)
            .x_label_area_size(40)
            .build_cartesian_2d(-0.1..d as f64 + 0.1, -0.22..1.15)?;
        let line_of = |e: &Entry| -> Vec<(f64, f64)> {
            let v = &o.candidates[e.candidate as usize].values;
            let mut pts: Vec<(f64, f64)> = (0..d).map(|k| (k as f64, norm(k, v[k]))).collect();
            let obj = e.score.objective;
            let y = if obj.is_finite() { (obj - lo) / (hi - lo) } else { inf_y };
            pts.push((d as f64, y));
            pts
        };
        // infeasible first, underneath; then feasible from the worst up, so the best lie on top
        let mut order: Vec<&&Entry> = r.entries.iter().collect();
        order.sort_by(|a, b| {
            let key = |e: &Entry| if e.score.feasible() { e.score.objective } else { f64::INFINITY };
            key(b).total_cmp(&key(a))
        });
        for e in order {
            let ok = e.score.feasible() && e.score.objective.is_finite();
            let c = if ok { viridis((e.score.objective - lo) / (hi - lo)) } else { RGBColor(190, 190, 190) };
            chart.draw_series(LineSeries::new(line_of(e), c.stroke_width(2)))?;
        }
        let highlight = [(r.paper, "paper gains", true), (r.best, "best", false)];
        for (id, label, dashed) in highlight {
            let Some(e) = id.and_then(|c| r.entries.iter().find(|e| e.candidate == c)) else { continue };
            let pts = line_of(e);
            let style = BLACK.stroke_width(4);
            let drawn = if dashed {
                chart.draw_series(DashedLineSeries::new(pts, 14, 8, style))?
            } else {
                chart.draw_series(LineSeries::new(pts, style))?
            };
            let legend_style = BLACK.stroke_width(4);
            drawn.label(label).legend(move |(x, y)| {
                let gap = if dashed { 8 } else { 0 };
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (12, 0)], legend_style)
                    + PathElement::new(vec![(12 + gap, 0), (30, 0)], legend_style)
            });
        }
        // the axes with their names and end values
        let font = ("sans-serif", 18).into_font();
        for (k, (name, _)) in o.tune.space.iter().enumerate() {
            let x = k as f64;
            chart.draw_series(LineSeries::new([(x, 0.0), (x, 1.0)], BLACK.stroke_width(1)))?;
            let (a, b, log) = axes[k];
            let tag = if log { format!("{name} (log)") } else { name.clone() };
            chart.draw_series([
                Text::new(tag, (x - 0.05, 1.12), font.clone()),
                Text::new(fmt(b), (x - 0.05, 1.055), font.clone()),
                Text::new(fmt(a), (x - 0.05, -0.025), font.clone()),
            ])?;
        }
        let x = d as f64;
        chart.draw_series(LineSeries::new([(x, 0.0), (x, 1.0)], BLACK.stroke_width(1)))?;
        chart.draw_series([
            Text::new("objective".to_string(), (x - 0.1, 1.12), font.clone()),
            Text::new(fmt(hi), (x + 0.02, 1.0), font.clone()),
            Text::new(fmt(lo), (x + 0.02, -0.025), font.clone()),
            Text::new("+inf".to_string(), (x + 0.02, inf_y), font),
        ])?;
        legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        colour_bar(&bar, lo, hi)
    }
}

/// The two Pareto statistics of every feasible candidate, the front joined, the paper's
/// gains and the best candidate marked.
struct Pareto<'a> {
    o: &'a TuneOutcome,
    rung: Rung<'a>,
    /// the Pareto statistics' positions in `TuneSpec::stats_used`
    ia: usize,
    ib: usize,
}

impl Figure for Pareto<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (o, r) = (self.o, &self.rung);
        let [a, b] = o.tune.pareto.as_ref().expect("a Pareto figure has Pareto statistics");
        root.fill(&WHITE)?;
        let point = |e: &Entry| {
            e.score.stats[self.ia].zip(e.score.stats[self.ib]).filter(|(x, y)| x.is_finite() && y.is_finite())
        };
        let all: Vec<(f64, f64)> = r.entries.iter().filter_map(|e| point(e)).collect();
        let range = |v: &mut dyn Iterator<Item = f64>| {
            let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
            if !lo.is_finite() {
                (0.0, 1.0)
            } else {
                let pad = if hi > lo { 0.06 * (hi - lo) } else { 0.5 * lo.abs().max(1e-9) };
                (lo - pad, hi + pad)
            }
        };
        let (x_lo, x_hi) = range(&mut all.iter().map(|p| p.0));
        let (y_lo, y_hi) = range(&mut all.iter().map(|p| p.1));
        let title = format!(
            "{} Pareto front: {a} against {b}, both minimised ({} scenarios per candidate)",
            o.tune.controller.label(),
            r.scenarios
        );
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(110)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        chart
            .configure_mesh()
            .x_desc(format!("{a} [{}]", stat_unit(a)))
            .y_desc(format!("{b} [{}]", stat_unit(b)))
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 22))
            .draw()?;
        let c = colour(o.tune.controller);
        let grey = RGBColor(150, 150, 150);
        let infeasible: Vec<(f64, f64)> =
            r.entries.iter().filter(|e| !e.score.feasible()).filter_map(|e| point(e)).collect();
        let n_inf = r.entries.iter().filter(|e| !e.score.feasible()).count();
        chart
            .draw_series(infeasible.iter().map(|p| Cross::new(*p, 6, grey.stroke_width(2))))?
            .label(format!("infeasible ({n_inf})"))
            .legend(move |(x, y)| Cross::new((x + 12, y), 6, grey.stroke_width(2)));
        let feasible: Vec<(f64, f64)> =
            r.entries.iter().filter(|e| e.score.feasible()).filter_map(|e| point(e)).collect();
        chart
            .draw_series(feasible.iter().map(|p| Circle::new(*p, 6, c.mix(0.35).filled())))?
            .label(format!("feasible candidates ({})", feasible.len()))
            .legend(move |(x, y)| Circle::new((x + 12, y), 6, c.mix(0.35).filled()));
        let mut front: Vec<(f64, f64)> =
            r.entries.iter().filter(|e| e.pareto_optimal).filter_map(|e| point(e)).collect();
        front.sort_by(|p, q| p.0.total_cmp(&q.0));
        let n_front = front.len();
        chart.draw_series(LineSeries::new(front.clone(), c.stroke_width(3)))?;
        chart
            .draw_series(front.iter().map(|p| Circle::new(*p, 8, c.filled())))?
            .label(format!("Pareto front ({n_front})"))
            .legend(move |(x, y)| Circle::new((x + 12, y), 8, c.filled()));
        let marks = [(r.paper, "paper gains"), (r.best, "best (objective)")];
        for (k, (id, label)) in marks.into_iter().enumerate() {
            let Some(p) = id.and_then(|c| r.entries.iter().find(|e| e.candidate == c)).and_then(|e| point(e)) else {
                continue;
            };
            let drawn = if k == 0 {
                chart.draw_series([TriangleMarker::new(p, 14, BLACK.filled())])?
            } else {
                chart.draw_series([Circle::new(p, 14, BLACK.stroke_width(3))])?
            };
            if k == 0 {
                drawn.label(label).legend(|(x, y)| TriangleMarker::new((x + 12, y), 9, BLACK.filled()));
            } else {
                drawn.label(label).legend(|(x, y)| Circle::new((x + 12, y), 9, BLACK.stroke_width(3)));
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}

/// The unit of a statistic: a settled fraction is a fraction, a count counts runs,
/// anything else has its metric's unit.
fn stat_unit(s: &StatRef) -> &'static str {
    match s.stat.as_str() {
        "settled_fraction" | "settled_lo95" | "settled_hi95" => return "-",
        "count" | "ok_count" => return "runs",
        _ => {}
    }
    match s.metric.as_str() {
        "force_impulse_ns" => "N s",
        "torque_impulse_nms" => "N m s",
        "force_peak_n" => "N",
        "torque_peak_nm" => "N m",
        "delta_v_m_s" => "m/s",
        m if m.ends_with("_settle_s") => "s",
        m => crate::sim::ERROR_NAMES.iter().position(|e| m.starts_with(e)).map_or("", |i| crate::sim::ERROR_UNITS[i]),
    }
}

/// CMA-ES progress: per generation, against the simulations spent so far, the best
/// feasible objective yet and the generation's median (over its finite objectives), with
/// the base gains' objective on the same scenarios as a dashed line.
struct Progress<'a> {
    o: &'a TuneOutcome,
    rung: Rung<'a>,
    /// (simulations spent after the generation, best so far, generation median)
    points: Vec<(f64, Option<f64>, Option<f64>)>,
    base: Option<f64>,
}

impl<'a> Progress<'a> {
    fn of(o: &'a TuneOutcome, population: usize, generations: u64) -> Self {
        let rung = Rung::of(o, 0);
        let n = rung.scenarios as f64;
        let base = rung.entries.iter().find(|e| o.candidates[e.candidate as usize].generation.is_none());
        let mut spent = if base.is_some() { n } else { 0.0 };
        let mut best = base.filter(|e| e.score.feasible()).map(|e| e.score.objective).filter(|v| v.is_finite());
        let mut points = Vec::new();
        for g in 0..generations as u32 {
            let mut objectives: Vec<f64> = Vec::new();
            for e in rung.entries.iter().filter(|e| o.candidates[e.candidate as usize].generation == Some(g)) {
                let v = e.score.objective;
                if v.is_finite() {
                    objectives.push(v);
                }
                if e.score.feasible() && v.is_finite() && best.is_none_or(|b| v < b) {
                    best = Some(v);
                }
            }
            objectives.sort_by(f64::total_cmp);
            let k = objectives.len();
            let median = (k > 0).then(|| {
                if k % 2 == 1 { objectives[k / 2] } else { 0.5 * (objectives[k / 2 - 1] + objectives[k / 2]) }
            });
            spent += population as f64 * n;
            points.push((spent, best, median));
        }
        let base = base.map(|e| e.score.objective).filter(|v| v.is_finite());
        Self { o, rung, points, base }
    }
}

impl Figure for Progress<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let ys: Vec<f64> = self
            .points
            .iter()
            .flat_map(|p| [p.1, p.2])
            .flatten()
            .chain(self.base)
            .chain(self.o.reference.as_ref().map(|r| r.objective))
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        let (lo, hi) = if lo.is_finite() { (lo, if hi > lo { hi } else { lo + 1.0 }) } else { (0.0, 1.0) };
        let pad = 0.08 * (hi - lo);
        // room above the lines for the legend (upper right)
        let top = 0.3 * (hi - lo);
        let reach = self.o.reference.as_ref().map_or(0.0, |r| r.simulations as f64);
        let x_hi = self.points.last().map_or(1.0, |p| p.0).max(reach) * 1.04;
        let title = format!(
            "{} CMA-ES: objective against simulations ({} scenarios per candidate; lower is better)",
            self.o.tune.controller.label(),
            self.rung.scenarios
        );
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(110)
            .build_cartesian_2d(0.0..x_hi, (lo - pad)..(hi + top))?;
        chart
            .configure_mesh()
            .x_desc("simulations spent (one candidate on one scenario)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_desc("objective [-]")
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 22))
            .draw()?;
        let c = colour(self.o.tune.controller);
        let best: Vec<(f64, f64)> = self.points.iter().filter_map(|p| p.1.map(|b| (p.0, b))).collect();
        let median: Vec<(f64, f64)> = self.points.iter().filter_map(|p| p.2.map(|m| (p.0, m))).collect();
        chart
            .draw_series(LineSeries::new(best.clone(), c.stroke_width(3)))?
            .label("best feasible so far")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 30, y)], c.stroke_width(3)));
        chart.draw_series(best.iter().map(|p| Circle::new(*p, 5, c.filled())))?;
        let m = RGBColor(120, 120, 120);
        chart
            .draw_series(LineSeries::new(median.clone(), m.stroke_width(2)))?
            .label("generation median")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 30, y)], m.stroke_width(2)));
        chart.draw_series(median.iter().map(|p| Cross::new(*p, 5, m.stroke_width(2))))?;
        if let Some(b) = self.base {
            let dashes = DashedLineSeries::new([(0.0, b), (x_hi, b)], 10, 6, BLACK.stroke_width(2));
            chart
                .draw_series(dashes)?
                .label("base gains, same scenarios")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 30, y)], BLACK.stroke_width(2)));
        }
        if let Some(r) = &self.o.reference {
            // the other search's best on the same scenarios, and where its budget ends
            let g = RGBColor(213, 94, 0);
            chart
                .draw_series(LineSeries::new([(0.0, r.objective), (x_hi, r.objective)], g.stroke_width(3)))?
                .label(format!("{} search best, same scenarios ({} simulations)", r.search, r.simulations))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 30, y)], g.stroke_width(3)));
            chart.draw_series(std::iter::once(TriangleMarker::new((reach, r.objective), 9, g.filled())))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

/// The axes of a grid search over two listed gains (sorted), which the heatmap draws.
fn grid_axes(o: &TuneOutcome) -> Option<(Vec<f64>, Vec<f64>)> {
    let t = &o.tune;
    if t.space.len() != 2 || !matches!(t.search, Search::Grid) {
        return None;
    }
    let axis = |k: usize| match &t.space[k].1 {
        GainSpace::Values(v) => {
            let mut v = v.clone();
            v.sort_by(f64::total_cmp);
            Some(v)
        }
        _ => None,
    };
    let (xs, ys) = (axis(0)?, axis(1)?);
    (xs.len() <= 20 && ys.len() <= 20).then_some((xs, ys))
}

/// Draw the tune figures into `dir`: the objective, and the Pareto front when the search
/// names Pareto statistics.
pub fn tune_figures(dir: &OutputDir, o: &TuneOutcome) -> Result<Vec<Drawn>, OutputError> {
    let mut drawn = Vec::new();
    let rung = Rung::of(o, 0);
    if rung.entries.is_empty() {
        return Ok(drawn);
    }
    let scope = if o.rungs.len() > 1 {
        "the first rung of the halving search, where every flown candidate flew the same scenarios; infeasible or +inf candidates grey"
    } else {
        "every flown candidate, on the same scenarios; infeasible or +inf candidates grey"
    };
    match grid_axes(o) {
        Some((xs, ys)) => {
            let caption = format!(
                "Objective over the two searched gains ({scope}); the paper's gains and the best candidate outlined."
            );
            drawn.push(write_figure(dir, TUNE_FIGURES[0], caption, &Heatmap { o, rung, xs, ys })?);
        }
        None => {
            let caption = format!(
                "Objective in parallel coordinates: one line per candidate across its gains and its objective ({scope}); the paper's gains dashed, the best solid black."
            );
            drawn.push(write_figure(dir, TUNE_FIGURES[0], caption, &Parallel { o, rung })?);
        }
    }
    if let Search::Cmaes(c) = o.tune.search {
        let caption = format!(
            "CMA-ES progress: after each generation of {}, the best feasible objective so far and the generation's median, against the simulations spent (every candidate on the same scenarios{}); the base gains' objective dashed{}.",
            c.population,
            c.rescore.map_or(String::new(), |(top, runs)| format!(
                "; the re-scoring of the best {top} on {runs} scenarios after the search is not drawn"
            )),
            o.reference.as_ref().map_or(String::new(), |r| format!(
                "; the best of the {} search in {} (candidate {}, {} simulations in all, triangle) on the same {} scenarios solid",
                r.search,
                r.dir.display(),
                r.candidate,
                r.simulations,
                r.runs
            ))
        );
        drawn.push(write_figure(dir, TUNE_FIGURES[2], caption, &Progress::of(o, c.population, c.generations))?);
    }
    if let Some([a, b]) = &o.tune.pareto {
        let used = o.tune.stats_used();
        let pos = |s| used.iter().position(|u| u == s);
        if let (Some(ia), Some(ib)) = (pos(a), pos(b)) {
            // the final rung: the front that tune.parquet and the printed result give
            let last = o.rungs.len() - 1;
            let which = if last == 0 {
                "every flown candidate".to_string()
            } else {
                format!("the {} survivors of the final rung", o.rungs[last].1)
            };
            let caption = format!(
                "Pareto front of {a} against {b} over {which}, the paper's gains (triangle) and the best candidate by objective (ring) marked."
            );
            drawn.push(write_figure(dir, TUNE_FIGURES[1], caption, &Pareto { o, rung: Rung::of(o, last), ia, ib })?);
        }
    }
    Ok(drawn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_from_purple_to_yellow_through_its_stops() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(33, 144, 141));
        assert_eq!(viridis(-3.0), viridis(0.0));
        // luminance increases monotonically (a sequential map)
        let lum = |c: RGBColor| 0.2126 * f64::from(c.0) + 0.7152 * f64::from(c.1) + 0.0722 * f64::from(c.2);
        let l: Vec<f64> = (0..=100).map(|k| lum(viridis(k as f64 / 100.0))).collect();
        assert!(l.windows(2).all(|w| w[1] >= w[0] - 1e-9), "{l:?}");
    }
}
