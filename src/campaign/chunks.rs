//! Chunks and shards of a campaign's runs, and the parallel flight of chunk after chunk.
//!
//! Runs are flown in chunks of [`CHUNK_RUNS`]: rayon flies a chunk's lane groups (four
//! consecutive runs by default, `sim::lane_width`, flown in lockstep on SIMD lanes by `sim::fly_lanes`, bit for bit
//! what one-by-one flights give) in parallel, and `collect` puts them back in run order.
//! So the rows of a chunk do not depend on the thread count or on which run finished
//! first, and memory holds one chunk, not the campaign.

use super::fly::{RunRow, fly_group};
use super::spec::Campaign;
use crate::sim::{LANE_GROUP, lane_width};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// Runs per chunk: one part file of runs.parquet (512 rows with two controllers; see
/// `output::RunsWriter`). A chunk in flight costs about 5 kB per run with its DataFrame and
/// encoding buffers, so 256 runs keep the flight near 1.3 MB, and even a 1000-run
/// campaign has the same steady state as a large one (README, "Speed and memory").
pub const CHUNK_RUNS: u64 = 256;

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

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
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

/// Fly chunks `chunks` of `campaign` in parallel, one chunk at a time, handing each
/// complete chunk, in run order, to `sink` with its index. `on_runs` is told of every lane group flown
/// (its number of runs), from any thread; `busy_ns` sums the groups' flight times. Stops
/// before the next chunk, abandoning the one in flight, once `stop` is set (SIGINT,
/// SIGTERM): returns the runs flown and whether it stopped early.
pub fn fly_chunks<E>(
    campaign: &Campaign,
    chunks: std::ops::Range<u64>,
    on_runs: &(dyn Fn(u64) + Sync),
    stop: &AtomicBool,
    busy_ns: &AtomicU64,
    mut sink: impl FnMut(u64, &[RunRow]) -> Result<(), E>,
) -> Result<(u64, bool), E> {
    let mut flown = 0;
    for chunk in chunks {
        let runs = chunk_runs(&(chunk..chunk + 1), campaign.runs);
        if stop.load(Ordering::Relaxed) {
            return Ok((flown, true));
        }
        // Whole lane groups of consecutive runs go to rayon.
        let width = lane_width().unwrap_or(LANE_GROUP);
        let groups: Vec<std::ops::Range<u64>> =
            runs.clone().step_by(width).map(|start| start..(start + width as u64).min(runs.end)).collect();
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
                on_runs(n);
                Some(rows)
            })
            .collect();
        let Some(rows) = rows else { return Ok((flown, true)) };
        let rows: Vec<RunRow> = rows.into_iter().flatten().collect();
        sink(chunk, &rows)?;
        flown += runs.end - runs.start;
    }
    Ok((flown, false))
}
