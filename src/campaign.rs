//! `prox-mc run`: draw every run's scenario from its keyed streams, fly it with every
//! controller (paired, common random numbers), stream the rows to runs.parquet in chunks,
//! then compute the statistics, evaluate the gates and write the manifest.
//!
//! Runs are flown in chunks of [`CHUNK_RUNS`]: rayon flies a chunk's lane groups (four
//! consecutive runs, flown in lockstep on SIMD lanes by `sim::fly_lanes`, bit for bit
//! what one-by-one flights give) in parallel, `collect` puts them back in run order, and the chunk becomes one part of runs.parquet
//! (`sink::RunsWriter`) and one stretch of the statistics spool (`summary::Spool`). So the
//! file is sorted by (run, controller), its bytes do not depend on the thread count or on
//! which run finished first, and memory holds one chunk, not the campaign.

use crate::Error;
use crate::config::{self, Campaign, ConfigError};
use crate::control::ControllerKind;
use crate::control::ControllerSpec;
use crate::gates::{self, Verdict};
use crate::scenario::{SampleError, Scenario};
use crate::sensitivity::{CampaignData, Sensitivity};
use crate::sim::{LANE_GROUP, RunRecord, RunStatus, fly, fly_lanes};
use crate::sink::{OutputDir, RunRow, RunsWriter};
use crate::summary::{Spool, SummaryTable};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// Runs per chunk: one part file of runs.parquet (512 rows with two controllers; see
/// `sink::RunsWriter`). A chunk in flight costs about 5 kB per run with its DataFrame and
/// encoding buffers, so 256 runs keep the flight near 1.3 MB, and even a 1000-run
/// campaign has the same steady state as a large one (README, "Speed and memory").
pub const CHUNK_RUNS: u64 = 256;

/// The command-line choices of `prox-mc run`.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub runs: Option<u64>,
    pub seed: Option<u64>,
    pub out: Option<PathBuf>,
    pub quiet: bool,
    pub force: bool,
    /// continue an interrupted campaign in `out`
    pub resume: bool,
    /// fly only slice `k` (0-based) of `n`
    pub shard: Option<Shard>,
    /// also write the Hive-partitioned copy `runs/controller=*/part-*.parquet`
    pub hive: bool,
    /// draw no figures (report.html and sensitivity.parquet are still written)
    pub no_plots: bool,
}

/// The optional outputs of [`finish_outputs`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Optional {
    /// the Hive-partitioned copy of runs.parquet
    pub hive: bool,
    /// skip the figures
    pub no_plots: bool,
}

/// Slice `k` (0-based) of `n` of a campaign's chunks: chunks `[k C / n, (k + 1) C / n)`
/// of the `C = ceil(runs / CHUNK_RUNS)` chunks, so the slices are contiguous, disjoint,
/// cover every run, and start on chunk boundaries (the merged parts are those of a
/// single-machine run).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Shard {
    /// Parse `K/N` with `0 <= K < N`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (k, n) = text.split_once('/').ok_or("must be K/N, e.g. 0/3 (K counts from 0)")?;
        let (k, n) = (k.trim().parse::<u64>(), n.trim().parse::<u64>());
        match (k, n) {
            (Ok(k), Ok(n)) if n >= 1 && k < n => Ok(Self { k, n }),
            (Ok(_), Ok(_)) => {
                Err("needs 0 <= K < N (K counts from 0, as SLURM_ARRAY_TASK_ID=0.. and JOB_COMPLETION_INDEX do)".into())
            }
            _ => Err("must be K/N with whole numbers, e.g. 0/3".into()),
        }
    }

    /// The chunk indices of this slice of `chunks` chunks.
    pub fn chunks(&self, chunks: u64) -> std::ops::Range<u64> {
        (self.k * chunks / self.n)..((self.k + 1) * chunks / self.n)
    }
}

/// Chunks of a campaign of `runs` runs.
pub fn chunk_count(runs: u64) -> u64 {
    runs.div_ceil(CHUNK_RUNS)
}

/// The runs of chunk indices `chunks`, for a campaign of `runs` runs.
pub fn chunk_runs(chunks: &std::ops::Range<u64>, runs: u64) -> std::ops::Range<u64> {
    (chunks.start * CHUNK_RUNS).min(runs)..(chunks.end * CHUNK_RUNS).min(runs)
}

/// Counts of each run status, per controller, in campaign order.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StatusCounts {
    pub ok: u64,
    pub diverged: u64,
    pub sample_failed: u64,
    pub panicked: u64,
}

impl StatusCounts {
    /// Count one row by its runs.parquet `status` name.
    fn add_name(&mut self, status: &str) {
        match status {
            "ok" => self.ok += 1,
            "diverged" => self.diverged += 1,
            "sample_failed" => self.sample_failed += 1,
            _ => self.panicked += 1,
        }
    }
}

