//! The safety figures (issue 22): `fig_closest_approach`, the distribution of each
//! controller's closest approach over a campaign with the keep-out radius marked, and
//! `fig_separation`, one run's separation against time with the radius and each
//! controller's corridor verdict (`prox-mc sim` and `prox-mc replay`).

use super::draw::{DrawResult, Drawn, Figure, Line, colour, legend, line_panel, write_figure};
use crate::control::ControllerKind;
use crate::output::{OutputDir, OutputError, ParquetColumns};
use crate::safety::Safety;
use crate::scenario::Scenario;
use crate::sensitivity::{CampaignData, ColumnsError, RunColumns};
use crate::sim::{RunRecord, TraceRow};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The campaign figure's stem (written as .png and .svg).
pub const CLOSEST_FIGURE: &str = "fig_closest_approach";

/// The run figure's stem.
pub const SEPARATION_FIGURE: &str = "fig_separation";

/// Bins of the closest-approach histogram.
const BINS: usize = 40;

/// One controller's closest approaches and violations over the runs read.
struct Closest {
    kind: ControllerKind,
    /// [m] `min_separation_m` of the runs that completed
    values: Vec<f64>,
    /// runs that entered the keep-out sphere / that violated the corridor
    inside: usize,
    violated: usize,
    /// runs that did not complete
    failed: usize,
}

/// The histogram of `min_separation_m` per controller, the keep-out radius (or, where it
/// varies between runs, its range) marked.
struct ClosestFigure {
    closest: Vec<Closest>,
    /// [m] the smallest and largest keep-out radius over the runs
    radius: (f64, f64),
    runs: usize,
    scope: String,
}

/// The keep-out radius of every run read: `p_safety_keep_out_radius_m` with a `safety:`
/// section, otherwise the default fraction of `|p_t|` (`crate::safety`).
fn radii(data: &CampaignData, runs: &dyn RunColumns) -> Result<Vec<f64>, ColumnsError> {
    let nc = data.controllers.len();
    let column = |df: &polars::prelude::DataFrame, name: &str| -> Result<Vec<f64>, ColumnsError> {
        Ok(df.column(name)?.f64()?.iter().step_by(nc).map(|v| v.unwrap_or(f64::NAN)).collect())
    };
    let name = crate::safety::PARAM_NAMES[0];
    if let Ok(df) = runs.read(&[name], data.n * nc) {
        return column(&df, name);
    }
    let p: Vec<String> = (1..=3).map(|i| format!("p_target_docking_offset_m_{i}")).collect();
    let df = runs.read(&p.iter().map(String::as_str).collect::<Vec<_>>(), data.n * nc)?;
    let c: Vec<Vec<f64>> = p.iter().map(|n| column(&df, n)).collect::<Result<_, _>>()?;
    let p_t = |i: usize| nalgebra::Vector3::new(c[0][i], c[1][i], c[2][i]);
    Ok((0..data.n).map(|i| Safety::default_for(&p_t(i)).keep_out_radius_m).collect())
}

