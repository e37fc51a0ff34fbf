//! The `prox-mc run` figures: settling-time ECDFs, steady-peak histograms, paired
//! AFT-against-PD-H-infinity scatters, the sensitivity chart with the scatters of its
//! strongest parameters, and (from `success`) the settled fractions against one parameter.
//!
//! Every figure is drawn from [`CampaignData`] (the key metrics of every run, read back
//! from runs.parquet) and [`Sensitivity`]. Scatter plots draw at most [`MAX_POINTS`]
//! runs per panel: above that, every k-th run (runs are independent draws, so this is a
//! uniform subsample), and the panel title says so. Curves and histograms use every run.

use super::draw::{DrawResult, Drawn, Figure, PD_COLOUR, band_text, colour, legend, write_figure};
use crate::control::ControllerKind;
use crate::output::{OutputDir, OutputError, ParquetColumns};
use crate::sensitivity::{CampaignData, KEY_METRIC_SHORT, KEY_METRICS, Sensitivity};
use crate::sim::ERROR_NAMES;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Scatter panels draw at most this many runs (every k-th run above it).
pub const MAX_POINTS: usize = 5000;

/// The figure stems of `prox-mc run` (each as .png and .svg).
pub const CAMPAIGN_FIGURES: [&str; 8] = [
    "fig_settle_ecdf",
    "fig_steady_peak",
    "fig_paired_settle",
    "fig_paired_peak",
    "fig_sensitivity",
    "fig_sensitivity_top",
    super::success::SUCCESS_FIGURE,
    super::safety::CLOSEST_FIGURE,
];

/// What the campaign figures are drawn from.
pub struct CampaignFigures<'a> {
    pub data: &'a CampaignData,
    pub sensitivity: &'a Sensitivity,
    /// runs.parquet, for the top parameters' values
    pub runs: &'a ParquetColumns,
    pub bands: [f64; 4],
    pub horizon_s: f64,
    /// `campaign.success_parameter`: the parameter of `fig_success_vs_parameter` (`None`:
    /// the strongest)
    pub success_parameter: Option<&'a str>,
}

const UNITS: [&str; 4] = crate::sim::ERROR_UNITS;

fn key(name: &str) -> usize {
    KEY_METRICS.iter().position(|m| *m == name).expect("a key metric")
}

fn pct(k: usize, n: usize) -> f64 {
    if n == 0 { 0.0 } else { 100.0 * k as f64 / n as f64 }
}

/// `(lo, hi)` padded by 5%, or a unit range around a constant.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { (hi - lo) * 0.05 } else { 0.5 };
    (lo - pad, hi + pad)
}

fn finite_range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        v.filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    padded(lo, hi)
}

/// Label of a log10 axis tick: the value it stands for.
fn pow10_label(v: &f64) -> String {
    format!("{:.1e}", 10f64.powf(*v))
}

/// The stride that keeps a panel at [`MAX_POINTS`], and the note that says so.
fn thinning(n: usize) -> (usize, String) {
    let k = n.div_ceil(MAX_POINTS).max(1);
    let note = if k > 1 { format!(" (every {k}th of {n} runs shown)") } else { String::new() };
    (k, note)
}

/// Settling-time empirical CDFs, one panel per error: the fraction of all runs settled
/// by t. A curve ends below 1 by the runs that never settled (or did not complete).
struct EcdfFigure<'a>(&'a CampaignFigures<'a>);

