//! `prox-mc replay`: re-fly one run of a campaign from its keyed streams, with a trace.
//!
//! The run's scenario is drawn from the same (seed, run, parameter path) streams as
//! `prox-mc run` draws it, and flown by the same code with a trace observer attached
//! (which only reads the state; `campaign::fly_replay`), so its metrics equal that run's
//! rows of runs.parquet bit for bit. That makes any suspicious run of an overnight
//! campaign reproducible on a laptop.

use super::Outputs;
use super::error::Error;
use crate::campaign::{Campaign, RunRow, fly_replay};
use crate::config;
use crate::control::{ControllerKind, ControllerSpec};
use crate::output::{RunsLayout, runs_frame, trace_frame};
use std::path::{Path, PathBuf};

/// What `prox-mc replay` produced.
pub struct ReplayOutcome {
    pub campaign: Campaign,
    pub run: u64,
    /// one row per replayed controller
    pub rows: Vec<RunRow>,
    pub out_dir: PathBuf,
}

/// The command-line choices of `prox-mc replay`.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// the run to re-fly
    pub run: u64,
    /// the campaign's runs, if it was flown with `--runs`
    pub runs: Option<u64>,
    /// only this controller
    pub controller: Option<ControllerKind>,
    pub seed: Option<u64>,
    pub out: Option<PathBuf>,
    pub force: bool,
    /// also write scenario.yaml: the run's drawn scenario as a fixed campaign
    pub as_yaml: bool,
}

/// The fixed campaign file `replay --as-yaml` writes.
pub const SCENARIO_YAML: &str = "scenario.yaml";

/// Validate, draw run `run`, fly it with `controller` (default: every listed controller)
/// and write its runs.parquet, trace.parquet and `fig_separation` to `out` (default
/// `results/<name>/replay-<run>/`). A run beyond the campaign's runs is refused: a
/// campaign flown with `--runs N` is replayed with the same `--runs`.
pub fn replay(file: &Path, opts: &ReplayOptions) -> Result<ReplayOutcome, Error> {
    let mut loaded = config::load_file(file)?;
    loaded.override_with(opts.runs, opts.seed)?;
    let resolved = loaded.resolved.clone();
    let campaign = loaded.campaign;
    let run = opts.run;
    if run >= campaign.runs {
        let given = if opts.runs.is_some() { "--runs" } else { "the file's runs" };
        return Err(Error::refused(
            "--run",
            run,
            format!(
                "the campaign has {} runs ({given}), 0 to {}; a campaign flown with --runs N is replayed with the same --runs",
                campaign.runs,
                campaign.runs - 1
            ),
        ));
    }
    // A run's draws do not depend on the campaign's `runs`, so the run is the same run of
    // any campaign of this file that has it.
    let specs: Vec<ControllerSpec> = match opts.controller {
        None => campaign.controllers.clone(),
        Some(kind) => {
            let found: Vec<ControllerSpec> =
                campaign.controllers.iter().filter(|c| c.kind() == kind).copied().collect();
            if found.is_empty() {
                let flown = campaign.controller_names();
                return Err(Error::refused(
                    "--controller",
                    kind.name(),
                    format!("must be a controller the campaign flies: {}", flown.join(", ")),
                ));
            }
            found
        }
    };
    let out_dir = opts.out.clone().unwrap_or_else(|| super::default_out(&campaign.name).join(format!("replay-{run}")));
    let mut outputs = Outputs::prepare(&out_dir, opts.force)?;
    let (rows, trace) = fly_replay(&campaign, run, &specs);
    outputs.clear_stale()?;
    outputs.frame("runs.parquet", runs_frame(&rows, &RunsLayout::of(&campaign)))?;
    if !trace.rows.is_empty() {
        outputs.frame("trace.parquet", trace_frame(&trace.rows))?;
        // the separation of the replayed run, with its safety verdicts (the scenario is
        // drawn again from the same streams; a run whose draw failed flew nothing)
        if let Ok(scenario) = campaign.spec.draw(campaign.seed, run) {
            let records: Vec<_> = rows.iter().map(|r| r.record.clone()).collect();
            let drawn = crate::plots::separation_figure(
                outputs.dir(),
                &trace.rows,
                campaign.sim.horizon_s,
                &scenario,
                &records,
            )?;
            outputs.figures(&[drawn]);
        }
    }
    if opts.as_yaml {
        let scenario = campaign.spec.draw(campaign.seed, run).map_err(|e| {
            Error::refused(
                "--as-yaml",
                run,
                format!("run {run}'s scenario could not be drawn ({e}): there is nothing to fix"),
            )
        })?;
        let fixed = config::fixed_campaign(&resolved, &scenario, run);
        let yaml = serde_saphyr::to_string(&fixed)
            .map_err(|e| Error::Internal(format!("cannot write the fixed campaign: {e}")))?;
        let header = format!(
            "{}{run} of {} (seed {}), every drawn value fixed: `prox-mc sim` flies it to the bits of that run.\n",
            crate::output::SCENARIO_YAML_HEADER,
            file.display(),
            campaign.seed
        );
        outputs.text(SCENARIO_YAML, &(header + &yaml))?;
    }
    let dir = outputs.finish()?;
    Ok(ReplayOutcome { campaign, run, rows, out_dir: dir.path().to_path_buf() })
}

/// The printed metrics: every metric of every replayed controller, in full precision
/// (Rust's shortest round-trip form), so they can be compared with runs.parquet exactly.
pub fn report(o: &ReplayOutcome) -> String {
    let mut out = format!("{}: run {} (seed {})\n", o.campaign.name, o.run, o.campaign.seed);
    for row in &o.rows {
        let r = &row.record;
        out += &format!("\n{} ({}): {}\n", r.controller.label(), r.controller.name(), r.status.name());
        if let Some(m) = r.status.message() {
            out += &format!("  message: {m}\n");
        }
        if let Some(m) = &r.metrics {
            for (name, v) in crate::sim::METRIC_NAMES.iter().zip(m.values()) {
                out += &format!("  {name}: {}\n", v.map(|v| format!("{v:?}")).unwrap_or_else(|| "null".into()));
            }
        }
    }
    out += &format!("\nwrote {}/\n", o.out_dir.display());
    out
}