/// Draw `fig_closest_approach` from the campaign's runs.parquet; `None` when no run
/// completed.
pub fn closest_figure(
    dir: &OutputDir,
    data: &CampaignData,
    runs: &ParquetColumns,
) -> Result<Option<Drawn>, OutputError> {
    let nc = data.controllers.len();
    let read = |names: &[&str]| runs.read(names, data.n * nc).map_err(|e| runs.error(e));
    let df = read(&["min_separation_m", "keep_out_time_s", "corridor_violation_time_s"])?;
    let col = |name: &str, c: usize| -> Result<Vec<Option<f64>>, OutputError> {
        let s = df.column(name).and_then(|s| s.f64().cloned()).map_err(|e| runs.error(e.into()))?;
        Ok(s.iter().skip(c).step_by(nc).collect())
    };
    let mut closest = Vec::new();
    for (c, kind) in data.controllers.iter().enumerate() {
        let (sep, keep, corridor) =
            (col("min_separation_m", c)?, col("keep_out_time_s", c)?, col("corridor_violation_time_s", c)?);
        let positive = |v: &[Option<f64>]| v.iter().filter(|x| x.is_some_and(|x| x > 0.0)).count();
        let values: Vec<f64> = sep.iter().flatten().copied().collect();
        closest.push(Closest {
            kind: *kind,
            failed: data.n - values.len(),
            values,
            inside: positive(&keep),
            violated: positive(&corridor),
        });
    }
    if closest.iter().all(|c| c.values.is_empty()) {
        return Ok(None);
    }
    let r = radii(data, runs).map_err(|e| runs.error(e))?;
    let radius =
        r.iter().filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
    let fig = ClosestFigure { closest, radius, runs: data.n, scope: data.scope() };
    let caption = format!(
        "Closest approach min |d| of the chaser's mass centre to the target's over each run (from the truth states), as a fraction of runs per bin, per controller; the keep-out radius dashed (a band where it varies). The legend counts the runs that entered the keep-out sphere and those that were inside it outside the approach corridor.{}",
        if data.scope().is_empty() { String::new() } else { format!(" Drawn from{}.", data.scope()) }
    );
    Ok(Some(write_figure(dir, CLOSEST_FIGURE, caption, &fig)?))
}

impl Figure for ClosestFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (r_lo, r_hi) = self.radius;
        let all = self.closest.iter().flat_map(|c| c.values.iter().copied());
        let (lo, hi) = all
            .chain([r_lo, r_hi])
            .filter(|x| x.is_finite())
            .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        let (lo, hi) = ((lo - 0.05 * (hi - lo)).max(0.0), hi + 0.05 * (hi - lo).max(1e-3));
        let width = (hi - lo) / BINS as f64;
        let counts: Vec<Vec<f64>> = self
            .closest
            .iter()
            .map(|c| {
                let mut h = vec![0.0; BINS];
                for x in &c.values {
                    h[(((x - lo) / width) as usize).min(BINS - 1)] += 1.0 / self.runs as f64;
                }
                h
            })
            .collect();
        let top = counts.iter().flatten().fold(0.0f64, |m, x| m.max(*x)).max(1e-3) * 1.35;
        let mut chart = ChartBuilder::on(root)
            .caption(format!("Closest approach to the target's mass centre{}", self.scope), ("sans-serif", 26))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(lo..hi, 0.0..top)?;
        chart
            .configure_mesh()
            .x_desc("closest approach min |d| [m]")
            .y_desc("fraction of runs per bin")
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 20))
            .draw()?;
        let grey = RGBColor(90, 90, 90);
        if r_hi > r_lo {
            chart.draw_series([Rectangle::new([(r_lo, 0.0), (r_hi, top)], grey.mix(0.15).filled())])?;
        }
        chart
            .draw_series(DashedLineSeries::new([(r_lo, 0.0), (r_lo, top)], 8, 6, BLACK.stroke_width(2)))?
            .label(if r_hi > r_lo {
                format!("keep-out radius {r_lo:.3}-{r_hi:.3} m")
            } else {
                format!("keep-out radius {r_lo:.3} m")
            })
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2)));
        if r_hi > r_lo {
            chart.draw_series(DashedLineSeries::new([(r_hi, 0.0), (r_hi, top)], 8, 6, BLACK.stroke_width(2)))?;
        }
        for (c, h) in self.closest.iter().zip(&counts) {
            let col = colour(c.kind);
            chart.draw_series(h.iter().enumerate().map(|(b, v)| {
                let x0 = lo + b as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, *v)], col.mix(0.25).filled())
            }))?;
            let mut outline = vec![(lo, 0.0)];
            for (b, v) in h.iter().enumerate() {
                let x0 = lo + b as f64 * width;
                outline.extend([(x0, *v), (x0 + width, *v)]);
            }
            outline.push((hi, 0.0));
            let failed = if c.failed > 0 { format!("; {} did not complete", c.failed) } else { String::new() };
            let label = format!(
                "{}: {} of {} runs inside the keep-out sphere, {} outside the corridor there{failed}",
                c.kind.label(),
                c.inside,
                self.runs,
                c.violated
            );
            chart
                .draw_series(LineSeries::new(outline, col.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], col.mix(0.5).filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// One run's separation against time per controller, the keep-out radius dashed.
struct SeparationFigure<'a> {
    trace: &'a [TraceRow],
    horizon_s: f64,
    radius_m: f64,
    half_angle_deg: f64,
    records: &'a [RunRecord],
}