impl Figure for EcdfFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let f = self.0;
        let d = f.data;
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 2));
        for (i, area) in panels.iter().enumerate() {
            let e = ERROR_NAMES[i];
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{e}: settling time into the band {}{}", band_text(f.bands[i], UNITS[i]), d.scope()),
                    ("sans-serif", 22),
                )
                .margin(12)
                .margin_right(30)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..f.horizon_s, 0.0..1.38)?;
            chart
                .configure_mesh()
                .x_desc(format!("{e} settling time [s]"))
                .y_desc("fraction of runs settled")
                .y_labels(8)
                .y_label_formatter(&|y| if *y <= 1.0 + 1e-9 { format!("{y:.1}") } else { String::new() })
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 19))
                .draw()?;
            for (c, kind) in d.controllers.iter().enumerate() {
                let mut v: Vec<f64> =
                    d.values[c][key(&format!("{e}_settle_s"))].iter().copied().filter(|x| !x.is_nan()).collect();
                v.sort_by(f64::total_cmp);
                let n = d.n;
                let mut pts = Vec::with_capacity(2 * v.len() + 2);
                pts.push((0.0, 0.0));
                for (k, x) in v.iter().enumerate() {
                    pts.push((*x, k as f64 / n as f64));
                    pts.push((*x, (k + 1) as f64 / n as f64));
                }
                pts.push((f.horizon_s, v.len() as f64 / n as f64));
                let failed = d.completed[c].iter().filter(|ok| !**ok).count();
                let never = n - v.len() - failed.min(n - v.len());
                let col = colour(*kind);
                let label = format!(
                    "{}: {:.1}% settled; missing {:.1}% = {never} never settled{}",
                    kind.label(),
                    pct(v.len(), n),
                    pct(n - v.len(), n),
                    if failed > 0 { format!(" + {failed} failed") } else { String::new() }
                );
                chart
                    .draw_series(LineSeries::new(pts, col.stroke_width(3)))?
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(3)));
            }
            chart.draw_series(DashedLineSeries::new([(0.0, 1.0), (f.horizon_s, 1.0)], 8, 6, BLACK.stroke_width(1)))?;
            legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        Ok(())
    }
}

/// Histograms of log10 steady-state peaks, one panel per error, the band dashed.
struct PeakHistogramFigure<'a>(&'a CampaignFigures<'a>);

const BINS: usize = 40;

impl Figure for PeakHistogramFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let f = self.0;
        let d = f.data;
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 2));
        for (i, area) in panels.iter().enumerate() {
            let e = ERROR_NAMES[i];
            let k = key(&format!("{e}_steady_peak"));
            let logs: Vec<Vec<f64>> = (0..d.controllers.len())
                .map(|c| d.values[c][k].iter().filter(|x| **x > 0.0 && x.is_finite()).map(|x| x.log10()).collect())
                .collect();
            let band = f.bands[i].log10();
            let (lo, hi) = finite_range(logs.iter().flatten().copied().chain([band]));
            let width = (hi - lo) / BINS as f64;
            let counts: Vec<Vec<f64>> = logs
                .iter()
                .map(|v| {
                    let mut h = vec![0.0; BINS];
                    for x in v {
                        h[(((x - lo) / width) as usize).min(BINS - 1)] += 1.0 / d.n as f64;
                    }
                    h
                })
                .collect();
            // headroom above the tallest bar for the legend, which stays clear of every bar
            let top = counts.iter().flatten().fold(0.0f64, |m, x| m.max(*x)).max(1e-3) * 1.6;
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{e}: steady-state peak over the final window{}", d.scope()), ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(lo..hi, 0.0..top)?;
            chart
                .configure_mesh()
                .x_desc(format!("{e} steady peak max_i |{e}_i| [{}] (log scale)", UNITS[i]))
                .y_desc("fraction of runs per bin")
                .x_label_formatter(&pow10_label)
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 19))
                .draw()?;
            for (c, kind) in d.controllers.iter().enumerate() {
                let col = colour(*kind);
                let bars = counts[c].iter().enumerate().map(|(b, h)| {
                    let x0 = lo + b as f64 * width;
                    Rectangle::new([(x0, 0.0), (x0 + width, *h)], col.mix(0.25).filled())
                });
                chart.draw_series(bars)?;
                let mut outline = vec![(lo, 0.0)];
                for (b, h) in counts[c].iter().enumerate() {
                    let x0 = lo + b as f64 * width;
                    outline.extend([(x0, *h), (x0 + width, *h)]);
                }
                outline.push((hi, 0.0));
                let missing = d.n - logs[c].len();
                let label = format!(
                    "{} ({} runs{})",
                    kind.label(),
                    logs[c].len(),
                    if missing > 0 { format!("; {missing} did not complete") } else { String::new() }
                );
                chart
                    .draw_series(LineSeries::new(outline, col.stroke_width(2)))?
                    .label(label)
                    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], col.mix(0.5).filled()));
            }
            chart
                .draw_series(DashedLineSeries::new([(band, 0.0), (band, top)], 8, 6, BLACK.stroke_width(2)))?
                .label(format!("band {}", band_text(f.bands[i], UNITS[i])))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2)));
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// Paired scatter of one metric per error: PD-H-infinity (x) against AFT (y) on the same
/// scenario, the diagonal dashed. Below the diagonal AFT is better (AFT's colour), above it
/// PD-H-infinity (its colour), on it a tie (grey). For settling times, a run that never
/// settled is drawn on the "never" line beyond the horizon.
struct PairedFigure<'a> {
    f: &'a CampaignFigures<'a>,
    /// settling times (linear axes) or steady peaks (log axes)
    settle: bool,
}

