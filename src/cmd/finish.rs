//! The end of `run` and `merge`. First manifest.json is marked in progress (with the
//! command that finishes the job), so that from this moment the directory says it is a
//! campaign being finished, never old results mixed with new. Then runs.parquet is
//! assembled from its verified parts, and summary.parquet, the Hive copy (`--hive`),
//! paired.parquet, the gate files, sensitivity.parquet, the figures and report.html are
//! written, each atomically over any older one; the files of an earlier command that this
//! one did not write are removed; the complete manifest, with the SHA-256 of every file,
//! is written; and the parts are removed last. A signal between stages stops with exit 5
//! and the parts kept, so `--resume` finishes.

use super::Outputs;
use super::error::Error;
use crate::campaign::Interrupted;
use crate::campaign::{CHUNK_RUNS, Campaign, Shard, StatusCounts};
use crate::config::CampaignFile;
use crate::gates::{self, Verdict};
use crate::output::manifest::{CompleteManifest, InProgressManifest, MANIFEST_VERSION, State};
use crate::output::{HIVE_DIR, OutputDir, ParquetColumns, RunsWriter, Spool, write_hive_part};
use crate::plots::Drawn;
use crate::sensitivity::{CampaignData, Sensitivity};
use crate::summary::SummaryTable;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What [`finish_campaign`] returns: the summary, the gate verdicts, the status counts.
pub type Finished = (SummaryTable, Vec<Verdict>, Vec<(&'static str, StatusCounts)>);

/// What the command that flew (or merged) the runs records beside the results.
pub struct Finishing {
    /// the campaign file given (`run`)
    pub campaign_file: Option<String>,
    /// the shard directories (`merge`)
    pub merged_from: Option<Vec<String>>,
    pub shard: Option<Shard>,
    pub resumed_runs: Option<u64>,
    pub started_utc: Option<String>,
    /// [s] of the flight, or of the merge so far
    pub wall_s: f64,
    pub runs_per_s: Option<f64>,
    pub cpu_to_wall_speedup: Option<f64>,
    /// also write the Hive-partitioned copy
    pub hive: bool,
    /// skip the figures
    pub no_plots: bool,
    /// manifest.json while the outputs are written: the directory is in progress, with
    /// the command that finishes it
    pub in_progress: InProgressManifest,
    /// the stop flag of SIGINT/SIGTERM (`run`): looked at between stages
    pub stop: Option<&'static AtomicBool>,
    /// `runs: {until: decided}`: where and why the flight stopped
    pub stopping: Option<crate::output::manifest::Stopping>,
}

impl Finishing {
    /// Between two stages: stop if a signal came (with what is complete kept for
    /// `--resume`); the fault-injection hooks of the tests act here too.
    fn stage(&self, name: &str) -> Result<(), Error> {
        fault_at(name);
        match self.stop {
            Some(stop) if stop.load(Ordering::Relaxed) => {
                let m = &self.in_progress;
                Err(Error::Interrupted(Interrupted {
                    complete_runs: m.run_range[1] - m.run_range[0],
                    total_runs: m.run_range[1] - m.run_range[0],
                    resume: m.resume.clone(),
                }))
            }
            _ => Ok(()),
        }
    }
}

/// Fault injection for the durability tests: `PROX_MC_FAULT_SIGNAL_AT=<stage>` raises
/// SIGTERM at that stage of the finish (as a scheduler would send it), and
/// `PROX_MC_FAULT_ABORT_AT=<stage>` ends the process there at once (as `kill -9` would).
/// The stages: assembly, statistics, figures, report, stale, manifest.
fn fault_at(stage: &str) {
    if std::env::var("PROX_MC_FAULT_SIGNAL_AT").is_ok_and(|s| s == stage) {
        let _ = signal_hook::low_level::raise(signal_hook::consts::SIGTERM);
    }
    if std::env::var("PROX_MC_FAULT_ABORT_AT").is_ok_and(|s| s == stage) {
        std::process::abort();
    }
}

/// After the flight: assemble runs.parquet from the writer's parts, compute the
/// statistics from them, write every other output and the complete manifest, then
/// remove the parts. `runs` is the run range the parts hold.
pub fn finish_campaign(
    file: &CampaignFile,
    hash: &str,
    dir: OutputDir,
    writer: RunsWriter,
    runs: std::ops::Range<u64>,
    f: &Finishing,
    t0: Instant,
) -> Result<Finished, Error> {
    let campaign = &file.campaign;
    let mut out = Outputs::of(dir);
    let json = serde_json::to_string_pretty(&f.in_progress).expect("a manifest serialises");
    out.dir().write_text("manifest.json", &json)?;
    f.stage("assembly")?;
    writer.finish()?;
    out.written("runs.parquet");
    f.stage("statistics")?;
    let hwm_flight_kib = vm_hwm_kib();
    let names = campaign.controller_names();
    let mut counts: Vec<(&'static str, StatusCounts)> = names.iter().map(|n| (*n, StatusCounts::default())).collect();
    let mut spool = Spool::create(out.dir(), names.len())?;
    for part in writer.part_paths() {
        spool.write_part(&part, |c, status| counts[c].1.add_name(status))?;
    }
    let method = campaign.method();
    let (tallies, bounds) = spool.gate_evidence(&names, &campaign.thresholds, method)?;
    let stats = spool.statistics(&names)?;
    out.frame("summary.parquet", crate::output::meta::with_units(stats.summary.clone()))?;
    if f.hive {
        out.dir().remove_stale_hive()?;
        for (k, part) in writer.part_paths().iter().enumerate() {
            write_hive_part(out.dir(), part, k)?;
        }
        out.written(HIVE_DIR);
    }
    if let Some(paired) = &stats.paired {
        out.frame("paired.parquet", crate::output::meta::with_units(paired.clone()))?;
    }
    let verdicts = gates::evaluate(&campaign.thresholds, &stats.table, Some(&tallies), &bounds, method);
    if !campaign.thresholds.is_empty() {
        let info = crate::output::gates::SuiteInfo {
            campaign: &campaign.name,
            time_s: t0.elapsed().as_secs_f64(),
            seed: campaign.seed,
            runs: campaign.runs,
        };
        crate::output::gates::write(out.dir(), &info, &verdicts)?;
        crate::output::gates::GATE_FILES.iter().for_each(|n| out.written(*n));
    }
    f.stage("figures")?;
    let t_figures = Instant::now();
    let (mut drawn, sensitivity) = figures(campaign, &mut out, f.no_plots)?;
    if let Some(spec) = &campaign.traces {
        drawn.extend(traces(campaign, spec, &writer.part_paths(), &runs, &mut out, f.no_plots)?);
    }
    f.stage("report")?;
    let ran = super::ran(
        if f.merged_from.is_some() { "prox-mc merge" } else { "prox-mc run" },
        match (&f.campaign_file, &f.merged_from) {
            (Some(file), _) => file.clone(),
            (None, shards) => format!("merged from {}", shards.as_deref().unwrap_or_default().join(", ")),
        },
        Some(campaign.seed),
        t0,
        [
            ("description", campaign.description.clone().unwrap_or_default()),
            (
                "runs",
                format!(
                    "{}..{} ({} of {}), each flown by {}",
                    runs.start,
                    runs.end,
                    runs.end - runs.start,
                    campaign.runs,
                    names.join(" and ")
                ),
            ),
            ("campaign hash", hash.to_string()),
            ("threads", rayon::current_num_threads().to_string()),
        ]
        .into_iter()
        // a merge flies no campaign runs (only the kept traces): its own time is the
        // wall time above
        .chain(f.runs_per_s.map(|_| ("flight wall time", format!("{:.2} s", f.wall_s))))
        .collect(),
        f.no_plots,
    );
    let report = crate::report::pages::CampaignReport {
        name: &campaign.name,
        summary_md: &crate::report::run_table(campaign, &stats.table),
        verdicts: &verdicts,
        summary: &stats.summary,
        paired: stats.paired.as_ref(),
        sensitivity: &sensitivity,
    };
    crate::report::pages::campaign(out.dir(), &ran, &report, &drawn)?;
    out.written(crate::report::html::REPORT);
    let figures_wall_s = t_figures.elapsed().as_secs_f64();
    f.stage("stale")?;
    out.remove_stale()?;
    f.stage("manifest")?;
    let sha256 = out.checksums()?;
    out.manifest(|files| CompleteManifest {
        manifest_version: MANIFEST_VERSION,
        state: State::Complete,
        prox_mc_version: env!("CARGO_PKG_VERSION").into(),
        campaign_hash: hash.to_string(),
        campaign: file.resolved.clone(),
        runs: campaign.runs,
        seed: campaign.seed,
        chunk_runs: CHUNK_RUNS,
        run_range: [runs.start, runs.end],
        complete_runs: vec![[runs.start, runs.end]],
        controllers: names.iter().map(|n| n.to_string()).collect(),
        campaign_file: f.campaign_file.clone(),
        merged_from: f.merged_from.clone(),
        shard: f.shard,
        resumed_runs: f.resumed_runs,
        started_utc: f.started_utc.clone(),
        finished_utc: chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Millis, true),
        wall_s: f.wall_s,
        runs_per_s: f.runs_per_s,
        cpu_to_wall_speedup: f.cpu_to_wall_speedup,
        total_wall_s: t0.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        vm_hwm_after_flight_kib: hwm_flight_kib,
        vm_hwm_before_manifest_kib: vm_hwm_kib(),
        figures_wall_s,
        status_counts: counts.iter().map(|(n, c)| (n.to_string(), c.clone())).collect(),
        gates_passed: verdicts.iter().all(|v| v.passed),
        files,
        sha256,
        provenance: super::provenance(),
        stopping: f.stopping.clone(),
    })?;
    writer.remove_parts()?;
    Ok((stats.table, verdicts, counts))
}

/// sensitivity.parquet and (unless `no_plots`) the campaign figures, from the assembled
/// runs.parquet.
fn figures(campaign: &Campaign, out: &mut Outputs, no_plots: bool) -> Result<(Vec<Drawn>, Sensitivity), Error> {
    let runs = ParquetColumns::new(&out.dir().path().join("runs.parquet"));
    let kinds: Vec<_> = campaign.controllers.iter().map(|c| c.kind()).collect();
    let data = CampaignData::read(&runs, &kinds).map_err(|e| runs.error(e))?;
    let sensitivity = Sensitivity::compute(&runs, &data).map_err(|e| runs.error(e))?;
    out.frame("sensitivity.parquet", sensitivity.frame())?;
    if no_plots {
        return Ok((Vec::new(), sensitivity));
    }
    let b = &campaign.sim.bands;
    let f = crate::plots::CampaignFigures {
        data: &data,
        sensitivity: &sensitivity,
        runs: &runs,
        bands: [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s],
        horizon_s: campaign.sim.horizon_s,
        success_parameter: campaign.success_parameter.as_deref(),
    };
    let drawn = crate::plots::campaign_figures(out.dir(), &f)?;
    out.figures(&drawn);
    Ok((drawn, sensitivity))
}

/// `sim.traces`: fly the kept runs and the band's sample again with a trace (each equal
/// to its runs.parquet rows bit for bit), write traces.parquet and (unless `no_plots`)
/// the ensemble figures.
fn traces(
    campaign: &Campaign,
    spec: &crate::campaign::TraceSpec,
    parts: &[std::path::PathBuf],
    runs: &std::ops::Range<u64>,
    out: &mut Outputs,
    no_plots: bool,
) -> Result<Vec<Drawn>, Error> {
    let failed = crate::output::failed_runs(parts)?;
    if failed.len() as u64 != runs.end - runs.start {
        return Err(Error::Internal(format!(
            "the parts hold {} runs, not the {} of {runs:?}",
            failed.len(),
            runs.end - runs.start
        )));
    }
    let traced = crate::campaign::fly_traces(campaign, spec, runs, &failed);
    out.frame("traces.parquet", crate::output::traces_frame(&traced))?;
    if no_plots {
        return Ok(Vec::new());
    }
    let b = &campaign.sim.bands;
    let kinds: Vec<_> = campaign.controllers.iter().map(|c| c.kind()).collect();
    let data = crate::plots::EnsembleData {
        traced: &traced,
        spec,
        controllers: &kinds,
        bands: [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s],
        horizon_s: campaign.sim.horizon_s,
        runs: runs.end - runs.start,
        failed: failed.iter().filter(|f| f.iter().any(|x| *x)).count(),
    };
    let drawn = crate::plots::ensemble_figures(out.dir(), &data)?;
    out.figures(&drawn);
    Ok(drawn)
}

/// The process's peak resident set so far [KiB] (`VmHWM` of `/proc/self/status`; `None`
/// where that file does not exist, i.e. off Linux).
fn vm_hwm_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
