//! `prox-mc check`: validate a campaign without running it, print it fully resolved, and
//! estimate its run time on this machine.

use super::error::Error;
use crate::campaign::{Campaign, fly_group};
use crate::config;
use crate::sim::LANE_GROUP;
use std::path::Path;
use std::time::Instant;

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
    let mut loaded = config::load_file(file)?;
    loaded.override_with(runs, seed)?;
    let resolved_yaml =
        loaded.resolved_yaml().map_err(|e| Error::Internal(format!("cannot print the resolved campaign: {e}")))?;
    let campaign = loaded.campaign;
    let timed_runs = campaign.runs.clamp(1, LANE_GROUP as u64);
    let t0 = Instant::now();
    let _ = fly_group(&campaign, 0..timed_runs);
    let run_s = t0.elapsed().as_secs_f64() / timed_runs as f64;
    let threads = rayon::current_num_threads();
    let estimate_s = run_s * campaign.runs as f64 / threads.min(campaign.runs as usize).max(1) as f64;
    Ok(CheckOutcome { campaign, resolved_yaml, run_s, timed_runs, estimate_s, threads })
}

/// What `prox-mc check` prints: the resolved file, a note for a step coarser than the
/// accuracy-matched default, and the estimate.
pub fn report(o: &CheckOutcome) -> String {
    let mut out = o.resolved_yaml.clone();
    let step_s = o.campaign.sim.step_s;
    if o.campaign.spec.hardware.flight_software.is_some() {
        out += "# note: with flight_software the RK4 step resolves only the plant and the actuator lag (the controller runs once per period); README \"Robustness to hardware\" for the step study of that mode\n";
    } else if step_s > config::DEFAULT_STEP_S {
        out += &format!(
            "# note: sim.step_s = {} ms is coarser than the accuracy-matched default {} ms, the cheapest step whose metrics all stay within 0.1% of a 0.25 ms reference in the README's step study; coarser steps move some AFT steady-state metrics by more (in that study up to 0.65% at 1 ms, 6% at 2 ms)\n",
            step_s * 1e3,
            config::DEFAULT_STEP_S * 1e3
        );
    }
    out += &format!(
        "# valid. estimated run time: {:.1} s ({} runs x {:.1} ms per run with {} controller(s), timed on {}, on {} thread(s))\n",
        o.estimate_s,
        o.campaign.runs,
        o.run_s * 1e3,
        o.campaign.controllers.len(),
        if o.timed_runs == 1 { "run 0".to_string() } else { format!("runs 0-{}", o.timed_runs - 1) },
        o.threads
    );
    out
}
