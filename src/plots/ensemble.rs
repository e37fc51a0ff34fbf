//! The ensemble figures of `sim.traces` (issue 17): `fig_ensemble_{q_e,w_e,r_e,v_e}`,
//! max_i |e_i| of every kept run against time on a log axis, the p05-p95 band and the
//! median over time, the settling band dashed and the failed runs in black; one panel per
//! controller, side by side.

use super::draw::{DrawResult, Drawn, Figure, colour, legend, write_figure};
use crate::campaign::{Band, Keep, TraceSpec, TracedRun, band, error_norm};
use crate::control::ControllerKind;
use crate::output::{OutputDir, OutputError};
use crate::sim::{ERROR_NAMES, ERROR_UNITS};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The figures' stems, in the order of [`ERROR_NAMES`].
pub const ENSEMBLE_FIGURES: [&str; 4] =
    ["fig_ensemble_q_e", "fig_ensemble_w_e", "fig_ensemble_r_e", "fig_ensemble_v_e"];

/// Colour of a failed run's line.
const FAILED: RGBColor = RGBColor(40, 40, 40);

/// What the ensemble figures are drawn from.
pub struct EnsembleData<'a> {
    pub traced: &'a [TracedRun],
    pub spec: &'a TraceSpec,
    pub controllers: &'a [ControllerKind],
    /// the settling bands, in the order of [`ERROR_NAMES`]
    pub bands: [f64; 4],
    pub horizon_s: f64,
    /// runs in the directory, and how many of them failed
    pub runs: u64,
    pub failed: usize,
}

struct EnsembleFigure<'a> {
    data: &'a EnsembleData<'a>,
    error: usize,
    bands: Vec<(ControllerKind, Band)>,
    title: String,
}

/// One kept run's line: whether the panel's controller failed in it, and (t, max_i |e_i|).
type RunLine = (bool, Vec<(f64, f64)>);

/// The lines of the kept runs of `kind`.
fn lines(traced: &[TracedRun], kind: ControllerKind, i: usize) -> Vec<RunLine> {
    traced
        .iter()
        .filter(|t| t.kept)
        .map(|t| {
            let pts = t.rows.iter().filter(|r| r.controller == kind).map(|r| (r.t_s, error_norm(r, i))).collect();
            (t.failed.contains(&kind), pts)
        })
        .collect()
}

