//! `fig_success_vs_parameter`: how often each error settles, against one sampled parameter.
//!
//! The runs whose scenario was drawn are sorted by the parameter and cut into equal-count
//! (quantile) bins. Per bin, controller and error the figure plots the fraction of the
//! bin's runs whose error settled within the horizon, with its Wilson 95% score interval
//! (`summary::wilson`, the interval of summary.parquet's `settled_lo95`/`settled_hi95`).
//! The denominator is every run of the bin, so a run that did not complete counts as not
//! settled, as in summary.parquet's `settled_fraction`. A bin never splits runs of equal
//! parameter value (a `choice` parameter gets at most one bin per value), so bins hold
//! unequal counts where values tie.
//!
//! The parameter is `campaign.success_parameter` or, without one, the top row of
//! [`Sensitivity::rows`] (the strongest rank correlation with any key metric). The
//! statistics are [`success_bins`], a pure function of the runs' key metrics and the
//! parameter's values, so they are tested without drawing.

use super::draw::{DrawResult, Drawn, Figure, band_text, colour, range, write_figure};
use crate::control::ControllerKind;
use crate::output::{OutputDir, OutputError, ParquetColumns};
use crate::sensitivity::{CampaignData, ColumnsError, DERIVED, KEY_METRICS, Sensitivity, param_unit};
use crate::sim::{ERROR_NAMES, ERROR_UNITS};
use crate::summary::wilson;
use plotters::coord::Shift;
use plotters::prelude::*;
use polars::prelude::PolarsError;

/// The figure's stem (written as .png and .svg).
pub const SUCCESS_FIGURE: &str = "fig_success_vs_parameter";

/// Fewer drawn runs than this: no figure (a handful of runs per bin says nothing).
pub const MIN_SUCCESS_RUNS: usize = 20;

/// The most bins the figure cuts the runs into.
pub const SUCCESS_BINS: usize = 10;

/// The fewest runs per bin [`bin_count`] aims for.
const MIN_BIN_RUNS: usize = 5;

/// Why the figure shows its parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// named by `campaign.success_parameter`
    Campaign,
    /// the top row of [`Sensitivity::rows`]: the strongest rank correlation
    Strongest,
}

/// The parameter the figure bins the runs by.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessParameter {
    /// a `p_*` column of runs.parquet or one of [`DERIVED`]
    pub name: String,
    /// its unit ("" when the name carries none)
    pub unit: &'static str,
    pub choice: Choice,
}

impl SuccessParameter {
    /// The axis label: the name with its unit in brackets.
    pub fn label(&self) -> String {
        if self.unit.is_empty() { self.name.clone() } else { format!("{} [{}]", self.name, self.unit) }
    }
}

/// The figure's parameter: `chosen` (`campaign.success_parameter`) when given, else the
/// strongest parameter of `s`. `None` when `chosen` is neither a `p_*` column name nor a
/// derived parameter, or (without `chosen`) nothing varies. Any `p_*` name is taken as a
/// column: the hardware sections add columns by campaign, and the config has checked the
/// name against the campaign's (a name runs.parquet lacks skips the figure, see
/// [`success_figure`]).
pub fn success_parameter(chosen: Option<&str>, s: &Sensitivity) -> Option<SuccessParameter> {
    let Some(name) = chosen else {
        let top = s.rows.first()?;
        return Some(SuccessParameter { name: top.name.clone(), unit: top.unit, choice: Choice::Strongest });
    };
    let unit = match DERIVED.iter().find(|(d, _)| *d == name) {
        Some((_, unit)) => *unit,
        None if name.starts_with("p_") => param_unit(name),
        None => return None,
    };
    Some(SuccessParameter { name: name.to_string(), unit, choice: Choice::Campaign })
}

