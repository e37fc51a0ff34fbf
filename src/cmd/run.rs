//! `prox-mc run`: validate the campaign, take the output directory's lock, check it (or
//! pick up an interrupted campaign with `--resume`, keeping only the parts that verify),
//! fly the missing chunks into durable parts of runs.parquet, then write the statistics,
//! gates, figures, report and manifest.
//!
//! Old results are kept until new ones are flown: `--force` over a complete directory
//! flies into the hidden parts and leaves the old outputs and their manifest.json
//! untouched until the flight is complete; only then does `cmd::finish` mark the
//! directory in progress and replace the outputs. A `kill -9` at any moment leaves the old
//! complete results, or a new campaign that `--resume` continues.

use super::Done;
use super::error::{Error, exit};
use super::finish::{Finishing, finish_campaign};
use super::progress_bar;
use crate::campaign::{Flown, Interrupted, RunOutcome, Shard, chunk_count, chunk_runs, fly_chunks, stop_flag};
use crate::confidence::Method;
use crate::config;
use crate::gates::Tallies;
use crate::output::manifest::{self, InProgressManifest, MANIFEST_VERSION, Manifest, ResumeState, State};
use crate::output::manifest::{StopReason, Stopping};
use crate::output::{OutputDir, RunsLayout, RunsWriter, write_durably};
use crate::summary::Side;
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
    /// `--until-decided`: as `runs: {max: runs, until: decided}`
    pub until_decided: bool,
}

/// `arg` quoted for a POSIX shell: as it is when it holds only characters no shell
/// treats specially, else in single quotes (a single quote inside as `'\''`).
pub fn shell_quote(arg: &str) -> String {
    let plain = !arg.is_empty() && arg.bytes().all(|b| b.is_ascii_alphanumeric() || b"@%+=:,./_-".contains(&b));
    if plain { arg.to_string() } else { format!("'{}'", arg.replace('\'', r"'\''")) }
}

