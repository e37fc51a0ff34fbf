//! `prox-mc sim`: fly a campaign file's nominal scenario (every distribution at its
//! centre, see `Scalar::center`) with every listed controller, write runs.parquet,
//! trace.parquet, the figures and report.html, and return the Table 2-shaped report.

use super::Outputs;
use super::error::Error;
use crate::campaign::{Campaign, RunRow, fly_nominal};
use crate::config;
use crate::output::{RunsLayout, runs_frame, trace_frame};
use crate::sim::RunRecord;
use std::path::{Path, PathBuf};

/// What `prox-mc sim` produced.
pub struct SimOutcome {
    pub campaign: Campaign,
    pub records: Vec<RunRecord>,
    pub table: String,
    pub out_dir: PathBuf,
}

/// Validate `file`, check the output directory, fly, write. `out` defaults to
/// `results/<name>/`. Nothing is written when the file is invalid or the directory is
/// not empty without `force`.
pub fn sim(file: &Path, out: Option<&Path>, force: bool, no_plots: bool) -> Result<SimOutcome, Error> {
    let campaign = config::load(file)?;
    let scenario = campaign.nominal()?;
    let out_dir = out.map(Path::to_path_buf).unwrap_or_else(|| super::default_out(&campaign.name));
    let mut outputs = Outputs::prepare(&out_dir, force)?;
    let t0 = std::time::Instant::now();
    let (records, trace) = fly_nominal(&campaign, &scenario);
    let rows: Vec<RunRow> = records.iter().map(|r| RunRow::flown(&campaign, r.clone(), &scenario)).collect();
    outputs.clear_stale()?;
    outputs.frame("runs.parquet", runs_frame(&rows, &RunsLayout::of(&campaign)))?;
    outputs.frame("trace.parquet", trace_frame(&trace.rows))?;
    let drawn = if no_plots {
        Vec::new()
    } else {
        let b = &campaign.sim.bands;
        let bands = [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s];
        crate::plots::sim_figures(outputs.dir(), &trace.rows, campaign.sim.horizon_s, bands, &scenario, &records)?
    };
    outputs.figures(&drawn);
    let table = crate::report::sim_table(&campaign, &scenario, &records, &trace.rows);
    let s = &campaign.sim;
    let ran = super::ran(
        "prox-mc sim",
        file.display().to_string(),
        None,
        t0,
        vec![
            ("description", campaign.description.clone().unwrap_or_default()),
            ("controllers", campaign.controllers.iter().map(|c| c.kind().label()).collect::<Vec<_>>().join(", ")),
            ("horizon, RK4 step", format!("{} s, {} ms", s.horizon_s, s.step_s * 1e3)),
        ],
        no_plots,
    );
    crate::report::pages::sim(outputs.dir(), &ran, &campaign.name, &table, &drawn)?;
    outputs.written(crate::report::html::REPORT);
    let dir = outputs.finish()?;
    Ok(SimOutcome { campaign, records, table, out_dir: dir.path().to_path_buf() })
}

/// What `prox-mc sim` prints: the campaign's name and description, the table, and where
/// the files are.
pub fn report(o: &SimOutcome) -> String {
    let c = &o.campaign;
    format!("{}: {}\n\n{}\nwrote {}/\n", c.name, c.description.as_deref().unwrap_or(""), o.table, o.out_dir.display())
}