impl Figure for PairedFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (f, d) = (self.f, self.f.data);
        let (ia, ip) = (pair_index(d, ControllerKind::Aft), pair_index(d, ControllerKind::PdHinf));
        let (Some(ia), Some(ip)) = (ia, ip) else { return Ok(()) };
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 2));
        let never = f.horizon_s * 1.08;
        for (i, area) in panels.iter().enumerate() {
            let e = ERROR_NAMES[i];
            let metric = if self.settle { format!("{e}_settle_s") } else { format!("{e}_steady_peak") };
            let k = key(&metric);
            let map =
                |x: f64| -> f64 { if self.settle { if x.is_nan() { never } else { x } } else { x.max(1e-12).log10() } };
            let both: Vec<usize> = (0..d.n).filter(|&r| d.completed[ia][r] && d.completed[ip][r]).collect();
            // who is better, on the raw values with no value as +inf, as paired.parquet's
            // aft_better_fraction counts: 0 AFT, 1 PD-H-infinity, 2 a tie
            let raw = |c: usize, r: usize| {
                let v = d.values[c][k][r];
                if v.is_nan() { f64::INFINITY } else { v }
            };
            let class = |r: usize| match raw(ia, r).total_cmp(&raw(ip, r)) {
                std::cmp::Ordering::Less => 0,
                std::cmp::Ordering::Greater => 1,
                std::cmp::Ordering::Equal => 2,
            };
            let mut counts = [0usize; 3];
            for &r in &both {
                counts[class(r)] += 1;
            }
            let [aft, pd, ties] = counts;
            let (stride, note) = thinning(both.len());
            let pts: Vec<((f64, f64), usize)> = both
                .iter()
                .step_by(stride)
                .map(|&r| ((map(d.values[ip][k][r]), map(d.values[ia][k][r])), class(r)))
                .collect();
            let (lo, hi) = if self.settle {
                (0.0, f.horizon_s * 1.12)
            } else {
                finite_range(pts.iter().flat_map(|((x, y), _)| [*x, *y]))
            };
            let unit = UNITS[i];
            let title = format!("{metric}: same scenario, PD-H∞ against AFT{note}");
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d(lo..hi, lo..hi)?;
            let (xd, yd) = if self.settle {
                (format!("PD-H∞ {e} settling time [s]"), format!("AFT {e} settling time [s]"))
            } else {
                (format!("PD-H∞ {e} steady peak [{unit}] (log)"), format!("AFT {e} steady peak [{unit}] (log)"))
            };
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(xd).y_desc(yd).label_style(("sans-serif", 16)).axis_desc_style(("sans-serif", 18));
            if !self.settle {
                mesh.x_label_formatter(&pow10_label).y_label_formatter(&pow10_label);
            }
            mesh.draw()?;
            let groups = [
                (AFT_BETTER, format!("AFT better: {:.1}% of {} pairs", pct(aft, both.len()), both.len())),
                (PD_BETTER, format!("PD-H∞ better: {:.1}%", pct(pd, both.len()))),
                (TIE, format!("tie: {:.1}%", pct(ties, both.len()))),
            ];
            for (g, (col, label)) in groups.into_iter().enumerate() {
                let sel = pts.iter().filter(move |(_, c)| *c == g);
                chart
                    .draw_series(sel.map(|(p, _)| Circle::new(*p, 3, col.mix(0.55).filled())))?
                    .label(label)
                    .legend(move |(x, y)| Circle::new((x + 12, y), 5, col.filled()));
            }
            chart
                .draw_series(DashedLineSeries::new([(lo, lo), (hi, hi)], 8, 6, BLACK.stroke_width(1)))?
                .label("diagonal: equal")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(1)));
            if self.settle {
                let grey = RGBColor(120, 120, 120);
                chart.draw_series(DashedLineSeries::new(
                    [(lo, f.horizon_s), (hi, f.horizon_s)],
                    4,
                    4,
                    grey.stroke_width(1),
                ))?;
                chart.draw_series(DashedLineSeries::new(
                    [(f.horizon_s, lo), (f.horizon_s, hi)],
                    4,
                    4,
                    grey.stroke_width(1),
                ))?;
                chart.draw_series([Text::new(
                    "never settled",
                    (f.horizon_s * 0.80, never),
                    ("sans-serif", 15).into_font(),
                )])?;
            }
            legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        Ok(())
    }
}