/// One bin of the parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessBin {
    /// [parameter unit] the smallest value in the bin
    pub lo: f64,
    /// [parameter unit] the median of the bin's values, where its point is drawn
    pub median: f64,
    /// [parameter unit] the largest value in the bin
    pub hi: f64,
    /// runs in the bin (every one drawn): the denominator of its fractions
    pub n: usize,
    /// `settled[c][e]`: runs of the bin in which controller `c` (in
    /// `CampaignData::controllers` order) ended `ok` and error `e` (in `ERROR_NAMES`
    /// order) settled
    pub settled: Vec<[usize; 4]>,
}

impl SuccessBin {
    /// Controller `c`'s settled fraction of error `e` with its Wilson 95% interval:
    /// (fraction, lower, upper).
    pub fn fraction(&self, c: usize, e: usize) -> (f64, f64, f64) {
        wilson(self.settled[c][e] as f64, self.n as f64)
    }
}

/// How many bins `runs` drawn runs are cut into: [`SUCCESS_BINS`], fewer so that a bin
/// holds at least five runs.
pub fn bin_count(runs: usize) -> usize {
    (runs / MIN_BIN_RUNS).clamp(1, SUCCESS_BINS)
}

/// The drawn runs of `data` in up to `bins` equal-count bins of the parameter `x`
/// (`x[i]` of run `i`, NaN where its scenario was not drawn, as
/// `CampaignData::parameter` gives it), in increasing order of `x`, each with its settled
/// counts. The cut after bin b is at run round((b + 1) m / bins) of the m sorted runs,
/// moved to the nearer end of a run of equal values it would split; cuts that coincide
/// merge. `None` with fewer than [`MIN_SUCCESS_RUNS`] drawn runs, a drawn run without a
/// finite value, or a parameter that does not vary.
pub fn success_bins(data: &CampaignData, x: &[f64], bins: usize) -> Option<Vec<SuccessBin>> {
    assert_eq!(x.len(), data.n, "one value per run");
    let mut order: Vec<usize> = (0..data.n).filter(|&i| data.drawn[i]).collect();
    if order.len() < MIN_SUCCESS_RUNS || bins == 0 || order.iter().any(|&i| !x[i].is_finite()) {
        return None;
    }
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]).then(a.cmp(&b)));
    let m = order.len();
    if x[order[0]] == x[order[m - 1]] {
        return None;
    }
    let mut starts = vec![0];
    for b in 1..bins {
        let cut = (b * m + bins / 2) / bins;
        if cut == 0 || cut >= m {
            continue;
        }
        let v = x[order[cut]];
        let (first, past) = (order.partition_point(|&i| x[i] < v), order.partition_point(|&i| x[i] <= v));
        let nearer = if cut - first <= past - cut { [first, past] } else { [past, first] };
        let last = *starts.last().expect("starts at 0");
        if let Some(c) = nearer.into_iter().find(|&c| c > last && c < m) {
            starts.push(c);
        }
    }
    starts.push(m);
    let keys: [usize; 4] = std::array::from_fn(|e| {
        let name = format!("{}_settle_s", ERROR_NAMES[e]);
        KEY_METRICS.iter().position(|k| *k == name).expect("settling times are key metrics")
    });
    let bins = starts
        .windows(2)
        .map(|w| {
            let runs = &order[w[0]..w[1]];
            let n = runs.len();
            let median = if n % 2 == 1 { x[runs[n / 2]] } else { 0.5 * (x[runs[n / 2 - 1]] + x[runs[n / 2]]) };
            let settled = (0..data.controllers.len())
                .map(|c| {
                    std::array::from_fn(|e| {
                        let v = &data.values[c][keys[e]];
                        runs.iter().filter(|&&i| data.completed[c][i] && !v[i].is_nan()).count()
                    })
                })
                .collect();
            SuccessBin { lo: x[runs[0]], median, hi: x[runs[n - 1]], n, settled }
        })
        .collect();
    Some(bins)
}

