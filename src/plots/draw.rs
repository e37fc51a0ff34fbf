//! What every figure shares: the controllers' colours, the embedded font, the `Figure`
//! trait drawn on both backends, line panels and legends, and the atomic PNG + SVG write.

use crate::control::ControllerKind;
use crate::output::{OutputDir, OutputError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// AFT's colour in every figure (Okabe-Ito blue).
pub const AFT_COLOUR: RGBColor = RGBColor(0, 114, 178);
/// PD-H-infinity's colour in every figure (Okabe-Ito vermillion).
pub const PD_COLOUR: RGBColor = RGBColor(213, 94, 0);

/// Pixel size of every PNG (and the SVG's view box).
pub const FIGURE_PX: (u32, u32) = (1600, 1000);

/// A controller's colour.
pub fn colour(kind: ControllerKind) -> RGBColor {
    match kind {
        ControllerKind::Aft => AFT_COLOUR,
        ControllerKind::PdHinf => PD_COLOUR,
    }
}

/// Component `k` (0, 1, 2) of a vector: the controller's colour, lighter for k > 0.
pub(crate) fn shade(c: RGBColor, k: usize) -> RGBColor {
    let mix = [0.0, 0.4, 0.65][k.min(2)];
    let m = |x: u8| (f64::from(x) + (255.0 - f64::from(x)) * mix) as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// A band with its unit ("-" for a dimensionless one is left out).
pub(crate) fn band_text(band: f64, unit: &str) -> String {
    if unit == "-" { format!("{band:.3e}") } else { format!("{band:.3e} {unit}") }
}

/// Register the embedded font once, before the first drawing.
pub(crate) fn fonts() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // The embedded font is a valid TrueType file; registration cannot fail on it.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

pub(crate) type DrawResult<T, DB> = Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12);
    (lo - pad, hi + pad)
}

/// One line of a [`line_panel`].
pub(crate) struct Line {
    pub label: String,
    pub colour: RGBColor,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
}

/// A panel of lines against time, with a legend.
pub(crate) fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    horizon_s: f64,
    lines: &[Line],
) -> DrawResult<(), DB> {
    let (lo, hi) = range(lines.iter().flat_map(|l| l.points.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..horizon_s, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .draw()?;
    for l in lines {
        let c = l.colour;
        let style = c.stroke_width(if l.dashed { 1 } else { 2 });
        let drawn = if l.dashed {
            chart.draw_series(DashedLineSeries::new(l.points.iter().copied(), 8, 6, style))?
        } else {
            chart.draw_series(LineSeries::new(l.points.iter().copied(), style))?
        };
        if !l.label.is_empty() {
            drawn
                .label(l.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The legend of a chart's labelled series, on a translucent white box, at `pos`.
pub(crate) fn legend<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    pos: SeriesLabelPosition,
) -> DrawResult<(), DB>
where
    DB: DrawingBackend + 'a,
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
{
    chart
        .configure_series_labels()
        .position(pos)
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.88))
        .border_style(BLACK)
        .draw()
}

/// A figure that draws on any backend, so that its PNG and its SVG are one drawing.
pub(crate) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB>;
}

/// A figure written to an output directory: `<stem>.png` and `<stem>.svg`, and what it
/// shows (the report's caption).
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    pub stem: String,
    pub caption: String,
}

impl Drawn {
    /// The two file names.
    pub fn files(&self) -> [String; 2] {
        [format!("{}.png", self.stem), format!("{}.svg", self.stem)]
    }
}

/// Draw `figure` as `<stem>.png` and `<stem>.svg` in `dir`, each written atomically.
pub(crate) fn write_figure(
    dir: &OutputDir,
    stem: &str,
    caption: String,
    figure: &impl Figure,
) -> Result<Drawn, OutputError> {
    fonts();
    let failed = |file: &str, e: String| OutputError::Io {
        path: dir.path().join(file),
        source: std::io::Error::other(format!("drawing failed: {e}")),
    };
    let png_name = format!("{stem}.png");
    let tmp = dir.path().join(format!(".{stem}.tmp.png")); // the backend picks the format by extension
    let drawn = {
        let root = BitMapBackend::new(&tmp, FIGURE_PX).into_drawing_area();
        figure.draw(&root).and_then(|()| root.present()).map_err(|x| failed(&png_name, x.to_string()))
    };
    if let Err(e) = drawn.and_then(|()| finish_tmp(&tmp, &dir.path().join(&png_name))) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let svg_name = format!("{stem}.svg");
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, FIGURE_PX).into_drawing_area();
        figure.draw(&root).and_then(|()| root.present()).map_err(|x| failed(&svg_name, x.to_string()))?;
    }
    dir.write_text(&svg_name, &text)?;
    Ok(Drawn { stem: stem.to_string(), caption })
}

/// fsync `tmp`, rename it to `target` and fsync the directory (the bitmap backend writes
/// its own file).
fn finish_tmp(tmp: &Path, target: &Path) -> Result<(), OutputError> {
    let io = |source| OutputError::Io { path: target.to_path_buf(), source };
    std::fs::File::open(tmp).and_then(|f| f.sync_all()).map_err(io)?;
    std::fs::rename(tmp, target).map_err(io)?;
    crate::output::sync_dir(target.parent().unwrap_or(Path::new("."))).map_err(io)
}