const AFT_BETTER: RGBColor = super::draw::AFT_COLOUR;
const PD_BETTER: RGBColor = PD_COLOUR;
const TIE: RGBColor = RGBColor(140, 140, 140);

fn pair_index(d: &CampaignData, kind: ControllerKind) -> Option<usize> {
    d.controllers.iter().position(|k| *k == kind)
}

/// Diverging colour of a correlation: purple (-1), white (0), green (+1), ColorBrewer
/// PRGn, which stays distinguishable under the common colour-vision deficiencies.
fn rho_colour(rho: f64) -> RGBColor {
    let (neg, pos) = ((118.0, 42.0, 131.0), (27.0, 120.0, 55.0));
    let t = rho.abs().min(1.0);
    let end = if rho < 0.0 { neg } else { pos };
    let mix = |a: f64| (255.0 + (a - 255.0) * t) as u8;
    RGBColor(mix(end.0), mix(end.1), mix(end.2))
}

/// The sensitivity chart: the strongest parameters (rows, sorted by their largest |rho|)
/// against every key metric of every controller (columns), each cell coloured by
/// Spearman's rho and labelled with it.
struct SensitivityFigure<'a>(&'a CampaignFigures<'a>);

/// Rows of the sensitivity chart.
const TOP_PARAMETERS: usize = 15;

