//! The records that resume and merge trust: manifest.json of a campaign directory (and of a
//! tune directory), and state.json of an interrupted campaign's parts. Each is one serde
//! type, written and read by the same code.
//!
//! Versioning: every manifest carries [`MANIFEST_VERSION`] (3 since the provenance of
//! issue 17 was added, 2 since the part ledger and the files' SHA-256 were added; 1 had
//! neither). Any change to a manifest's
//! fields or their meaning increments it, and a reader accepts only the version it was
//! built with: a directory written by another version is refused with a message that
//! says which version wrote it and what to do, never misread. (Unknown fields are refused
//! too, so a hand-edited or foreign manifest is not half-read.)

use crate::campaign::{Shard, StatusCounts};
use crate::config::raw::RawCampaign;
use crate::config::tune::RawTune;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The version of manifest.json this prox-mc writes and reads.
pub const MANIFEST_VERSION: u32 = 3;

/// Where a result came from (issue 17): the command, the build and the machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// the full command line, shell-quoted (null when called as a library)
    pub command_line: Option<String>,
    /// the git commit prox-mc was built from (null when not built from a git checkout)
    pub git_commit: Option<String>,
    /// the CPU model (`model name` of /proc/cpuinfo; null off Linux)
    pub cpu_model: Option<String>,
    /// logical CPUs the operating system reports
    pub logical_cpus: usize,
    /// the operating system and architecture prox-mc was built for
    pub target: String,
}

impl Provenance {
    /// This process's provenance, with `command_line` as recorded at start-up.
    pub fn here(command_line: Option<String>) -> Self {
        Self {
            command_line,
            git_commit: option_env!("PROX_MC_GIT_COMMIT").map(str::to_string),
            cpu_model: cpu_model(),
            logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            target: format!("{}-{}", std::env::consts::ARCH, std::env::consts::OS),
        }
    }
}

/// The `model name` of the first processor in /proc/cpuinfo.
pub fn cpu_model() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("model name"))?;
    Some(line.split_once(':')?.1.trim().to_string())
}

/// Where a campaign directory stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// chunks are still being flown, or the campaign was interrupted
    InProgress,
    /// every output is written
    Complete,
}

/// manifest.json while a campaign is in flight (rewritten after every chunk).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InProgressManifest {
    pub manifest_version: u32,
    /// always [`State::InProgress`]
    pub state: State,
    pub prox_mc_version: String,
    pub campaign_hash: String,
    /// the campaign file as given on the command line
    pub campaign_file: String,
    pub shard: Option<Shard>,
    /// the runs this directory holds when complete, `[start, end)`
    pub run_range: [u64; 2],
    /// the runs complete so far, `[start, end)` ranges
    pub complete_runs: Vec<[u64; 2]>,
    /// the command that continues the campaign
    pub resume: String,
}

/// manifest.json of a complete campaign (`run` or `merge`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompleteManifest {
    pub manifest_version: u32,
    /// always [`State::Complete`]
    pub state: State,
    pub prox_mc_version: String,
    pub campaign_hash: String,
    /// the resolved campaign file, every default filled in
    pub campaign: RawCampaign,
    pub runs: u64,
    pub seed: u64,
    pub chunk_runs: u64,
    pub run_range: [u64; 2],
    pub complete_runs: Vec<[u64; 2]>,
    pub controllers: Vec<String>,
    /// the campaign file as given on the command line (`run`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub campaign_file: Option<String>,
    /// the shard directories merged (`merge`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<String>>,
    pub shard: Option<Shard>,
    /// runs kept from an interrupted attempt (`run --resume`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_runs: Option<u64>,
    /// when the flight began (`run`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_utc: Option<String>,
    pub finished_utc: String,
    /// [s] wall time of the flight (`run`) or of the merge
    pub wall_s: f64,
    /// runs flown per second of flight wall time (`run`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs_per_s: Option<f64>,
    /// summed flight time over all threads / flight wall time (`run`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_to_wall_speedup: Option<f64>,
    /// [s] wall time of the whole command
    pub total_wall_s: f64,
    pub threads: usize,
    /// [KiB] peak resident set at the end of the flight (Linux)
    pub vm_hwm_after_flight_kib: Option<u64>,
    /// [KiB] peak resident set before the manifest was written (Linux)
    pub vm_hwm_before_manifest_kib: Option<u64>,
    /// [s] sensitivity.parquet, the figures and report.html
    pub figures_wall_s: f64,
    /// per controller name
    pub status_counts: BTreeMap<String, StatusCounts>,
    pub gates_passed: bool,
    /// every file written, manifest.json last
    pub files: Vec<String>,
    /// SHA-256 of every file of `files` but the Hive directory and manifest.json itself,
    /// as 64 hex digits: what `merge` checks a shard's runs.parquet against
    pub sha256: BTreeMap<String, String>,
    /// the command line, build and machine that wrote this directory
    pub provenance: Provenance,
    /// `runs: {until: decided}`: why the campaign stopped where it did
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopping: Option<Stopping>,
}