/// What the fleet of runs did.
#[derive(Debug, Clone)]
pub struct Flown {
    /// (controller name, counts), over every run of the output (resumed ones included)
    pub counts: Vec<(&'static str, StatusCounts)>,
    /// [s] summed wall time of the runs flown by this process, over all threads
    pub busy_s: f64,
    /// runs flown by this process
    pub flown_runs: u64,
}

/// Fly run `run` of `campaign` with every controller on the same drawn scenario.
pub fn fly_run(campaign: &Campaign, run: u64) -> Vec<RunRow> {
    let drawn = draw(campaign, run);
    campaign.controllers.iter().map(|spec| fly_drawn(campaign, run, &drawn, spec)).collect()
}

/// Fly runs `runs` (at most [`LANE_GROUP`]) of `campaign` with every controller, the
/// scenarios of each controller in one lane group ([`fly_lanes`]): the rows of
/// [`fly_run`] for each run in turn, bit for bit, at a fraction of the cost.
pub fn fly_group(campaign: &Campaign, runs: std::ops::Range<u64>) -> Vec<RunRow> {
    let drawn: Vec<(u64, Result<Scenario, SampleError>)> = runs.map(|run| (run, draw(campaign, run))).collect();
    let per_spec: Vec<Vec<RunRow>> =
        campaign.controllers.iter().map(|spec| fly_drawn_group(campaign, &drawn, spec)).collect();
    let mut columns: Vec<_> = per_spec.into_iter().map(Vec::into_iter).collect();
    let mut rows = Vec::with_capacity(drawn.len() * columns.len());
    for _ in &drawn {
        rows.extend(columns.iter_mut().map(|c| c.next().expect("one row per run and controller")));
    }
    rows
}

/// Fly runs `runs` (at most [`LANE_GROUP`]) of `campaign` with controller `spec` alone
/// (gain tuning), in one lane group: the rows of [`fly_one`], bit for bit.
pub fn fly_one_group(campaign: &Campaign, runs: &[u64], spec: &ControllerSpec) -> Vec<RunRow> {
    let drawn: Vec<(u64, Result<Scenario, SampleError>)> = runs.iter().map(|&run| (run, draw(campaign, run))).collect();
    fly_drawn_group(campaign, &drawn, spec)
}

/// Groups of at most this many scenarios are flown one by one: a lane group costs the
/// same with one lane as with four (an AFT group 90.7 ms, against 43.2 ms for one
/// scenario alone, so two alone cost about as much as a group; `four_runs/*`, `run/*`
/// benchmarks, x86-64-v3 build).
/// The records are the same bits either way.
const SCALAR_UP_TO: usize = 2;

/// Fly the drawn scenarios of a group with `spec` in lockstep (one by one when there are
/// at most [`SCALAR_UP_TO`]); the ones that failed to
/// draw get their `sample_failed` row. A panic anywhere in the group flies each run
/// again on its own ([`fly_drawn`]), so that the panic is pinned on its run and the
/// others keep their results.
fn fly_drawn_group(
    campaign: &Campaign,
    drawn: &[(u64, Result<Scenario, SampleError>)],
    spec: &ControllerSpec,
) -> Vec<RunRow> {
    let ok: Vec<(u64, &Scenario)> = drawn.iter().filter_map(|(run, d)| Some((*run, d.as_ref().ok()?))).collect();
    let flown = if ok.is_empty() {
        Ok(Vec::new())
    } else {
        // Nothing inside calls rayon, so no other task runs on this thread while the
        // hook is quiet.
        let _quiet = QuietPanics::new();
        std::panic::catch_unwind(|| {
            if let Some(run) = fault_panic_run().filter(|f| ok.iter().any(|(run, _)| run == f)) {
                panic!("fault injected by PROX_MC_FAULT_PANIC_RUN={run}");
            }
            if let Some(run) = fault_panic_group().filter(|f| ok.iter().any(|(run, _)| run == f)) {
                panic!("fault injected by PROX_MC_FAULT_PANIC_GROUP={run}");
            }
            if ok.len() <= SCALAR_UP_TO {
                ok.iter().map(|(run, scenario)| fly(*run, scenario, spec, &campaign.sim)).collect()
            } else {
                fly_lanes(&ok, spec, &campaign.sim)
            }
        })
    };
    let flown = match flown {
        Ok(flown) => flown,
        Err(payload) => {
            // The group's panic went unprinted: the run that panics prints it now, once.
            let rows: Vec<RunRow> = drawn.iter().map(|(run, d)| fly_drawn(campaign, *run, d, spec)).collect();
            if !rows.iter().any(|r| matches!(r.record.status, RunStatus::Panicked { .. })) {
                let runs: Vec<String> = ok.iter().map(|(run, _)| run.to_string()).collect();
                eprintln!(
                    "warning: the lane group of runs {} ({}) panicked, but none of them panics flown alone; their rows are the one-by-one flights': {}",
                    runs.join(", "),
                    spec.kind().name(),
                    panic_message(payload.as_ref())
                );
            }
            return rows;
        }
    };
    let mut records = flown.into_iter();
    drawn
        .iter()
        .map(|(run, d)| match d {
            Ok(scenario) => RunRow {
                record: records.next().expect("one record per drawn scenario"),
                params: Some(scenario.params()),
            },
            Err(e) => sample_failed(*run, spec, e),
        })
        .collect()
}

thread_local! {
    /// Set while this thread flies a lane group whose panic will be flown again run by run.
    static QUIET_PANICS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// While alive, a panic on this thread is not printed by the panic hook (the run that
/// panics is flown again on its own and prints it then, once). Installs, on first use, a
/// process-wide hook that defers to the previous one unless this thread's flag is set;
/// dropping restores the flag it found, so guards nest.
struct QuietPanics {
    was: bool,
}

impl QuietPanics {
    fn new() -> Self {
        static HOOK: std::sync::Once = std::sync::Once::new();
        HOOK.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if !QUIET_PANICS.with(std::cell::Cell::get) {
                    previous(info);
                }
            }));
        });
        Self { was: QUIET_PANICS.with(|q| q.replace(true)) }
    }
}