impl Figure for SensitivityFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let s = self.0.sensitivity;
        root.fill(&WHITE)?;
        let (w, h) = root.dim_in_pixel();
        let (w, h) = (w as i32, h as i32);
        let (left, top, bottom, right) = (360, 175, 70, 20);
        let rows = s.rows.len().min(TOP_PARAMETERS);
        let cols = s.columns.len();
        let title = format!(
            "Sensitivity: Spearman rank correlation of each sampled parameter with each metric ({} runs{}; the {rows} strongest of {} varying parameters)",
            s.n,
            if self.0.data.n < self.0.data.total {
                format!(", the first of {}", self.0.data.total)
            } else {
                String::new()
            },
            s.rows.len()
        );
        root.draw(&Text::new(title, (20, 12), ("sans-serif", 21).into_font()))?;
        if rows == 0 || cols == 0 {
            root.draw(&Text::new("no parameter varies", (left, top), ("sans-serif", 20).into_font()))?;
            return Ok(());
        }
        let cw = (w - left - right) / cols as i32;
        let ch = ((h - top - bottom) / rows as i32).min(60);
        let group = KEY_METRICS.len() as i32;
        // controller headers over their column groups, in their colours
        for (g, kind) in s.columns.iter().map(|c| c.0).step_by(KEY_METRICS.len()).enumerate() {
            let x0 = left + g as i32 * group * cw;
            root.draw(&Rectangle::new([(x0 + 2, 44), (x0 + group * cw - 2, 52)], colour(kind).filled()))?;
            let font = ("sans-serif", 22).into_font().style(FontStyle::Bold).color(&colour(kind));
            root.draw(&Text::new(kind.label(), (x0 + group * cw / 2 - 30, 58), font))?;
        }
        // the colour scale of rho, under the title at the left
        let (bx0, bx1, by) = (20, 300, 70);
        for x in bx0..bx1 {
            let rho = -1.0 + 2.0 * f64::from(x - bx0) / f64::from(bx1 - bx0);
            root.draw(&Rectangle::new([(x, by), (x + 1, by + 18)], rho_colour(rho).filled()))?;
        }
        root.draw(&Rectangle::new([(bx0, by), (bx1, by + 18)], BLACK))?;
        let small = ("sans-serif", 16).into_font();
        for (label, at, dx) in [("-1", 0.0, -8), ("0", 0.5, -4), ("+1", 1.0, -10)] {
            let x = bx0 + (at * f64::from(bx1 - bx0)) as i32 + dx;
            root.draw(&Text::new(label, (x, by + 24), small.clone()))?;
        }
        root.draw(&Text::new("Spearman rho", (bx0 + 90, by - 22), small))?;
        let vertical = ("sans-serif", 17).into_font().transform(FontTransform::Rotate270);
        for (j, &(_, k)) in s.columns.iter().enumerate() {
            let x = left + j as i32 * cw + cw / 2 - 9;
            root.draw(&Text::new(KEY_METRIC_SHORT[k], (x, top - 8), vertical.clone()))?;
        }
        let noise = s.noise_level();
        for (r, row) in s.rows.iter().take(rows).enumerate() {
            let y0 = top + r as i32 * ch;
            let name = if row.derived { format!("{} *", row.name) } else { row.name.clone() };
            let label = if row.unit.is_empty() { name } else { format!("{name} [{}]", row.unit) };
            root.draw(&Text::new(label, (10, y0 + ch / 2 - 9), ("sans-serif", 16).into_font()))?;
            for (j, rho) in row.rho.iter().enumerate() {
                let x0 = left + j as i32 * cw;
                // a correlation indistinguishable from 0 is drawn pale, with grey text;
                // otherwise the ink follows the fill's luminance
                let fill = match rho {
                    Some(v) if v.abs() < noise => rho_colour(v * 0.3),
                    Some(v) => rho_colour(*v),
                    None => WHITE,
                };
                root.draw(&Rectangle::new([(x0, y0), (x0 + cw, y0 + ch)], fill.filled()))?;
                root.draw(&Rectangle::new([(x0, y0), (x0 + cw, y0 + ch)], RGBColor(200, 200, 200)))?;
                let luminance = 0.2126 * f64::from(fill.0) + 0.7152 * f64::from(fill.1) + 0.0722 * f64::from(fill.2);
                let (text, ink) = match rho {
                    Some(v) if v.abs() < noise => (format!("{v:.2}"), RGBColor(120, 120, 120)),
                    Some(v) if luminance < 140.0 => (format!("{v:.2}"), WHITE),
                    Some(v) => (format!("{v:.2}"), BLACK),
                    None => ("-".into(), RGBColor(120, 120, 120)),
                };
                root.draw(&Text::new(
                    text,
                    (x0 + cw / 2 - 18, y0 + ch / 2 - 9),
                    ("sans-serif", 16).into_font().color(&ink),
                ))?;
            }
        }
        // the group separator
        for g in 1..(cols as i32 / group) {
            let x = left + g * group * cw;
            root.draw(&PathElement::new(vec![(x, top - 130), (x, top + rows as i32 * ch)], BLACK.stroke_width(3)))?;
        }
        let foot = format!(
            "rho > 0: a larger parameter gives a larger (worse) metric; unsettled and failed runs rank worst. Pale: |rho| < {noise:.3}, not distinguishable from 0 at 5% (per cell: of many cells, about 5% pass by chance). * derived."
        );
        root.draw(&Text::new(foot, (10, h - bottom + 20), ("sans-serif", 16).into_font()))?;
        Ok(())
    }
}