impl Figure for SeparationFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 1));
        let mut kinds: Vec<ControllerKind> = self.trace.iter().map(|r| r.controller).collect();
        kinds.dedup();
        let verdict = |kind: ControllerKind| -> String {
            let record = self.records.iter().find(|r| r.controller == kind);
            match record.and_then(|r| r.metrics.as_ref()) {
                None => format!("{}: did not complete", kind.label()),
                Some(m) => {
                    let s = &m.safety;
                    let inside = if s.keep_out_time_s == 0.0 {
                        "never inside the keep-out sphere".to_string()
                    } else if s.corridor_violation_time_s > 0.0 {
                        format!(
                            "inside {:.3} s, corridor VIOLATED for {:.3} s",
                            s.keep_out_time_s, s.corridor_violation_time_s
                        )
                    } else {
                        format!("inside {:.3} s, within the corridor", s.keep_out_time_s)
                    };
                    format!(
                        "{}: closest {:.3} m at {:.2} s; {inside}",
                        kind.label(),
                        s.min_separation_m,
                        s.min_separation_t_s
                    )
                }
            }
        };
        // per controller a line of `get` against time, then the limit dashed
        let lines = |label: &dyn Fn(ControllerKind) -> String, get: fn(&TraceRow) -> f64, limit: (String, f64)| {
            let mut lines: Vec<Line> = kinds
                .iter()
                .map(|&k| Line {
                    label: label(k),
                    colour: colour(k),
                    points: self.trace.iter().filter(|r| r.controller == k).map(|r| (r.t_s, get(r))).collect(),
                    dashed: false,
                })
                .collect();
            let points = vec![(0.0, limit.1), (self.horizon_s, limit.1)];
            lines.push(Line { label: limit.0, colour: BLACK, points, dashed: true });
            lines
        };
        let radius = (format!("keep-out radius {:.3} m", self.radius_m), self.radius_m);
        let separation = lines(&verdict, |r| r.geometry.separation_m, radius);
        line_panel(&panels[0], "separation |d| of the mass centres (truth)", "|d| [m]", self.horizon_s, &separation)?;
        let cone = (format!("corridor half-angle {} deg", self.half_angle_deg), self.half_angle_deg);
        let lines = lines(&|k| k.label().to_string(), |r| r.geometry.off_axis_deg, cone);
        line_panel(
            &panels[1],
            "angle of d from the docking axis (matters only inside the keep-out sphere)",
            "off-axis angle [deg]",
            self.horizon_s,
            &lines,
        )
    }
}

/// Draw `fig_separation` of one run from its trace and records.
pub fn separation_figure(
    dir: &OutputDir,
    trace: &[TraceRow],
    horizon_s: f64,
    scenario: &Scenario,
    records: &[RunRecord],
) -> Result<Drawn, OutputError> {
    let s = scenario.safety;
    let fig = SeparationFigure {
        trace,
        horizon_s,
        radius_m: s.keep_out_radius_m,
        half_angle_deg: s.corridor_half_angle_deg,
        records,
    };
    let caption = format!(
        "Separation |d| of the chaser's mass centre from the target's against time (truth states), the keep-out radius {:.3} m dashed, and below the angle of d from the docking axis (p_t, turning with the target) against the corridor half-angle {} deg. The legend gives each controller's closest approach, time inside the sphere and corridor verdict, from the run's metrics (every integration step).",
        s.keep_out_radius_m, s.corridor_half_angle_deg
    );
    write_figure(dir, SEPARATION_FIGURE, caption, &fig)
}