impl Drop for QuietPanics {
    fn drop(&mut self) {
        QUIET_PANICS.with(|q| q.set(self.was));
    }
}

/// Fly run `run` of `campaign` with controller `spec` alone (gain tuning): the same
/// scenario, drawn from the same keyed streams, as [`fly_run`] flies.
pub fn fly_one(campaign: &Campaign, run: u64, spec: &ControllerSpec) -> RunRow {
    fly_drawn(campaign, run, &draw(campaign, run), spec)
}

/// Draw run `run`'s scenario; a panic inside the draw is caught like a flight's and
/// recorded (as `sample_failed`, with the panic's message).
fn draw(campaign: &Campaign, run: u64) -> Result<Scenario, SampleError> {
    std::panic::catch_unwind(|| campaign.spec.draw(campaign.seed, run)).unwrap_or_else(|payload| {
        Err(SampleError {
            path: "(scenario)".into(),
            reason: format!("the draw panicked: {}", panic_message(payload.as_ref())),
        })
    })
}

/// Run `flight` (run `run` with `spec`), catching a panic as status `panicked` with its
/// message.
pub fn isolated(run: u64, spec: &ControllerSpec, flight: impl FnOnce() -> RunRecord) -> RunRecord {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(flight)).unwrap_or_else(|payload| RunRecord {
        run,
        controller: spec.kind(),
        status: RunStatus::Panicked { reason: panic_message(payload.as_ref()) },
        metrics: None,
    })
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic with a non-text payload".into())
}

/// Fault injection for the failure-isolation tests: with `PROX_MC_FAULT_PANIC_RUN=N` in
/// the environment, run `N` panics inside its flight (every controller). Read once.
fn fault_panic_run() -> Option<u64> {
    static RUN: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    fault_run(&RUN, "PROX_MC_FAULT_PANIC_RUN")
}

/// Fault injection: with `PROX_MC_FAULT_PANIC_GROUP=N`, the lane group holding run `N`
/// panics, and run `N` flown alone does not. Read once.
fn fault_panic_group() -> Option<u64> {
    static RUN: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    fault_run(&RUN, "PROX_MC_FAULT_PANIC_GROUP")
}

/// The run number in environment variable `var`, read into `cell` once.
fn fault_run(cell: &std::sync::OnceLock<Option<u64>>, var: &str) -> Option<u64> {
    *cell.get_or_init(|| std::env::var(var).ok().and_then(|v| v.parse().ok()))
}

/// Fly one drawn scenario. A panic inside the flight is caught and recorded as status
/// `panicked` with its message, so one bad run never aborts a campaign.
fn fly_drawn(campaign: &Campaign, run: u64, drawn: &Result<Scenario, SampleError>, spec: &ControllerSpec) -> RunRow {
    match drawn {
        Ok(scenario) => {
            let record = isolated(run, spec, || {
                if fault_panic_run() == Some(run) {
                    panic!("fault injected by PROX_MC_FAULT_PANIC_RUN={run}");
                }
                fly(run, scenario, spec, &campaign.sim)
            });
            RunRow { record, params: Some(scenario.params()) }
        }
        Err(e) => sample_failed(run, spec, e),
    }
}

/// The row of a run whose scenario could not be drawn.
pub fn sample_failed(run: u64, spec: &ControllerSpec, e: &SampleError) -> RunRow {
    RunRow {
        record: RunRecord {
            run,
            controller: spec.kind(),
            status: RunStatus::SampleFailed { reason: e.to_string() },
            metrics: None,
        },
        params: None,
    }
}