/// One scatter panel of the top-parameter figure: a parameter against one metric, both
/// controllers.
struct TopPanel {
    parameter: String,
    unit: &'static str,
    metric: usize,
    values: Vec<f64>,
    rho: Vec<(ControllerKind, Option<f64>)>,
}

/// Scatter plots of the strongest parameters against their most affected metric, both
/// controllers; a settling time that never settled is drawn on the "never" line.
struct TopFigure<'a> {
    f: &'a CampaignFigures<'a>,
    panels: Vec<TopPanel>,
}

impl Figure for TopFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (f, d) = (self.f, self.f.data);
        root.fill(&WHITE)?;
        let areas = root.split_evenly((2, 2));
        let never = f.horizon_s * 1.08;
        for (area, p) in areas.iter().zip(&self.panels) {
            let metric = KEY_METRICS[p.metric];
            let settle = metric.ends_with("_settle_s");
            let map =
                |y: f64| -> f64 { if settle { if y.is_nan() { never } else { y } } else { y.max(1e-12).log10() } };
            let (x_lo, x_hi) = finite_range(p.values.iter().copied());
            let runs: Vec<usize> = (0..d.n).filter(|&r| p.values[r].is_finite()).collect();
            let (stride, note) = thinning(runs.len());
            let series: Vec<(ControllerKind, Vec<(f64, f64)>)> = d
                .controllers
                .iter()
                .enumerate()
                .map(|(c, kind)| {
                    let pts = runs
                        .iter()
                        .step_by(stride)
                        .filter(|&&r| d.completed[c][r] || settle)
                        .map(|&r| (p.values[r], map(d.values[c][p.metric][r])))
                        .collect();
                    (*kind, pts)
                })
                .collect();
            let (y_lo, y_hi) = if settle {
                (0.0, f.horizon_s * 1.12)
            } else {
                finite_range(series.iter().flat_map(|s| s.1.iter().map(|q| q.1)))
            };
            let rho: Vec<String> = p
                .rho
                .iter()
                .map(|(k, r)| format!("{} {}", k.label(), r.map_or("-".into(), |v| format!("{v:+.2}"))))
                .collect();
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{} vs {metric}: rho {}{note}", p.parameter, rho.join(", ")), ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
            let unit = if settle { "s".to_string() } else { metric_unit(metric).to_string() };
            let x_desc = if p.unit.is_empty() { p.parameter.clone() } else { format!("{} [{}]", p.parameter, p.unit) };
            let y_desc = format!("{metric} [{unit}]{}", if settle { "" } else { " (log)" });
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(x_desc).y_desc(y_desc).label_style(("sans-serif", 16)).axis_desc_style(("sans-serif", 18));
            if !settle {
                mesh.y_label_formatter(&pow10_label);
            }
            mesh.draw()?;
            for (kind, pts) in &series {
                let col = colour(*kind);
                chart
                    .draw_series(pts.iter().map(|q| Circle::new(*q, 3, col.mix(0.45).filled())))?
                    .label(kind.label())
                    .legend(move |(x, y)| Circle::new((x + 12, y), 5, col.filled()));
            }
            if settle {
                let grey = RGBColor(120, 120, 120);
                chart.draw_series(DashedLineSeries::new(
                    [(x_lo, f.horizon_s), (x_hi, f.horizon_s)],
                    4,
                    4,
                    grey.stroke_width(1),
                ))?;
                chart.draw_series([Text::new("never settled", (x_lo, never), ("sans-serif", 15).into_font())])?;
            }
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// The unit of a key metric's values.
fn metric_unit(metric: &str) -> &'static str {
    match metric {
        "force_impulse_ns" => "N s",
        "torque_impulse_nms" => "N m s",
        m => ERROR_NAMES.iter().position(|e| m.starts_with(e)).map_or("", |i| UNITS[i]),
    }
}