/// The command that continues an interrupted campaign with every choice that shaped
/// its outputs, quoted so that it can be pasted into a POSIX shell.
pub fn resume_command(file: &Path, opts: &RunOptions, out: &Path) -> String {
    let mut args = vec![
        "prox-mc".to_string(),
        "run".into(),
        file.display().to_string(),
        "--resume".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    if let Some(r) = opts.runs {
        args.extend(["--runs".into(), r.to_string()]);
    }
    if let Some(s) = opts.seed {
        args.extend(["--seed".into(), s.to_string()]);
    }
    if let Some(sh) = opts.shard {
        args.extend(["--shard".into(), sh.to_string()]);
    }
    if opts.hive {
        args.push("--hive".into());
    }
    if opts.no_plots {
        args.push("--no-plots".into());
    }
    if opts.until_decided {
        args.push("--until-decided".into());
    }
    args.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
}

/// Validate, check the output directory, fly (or, with `--resume`, fly what is left),
/// write runs.parquet, summary.parquet, paired.parquet, manifest.json and (with gates)
/// thresholds.json and junit.xml. Nothing is written when the file or the options are
/// invalid, or when another prox-mc holds the directory. Every chunk is committed
/// durably as it finishes; on SIGINT or SIGTERM the chunk in flight is abandoned, the
/// manifest says what is complete, and the command returns [`Error::Interrupted`] with
/// the resume command.
pub fn run(file: &Path, opts: &RunOptions) -> Result<Done<RunOutcome>, Error> {
    let mut loaded = config::load_file(file)?;
    loaded.override_with(opts.runs, opts.seed)?;
    if opts.until_decided {
        loaded.until_decided()?;
    }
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
            format!(
                "the campaign has only {} chunks of {} runs, so N must be at most {}",
                all.end, state.chunk_runs, all.end
            ),
        ));
    }
    let chunks = opts.shard.map(|s| s.chunks(all.end)).unwrap_or(all);
    let runs = chunk_runs(&chunks, campaign.runs);
    let expected: Vec<(u64, std::ops::Range<u64>)> =
        chunks.clone().map(|k| (k, chunk_runs(&(k..k + 1), campaign.runs))).collect();
    let nc = campaign.controllers.len();
    let resume_refused = |rule: String| Error::refused("--resume", out_dir.display(), rule);
    let (dir, mut writer) = if opts.resume && ResumeState::path(&out_dir).exists() {
        let dir = OutputDir::existing(&out_dir)?;
        let old = ResumeState::read(dir.path()).map_err(&resume_refused)?;
        if (&old.campaign_hash, old.shard, old.chunk_runs) != (&state.campaign_hash, state.shard, state.chunk_runs) {
            return Err(resume_refused(if old.campaign_hash != state.campaign_hash {
                format!(
                    "the campaign changed: its hash is {} but the interrupted one's is {}; resume with the same file, --runs and --seed, or start again with --force",
                    state.campaign_hash, old.campaign_hash
                )
            } else {
                format!(
                    "the interrupted campaign was shard {} with {}-run chunks; give the same --shard",
                    old.shard.map_or("none".to_string(), |s| s.to_string()),
                    old.chunk_runs
                )
            }));
        }
        let (writer, rejected) =
            RunsWriter::resume(&dir, "runs.parquet", old, &expected, nc, &RunsLayout::of(campaign))?;
        for r in rejected {
            eprintln!(
                "warning: part {} of runs.parquet failed verification ({}); set aside as {} and flown again",
                r.index,
                r.reason,
                r.moved_to.display()
            );
        }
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
        let writer = RunsWriter::create(&dir, "runs.parquet", state, &RunsLayout::of(campaign))?;
        (dir, writer)
    };

    let started = chrono::Utc::now();
    let t0 = Instant::now();
    let done_runs: u64 = writer.records().map(|r| r.runs[1] - r.runs[0]).sum();
    let progress = progress_bar(runs.end - runs.start, "runs", opts.quiet);
    progress.inc(done_runs);
    let stop = stop_flag(exit::INTERRUPTED);
    let busy_ns = AtomicU64::new(0);
    let resume = resume_command(file, opts, dir.path());
    let in_progress = |writer: &RunsWriter| InProgressManifest {
        manifest_version: MANIFEST_VERSION,
        state: State::InProgress,
        prox_mc_version: env!("CARGO_PKG_VERSION").into(),
        campaign_hash: hash.clone(),
        campaign_file: file.display().to_string(),
        shard: opts.shard,
        run_range: [runs.start, runs.end],
        complete_runs: complete_ranges(writer.records().map(|r| r.runs)),
        resume: resume.clone(),
    };
    // Over the complete results of an earlier campaign (--force), the in-progress record
    // stays beside the parts until the flight is complete, and the old manifest.json
    // keeps describing the old outputs.
    let over_old = matches!(manifest::read(dir.path()), Ok(Some(Manifest::Complete(_))));
    let record_path = if over_old { ".runs.parquet.parts/manifest.json" } else { "manifest.json" };
    let write_record = |m: &InProgressManifest| {
        let json = serde_json::to_string_pretty(m).expect("a manifest serialises");
        write_durably(&dir.path().join(record_path), json.as_bytes())
    };
    write_record(&in_progress(&writer))?;
    let mut flown_runs = 0;
    let mut stopped = false;
    // `runs: {until: decided}` on one machine: chunk after chunk in order, the gates
    // looked at after each; a shard flies its whole slice and `merge` finds the stop.
    let sequential = campaign.until_decided && opts.shard.is_none();
    let mut looks = sequential.then(|| Looks::new(campaign));
    let mut stopping = None;
    // with looks every chunk is its own range, those already on disk only read back
    let ranges: Vec<std::ops::Range<u64>> = match looks {
        Some(_) => chunks.clone().map(|k| k..k + 1).collect(),
        None => missing_ranges(&chunks, |k| writer.has_part(k)),
    };
    for range in ranges {
        let k = range.start;
        if let (Some(looks), true) = (&mut looks, writer.has_part(k)) {
            let part = writer.part_path(k).ok_or_else(|| Error::Internal(format!("part {k} is not committed")))?;
            crate::output::read_part_runs(&part, nc, |_, sides, _| looks.tallies.add(sides))?;
        } else {
            let (flown, stop_early) = fly_chunks(campaign, range, &|n| progress.inc(n), stop, &busy_ns, |k, rows| {
                if let Some(looks) = &mut looks {
                    looks.add_rows(rows, nc);
                }
                writer.write(k, chunk_runs(&(k..k + 1), campaign.runs), rows)?;
                write_record(&in_progress(&writer))
            })?;
            flown_runs += flown;
            if stop_early {
                stopped = true;
                break;
            }
        }
        if let Some(record) = looks.as_mut().and_then(|l| l.look(k, chunks.end)) {
            stopping = Some(record);
            break;
        }
    }
    progress.finish_and_clear();
    let complete: u64 = writer.records().map(|r| r.runs[1] - r.runs[0]).sum();
    if stopped || stop.load(Ordering::Relaxed) {
        return Err(Error::Interrupted(Interrupted {
            complete_runs: complete,
            total_runs: runs.end - runs.start,
            resume,
        }));
    }
    // a campaign that stopped when its gates were decided holds the first runs only
    let kept = match &stopping {
        Some(record) => {
            let end = record.runs;
            if writer.records().any(|r| r.runs[1] > end) {
                return Err(Error::Internal(format!("parts beyond the stop at {end} runs")));
            }
            runs.start..end
        }
        None => runs.clone(),
    };
    let wall_s = t0.elapsed().as_secs_f64();
    let busy_s = busy_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    let finishing = Finishing {
        campaign_file: Some(file.display().to_string()),
        merged_from: None,
        shard: opts.shard,
        resumed_runs: Some(done_runs),
        started_utc: Some(started.to_rfc3339_opts(chrono::SecondsFormat::Millis, true)),
        wall_s,
        runs_per_s: Some(flown_runs as f64 / wall_s),
        cpu_to_wall_speedup: Some(busy_s / wall_s),
        hive: opts.hive,
        no_plots: opts.no_plots,
        in_progress: in_progress(&writer),
        stop: Some(stop),
        stopping,
    };
    let mut loaded = loaded.clone();
    if finishing.stopping.is_some() {
        loaded.campaign.runs = kept.end; // the campaign is the runs it kept
    }
    let (summary, verdicts, counts) = finish_campaign(&loaded, &hash, dir.clone(), writer, kept, &finishing, t0)?;
    let flown = Flown { counts, busy_s, flown_runs };
    let outcome = RunOutcome { campaign: loaded.campaign, flown, summary, verdicts, wall_s };
    Ok(Done { outcome, out_dir: dir.path().to_path_buf() })
}