/// Fly chunks `chunks` of `campaign` in parallel, one chunk at a time, handing each
/// complete chunk, in run order, to `sink`. Stops before the next chunk, abandoning the
/// one in flight, once `stop` is set (SIGINT, SIGTERM): returns the runs flown and
/// whether it stopped early.
pub fn fly_chunks<E>(
    campaign: &Campaign,
    chunks: std::ops::Range<u64>,
    progress: &ProgressBar,
    stop: &AtomicBool,
    busy_ns: &AtomicU64,
    mut sink: impl FnMut(&[RunRow]) -> Result<(), E>,
) -> Result<(u64, bool), E> {
    let mut flown = 0;
    for chunk in chunks {
        let runs = chunk_runs(&(chunk..chunk + 1), campaign.runs);
        if stop.load(Ordering::Relaxed) {
            return Ok((flown, true));
        }
        // Whole lane groups of consecutive runs go to rayon.
        let groups: Vec<std::ops::Range<u64>> =
            runs.clone().step_by(LANE_GROUP).map(|start| start..(start + LANE_GROUP as u64).min(runs.end)).collect();
        let rows: Option<Vec<Vec<RunRow>>> = groups
            .into_par_iter()
            .map(|group| {
                if stop.load(Ordering::Relaxed) {
                    return None; // abandon the chunk
                }
                let t0 = Instant::now();
                let n = group.end - group.start;
                let rows = fly_group(campaign, group);
                busy_ns.fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
                progress.inc(n);
                Some(rows)
            })
            .collect();
        let Some(rows) = rows else { return Ok((flown, true)) };
        let rows: Vec<RunRow> = rows.into_iter().flatten().collect();
        sink(&rows)?;
        flown += runs.end - runs.start;
    }
    Ok((flown, false))
}

/// A progress bar on stderr: runs done, runs per second and ETA; hidden when stderr is
/// not a terminal or `quiet`.
pub fn progress_bar(runs: u64, quiet: bool) -> ProgressBar {
    progress_bar_of(runs, "runs", quiet)
}

/// A progress bar over `n` `unit`s (see [`progress_bar`]).
pub fn progress_bar_of(n: u64, unit: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  ETA {{eta}}");
    let style = ProgressStyle::with_template(&template).expect("the template is valid");
    bar.set_style(style);
    bar
}

/// The process's peak resident set so far [KiB] (`VmHWM` of `/proc/self/status`; `None`
/// where that file does not exist, i.e. off Linux).
fn vm_hwm_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// What `prox-mc run` produced.
pub struct RunOutcome {
    pub campaign: Campaign,
    pub out_dir: PathBuf,
    pub flown: Flown,
    pub summary: SummaryTable,
    pub verdicts: Vec<Verdict>,
    pub wall_s: f64,
}

impl RunOutcome {
    pub fn passed(&self) -> bool {
        self.verdicts.iter().all(|v| v.passed)
    }
}

/// The hash of a resolved campaign (with its `runs` and `seed`) and the prox-mc version:
/// 128 bits of FNV-1a over its JSON, as 32 hex digits. Resume and merge refuse results
/// whose hash differs. (A change detector, not a cryptographic digest.)
pub fn campaign_hash(campaign: &Campaign) -> String {
    let json = serde_json::to_string(&campaign.resolved).expect("JSON values serialise");
    let text = format!("prox-mc {}\n{json}", env!("CARGO_PKG_VERSION"));
    let (a, b) = crate::sampling::fnv1a128(text.as_bytes());
    format!("{a:016x}{b:016x}")
}

/// What an interrupted or sharded campaign keeps next to its parts
/// (`.runs.parquet.parts/state.json`), so that `--resume` continues the same campaign.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct ResumeState {
    campaign_hash: String,
    shard: Option<Shard>,
    chunk_runs: u64,
}

/// Why a campaign stopped before its end.
#[derive(Debug)]
pub struct Interrupted {
    pub complete_runs: u64,
    pub total_runs: u64,
    pub resume: String,
}

fn resume_command(file: &Path, opts: &RunOptions, out: &Path) -> String {
    let mut cmd = format!("prox-mc run {} --resume --out {}", file.display(), out.display());
    if let Some(r) = opts.runs {
        cmd += &format!(" --runs {r}");
    }
    if let Some(s) = opts.seed {
        cmd += &format!(" --seed {s}");
    }
    if let Some(sh) = opts.shard {
        cmd += &format!(" --shard {}/{}", sh.k, sh.n);
    }
    cmd
}

/// Stop flags set by SIGINT and SIGTERM (registered once per process).
fn stop_flag() -> &'static Arc<AtomicBool> {
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    STOP.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // A second signal exits at once with the interrupted code (the complete parts
            // stay); the first sets the flag. Registration fails only for a forbidden
            // signal; these two are allowed.
            let _ = signal_hook::flag::register_conditional_shutdown(
                signal,
                crate::exit::INTERRUPTED.into(),
                Arc::clone(&flag),
            );
            let _ = signal_hook::flag::register(signal, Arc::clone(&flag));
        }
        flag
    })
}

