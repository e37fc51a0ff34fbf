//! `prox-mc merge`: check that shard outputs come from the same campaign, are complete and
//! cover every run exactly once, then write the outputs of a single-machine run.

use super::Done;
use super::error::Error;
use super::finish::{Finishing, finish_campaign};
use super::run::shell_quote;
use crate::campaign::{CHUNK_RUNS, Flown, RunOutcome, chunk_count};
use crate::config;
use crate::output::manifest::{self, CompleteManifest, InProgressManifest, MANIFEST_VERSION, Manifest, State};
use crate::output::{OutputDir, RunsLayout, RunsWriter, first_run, read_rows, row_count, runs_frame, sha256_file};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The optional outputs of a merge.
#[derive(Debug, Clone, Copy, Default)]
pub struct MergeOptions {
    /// also write the Hive-partitioned copy of runs.parquet
    pub hive: bool,
    /// skip the figures
    pub no_plots: bool,
}

/// One shard directory and its manifest.
struct ShardDir {
    dir: PathBuf,
    manifest: Box<CompleteManifest>,
}

impl ShardDir {
    fn lo(&self) -> u64 {
        self.manifest.run_range[0]
    }
    fn hi(&self) -> u64 {
        self.manifest.run_range[1]
    }
}

/// A refusal of shard directory `dir`.
fn bad(dir: &Path, rule: impl Into<String>) -> Error {
    Error::refused("merge", dir.display(), rule)
}