impl Figure for EnsembleFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let d = self.data;
        let (name, unit) = (ERROR_NAMES[self.error], ERROR_UNITS[self.error]);
        root.fill(&WHITE)?;
        let root = root.titled(&self.title, ("sans-serif", 22))?;
        let panels = root.split_evenly((1, self.bands.len().max(1)));
        // One y range for both panels, so that they compare by eye.
        let all: Vec<Vec<RunLine>> = self.bands.iter().map(|(k, _)| lines(d.traced, *k, self.error)).collect();
        let values = all
            .iter()
            .flatten()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .chain(self.bands.iter().flat_map(|(_, b)| b.p05.iter().chain(&b.p95).copied()))
            .chain([d.bands[self.error]])
            .filter(|v| v.is_finite() && *v > 0.0);
        let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        let (lo, hi) = if hi > 0.0 { ((lo.max(hi * 1e-9)) / 2.0, hi * 2.0) } else { (1e-9, 1.0) };
        let floor = |v: f64| v.max(lo);
        for ((area, (kind, b)), runs) in panels.iter().zip(&self.bands).zip(&all) {
            let c = colour(*kind);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{}: max_i |{name}_i|", kind.label()), ("sans-serif", 24))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d(0.0..d.horizon_s, (lo..hi).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(if unit == "-" { format!("max_i |{name}_i|") } else { format!("max_i |{name}_i| [{unit}]") })
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .label_style(("sans-serif", 18))
                .axis_desc_style(("sans-serif", 20))
                .draw()?;
            // the kept runs, then the band over them (translucent), the median and the
            // settling band
            let thin = c.mix(0.45).stroke_width(1);
            for (_, pts) in runs.iter().filter(|(f, _)| !f) {
                chart.draw_series(LineSeries::new(pts.iter().map(|(t, v)| (*t, floor(*v))), thin))?;
            }
            let mut labelled = false;
            for (_, pts) in runs.iter().filter(|(f, _)| *f) {
                let s = chart.draw_series(LineSeries::new(
                    pts.iter().map(|(t, v)| (*t, floor(*v))),
                    FAILED.mix(0.8).stroke_width(1),
                ))?;
                if !labelled {
                    s.label(format!("{} failed in this run", kind.label()))
                        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], FAILED.stroke_width(2)));
                    labelled = true;
                }
            }
            let mut area_pts: Vec<(f64, f64)> = b.t_s.iter().zip(&b.p95).map(|(t, v)| (*t, floor(*v))).collect();
            area_pts.extend(b.t_s.iter().zip(&b.p05).rev().map(|(t, v)| (*t, floor(*v))));
            chart
                .draw_series(std::iter::once(Polygon::new(area_pts, c.mix(0.3).filled())))?
                .label("p05-p95 band")
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.mix(0.3).filled()));
            chart
                .draw_series(LineSeries::new(
                    b.t_s.iter().zip(&b.p50).map(|(t, v)| (*t, floor(*v))),
                    c.stroke_width(3),
                ))?
                .label("median (p50)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
            let band = d.bands[self.error];
            chart
                .draw_series(DashedLineSeries::new([(0.0, band), (d.horizon_s, band)], 8, 6, BLACK.stroke_width(2)))?
                .label(format!("settling band {} (dashed)", super::draw::band_text(band, unit)))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2)));
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// Draw the four ensemble figures.
pub fn ensemble_figures(dir: &OutputDir, d: &EnsembleData<'_>) -> Result<Vec<Drawn>, OutputError> {
    let sample = d.traced.iter().filter(|t| t.in_band).count();
    let kept = d.traced.iter().filter(|t| t.kept).count();
    let kept_failed = d.traced.iter().filter(|t| t.kept && !t.failed.is_empty()).count();
    let every = if sample as u64 >= d.runs {
        "every run".to_string()
    } else {
        format!("{sample} evenly spaced runs of {}", d.runs)
    };
    let kept_text = match d.spec.keep {
        Keep::Failed => format!("lines: the first {kept} of the {} failed runs", d.failed),
        Keep::All => format!("lines: the first {kept} runs ({kept_failed} failed)"),
        Keep::Sample => format!("lines: {kept} evenly spaced runs ({kept_failed} failed)"),
    };
    let mut drawn = Vec::new();
    for (i, stem) in ENSEMBLE_FIGURES.iter().enumerate() {
        let bands: Vec<(ControllerKind, Band)> = d.controllers.iter().map(|k| (*k, band(d.traced, *k, i))).collect();
        let title =
            format!("{}: band and median exact over a deterministic sample ({every}); {kept_text}", ERROR_NAMES[i]);
        let caption = format!(
            "Ensemble of {}: max_i |{}_i| against time, log axis, one panel per controller. Shaded: p05 to p95 at each trace time (every {} s), solid: median, both exact (type-7 quantiles) over {every}, the same for any thread count; a run that diverged leaves the sample when it stops. Thin lines: the runs kept in traces.parquet ({kept_text}; a run failed when some controller left an error unsettled at the end of the horizon, diverged or was not flown), dark where the panel's controller is the one that failed, in its colour otherwise. Dashed: the settling band.",
            ERROR_NAMES[i], ERROR_NAMES[i], d.spec.step_s
        );
        let fig = EnsembleFigure { data: d, error: i, bands, title };
        drawn.push(write_figure(dir, stem, caption, &fig)?);
    }
    Ok(drawn)
}
