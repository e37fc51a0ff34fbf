//! report.html: one self-contained page per result directory.
//!
//! The figures' PNGs are inlined as `data:` URIs (base64), the style sheet is inline, and
//! there is no script and no external reference of any kind, so the page renders the same
//! offline, from an e-mail attachment or a CI artefact store, with JavaScript off.
//! Collapsible detail uses `<details>`, which needs no script.

use crate::output::{OutputDir, OutputError};
use crate::plots::Drawn;
use polars::prelude::*;
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

/// The inline style sheet: readable tables, figures at full column width, print-friendly.
const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.8em}\
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}th,td{border:1px solid #ccc;padding:.25em .55em;text-align:left}\
th{background:#f2f2f2}td.n{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}\
.pass{color:#0a6e2c;font-weight:bold}.fail{color:#b00020;font-weight:bold}.undecided{color:#9a5b00;font-weight:bold}\
figure{margin:1.2em 0}figure img{width:100%;height:auto;border:1px solid #ddd}figcaption{font-size:.9em;color:#444}\
pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.85em}code{font-size:.95em}.aft{color:#0072b2}.pd{color:#d55e00}.scroll{overflow-x:auto;max-width:100%}";

/// The page's Content-Security-Policy: nothing may load but inline images and the inline
/// style sheet, and no script may run, so a browser enforces what the report promises.
pub const CSP: &str = "default-src 'none'; img-src data:; style-src 'unsafe-inline'";

/// Escape text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A page under construction: a title, a table of what was run, then the body, whose
/// figures are read and base64-encoded only as the page is written, one at a time, so
/// that memory does not hold the page.
pub struct Page {
    title: String,
    meta: Vec<(String, String)>,
    body: Vec<Block>,
}

enum Block {
    Html(String),
    Figure(Drawn),
}

impl Page {
    pub fn new(title: &str) -> Self {
        Self { title: title.to_string(), meta: Vec::new(), body: Vec::new() }
    }

    /// One row of the "what was run" table.
    pub fn meta(&mut self, key: &str, value: impl std::fmt::Display) -> &mut Self {
        self.meta.push((key.to_string(), value.to_string()));
        self
    }

    /// HTML the caller built (already escaped).
    pub fn raw(&mut self, html: &str) -> &mut Self {
        match self.body.last_mut() {
            Some(Block::Html(last)) => last.push_str(html),
            _ => self.body.push(Block::Html(html.to_string())),
        }
        self
    }

    /// A section heading.
    pub fn heading(&mut self, text: &str) -> &mut Self {
        self.raw(&format!("<h2>{}</h2>\n", escape(text)))
    }

    /// A paragraph of plain text.
    pub fn paragraph(&mut self, text: &str) -> &mut Self {
        self.raw(&format!("<p>{}</p>\n", escape(text)))
    }

    /// Preformatted text (a printed table).
    pub fn pre(&mut self, text: &str) -> &mut Self {
        self.raw(&format!("<pre>{}</pre>\n", escape(text)))
    }

    /// The text prox-mc prints, with its Markdown pipe tables as HTML tables and every
    /// other line as a paragraph.
    pub fn markdown(&mut self, md: &str) -> &mut Self {
        self.raw(&markdown(md))
    }

    /// Figures, each inlined from `<stem>.png` in the output directory with its caption
    /// when the page is written.
    pub fn figures(&mut self, drawn: &[Drawn]) -> &mut Self {
        self.body.extend(drawn.iter().cloned().map(Block::Figure));
        self
    }

    /// Write the whole document to `out`, reading the figures from `dir`.
    fn write_to(&self, dir: &Path, out: &mut impl Write) -> Result<(), OutputError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| OutputError::Io { path: path.clone(), source }
        };
        let page = dir.join(REPORT);
        let mut head = format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<meta http-equiv=\"Content-Security-Policy\" content=\"{CSP}\">\n<title>{t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n<table class=\"meta\">\n",
            t = escape(&self.title)
        );
        for (k, v) in &self.meta {
            let _ = writeln!(head, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(v));
        }
        head.push_str("</table>\n");
        out.write_all(head.as_bytes()).map_err(io(&page))?;
        for block in &self.body {
            match block {
                Block::Html(html) => out.write_all(html.as_bytes()).map_err(io(&page))?,
                Block::Figure(d) => {
                    let (stem, alt) = (escape(&d.stem), escape(&d.caption));
                    let open = format!("<figure id=\"{stem}\"><img alt=\"{alt}\" src=\"data:image/png;base64,");
                    out.write_all(open.as_bytes()).map_err(io(&page))?;
                    let png = dir.join(format!("{}.png", d.stem));
                    let mut file = std::fs::File::open(&png).map_err(io(&png))?;
                    {
                        let mut enc =
                            base64::write::EncoderWriter::new(&mut *out, &base64::engine::general_purpose::STANDARD);
                        std::io::copy(&mut file, &mut enc).map_err(io(&png))?;
                        enc.finish().map_err(io(&page))?;
                    }
                    let close = format!("\"><figcaption><b>{stem}</b> (.png, .svg): {alt}</figcaption></figure>\n");
                    out.write_all(close.as_bytes()).map_err(io(&page))?;
                }
            }
        }
        out.write_all(b"</body>\n</html>\n").map_err(io(&page))
    }

    /// The whole document as a string (its figures read from `dir`).
    pub fn render(&self, dir: &Path) -> Result<String, OutputError> {
        let mut out = Vec::new();
        self.write_to(dir, &mut out)?;
        Ok(String::from_utf8(out).expect("the page is UTF-8"))
    }

    /// Write it as report.html in `dir`, atomically, streaming the figures.
    pub fn write(&self, dir: &OutputDir) -> Result<(), OutputError> {
        dir.write_atomic(REPORT, |file| {
            let mut out = std::io::BufWriter::with_capacity(1 << 16, file);
            self.write_to(dir.path(), &mut out)?;
            out.flush().map_err(|source| OutputError::Io { path: dir.path().join(REPORT), source })
        })
        .map(drop)
    }
}

/// The report's file name.
pub const REPORT: &str = "report.html";

/// Markdown pipe tables to HTML tables (the row after the header is the rule); other
/// non-empty lines to paragraphs, a line's continuations (indented by two spaces, as
/// `report::sim_table` wraps) joined to it. Cells are escaped; `PASS`/`FAIL` cells are coloured.
pub fn markdown(md: &str) -> String {
    let mut out = String::new();
    let mut lines = md.lines().peekable();
    let cells = |line: &str| -> Vec<String> {
        line.trim().trim_start_matches('|').trim_end_matches('|').split('|').map(|c| c.trim().to_string()).collect()
    };
    while let Some(line) = lines.next() {
        if line.trim_start().starts_with('|') {
            out.push_str("<div class=\"scroll\"><table>\n<tr>");
            for c in cells(line) {
                let _ = write!(out, "<th>{}</th>", escape(&c));
            }
            out.push_str("</tr>\n");
            if lines.peek().is_some_and(|l| l.trim_start().starts_with("|-") || l.trim_start().starts_with("|:")) {
                lines.next();
            }
            while let Some(row) = lines.next_if(|l| l.trim_start().starts_with('|')) {
                out.push_str("<tr>");
                for c in cells(row) {
                    let _ = write!(out, "<td{}>{}</td>", verdict_class(&c), escape(&c));
                }
                out.push_str("</tr>\n");
            }
            out.push_str("</table></div>\n");
        } else if !line.trim().is_empty() {
            // a wrapped line's continuations (indented two spaces) join its paragraph
            let mut text = line.trim_end().to_string();
            while let Some(more) = lines.next_if(|l| l.starts_with("  ") && !l.trim_start().starts_with('|')) {
                text.push(' ');
                text.push_str(more.trim());
            }
            let _ = writeln!(out, "<p>{}</p>", escape(&text));
        }
    }
    out
}

fn verdict_class(cell: &str) -> &'static str {
    match cell {
        "PASS" => " class=\"pass\"",
        "FAIL" => " class=\"fail\"",
        c if numeric(c) => " class=\"n\"",
        _ => "",
    }
}