/// Why a `runs: {max, until: decided}` campaign stopped.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// every gate was decided at a chunk boundary
    Decided,
    /// `max` runs were flown with a gate still undecided
    MaxRuns,
}

/// The stop of a `runs: {max, until: decided}` campaign, in manifest.json.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Stopping {
    /// `until decided`
    pub rule: String,
    pub reason: StopReason,
    /// the runs flown: the first `runs` of the keyed sequence
    pub runs: u64,
    /// `runs.max`
    pub max_runs: u64,
    /// looks at the gates (one per chunk)
    pub looks: u64,
    /// gates still undecided at the stop
    pub undecided_gates: u64,
    /// per gate, in the campaign's order: the runs at the first look that decided it
    /// (null: undecided at the stop)
    pub gates_decided_at_runs: Vec<Option<u64>>,
    /// the test the gates used
    pub method: String,
}

/// A campaign directory's manifest.json, either state.
#[derive(Debug, Clone)]
pub enum Manifest {
    InProgress(InProgressManifest),
    Complete(Box<CompleteManifest>),
}

/// What every version of a record is read by first: its version, and which prox-mc wrote
/// it, each of any JSON type (a later version may change anything else).
#[derive(Deserialize)]
struct Header {
    manifest_version: Option<serde_json::Value>,
    prox_mc_version: Option<serde_json::Value>,
}

/// The state of a manifest of this version.
#[derive(Deserialize)]
struct StateOf {
    state: State,
}

/// Check that `text`, the record `name` (manifest.json, state.json), is of this version.
fn check_version(text: &str, name: &str) -> Result<(), String> {
    let header: Header = serde_json::from_str(text).map_err(|e| format!("its {name} is not a prox-mc record: {e}"))?;
    if header.manifest_version == Some(serde_json::Value::from(MANIFEST_VERSION)) {
        return Ok(());
    }
    let by = match header.prox_mc_version {
        Some(serde_json::Value::String(v)) => format!(" (written by prox-mc {v})"),
        _ => String::new(),
    };
    let version =
        header.manifest_version.map_or("no manifest_version".to_string(), |v| format!("manifest version {v}"));
    Err(format!(
        "its {name} has {version}{by}; this prox-mc {} reads manifest version {MANIFEST_VERSION} only: use the prox-mc that wrote it, or start again with --force",
        env!("CARGO_PKG_VERSION")
    ))
}

/// The text of `dir`'s manifest.json, of this manifest version: `None` when there is none;
/// the reason when it cannot be read or is of another version.
fn manifest_text(dir: &Path) -> Result<Option<String>, String> {
    let text = match std::fs::read_to_string(dir.join("manifest.json")) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("its manifest.json cannot be read ({e})")),
    };
    check_version(&text, "manifest.json")?;
    Ok(Some(text))
}