/// The looks of a `runs: {until: decided}` campaign at its gates, chunk after chunk.
pub struct Looks {
    pub tallies: Tallies,
    max_runs: u64,
    chunk_runs: u64,
    /// per gate: the runs at the first look that found it decided
    decided_at: Vec<Option<u64>>,
}

impl Looks {
    pub fn new(campaign: &crate::campaign::Campaign) -> Self {
        let names = campaign.controller_names();
        Self {
            tallies: Tallies::new(&campaign.thresholds, &names, Method::Sequential),
            max_runs: campaign.runs,
            chunk_runs: crate::campaign::CHUNK_RUNS,
            decided_at: vec![None; campaign.thresholds.len()],
        }
    }

    /// Count a chunk's rows (one per controller per run, in run order).
    pub fn add_rows(&mut self, rows: &[crate::campaign::RunRow], controllers: usize) {
        let mut sides = vec![Side::default(); controllers];
        for run in rows.chunks(controllers) {
            for (side, row) in sides.iter_mut().zip(run) {
                *side = Side::of(&row.record);
            }
            self.tallies.add(&sides);
        }
    }

    /// After chunk `k` (of `chunks`): the stop record when every gate is decided or this
    /// was the last chunk.
    pub fn look(&mut self, k: u64, chunks: u64) -> Option<Stopping> {
        let runs = ((k + 1) * self.chunk_runs).min(self.max_runs);
        for (at, decided) in self.decided_at.iter_mut().zip(self.tallies.decided()) {
            if decided && at.is_none() {
                *at = Some(runs);
            }
        }
        let undecided = self.tallies.undecided();
        let reason = if undecided == 0 {
            StopReason::Decided
        } else if k + 1 >= chunks {
            StopReason::MaxRuns
        } else {
            return None;
        };
        Some(Stopping {
            rule: "until decided".into(),
            reason,
            runs,
            max_runs: self.max_runs,
            looks: k + 1,
            undecided_gates: undecided as u64,
            gates_decided_at_runs: self.decided_at.clone(),
            method: Method::Sequential.name().into(),
        })
    }
}

/// The maximal runs of consecutive chunks of `chunks` that `present` says are missing.
fn missing_ranges(chunks: &std::ops::Range<u64>, present: impl Fn(u64) -> bool) -> Vec<std::ops::Range<u64>> {
    let mut out: Vec<std::ops::Range<u64>> = Vec::new();
    for k in chunks.clone().filter(|&k| !present(k)) {
        match out.last_mut() {
            Some(r) if r.end == k => r.end = k + 1,
            _ => out.push(k..k + 1),
        }
    }
    out
}

/// Run ranges `[start, end)`, in order, merged where they touch.
fn complete_ranges(ranges: impl Iterator<Item = [u64; 2]>) -> Vec<[u64; 2]> {
    let mut out: Vec<[u64; 2]> = Vec::new();
    for r in ranges {
        match out.last_mut() {
            Some(last) if last[1] == r[0] => last[1] = r[1],
            _ => out.push(r),
        }
    }
    out
}

/// What `prox-mc run` prints: the summary table, the gates and where the files are.
pub fn report(d: &Done<RunOutcome>) -> String {
    crate::report::run_outcome(&d.outcome, &d.out_dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Oracle: a POSIX shell reads each quoted argument back as the argument itself.
    #[test]
    fn shell_quoting_round_trips_through_sh() {
        let args = ["plain/path.yaml", "camp dir/rob 10.yaml", "it's", "", "$HOME `x` \"q\" \\ *", "a'b'c", "-x=1,2"];
        for a in args {
            let out = std::process::Command::new("sh").arg("-c").arg(format!("printf %s {}", shell_quote(a))).output();
            let out = out.expect("sh runs");
            assert_eq!(String::from_utf8_lossy(&out.stdout), a, "{}", shell_quote(a));
        }
    }

    #[test]
    fn missing_chunks_form_maximal_ranges() {
        let present = [0u64, 1, 4, 6];
        assert_eq!(missing_ranges(&(0..8), |k| present.contains(&k)), [2..4, 5..6, 7..8]);
        assert_eq!(missing_ranges(&(3..5), |_| true), Vec::<std::ops::Range<u64>>::new());
        assert_eq!(complete_ranges([[0, 256], [256, 512], [768, 1000]].into_iter()), [[0, 512], [768, 1000]]);
    }
}