/// Merge the shard outputs `dirs` into `out`: the same parts, so the same runs.parquet
/// bytes, and the summary.parquet, paired.parquet, gates and manifest of a
/// single-machine run. Nothing is written unless every shard's manifest, campaign and
/// run range check out; the rows are then checked chunk by chunk as they are copied.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool, opts: MergeOptions) -> Result<Done<RunOutcome>, Error> {
    let t0 = Instant::now();
    let mut shards = Vec::new();
    for dir in dirs {
        let manifest = match manifest::read(dir).map_err(|rule| bad(dir, rule))? {
            None => return Err(bad(dir, "has no manifest.json: it is not the output of `prox-mc run --shard`")),
            Some(Manifest::InProgress(_)) => {
                return Err(bad(dir, "is not a complete run (resume it first: its manifest.json says how)"));
            }
            Some(Manifest::Complete(m)) => m,
        };
        if manifest.chunk_runs != CHUNK_RUNS {
            return Err(bad(
                dir,
                format!("was written with chunks of {} runs; this prox-mc uses {CHUNK_RUNS}", manifest.chunk_runs),
            ));
        }
        shards.push(ShardDir { dir: dir.clone(), manifest });
    }
    shards.sort_by_key(|s| (s.lo(), s.hi()));
    let first = &shards[0];
    let hash = first.manifest.campaign_hash.clone();
    for s in &shards {
        if s.manifest.campaign_hash != hash {
            return Err(bad(
                &s.dir,
                format!(
                    "comes from campaign hash {}, but {} from {hash}",
                    s.manifest.campaign_hash,
                    first.dir.display()
                ),
            ));
        }
    }
    let loaded = config::from_resolved(&first.manifest.campaign).map_err(|errors| {
        let list: Vec<String> = errors.iter().map(ToString::to_string).collect();
        bad(&first.dir, format!("its campaign does not validate: {}", list.join("; ")))
    })?;
    if loaded.hash() != hash {
        return Err(bad(
            &first.dir,
            format!(
                "its campaign hash {hash} is not this prox-mc's for the same campaign ({}); merge with the version that ran it",
                loaded.hash()
            ),
        ));
    }
    let campaign = &loaded.campaign;
    let mut next = 0;
    for s in &shards {
        match s.lo().cmp(&next) {
            std::cmp::Ordering::Less => {
                return Err(bad(&s.dir, format!("runs {}..{} are also in another shard", s.lo(), next.min(s.hi()))));
            }
            std::cmp::Ordering::Greater => return Err(bad(&s.dir, format!("runs {next}..{} are in no shard", s.lo()))),
            std::cmp::Ordering::Equal => next = s.hi(),
        }
    }
    if next != campaign.runs {
        let last = &shards.last().expect("one").dir;
        return Err(bad(last, format!("runs {next}..{} are in no shard", campaign.runs)));
    }

    // Check every shard's runs.parquet before anything is written: its bytes are the ones
    // its manifest recorded, and it holds the runs the manifest says.
    let nc = campaign.controllers.len();
    for s in &shards {
        let path = s.dir.join("runs.parquet");
        let recorded = s.manifest.sha256.get("runs.parquet");
        let sha = sha256_file(&path).map_err(|e| bad(&s.dir, format!("its runs.parquet cannot be read ({e})")))?;
        if recorded != Some(&sha) {
            return Err(bad(
                &s.dir,
                format!(
                    "its runs.parquet is not the one its manifest.json recorded (SHA-256 {sha}, recorded {}): it was changed or replaced after the run",
                    recorded.map_or("none", String::as_str)
                ),
            ));
        }
        let (lo, hi) = (s.lo(), s.hi());
        let rows = ((hi - lo) as usize) * nc;
        let run_at = |i: usize| -> Option<u64> { first_run(&read_rows(&path, i, 1).ok()?) };
        let (first, last) = (run_at(0), if rows > 0 { run_at(rows - 1) } else { None });
        let n = row_count(&path).ok();
        if n != Some(rows) || first != Some(lo) || last != hi.checked_sub(1) {
            return Err(bad(
                &s.dir,
                format!("its runs.parquet does not hold runs {lo}..{hi} ({rows} rows), as its manifest says"),
            ));
        }
    }
    let dir = OutputDir::prepare(out, force)?;
    let schema = runs_frame(&[], &RunsLayout::of(campaign))
        .map(|df| df.schema().as_ref().clone())
        .map_err(|source| crate::output::OutputError::Parquet { path: dir.path().join("runs.parquet"), source })?;
    let mut writer = RunsWriter::create_with_schema(&dir, "runs.parquet", schema, &hash)?.discard_on_drop();
    // `runs: {until: decided}`: the shards flew every chunk; the merge looks at the gates
    // after each, in order, and keeps the runs up to the first look where all are decided,
    // as one machine would have stopped
    let mut looks = campaign.until_decided.then(|| super::run::Looks::new(campaign));
    let mut stopping = None;
    'shards: for s in &shards {
        let path = s.dir.join("runs.parquet");
        let mut start = s.lo();
        while start < s.hi() {
            let end = (start + CHUNK_RUNS).min(s.hi());
            let offset = ((start - s.lo()) as usize) * nc;
            let df = read_rows(&path, offset, (end - start) as usize * nc)?;
            if df.height() != (end - start) as usize * nc || first_run(&df) != Some(start) {
                return Err(bad(&s.dir, format!("runs.parquet does not hold runs {start}..{end} in order")));
            }
            if let Some(looks) = &mut looks {
                crate::output::frame_runs(&df, &path, nc, |_, sides, _| looks.tallies.add(sides))?;
            }
            writer.append_frame(df, start..end)?;
            start = end;
            if let Some(record) =
                looks.as_mut().and_then(|l| l.look(start.div_ceil(CHUNK_RUNS) - 1, chunk_count(campaign.runs)))
            {
                stopping = Some(record);
                break 'shards;
            }
        }
    }
    let mut merged = loaded.clone();
    if let Some(record) = &stopping {
        merged.campaign.runs = record.runs;
    }
    let merged_from: Vec<String> = shards.iter().map(|s| s.dir.display().to_string()).collect();
    let mut again: Vec<String> = vec!["prox-mc".into(), "merge".into()];
    again.extend(dirs.iter().map(|d| d.display().to_string()));
    again.extend(["--out".into(), out.display().to_string(), "--force".into()]);
    again.extend(opts.hive.then(|| "--hive".to_string()));
    again.extend(opts.no_plots.then(|| "--no-plots".to_string()));
    let in_progress = InProgressManifest {
        manifest_version: MANIFEST_VERSION,
        state: State::InProgress,
        prox_mc_version: env!("CARGO_PKG_VERSION").into(),
        campaign_hash: hash.clone(),
        campaign_file: format!("merged from {}", merged_from.join(", ")),
        shard: None,
        run_range: [0, campaign.runs],
        complete_runs: vec![[0, campaign.runs]],
        resume: again.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" "),
    };
    let finishing = Finishing {
        campaign_file: None,
        merged_from: Some(merged_from),
        shard: None,
        resumed_runs: None,
        started_utc: None,
        wall_s: t0.elapsed().as_secs_f64(),
        runs_per_s: None,
        cpu_to_wall_speedup: None,
        hive: opts.hive,
        no_plots: opts.no_plots,
        in_progress,
        stop: None,
        stopping,
    };
    let (summary, verdicts, counts) =
        finish_campaign(&merged, &hash, dir.clone(), writer, 0..merged.campaign.runs, &finishing, t0)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let flown = Flown { counts, busy_s: 0.0, flown_runs: 0 };
    let outcome = RunOutcome { campaign: merged.campaign, flown, summary, verdicts, wall_s };
    Ok(Done { outcome, out_dir: dir.path().to_path_buf() })
}

/// What `prox-mc merge` prints: as `prox-mc run`.
pub fn report(d: &Done<RunOutcome>) -> String {
    crate::report::run_outcome(&d.outcome, &d.out_dir)
}