/// The settled fractions of the four errors against the parameter, one panel per error,
/// every controller with its Wilson band; the legend is in the header, off the data.
struct SuccessFigure<'a> {
    data: &'a CampaignData,
    parameter: &'a SuccessParameter,
    bins: &'a [SuccessBin],
    bands: [f64; 4],
}

/// Height of the header (title and legend) [px].
const HEADER_PX: u32 = 96;

/// "10 equal-count bins of 20 runs", or where tied values made the counts unequal
/// "3 quantile bins of 18-22 runs (equal values kept together)".
fn binning(bins: &[SuccessBin]) -> String {
    let (lo, hi) = bins.iter().fold((usize::MAX, 0), |(a, b), bin| (a.min(bin.n), b.max(bin.n)));
    let runs = if lo == hi { format!("{lo}") } else { format!("{lo}-{hi}") };
    if hi - lo <= 1 {
        format!("{} equal-count bins of {runs} runs", bins.len())
    } else {
        format!("{} quantile bins of {runs} runs (equal values kept together)", bins.len())
    }
}

impl Figure for SuccessFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (d, p, bins) = (self.data, self.parameter, self.bins);
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(HEADER_PX);
        let runs: usize = bins.iter().map(|b| b.n).sum();
        let title =
            format!("Settled fraction against {}: {runs} drawn runs{} in {}", p.label(), d.scope(), binning(bins));
        head.draw(&Text::new(title, (20, 10), ("sans-serif", 24).into_font()))?;
        let mut x = 20;
        let y = 58;
        for kind in &d.controllers {
            let col = colour(*kind);
            head.draw(&Rectangle::new([(x, y - 11), (x + 44, y + 11)], col.mix(0.2).filled()))?;
            match kind {
                ControllerKind::Aft => {
                    head.draw(&PathElement::new(vec![(x, y), (x + 44, y)], col.stroke_width(3)))?;
                    head.draw(&Circle::new((x + 22, y), 6, col.filled()))?;
                }
                ControllerKind::PdHinf => {
                    for x0 in [x, x + 30] {
                        head.draw(&PathElement::new(vec![(x0, y), (x0 + 14, y)], col.stroke_width(3)))?;
                    }
                    head.draw(&TriangleMarker::new((x + 22, y), 7, col.filled()))?;
                }
            }
            let font = ("sans-serif", 20).into_font().style(FontStyle::Bold).color(&col);
            head.draw(&Text::new(kind.label(), (x + 54, y - 11), font))?;
            x += 180;
        }
        let key = "points: settled fraction of each bin (at its median); shaded: Wilson 95% interval; grey dashes: bin edges; not completed = not settled";
        head.draw(&Text::new(key, (x, y - 10), ("sans-serif", 18).into_font()))?;

        let (x_lo, x_hi) = range(bins.iter().flat_map(|b| [b.lo, b.hi]));
        let edges: Vec<f64> = bins.windows(2).map(|w| 0.5 * (w[0].hi + w[1].lo)).collect();
        let grey = RGBColor(110, 110, 110);
        for (i, area) in body.split_evenly((2, 2)).iter().enumerate() {
            let e = ERROR_NAMES[i];
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!(
                        "{e}: settled into the band {} within the horizon",
                        band_text(self.bands[i], ERROR_UNITS[i])
                    ),
                    ("sans-serif", 20),
                )
                .margin(12)
                .margin_right(30)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(x_lo..x_hi, -0.03..1.05)?;
            chart
                .configure_mesh()
                .x_desc(p.label())
                .y_desc(format!("fraction {e} settled"))
                .y_labels(12)
                .y_label_formatter(&|v| {
                    if (-1e-9..=1.0 + 1e-9).contains(v) { format!("{v:.1}") } else { String::new() }
                })
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 19))
                .light_line_style(TRANSPARENT)
                .draw()?;
            for &edge in &edges {
                chart.draw_series(DashedLineSeries::new([(edge, 0.0), (edge, 1.0)], 3, 5, grey.stroke_width(1)))?;
            }
            // per controller, per bin: (median, (fraction, lower, upper))
            let stats: Vec<Vec<_>> =
                (0..d.controllers.len()).map(|c| bins.iter().map(|b| (b.median, b.fraction(c, i))).collect()).collect();
            // every band before any line, so that no band washes out a line
            for (kind, s) in d.controllers.iter().zip(&stats) {
                let band: Vec<(f64, f64)> =
                    s.iter().map(|(m, w)| (*m, w.1)).chain(s.iter().rev().map(|(m, w)| (*m, w.2))).collect();
                chart.draw_series([Polygon::new(band, colour(*kind).mix(0.18).filled())])?;
            }
            // AFT solid with circles, PD-H-infinity dashed with triangles: told apart
            // where the lines coincide (both at 1) and without colour
            for (kind, s) in d.controllers.iter().zip(&stats) {
                let col = colour(*kind);
                let line = s.iter().map(|(m, w)| (*m, w.0));
                match kind {
                    ControllerKind::Aft => {
                        chart.draw_series(LineSeries::new(line, col.stroke_width(3)))?;
                        chart.draw_series(s.iter().map(|(m, w)| Circle::new((*m, w.0), 6, col.filled())))?;
                    }
                    ControllerKind::PdHinf => {
                        chart.draw_series(DashedLineSeries::new(line, 10, 6, col.stroke_width(3)))?;
                        chart.draw_series(s.iter().map(|(m, w)| TriangleMarker::new((*m, w.0), 7, col.filled())))?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The caption of the report.
fn caption(p: &SuccessParameter, data: &CampaignData, bins: &[SuccessBin]) -> String {
    let runs: usize = bins.iter().map(|b| b.n).sum();
    let why = match p.choice {
        Choice::Campaign => "The parameter is the campaign's success_parameter.".to_string(),
        Choice::Strongest => format!(
            "{} is the parameter with the strongest rank correlation with a key metric (the top row of fig_sensitivity); set success_parameter in the campaign file to choose another.",
            p.name
        ),
    };
    let scope = data.scope();
    let scope = if scope.is_empty() { String::new() } else { format!(" Drawn from{scope}.") };
    format!(
        "Fraction of runs whose error settled within the horizon against {}, over the {runs} runs whose scenario was drawn in {} (points at each bin's median), for {}; a run that did not complete counts as not settled. Shaded: Wilson 95% score intervals. {why}{scope}",
        p.label(),
        binning(bins),
        data.controllers.iter().map(|k| k.label()).collect::<Vec<_>>().join(" and "),
    )
}

/// Draw `fig_success_vs_parameter` into `dir`; `None` (nothing written) when there is no
/// parameter to show, runs.parquet has no such column, the parameter does not vary, or
/// fewer than [`MIN_SUCCESS_RUNS`] runs were drawn. The campaign's results are written by
/// then, so a figure that cannot be drawn is left out rather than failing them.
pub fn success_figure(
    dir: &OutputDir,
    data: &CampaignData,
    sensitivity: &Sensitivity,
    runs: &ParquetColumns,
    chosen: Option<&str>,
    bands: [f64; 4],
) -> Result<Option<Drawn>, OutputError> {
    let Some(parameter) = success_parameter(chosen, sensitivity) else { return Ok(None) };
    let drawn = data.drawn.iter().filter(|d| **d).count();
    if drawn < MIN_SUCCESS_RUNS {
        return Ok(None);
    }
    let x = match data.parameter(runs, &parameter.name) {
        Ok(x) => x,
        Err(ColumnsError::Polars(PolarsError::ColumnNotFound(_))) => return Ok(None),
        Err(e) => return Err(runs.error(e)),
    };
    let Some(bins) = success_bins(data, &x, bin_count(drawn)) else { return Ok(None) };
    let text = caption(&parameter, data, &bins);
    let figure = SuccessFigure { data, parameter: &parameter, bins: &bins, bands };
    write_figure(dir, SUCCESS_FIGURE, text, &figure).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerKind::{Aft, PdHinf};
    use crate::sensitivity::ParameterRow;

    /// `n` runs of two controllers, every run drawn and `ok`, every error settled at 1 s.
    fn data(n: usize) -> CampaignData {
        let metrics = || (0..KEY_METRICS.len()).map(|_| vec![1.0; n]).collect::<Vec<_>>();
        CampaignData {
            controllers: vec![Aft, PdHinf],
            n,
            total: n,
            completed: vec![vec![true; n]; 2],
            values: vec![metrics(), metrics()],
            drawn: vec![true; n],
        }
    }

    fn settle(d: &mut CampaignData, c: usize, e: usize) -> &mut Vec<f64> {
        let k = KEY_METRICS.iter().position(|m| *m == format!("{}_settle_s", ERROR_NAMES[e])).unwrap();
        &mut d.values[c][k]
    }

    #[test]
    fn bins_count_every_drawn_run_once_and_not_completed_as_not_settled() {
        // 26 runs, x = run index, two not drawn (runs 0 and 13): 24 drawn runs in 4 bins
        // of 6. AFT's q_e never settles in runs 1..=6 (the whole first bin); PD-H-inf's
        // run 20 did not complete though a settling time is stored: it counts as not
        // settled; the undrawn runs settle nothing and are in no bin.
        let mut d = data(26);
        d.drawn[0] = false;
        d.drawn[13] = false;
        for i in 1..=6 {
            settle(&mut d, 0, 0)[i] = f64::NAN;
        }
        d.completed[1][20] = false;
        let x: Vec<f64> = (0..26).map(|i| if d.drawn[i] { i as f64 } else { f64::NAN }).collect();
        let bins = success_bins(&d, &x, 4).unwrap();
        let ranges: Vec<(f64, f64, f64, usize)> = bins.iter().map(|b| (b.lo, b.median, b.hi, b.n)).collect();
        assert_eq!(ranges, [(1.0, 3.5, 6.0, 6), (7.0, 9.5, 12.0, 6), (14.0, 16.5, 19.0, 6), (20.0, 22.5, 25.0, 6)]);
        assert_eq!(bins[0].settled, [[0, 6, 6, 6], [6, 6, 6, 6]]);
        assert_eq!(bins[1].settled, [[6; 4], [6; 4]]);
        assert_eq!(bins[3].settled, [[6; 4], [5; 4]]);
        assert_eq!(bins[0].fraction(0, 0).0, 0.0);
        assert_eq!(bins[3].fraction(1, 2).0, 5.0 / 6.0);
    }

    #[test]
    fn the_bands_are_wilson_score_intervals() {
        // 5 of 10: the textbook Wilson interval (0.2366, 0.7634); 0 of 10 and 10 of 10 reach
        // the ends exactly: [0, z^2 / (n + z^2)] and its mirror
        let bin = SuccessBin { lo: 0.0, median: 0.0, hi: 0.0, n: 10, settled: vec![[5, 0, 10, 1]] };
        let (p, lo, hi) = bin.fraction(0, 0);
        assert_eq!(p, 0.5);
        assert!((lo - 0.236_593).abs() < 1e-6 && (hi - 0.763_407).abs() < 1e-6, "{lo} {hi}");
        let z2 = 1.959_963_984_540_054f64.powi(2);
        let (p, lo, hi) = bin.fraction(0, 1);
        assert_eq!((p, lo), (0.0, 0.0));
        assert!((hi - z2 / (10.0 + z2)).abs() < 1e-12, "{hi}");
        let (p, lo, hi) = bin.fraction(0, 2);
        assert_eq!((p, hi), (1.0, 1.0));
        assert!((lo - 10.0 / (10.0 + z2)).abs() < 1e-12, "{lo}");
    }

    #[test]
    fn ties_stay_in_one_bin_and_a_constant_or_small_sample_has_no_figure() {
        // a choice parameter: 12 runs at 0.5, 3 at 1.0, 9 at 2.0, shuffled; four bins of
        // 6 would split every value, so the cuts move to the nearer value boundary and
        // the bins are the three values
        let d = data(24);
        let values = [0.5; 12].into_iter().chain([1.0; 3]).chain([2.0; 9]);
        let mut x: Vec<f64> = values.collect();
        x.rotate_left(7);
        let bins = success_bins(&d, &x, 4).unwrap();
        let got: Vec<(f64, f64, usize)> = bins.iter().map(|b| (b.lo, b.hi, b.n)).collect();
        assert_eq!(got, [(0.5, 0.5, 12), (1.0, 1.0, 3), (2.0, 2.0, 9)]);
        // the largest value shared by all but one run still gives two bins
        let mut x = vec![3.0; 24];
        x[5] = 1.0;
        let got: Vec<usize> = success_bins(&d, &x, 4).unwrap().iter().map(|b| b.n).collect();
        assert_eq!(got, [1, 23]);
        assert_eq!(success_bins(&d, &[2.0; 24], 4), None, "a constant parameter");
        let few = data(MIN_SUCCESS_RUNS - 1);
        let x: Vec<f64> = (0..few.n).map(|i| i as f64).collect();
        assert_eq!(success_bins(&few, &x, 4), None, "too few runs");
        let mut undrawn = data(MIN_SUCCESS_RUNS);
        undrawn.drawn[3] = false;
        let x: Vec<f64> = (0..undrawn.n).map(|i| i as f64).collect();
        assert_eq!(success_bins(&undrawn, &x, 4), None, "too few drawn runs");
        assert!(success_bins(&data(MIN_SUCCESS_RUNS), &x, 4).is_some());
    }

    #[test]
    fn one_controller_gives_one_count_per_bin() {
        let mut d = data(30);
        d.controllers = vec![PdHinf];
        d.completed.truncate(1);
        d.values.truncate(1);
        let x: Vec<f64> = (0..30u32).map(|i| f64::from(i).sqrt()).collect();
        let bins = success_bins(&d, &x, bin_count(30)).unwrap();
        assert_eq!(bins.len(), 6);
        assert!(bins.iter().all(|b| b.n == 5 && b.settled == [[5; 4]]));
    }

    #[test]
    fn the_parameter_is_the_campaigns_or_the_strongest() {
        let row = |name: &str, unit, derived| ParameterRow { name: name.into(), unit, derived, rho: vec![Some(0.5)] };
        let s = Sensitivity {
            columns: vec![(Aft, 0)],
            n: 30,
            rows: vec![row("target_rate_norm_rad_s", "rad/s", true), row("p_chaser_mass_kg", "kg", false)],
        };
        let top = success_parameter(None, &s).unwrap();
        assert_eq!((top.name.as_str(), top.unit, top.choice), ("target_rate_norm_rad_s", "rad/s", Choice::Strongest));
        assert_eq!(top.label(), "target_rate_norm_rad_s [rad/s]");
        let mass = success_parameter(Some("p_chaser_mass_kg"), &s).unwrap();
        assert_eq!((mass.unit, mass.choice), ("kg", Choice::Campaign));
        let derived = success_parameter(Some("separation0_m"), &s).unwrap();
        assert_eq!(derived.label(), "separation0_m [m]");
        // any p_* name is a column (the hardware sections add some); nothing else is
        assert_eq!(success_parameter(Some("p_actuators_lag_s"), &s).unwrap().choice, Choice::Campaign);
        assert_eq!(success_parameter(Some("chaser_mass_kg"), &s), None);
        assert_eq!(success_parameter(None, &Sensitivity { rows: vec![], ..s }), None);
    }
}
