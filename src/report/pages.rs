//! The report.html of each command: what ran, the tables it prints, the verdicts and the
//! figures, laid out by [`Page`].

use super::html::{Page, escape, frame_table, number};
use crate::gates::Verdict;
use crate::output::{OutputDir, OutputError};
use crate::plots::Drawn;
use crate::sensitivity::{KEY_METRICS, Sensitivity};
use polars::prelude::DataFrame;
use std::fmt::Write as _;

/// What every report states about the command that wrote it.
pub struct Ran {
    /// the command line (or the verb, when the library was called directly)
    pub command: String,
    pub file: String,
    pub seed: Option<u64>,
    pub wall_s: f64,
    /// extra rows (key, value) after the common ones
    pub extra: Vec<(&'static str, String)>,
    /// why figures are missing (`--no-plots`), if they are
    pub no_figures: Option<&'static str>,
}

fn start(title: &str, ran: &Ran) -> Page {
    let mut p = Page::new(title);
    p.meta("command", &ran.command)
        .meta("file", &ran.file)
        .meta("seed", ran.seed.map_or("- (the nominal scenario draws nothing)".to_string(), |s| s.to_string()))
        .meta("prox-mc version", env!("CARGO_PKG_VERSION"))
        .meta("wall time", format!("{:.2} s", ran.wall_s))
        .meta("written (UTC)", chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true));
    for (k, v) in &ran.extra {
        p.meta(k, v);
    }
    p
}

fn figures(p: &mut Page, ran: &Ran, drawn: &[Drawn]) {
    p.heading("Figures");
    match ran.no_figures {
        Some(why) => p.paragraph(why),
        None if drawn.is_empty() => p.paragraph("Nothing to draw: nothing was flown."),
        None => p.figures(drawn),
    };
}

/// The verdicts as a table, PASS/FAIL coloured.
fn verdicts_html(verdicts: &[Verdict]) -> String {
    let mut out = String::from("<table>\n<tr><th>gate</th><th>rule</th><th>value</th></tr>\n");
    for v in verdicts {
        let class = if v.undecided() {
            "undecided"
        } else if v.passed {
            "pass"
        } else {
            "fail"
        };
        let mark = v.mark();
        let _ = writeln!(
            out,
            "<tr><td class=\"{class}\">{mark}</td><td>{}</td><td class=\"n\">{}</td></tr>",
            escape(&v.threshold.label()),
            escape(&crate::gates::show(v))
        );
    }
    out.push_str("</table>\n");
    let failed = verdicts.iter().filter(|v| !v.passed).count();
    let _ = writeln!(
        out,
        "<p class=\"{}\">{}</p>",
        if failed == 0 { "pass" } else { "fail" },
        crate::gates::tally_line(verdicts)
    );
    out
}

/// report.html of `prox-mc sim`: the Table 2/3 comparison with the paper and the figures.
pub fn sim(dir: &OutputDir, ran: &Ran, name: &str, table_md: &str, drawn: &[Drawn]) -> Result<(), OutputError> {
    let mut p = start(&format!("prox-mc sim: {name}"), ran);
    p.heading("Comparison with the paper").markdown(table_md);
    figures(&mut p, ran, drawn);
    p.write(dir)
}

/// What the campaign report shows beyond the common rows.
pub struct CampaignReport<'a> {
    pub name: &'a str,
    pub summary_md: &'a str,
    pub verdicts: &'a [Verdict],
    pub summary: &'a DataFrame,
    pub paired: Option<&'a DataFrame>,
    pub sensitivity: &'a Sensitivity,
}

/// report.html of `prox-mc run` and `merge`.
pub fn campaign(dir: &OutputDir, ran: &Ran, r: &CampaignReport, drawn: &[Drawn]) -> Result<(), OutputError> {
    let mut p = start(&format!("prox-mc run: {}", r.name), ran);
    p.heading("Threshold verdicts");
    if r.verdicts.is_empty() {
        p.paragraph("The campaign has no thresholds.");
    } else {
        p.raw(&verdicts_html(r.verdicts));
    }
    p.heading("Summary").markdown(r.summary_md);
    if let Some(paired) = r.paired {
        p.heading("Paired comparison (AFT minus PD-H∞ on the same scenario)").raw(&frame_table(paired));
    }
    p.heading("Sensitivity");
    let s = r.sensitivity;
    let mut t = String::from("<table>\n<tr><th>parameter</th><th>largest |rho|</th><th>for</th><th>rho</th></tr>\n");
    for row in s.rows.iter().take(10) {
        let best = row
            .rho
            .iter()
            .enumerate()
            .filter_map(|(j, v)| v.map(|v| (j, v)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        if let Some((j, v)) = best {
            let (kind, k) = s.columns[j];
            let _ = writeln!(
                t,
                "<tr><td>{}{}</td><td class=\"n\">{}</td><td>{} {}</td><td class=\"n\">{:+.3}</td></tr>",
                escape(&row.name),
                if row.derived { " (derived)" } else { "" },
                number(v.abs()),
                kind.label(),
                KEY_METRICS[k],
                v
            );
        }
    }
    t.push_str("</table>\n");
    p.paragraph(&format!(
        "Spearman rank correlations over {} runs; |rho| below {:.3} is not distinguishable from 0 at 5%. Unsettled and failed runs rank worst. The ten strongest parameters; every one is in sensitivity.parquet.",
        s.n,
        s.noise_level()
    ))
    .raw(&t);
    figures(&mut p, ran, drawn);
    p.raw(&format!("<details><summary>summary.parquet in full</summary>\n{}</details>\n", frame_table(r.summary)));
    p.write(dir)
}

/// report.html of `prox-mc tune`.
pub fn tune(dir: &OutputDir, ran: &Ran, name: &str, outcome_md: &str, drawn: &[Drawn]) -> Result<(), OutputError> {
    let mut p = start(&format!("prox-mc tune: {name}"), ran);
    p.heading("Ranking").markdown(outcome_md);
    figures(&mut p, ran, drawn);
    p.write(dir)
}
