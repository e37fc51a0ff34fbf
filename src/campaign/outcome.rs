//! What a campaign produced: status counts, the fleet's times, the statistics and verdicts.

use super::spec::Campaign;
use crate::gates::Verdict;
use crate::summary::SummaryTable;

/// Counts of each run status, per controller, in campaign order.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StatusCounts {
    pub ok: u64,
    pub diverged: u64,
    pub sample_failed: u64,
    pub panicked: u64,
}

impl StatusCounts {
    /// Count one row by its runs.parquet `status` name.
    pub fn add_name(&mut self, status: &str) {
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

/// What `prox-mc run` or `merge` produced.
pub struct RunOutcome {
    pub campaign: Campaign,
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