/// Validate, check the output directory, fly (or, with `--resume`, fly what is left),
/// write runs.parquet, summary.parquet, paired.parquet, manifest.json and (with gates)
/// thresholds.json and junit.xml. Nothing is written when the file or the options are
/// invalid. Every chunk is committed durably as it finishes; on SIGINT or SIGTERM the
/// chunk in flight is abandoned, the manifest says what is complete, and the command
/// returns [`Error::Interrupted`] with the resume command.
pub fn run(file: &Path, opts: &RunOptions) -> Result<RunOutcome, Error> {
    let mut campaign = config::load(file)?;
    campaign.override_with(opts.runs, opts.seed)?;
    let hash = campaign_hash(&campaign);
    let default_out = match opts.shard {
        None => Path::new("results").join(&campaign.name),
        Some(sh) => Path::new("results").join(&campaign.name).join(format!("shard-{}-of-{}", sh.k, sh.n)),
    };
    let out_dir = opts.out.clone().unwrap_or(default_out);
    let state = ResumeState { campaign_hash: hash.clone(), shard: opts.shard, chunk_runs: CHUNK_RUNS };
    let all = 0..chunk_count(campaign.runs);
    if let Some(sh) = opts.shard
        && sh.n > all.end
    {
        return Err(ConfigError::Override {
            flag: "--shard",
            value: format!("{}/{}", sh.k, sh.n),
            rule: format!(
                "the campaign has only {} chunks of {CHUNK_RUNS} runs, so N must be at most {}",
                all.end, all.end
            ),
        }
        .into());
    }
    let state_path = |dir: &OutputDir| dir.path().join(".runs.parquet.parts").join("state.json");
    let interrupted = out_dir.join(".runs.parquet.parts").join("state.json").exists();
    let resume_refused = |rule: String| -> Error {
        ConfigError::Override { flag: "--resume", value: out_dir.display().to_string(), rule }.into()
    };
    let (dir, mut writer) = if opts.resume && interrupted {
        let dir = OutputDir::existing(&out_dir)?;
        let text = std::fs::read_to_string(state_path(&dir)).unwrap_or_default();
        let old: ResumeState = serde_json::from_str(&text).map_err(|e| {
            resume_refused(format!("its .runs.parquet.parts/state.json is unreadable ({e}); start again with --force"))
        })?;
        if old != state {
            return Err(resume_refused(if old.campaign_hash != state.campaign_hash {
                format!(
                    "the campaign changed: its hash is {} but the interrupted one's is {}; resume with the same file, --runs and --seed, or start again with --force",
                    state.campaign_hash, old.campaign_hash
                )
            } else {
                format!(
                    "the interrupted campaign was shard {:?} with {}-run chunks; give the same --shard",
                    old.shard, old.chunk_runs
                )
            }));
        }
        let writer = RunsWriter::resume(&dir, "runs.parquet")?;
        (dir, writer)
    } else {
        if opts.resume && out_dir.join("manifest.json").exists() {
            // --resume of a campaign that is complete: nothing to fly, if it is this one
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out_dir.join("manifest.json")).unwrap_or_default())
                    .unwrap_or_default();
            if m["state"] == "complete"
                && m["campaign_hash"] == hash.as_str()
                && m["shard"] == serde_json::json!(opts.shard)
            {
                return Err(Error::AlreadyComplete { dir: out_dir, gates_passed: m["gates_passed"] != false });
            }
            return Err(resume_refused(format!(
                "holds a finished campaign with hash {} (shard {}), not this one ({hash}); start again with --force or choose another --out",
                m["campaign_hash"], m["shard"]
            )));
        }
        // --resume where nothing was started yet starts the campaign (a scheduler's
        // first attempt and its retries run the same command)
        let dir = OutputDir::prepare(&out_dir, opts.force)?;
        if opts.force {
            dir.remove_stale(&[])?; // never leave an earlier campaign's verdicts beside this one
        }
        let writer = RunsWriter::create(&dir, "runs.parquet")?;
        let json = serde_json::to_string_pretty(&state).expect("JSON values serialise");
        crate::sink::write_durably(&state_path(&dir), json.as_bytes())?;
        (dir, writer)
    };

    let started = chrono::Utc::now();
    let t0 = Instant::now();
    let chunks = opts.shard.map(|s| s.chunks(all.end)).unwrap_or(all);
    let runs = chunk_runs(&chunks, campaign.runs);
    let done = chunk_runs(&(chunks.start..chunks.start + writer.part_count() as u64), campaign.runs);
    let progress = progress_bar(runs.end - runs.start, opts.quiet);
    progress.inc(done.end - done.start);
    let stop = stop_flag();
    let busy_ns = AtomicU64::new(0);
    let in_progress = |complete: u64| {
        serde_json::json!({
            "state": "in_progress",
            "campaign_hash": hash,
            "campaign_file": file.display().to_string(),
            "shard": opts.shard,
            "run_range": [runs.start, runs.end],
            "complete_runs": [[runs.start, complete]],
            "resume": resume_command(file, opts, dir.path()),
        })
    };
    let mut complete = done.end;
    dir.write_text("manifest.json", &serde_json::to_string_pretty(&in_progress(complete)).expect("JSON"))?;
    let (flown_runs, stopped) = fly_chunks(
        &campaign,
        chunks.start + writer.part_count() as u64..chunks.end,
        &progress,
        stop,
        &busy_ns,
        |rows| {
            writer.write(rows)?;
            complete += rows.len() as u64 / campaign.controllers.len() as u64;
            dir.write_text("manifest.json", &serde_json::to_string_pretty(&in_progress(complete)).expect("JSON"))
                .map(drop)
        },
    )?;
    progress.finish_and_clear();
    if stopped || stop.load(Ordering::Relaxed) {
        return Err(Error::Interrupted(Interrupted {
            complete_runs: complete - runs.start,
            total_runs: runs.end - runs.start,
            resume: resume_command(file, opts, dir.path()),
        }));
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let busy_s = busy_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    let extra = serde_json::json!({
        "campaign_file": file.display().to_string(),
        "shard": opts.shard,
        "resumed_runs": done.end - done.start,
        "started_utc": started.to_rfc3339_opts(chrono::SecondsFormat::Millis, true),
        "wall_s": wall_s,
        "runs_per_s": flown_runs as f64 / wall_s,
        "cpu_to_wall_speedup": busy_s / wall_s,
    });
    let (summary, verdicts, counts) = finish_outputs(
        &campaign,
        &dir,
        writer,
        runs.clone(),
        extra,
        Optional { hive: opts.hive, no_plots: opts.no_plots },
        t0,
    )?;
    let flown = Flown { counts, busy_s, flown_runs };
    Ok(RunOutcome { campaign, out_dir: dir.path().to_path_buf(), flown, summary, verdicts, wall_s })
}