/// The manifest.json of directory `dir`: `None` when there is none; the reason when it
/// cannot be trusted (not JSON, another manifest version, missing or unknown fields).
pub fn read(dir: &Path) -> Result<Option<Manifest>, String> {
    let Some(text) = manifest_text(dir)? else { return Ok(None) };
    let bad =
        |e: serde_json::Error| format!("its manifest.json (manifest version {MANIFEST_VERSION}) is malformed: {e}");
    Ok(Some(match serde_json::from_str::<StateOf>(&text).map_err(bad)?.state {
        State::InProgress => Manifest::InProgress(serde_json::from_str(&text).map_err(bad)?),
        State::Complete => Manifest::Complete(Box::new(serde_json::from_str(&text).map_err(bad)?)),
    }))
}

/// The manifest.json of the tune directory `dir`: `None` when there is none; the reason
/// when it cannot be trusted (not JSON, another manifest version, not a tune manifest).
pub fn read_tune(dir: &Path) -> Result<Option<TuneManifest>, String> {
    let Some(text) = manifest_text(dir)? else { return Ok(None) };
    serde_json::from_str(&text).map(Some).map_err(|e| {
        format!("its manifest.json is not that of a prox-mc tune (manifest version {MANIFEST_VERSION}): {e}")
    })
}

/// manifest.json of `prox-mc tune`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneManifest {
    pub manifest_version: u32,
    pub prox_mc_version: String,
    pub tune_file: String,
    /// the resolved tune file
    pub tune: RawTune,
    pub base_file: String,
    /// the resolved base campaign, as the candidates fly it
    pub base_campaign: RawCampaign,
    pub seed: u64,
    pub runs_per_candidate: u64,
    pub controller: String,
    pub candidates: usize,
    pub skipped: usize,
    /// scenarios and candidates of each rung
    pub rungs: Vec<Rung>,
    pub simulations: u64,
    pub simulations_without_halving: u64,
    pub best_candidate: Option<u32>,
    pub started_utc: String,
    /// [s] wall time of the search
    pub wall_s: f64,
    pub threads: usize,
    pub files: Vec<String>,
    /// SHA-256 of every file of `files` but manifest.json itself, as 64 hex digits
    pub sha256: BTreeMap<String, String>,
    /// the command line, build and machine that wrote this directory
    pub provenance: Provenance,
}

/// One rung of a tune manifest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rung {
    pub runs: u64,
    pub candidates: usize,
}

/// What an interrupted or sharded campaign keeps next to its parts
/// (`.runs.parquet.parts/state.json`), so that `--resume` continues the same campaign.
/// It follows the manifest's version rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResumeState {
    pub manifest_version: u32,
    pub prox_mc_version: String,
    pub campaign_hash: String,
    pub shard: Option<Shard>,
    pub chunk_runs: u64,
    /// every committed part, by chunk index
    pub parts: Vec<PartRecord>,
}

/// One committed part of runs.parquet: what it holds and the SHA-256 of its file, recorded
/// when it was committed. The part file itself carries the campaign hash and the run
/// range in its Parquet key-value metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartRecord {
    /// the chunk index
    pub index: u64,
    /// the runs it holds, `[start, end)`
    pub runs: [u64; 2],
    pub rows: u64,
    /// SHA-256 of the part file, 64 hex digits
    pub sha256: String,
}

impl ResumeState {
    /// The state of a campaign with hash `campaign_hash`, flown as `shard`.
    pub fn new(campaign_hash: &str, shard: Option<Shard>) -> Self {
        Self {
            manifest_version: MANIFEST_VERSION,
            prox_mc_version: env!("CARGO_PKG_VERSION").into(),
            campaign_hash: campaign_hash.into(),
            shard,
            chunk_runs: crate::campaign::CHUNK_RUNS,
            parts: Vec::new(),
        }
    }

    /// The state file of an interrupted campaign in `dir`.
    pub fn path(dir: &Path) -> std::path::PathBuf {
        dir.join(".runs.parquet.parts").join("state.json")
    }

    /// The state file in `dir`, of this version; the reason when it cannot be trusted.
    pub fn read(dir: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(Self::path(dir))
            .map_err(|e| format!("its .runs.parquet.parts/state.json cannot be read ({e})"))?;
        check_version(&text, ".runs.parquet.parts/state.json")?;
        serde_json::from_str(&text).map_err(|e| format!("its .runs.parquet.parts/state.json is malformed: {e}"))
    }
}
