//! `prox-mc sim`: fly a campaign file's nominal scenario (every distribution at its
//! centre, see `Scalar::center`) with every listed controller,
//! write runs.parquet and trace.parquet, and return the Table 2-shaped report.

use crate::config::{self, Campaign};
use crate::scenario::Scenario;
use crate::sim::{RunRecord, Trace, fly_observed};
use crate::sink::{self, OutputDir, RunRow};

use crate::Error;
use std::path::{Path, PathBuf};

/// What `prox-mc sim` produced.
pub struct SimOutcome {
    pub campaign: Campaign,
    pub records: Vec<RunRecord>,
    pub table: String,
    pub out_dir: PathBuf,
}

/// Fly the nominal scenario of every controller of `campaign`, with a trace.
pub fn fly_nominal(campaign: &Campaign, scenario: &Scenario) -> (Vec<RunRecord>, Trace) {
    let mut trace = Trace::new(campaign.trace_every());
    let records =
        campaign.controllers.iter().map(|spec| fly_observed(0, scenario, spec, &campaign.sim, &mut trace)).collect();
    (records, trace)
}

/// Validate `file`, check the output directory, fly, write. `out` defaults to
/// `results/<name>/`. Nothing is written when the file is invalid or the directory is
/// not empty without `force`.
pub fn run(file: &Path, out: Option<&Path>, force: bool, no_plots: bool) -> Result<SimOutcome, Error> {
    let campaign = config::load(file)?;
    let scenario = campaign.nominal()?;
    let out_dir = out.map(Path::to_path_buf).unwrap_or_else(|| Path::new("results").join(&campaign.name));
    let dir = OutputDir::prepare(&out_dir, force)?;
    let t0 = std::time::Instant::now();
    let (records, trace) = fly_nominal(&campaign, &scenario);
    let params = Some(scenario.params());
    let rows: Vec<RunRow> = records.iter().map(|r| RunRow { record: r.clone(), params }).collect();
    dir.remove_stale(&[])?;
    dir.write_frame("runs.parquet", sink::runs_frame(&rows))?;
    dir.write_frame("trace.parquet", sink::trace_frame(&trace.rows))?;
    let mut files = vec!["runs.parquet".to_string(), "trace.parquet".to_string()];
    let drawn = if no_plots {
        Vec::new()
    } else {
        let b = &campaign.sim.bands;
        let bands = [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s];
        crate::plots::sim_figures(&dir, &trace.rows, campaign.sim.horizon_s, bands, &scenario)?
    };
    files.extend(drawn.iter().flat_map(|d| d.files()));
    let table = crate::report::sim_table(&campaign, &scenario, &records, &trace.rows);
    let s = &campaign.sim;
    let ran = crate::report::pages::Ran {
        command: "prox-mc sim",
        file: file.display().to_string(),
        seed: None,
        wall_s: t0.elapsed().as_secs_f64(),
        extra: vec![
            ("description", campaign.description.clone().unwrap_or_default()),
            ("controllers", campaign.controllers.iter().map(|c| c.kind().label()).collect::<Vec<_>>().join(", ")),
            ("horizon, RK4 step", format!("{} s, {} ms", s.horizon_s, s.step_s * 1e3)),
        ],
        no_figures: no_plots.then_some("Figures were not drawn (--no-plots)."),
    };
    crate::report::pages::sim(&dir, &ran, &campaign.name, &table, &drawn)?;
    files.push(crate::report::html::REPORT.into());
    let written: Vec<&str> = files.iter().map(String::as_str).collect();
    dir.remove_stale(&written)?;
    Ok(SimOutcome { campaign, records, table, out_dir: dir.path().to_path_buf() })
}