/// What [`finish_outputs`] returns: the summary, the gate verdicts, the status counts.
pub type Finished = (SummaryTable, Vec<Verdict>, Vec<(&'static str, StatusCounts)>);

/// After the flight: assemble runs.parquet from the writer's parts, compute the
/// statistics from them, write summary.parquet, paired.parquet, the gate files and the
/// final manifest (`extra` adds its keys), then remove the parts. `runs` is the run range
/// the parts hold.
pub fn finish_outputs(
    campaign: &Campaign,
    dir: &OutputDir,
    writer: RunsWriter,
    runs: std::ops::Range<u64>,
    extra: serde_json::Value,
    optional: Optional,
    t0: Instant,
) -> Result<Finished, Error> {
    // Clear every prox-mc output an earlier command left (under --force), so that a
    // failure from here on never leaves old and new results mixed.
    dir.remove_stale(&[])?;
    writer.finish()?;
    let hwm_flight_kib = vm_hwm_kib();
    let names: Vec<&str> = campaign.controllers.iter().map(|c| c.kind().name()).collect();
    let mut counts: Vec<(&'static str, StatusCounts)> =
        campaign.controllers.iter().map(|c| (c.kind().name(), StatusCounts::default())).collect();
    let mut spool = Spool::create(dir, names.len())?;
    for part in writer.part_paths() {
        spool.write_part(&part, |c, status| counts[c].1.add_name(status))?;
    }
    let stats = spool.statistics(&names)?;
    dir.write_frame("summary.parquet", Ok(stats.summary.clone()))?;
    let mut files = vec!["runs.parquet", "summary.parquet"];
    if optional.hive {
        for (k, part) in writer.part_paths().iter().enumerate() {
            crate::sink::write_hive_part(dir, part, k)?;
        }
        files.push(crate::sink::HIVE_DIR);
    }
    if let Some(paired) = &stats.paired {
        dir.write_frame("paired.parquet", Ok(paired.clone()))?;
        files.push("paired.parquet");
    }
    let verdicts = gates::evaluate(&campaign.thresholds, &stats.table);
    if !campaign.thresholds.is_empty() {
        let json = serde_json::to_string_pretty(&gates::to_json(&verdicts)).expect("JSON values serialise");
        dir.write_text("thresholds.json", &json)?;
        let xml = gates::junit(&campaign.name, &verdicts).map_err(|e| Error::Internal(format!("junit.xml: {e}")))?;
        dir.write_text("junit.xml", &xml)?;
        files.extend(["thresholds.json", "junit.xml"]);
    }
    let t_figures = Instant::now();
    let (drawn, sensitivity) = figures(campaign, dir, optional.no_plots)?;
    files.push("sensitivity.parquet");
    let figure_files: Vec<String> = drawn.iter().flat_map(|d| d.files()).collect();
    files.extend(figure_files.iter().map(String::as_str));
    let file = extra["campaign_file"].as_str().map(String::from).unwrap_or_else(|| {
        let shards: Vec<&str> =
            extra["merged_from"].as_array().into_iter().flatten().filter_map(|v| v.as_str()).collect();
        format!("merged from {}", shards.join(", "))
    });
    let ran = crate::report::pages::Ran {
        command: if extra["merged_from"].is_array() { "prox-mc merge" } else { "prox-mc run" },
        file,
        seed: Some(campaign.seed),
        wall_s: t0.elapsed().as_secs_f64(),
        extra: vec![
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
            ("campaign hash", campaign_hash(campaign)),
            ("threads", rayon::current_num_threads().to_string()),
        ]
        .into_iter()
        // a merge flies nothing: its own time is the wall time above
        .chain(
            extra["runs_per_s"]
                .as_f64()
                .map(|_| ("flight wall time", format!("{:.2} s", extra["wall_s"].as_f64().unwrap_or_default()))),
        )
        .collect(),
        no_figures: optional.no_plots.then_some("Figures were not drawn (--no-plots)."),
    };
    let report = crate::report::pages::CampaignReport {
        name: &campaign.name,
        summary_md: &crate::report::run_table(campaign, &stats.table),
        verdicts: &verdicts,
        summary: &stats.summary,
        paired: stats.paired.as_ref(),
        sensitivity: &sensitivity,
    };
    crate::report::pages::campaign(dir, &ran, &report, &drawn)?;
    files.push(crate::report::html::REPORT);
    let figures_wall_s = t_figures.elapsed().as_secs_f64();
    files.push("manifest.json");
    let mut manifest = serde_json::json!({
        "state": "complete",
        "prox_mc_version": env!("CARGO_PKG_VERSION"),
        "campaign_hash": campaign_hash(campaign),
        "campaign": &campaign.resolved,
        "runs": campaign.runs,
        "seed": campaign.seed,
        "chunk_runs": CHUNK_RUNS,
        "run_range": [runs.start, runs.end],
        "complete_runs": [[runs.start, runs.end]],
        "controllers": names,
        "finished_utc": chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Millis, true),
        "total_wall_s": t0.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
        "vm_hwm_after_flight_kib": hwm_flight_kib,
        "vm_hwm_before_manifest_kib": vm_hwm_kib(),
        "figures_wall_s": figures_wall_s,
        "status_counts": counts.iter().map(|(n, c)| (n.to_string(), serde_json::json!(c))).collect::<serde_json::Map<_, _>>(),
        "gates_passed": verdicts.iter().all(|v| v.passed),
        "files": files,
    });
    if let (Some(m), serde_json::Value::Object(extra)) = (manifest.as_object_mut(), extra) {
        m.extend(extra);
    }
    let json = serde_json::to_string_pretty(&manifest).expect("JSON values serialise");
    dir.write_text("manifest.json", &json)?;
    dir.remove_stale(&files)?;
    writer.remove_parts()?;
    Ok((stats.table, verdicts, counts))
}

/// sensitivity.parquet and (unless `no_plots`) the campaign figures, from the assembled
/// runs.parquet in `dir`.
fn figures(
    campaign: &Campaign,
    dir: &OutputDir,
    no_plots: bool,
) -> Result<(Vec<crate::plots::Drawn>, Sensitivity), Error> {
    let runs_parquet = dir.path().join("runs.parquet");
    let kinds: Vec<ControllerKind> = campaign.controllers.iter().map(|c| c.kind()).collect();
    let data = CampaignData::read(&runs_parquet, &kinds)?;
    let sensitivity = Sensitivity::compute(&runs_parquet, &data)?;
    dir.write_frame("sensitivity.parquet", sensitivity.frame())?;
    if no_plots {
        return Ok((Vec::new(), sensitivity));
    }
    let b = &campaign.sim.bands;
    let f = crate::plots::CampaignFigures {
        data: &data,
        sensitivity: &sensitivity,
        runs_parquet: &runs_parquet,
        bands: [b.q_e, b.w_e_rad_s, b.r_e_m, b.v_e_m_s],
        horizon_s: campaign.sim.horizon_s,
    };
    let drawn = crate::plots::campaign_figures(dir, &f)?;
    Ok((drawn, sensitivity))
}

/// `prox-mc merge`: check that the shard outputs `dirs` come from the same campaign (hash),
/// are complete, and cover every run exactly once; then write to `out` the runs.parquet
/// (the same parts, so the same bytes), summary.parquet, paired.parquet, gates and
/// manifest of a single-machine run.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool, optional: Optional) -> Result<RunOutcome, Error> {
    let t0 = Instant::now();
    let bad = |dir: &Path, rule: String| -> Error {
        ConfigError::Override { flag: "merge", value: dir.display().to_string(), rule }.into()
    };
    let mut shards = Vec::new();
    for dir in dirs {
        let path = dir.join("manifest.json");
        let text =
            std::fs::read_to_string(&path).map_err(|e| bad(dir, format!("has no readable manifest.json ({e})")))?;
        let m: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(dir, format!("manifest.json is not JSON: {e}")))?;
        if m["state"] != "complete" {
            return Err(bad(dir, "is not a complete run (resume it first: its manifest.json says how)".into()));
        }
        if m["chunk_runs"] != CHUNK_RUNS {
            return Err(bad(
                dir,
                format!("was written with chunks of {} runs; this prox-mc uses {CHUNK_RUNS}", m["chunk_runs"]),
            ));
        }
        let range = m["run_range"].as_array().and_then(|r| Some((r.first()?.as_u64()?, r.get(1)?.as_u64()?)));
        let hash = m["campaign_hash"].as_str().map(String::from);
        let (Some((lo, hi)), Some(hash)) = (range, hash) else {
            return Err(bad(dir, "manifest.json lacks run_range or campaign_hash".into()));
        };
        shards.push((lo, hi, hash, m, dir.clone()));
    }
    shards.sort_by_key(|s| (s.0, s.1));
    let (hash, first) = (shards[0].2.clone(), shards[0].4.clone());
    for s in &shards {
        if s.2 != hash {
            return Err(bad(&s.4, format!("comes from campaign hash {}, but {} from {hash}", s.2, first.display())));
        }
    }
    let campaign = config::from_resolved(&shards[0].3["campaign"])
        .map_err(|e| bad(&first, format!("its campaign does not validate: {e:?}")))?;
    if campaign_hash(&campaign) != hash {
        return Err(bad(
            &first,
            format!(
                "its campaign hash {hash} is not this prox-mc's for the same campaign ({}); merge with the version that ran it",
                campaign_hash(&campaign)
            ),
        ));
    }
    let mut next = 0;
    for (lo, hi, _, _, dir) in &shards {
        match lo.cmp(&next) {
            std::cmp::Ordering::Less => {
                return Err(bad(dir, format!("runs {lo}..{} are also in another shard", next.min(*hi))));
            }
            std::cmp::Ordering::Greater => return Err(bad(dir, format!("runs {next}..{lo} are in no shard"))),
            std::cmp::Ordering::Equal => next = *hi,
        }
    }
    if next != campaign.runs {
        return Err(bad(&shards.last().expect("one").4, format!("runs {next}..{} are in no shard", campaign.runs)));
    }

    // Check every shard's runs.parquet before anything is written.
    let nc = campaign.controllers.len();
    for (lo, hi, _, _, shard_dir) in &shards {
        let path = shard_dir.join("runs.parquet");
        let rows = ((hi - lo) as usize) * nc;
        let run_at = |i: usize| -> Option<u64> { crate::sink::first_run(&crate::sink::read_rows(&path, i, 1).ok()?) };
        let (first, last) = (run_at(0), if rows > 0 { run_at(rows - 1) } else { None });
        let n = crate::sink::row_count(&path).ok();
        if n != Some(rows) || first != Some(*lo) || last != hi.checked_sub(1) {
            return Err(bad(
                shard_dir,
                format!("its runs.parquet does not hold runs {lo}..{hi} ({rows} rows), as its manifest says"),
            ));
        }
    }
    let dir = OutputDir::prepare(out, force)?;
    let mut writer = RunsWriter::create(&dir, "runs.parquet")?.discard_on_drop();
    for (lo, hi, _, _, shard_dir) in &shards {
        let path = shard_dir.join("runs.parquet");
        let mut start = *lo;
        while start < *hi {
            let end = (start + CHUNK_RUNS).min(*hi);
            let offset = ((start - lo) as usize) * nc;
            let df = crate::sink::read_rows(&path, offset, (end - start) as usize * nc)?;
            let first_run = crate::sink::first_run(&df);
            if df.height() != (end - start) as usize * nc || first_run != Some(start) {
                return Err(bad(shard_dir, format!("runs.parquet does not hold runs {start}..{end} in order")));
            }
            writer.write_frame(df)?;
            start = end;
        }
    }
    let extra = serde_json::json!({
        "merged_from": shards.iter().map(|s| s.4.display().to_string()).collect::<Vec<_>>(),
        "shard": null,
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    let (summary, verdicts, counts) = finish_outputs(&campaign, &dir, writer, 0..campaign.runs, extra, optional, t0)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let flown = Flown { counts, busy_s: 0.0, flown_runs: 0 };
    Ok(RunOutcome { campaign, out_dir: dir.path().to_path_buf(), flown, summary, verdicts, wall_s })
}

/// What `prox-mc check` found.
pub struct CheckOutcome {
    pub campaign: Campaign,
    /// the resolved campaign as YAML, every default filled in
    pub resolved_yaml: String,
    /// [s] wall time per run with every controller, timed here on the first lane group
    /// (runs 0 to 3, as `run` flies them)
    pub run_s: f64,
    /// runs in the timed group
    pub timed_runs: u64,
    /// [s] estimated wall time of the whole campaign on this machine
    pub estimate_s: f64,
    pub threads: usize,
}

/// Validate `file` (with the overrides), resolve it and estimate its run time by timing
/// the first lane group (runs 0 to 3, flown as `run` flies them). Writes nothing.
pub fn check(file: &Path, runs: Option<u64>, seed: Option<u64>) -> Result<CheckOutcome, Error> {
    let mut campaign = config::load(file)?;
    campaign.override_with(runs, seed)?;
    let resolved_yaml = serde_saphyr::to_string(&campaign.resolved)
        .map_err(|e| Error::Internal(format!("cannot print the resolved campaign: {e}")))?;
    let timed_runs = campaign.runs.clamp(1, LANE_GROUP as u64);
    let t0 = Instant::now();
    let _ = fly_group(&campaign, 0..timed_runs);
    let run_s = t0.elapsed().as_secs_f64() / timed_runs as f64;
    let threads = rayon::current_num_threads();
    let estimate_s = run_s * campaign.runs as f64 / threads.min(campaign.runs as usize).max(1) as f64;
    Ok(CheckOutcome { campaign, resolved_yaml, run_s, timed_runs, estimate_s, threads })
}