/// Draw the campaign figures into `dir`. The paired figures need both controllers;
/// `fig_success_vs_parameter` a varying parameter and at least
/// `success::MIN_SUCCESS_RUNS` drawn runs.
pub fn campaign_figures(dir: &OutputDir, f: &CampaignFigures) -> Result<Vec<Drawn>, OutputError> {
    let scope = f.data.scope();
    let caption = |text: &str| if scope.is_empty() { text.to_string() } else { format!("{text} Drawn from{scope}.") };
    let mut drawn = Vec::new();
    let ecdf = "Empirical CDFs of each error's settling time (fraction of all runs settled by t). The gap between a curve's end and 1 is the runs that never settled within the horizon, or did not complete; the legend states it.";
    drawn.push(write_figure(dir, CAMPAIGN_FIGURES[0], caption(ecdf), &EcdfFigure(f))?);
    let hist = "Histograms of each error's steady-state peak (max_i |e_i| over the final window), log scale, as a fraction of runs per bin; the settling band dashed.";
    drawn.push(write_figure(dir, CAMPAIGN_FIGURES[1], caption(hist), &PeakHistogramFigure(f))?);
    let both =
        pair_index(f.data, ControllerKind::Aft).is_some() && pair_index(f.data, ControllerKind::PdHinf).is_some();
    if both {
        let paired = "Paired comparison on the same scenario (common random numbers): PD-H∞ on x, AFT on y. Below the diagonal AFT is better (blue), above it PD-H∞ (vermillion); runs where either controller failed are left out.";
        let settle = caption(&format!(
            "Settling times. {paired} Runs that never settled sit on the 'never settled' line beyond the horizon."
        ));
        drawn.push(write_figure(dir, CAMPAIGN_FIGURES[2], settle, &PairedFigure { f, settle: true })?);
        let peak = caption(&format!("Steady-state peaks (log-log). {paired}"));
        drawn.push(write_figure(dir, CAMPAIGN_FIGURES[3], peak, &PairedFigure { f, settle: false })?);
    }
    let sens = format!(
        "Spearman rank correlation of each sampled parameter with each key metric, per controller, the {TOP_PARAMETERS} strongest parameters sorted by their largest |rho|. The full table is sensitivity.parquet."
    );
    drawn.push(write_figure(dir, CAMPAIGN_FIGURES[4], caption(&sens), &SensitivityFigure(f))?);
    let panels = top_panels(f)?;
    if !panels.is_empty() {
        let top = caption("The strongest parameters against the metric each affects most, both controllers.");
        drawn.push(write_figure(dir, CAMPAIGN_FIGURES[5], top, &TopFigure { f, panels })?);
    }
    let success = super::success::success_figure(dir, f.data, f.sensitivity, f.runs, f.success_parameter, f.bands)?;
    drawn.extend(success);
    drawn.extend(super::safety::closest_figure(dir, f.data, f.runs)?);
    Ok(drawn)
}

/// The four strongest parameters, each with the metric of its largest |rho|.
fn top_panels(f: &CampaignFigures) -> Result<Vec<TopPanel>, OutputError> {
    let s = f.sensitivity;
    let mut panels = Vec::new();
    for row in s.rows.iter().take(4) {
        let best =
            row.rho.iter().enumerate().filter_map(|(j, r)| r.map(|r| (j, r.abs()))).max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((j, _)) = best else { continue };
        let metric = s.columns[j].1;
        let rho =
            s.columns.iter().zip(&row.rho).filter(|((_, k), _)| *k == metric).map(|((c, _), r)| (*c, *r)).collect();
        let values = f.data.parameter(f.runs, &row.name).map_err(|e| f.runs.error(e))?;
        panels.push(TopPanel { parameter: row.name.clone(), unit: row.unit, metric, values, rho });
    }
    Ok(panels)
}