/// Whether a cell reads as a number (right-aligned), e.g. `0.52`, `5.00e-3`, `92.2% [90.4, 93.7]`, `inf`.
fn numeric(cell: &str) -> bool {
    let head = cell.split([' ', '%']).next().unwrap_or("");
    head.parse::<f64>().is_ok() || matches!(head, "never" | "-" | "not" | "diverged")
}

/// A data frame as an HTML table: each column's numbers in one form (`NumberForm`), nulls
/// as "-".
pub fn frame_table(df: &DataFrame) -> String {
    let mut out = String::from("<div class=\"scroll\"><table>\n<tr>");
    for c in df.columns() {
        let _ = write!(out, "<th>{}</th>", escape(c.name()));
    }
    out.push_str("</tr>\n");
    // One number form per column, so that a column's values line up and compare by eye.
    let forms: Vec<NumberForm> = df
        .columns()
        .iter()
        .map(|c| NumberForm::of((0..df.height()).filter_map(|i| c.get(i).ok().and_then(|v| float(&v)))))
        .collect();
    for i in 0..df.height() {
        out.push_str("<tr>");
        for (c, form) in df.columns().iter().zip(&forms) {
            let v = c.get(i).map(|v| cell(&v, *form)).unwrap_or_default();
            let _ = write!(out, "<td{}>{}</td>", if numeric(&v) { " class=\"n\"" } else { "" }, escape(&v));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table></div>\n");
    out
}

fn float(v: &AnyValue) -> Option<f64> {
    match v {
        AnyValue::Float64(x) => Some(*x),
        AnyValue::Float32(x) => Some(f64::from(*x)),
        _ => None,
    }
}

fn cell(v: &AnyValue, form: NumberForm) -> String {
    match v {
        AnyValue::Null => "-".into(),
        AnyValue::Float64(_) | AnyValue::Float32(_) => form.write(float(v).expect("a float")),
        AnyValue::String(s) => s.to_string(),
        AnyValue::StringOwned(s) => s.to_string(),
        other => other.to_string(),
    }
}

/// How every number of one table column is written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NumberForm {
    /// fixed point with this many decimals
    Fixed(usize),
    /// scientific, six significant figures
    Sci,
}

impl NumberForm {
    /// The form of a column of `values`: fixed point when every finite non-zero magnitude
    /// lies in [1e-3, 1e6) within a factor 1e4 of the largest (six significant figures
    /// of the largest, none lost to the smallest beyond that factor), whole numbers
    /// without decimals; scientific otherwise.
    pub fn of(values: impl Iterator<Item = f64>) -> Self {
        let (mut lo, mut hi, mut whole) = (f64::INFINITY, 0.0f64, true);
        for x in values.filter(|x| x.is_finite() && *x != 0.0) {
            (lo, hi) = (lo.min(x.abs()), hi.max(x.abs()));
            whole &= x.fract() == 0.0 && x.abs() < 1e15;
        }
        if hi == 0.0 {
            return Self::Fixed(0);
        }
        if whole && hi < 1e6 {
            return Self::Fixed(0);
        }
        if lo >= 1e-3 && hi < 1e6 && hi / lo <= 1e4 {
            Self::Fixed((5 - hi.log10().floor() as i32).max(0) as usize)
        } else {
            Self::Sci
        }
    }

    pub fn write(self, x: f64) -> String {
        if x.is_infinite() {
            return if x > 0.0 { "inf".into() } else { "-inf".into() };
        }
        if x.is_nan() {
            return "NaN".into();
        }
        match self {
            Self::Fixed(d) => format!("{x:.d$}"),
            Self::Sci => format!("{x:.5e}"),
        }
    }
}

/// A number to six significant figures, `inf` spelled out.
pub fn number(x: f64) -> String {
    if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        let digits = if x == 0.0 { 0 } else { (5 - x.abs().log10().floor() as i32).max(0) as usize };
        format!("{x:.digits$}")
    } else {
        format!("{x:.5e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_everywhere() {
        assert_eq!(escape("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
        let mut p = Page::new("a < b");
        p.meta("file", "<script>").paragraph("x & y");
        let html = p.render(Path::new(".")).unwrap();
        assert!(!html.contains("<script>"));
        assert!(html.contains("&lt;script&gt;") && html.contains("x &amp; y") && html.contains("a &lt; b"));
    }

    #[test]
    fn pipe_tables_become_tables_and_verdicts_are_coloured() {
        let md = "intro line\n| a | b |\n|---|---:|\n| 1 | PASS |\n| 2 | FAIL |\n\nafter";
        let html = markdown(md);
        assert_eq!(html.matches("<div class=\"scroll\"><table>").count(), 1);
        assert!(html.contains("<th>a</th><th>b</th>"));
        assert!(html.contains("<td class=\"n\">1</td><td class=\"pass\">PASS</td>"));
        assert!(html.contains("<td class=\"fail\">FAIL</td>"));
        assert!(html.starts_with("<p>intro line</p>") && html.ends_with("<p>after</p>\n"));
        assert!(!html.contains("---"));
    }

    #[test]
    fn numbers_keep_six_significant_figures() {
        assert_eq!(number(0.0), "0");
        assert_eq!(number(1.0), "1.00000");
        assert_eq!(number(123.456789), "123.457");
        assert_eq!(number(0.00123456789), "0.00123457");
        assert_eq!(number(1.5e-7), "1.50000e-7");
        assert_eq!(number(f64::INFINITY), "inf");
    }

    #[test]
    fn wrapped_lines_join_their_paragraph() {
        let html = markdown("first part;\n  second part\nnext\n");
        assert_eq!(html, "<p>first part; second part</p>\n<p>next</p>\n");
    }

    /// Every column of a report table has one number form (issue 17: the paired table
    /// mixed fixed and scientific forms within a column).
    #[test]
    fn a_column_is_written_in_one_form() {
        use polars::prelude::*;
        let df = df!(
            "mixed" => [0.5, 1.2e-5, 3.0],
            "plain" => [0.5, 12.25, 3.0],
            "whole" => [1.0, 200.0, 0.0],
            "wide" => [0.5, 2.0e4, 1.0],
        )
        .unwrap();
        let html = frame_table(&df);
        assert!(
            html.contains("<td class=\"n\">5.00000e-1</td><td class=\"n\">0.5000</td><td class=\"n\">1</td>"),
            "{html}"
        );
        assert!(
            html.contains("<td class=\"n\">1.20000e-5</td><td class=\"n\">12.2500</td><td class=\"n\">200</td>"),
            "{html}"
        );
        // 0.5 and 2e4: a factor 4e4 apart, so scientific.
        assert!(html.contains("<td class=\"n\">2.00000e4</td>"), "{html}");
        assert_eq!(NumberForm::of([0.0, f64::NAN].into_iter()), NumberForm::Fixed(0));
    }
}
