//! `prox-mc run`: validate the campaign, check the output directory (or pick up an
//! interrupted campaign with `--resume`), fly chunk after chunk into durable parts of
//! runs.parquet, then write the statistics, gates, figures, report and manifest.

use super::Done;
use super::error::{Error, exit};
use super::finish::{Finishing, finish_campaign};
use super::progress_bar;
use crate::campaign::{
    CHUNK_RUNS, Flown, Interrupted, RunOutcome, Shard, chunk_count, chunk_runs, fly_chunks, stop_flag,
};
use crate::config;
use crate::output::manifest::{self, InProgressManifest, MANIFEST_VERSION, Manifest, ResumeState, State};
use crate::output::{OutputDir, RunsWriter, write_durably};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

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

/// The command that continues an interrupted campaign with the same choices.
fn resume_command(file: &Path, opts: &RunOptions, out: &Path) -> String {
    let mut cmd = format!("prox-mc run {} --resume --out {}", file.display(), out.display());
    if let Some(r) = opts.runs {
        cmd += &format!(" --runs {r}");
    }
    if let Some(s) = opts.seed {
        cmd += &format!(" --seed {s}");
    }
    if let Some(sh) = opts.shard {
        cmd += &format!(" --shard {sh}");
    }
    cmd
}

/// Validate, check the output directory, fly (or, with `--resume`, fly what is left),
/// write runs.parquet, summary.parquet, paired.parquet, manifest.json and (with gates)
/// thresholds.json and junit.xml. Nothing is written when the file or the options are
/// invalid. Every chunk is committed durably as it finishes; on SIGINT or SIGTERM the
/// chunk in flight is abandoned, the manifest says what is complete, and the command
/// returns [`Error::Interrupted`] with the resume command.
pub fn run(file: &Path, opts: &RunOptions) -> Result<Done<RunOutcome>, Error> {
    let mut loaded = config::load_file(file)?;
    loaded.override_with(opts.runs, opts.seed)?;
    let hash = loaded.hash();
    let campaign = &loaded.campaign;
    let default_out = match opts.shard {
        None => super::default_out(&campaign.name),
        Some(sh) => super::default_out(&campaign.name).join(format!("shard-{}-of-{}", sh.k, sh.n)),
    };
    let out_dir = opts.out.clone().unwrap_or(default_out);
    let state = ResumeState::new(&hash, opts.shard);
    let all = 0..chunk_count(campaign.runs);
    if let Some(sh) = opts.shard
        && sh.n > all.end
    {
        return Err(Error::refused(
            "--shard",
            sh,
            format!("the campaign has only {} chunks of {CHUNK_RUNS} runs, so N must be at most {}", all.end, all.end),
        ));
    }
    let interrupted = ResumeState::path(&out_dir).exists();
    let resume_refused = |rule: String| Error::refused("--resume", out_dir.display(), rule);
    let (dir, mut writer) = if opts.resume && interrupted {
        let dir = OutputDir::existing(&out_dir)?;
        let old = ResumeState::read(dir.path()).map_err(&resume_refused)?;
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
            return Err(match manifest::read(&out_dir).map_err(&resume_refused)? {
                Some(Manifest::Complete(m)) if m.campaign_hash == hash && m.shard == opts.shard => {
                    Error::AlreadyComplete { dir: out_dir, gates_passed: m.gates_passed }
                }
                Some(Manifest::Complete(m)) => resume_refused(format!(
                    "holds a finished campaign with hash {} (shard {}), not this one ({hash}); start again with --force or choose another --out",
                    m.campaign_hash,
                    m.shard.map_or("none".to_string(), |s| s.to_string())
                )),
                _ => resume_refused(
                    "holds a manifest.json of a campaign in progress but no state of its parts; start again with --force"
                        .into(),
                ),
            });
        }
        // --resume where nothing was started yet starts the campaign (a scheduler's
        // first attempt and its retries run the same command)
        let dir = OutputDir::prepare(&out_dir, opts.force)?;
        if opts.force {
            dir.remove_stale(&[])?; // never leave an earlier campaign's verdicts beside this one
        }
        let writer = RunsWriter::create(&dir, "runs.parquet")?;
        let json = serde_json::to_string_pretty(&state).expect("JSON values serialise");
        write_durably(&ResumeState::path(dir.path()), json.as_bytes())?;
        (dir, writer)
    };

    let started = chrono::Utc::now();
    let t0 = Instant::now();
    let chunks = opts.shard.map(|s| s.chunks(all.end)).unwrap_or(all);
    let runs = chunk_runs(&chunks, campaign.runs);
    let done = chunk_runs(&(chunks.start..chunks.start + writer.part_count() as u64), campaign.runs);
    let progress = progress_bar(runs.end - runs.start, "runs", opts.quiet);
    progress.inc(done.end - done.start);
    let stop = stop_flag(exit::INTERRUPTED);
    let busy_ns = AtomicU64::new(0);
    let resume = resume_command(file, opts, dir.path());
    let in_progress = |complete: u64| InProgressManifest {
        manifest_version: MANIFEST_VERSION,
        state: State::InProgress,
        prox_mc_version: env!("CARGO_PKG_VERSION").into(),
        campaign_hash: hash.clone(),
        campaign_file: file.display().to_string(),
        shard: opts.shard,
        run_range: [runs.start, runs.end],
        complete_runs: vec![[runs.start, complete]],
        resume: resume.clone(),
    };
    let write_manifest = |complete: u64| {
        let json = serde_json::to_string_pretty(&in_progress(complete)).expect("a manifest serialises");
        dir.write_text("manifest.json", &json).map(drop)
    };
    let mut complete = done.end;
    write_manifest(complete)?;
    let (flown_runs, stopped) = fly_chunks(
        campaign,
        chunks.start + writer.part_count() as u64..chunks.end,
        &|n| progress.inc(n),
        stop,
        &busy_ns,
        |rows| {
            writer.write(rows)?;
            complete += rows.len() as u64 / campaign.controllers.len() as u64;
            write_manifest(complete)
        },
    )?;
    progress.finish_and_clear();
    if stopped || stop.load(Ordering::Relaxed) {
        return Err(Error::Interrupted(Interrupted {
            complete_runs: complete - runs.start,
            total_runs: runs.end - runs.start,
            resume,
        }));
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let busy_s = busy_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    let finishing = Finishing {
        campaign_file: Some(file.display().to_string()),
        merged_from: None,
        shard: opts.shard,
        resumed_runs: Some(done.end - done.start),
        started_utc: Some(started.to_rfc3339_opts(chrono::SecondsFormat::Millis, true)),
        wall_s,
        runs_per_s: Some(flown_runs as f64 / wall_s),
        cpu_to_wall_speedup: Some(busy_s / wall_s),
        hive: opts.hive,
        no_plots: opts.no_plots,
    };
    let (summary, verdicts, counts) = finish_campaign(&loaded, &hash, dir.clone(), writer, runs, &finishing, t0)?;
    let flown = Flown { counts, busy_s, flown_runs };
    let outcome = RunOutcome { campaign: loaded.campaign, flown, summary, verdicts, wall_s };
    Ok(Done { outcome, out_dir: dir.path().to_path_buf() })
}

/// What `prox-mc run` prints: the summary table, the gates and where the files are.
pub fn report(d: &Done<RunOutcome>) -> String {
    crate::report::run_outcome(&d.outcome, &d.out_dir)
}
