//! `prox-mc check`: validate a campaign or a tune file without running it, print it fully
//! resolved, and estimate its run time on this machine.

use super::error::Error;
use crate::campaign::{Campaign, fly_group};
use crate::config;
use crate::config::tune::TuneFile;
use crate::gates::BinomialForm;
use crate::sim::LANE_GROUP;
use crate::tune::{candidates, planned_simulations};
use std::path::Path;
use std::time::Instant;

/// What `prox-mc check` found.
pub enum Checked {
    Campaign(Box<CheckOutcome>),
    Tune(Box<TuneCheck>),
}

/// What `prox-mc check` found in a campaign file.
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

/// What `prox-mc check` found in a tune file.
pub struct TuneCheck {
    pub tune: TuneFile,
    /// the resolved tune file as YAML, every default filled in
    pub resolved_yaml: String,
    /// candidates of the search, and how many of them are skipped (Theorem 1 or the RK4
    /// step limit)
    pub candidates: usize,
    pub skipped: usize,
    /// simulations (one candidate on one scenario) the search will fly, halving included
    pub simulations: u64,
    /// [s] wall time of one simulation of the tuned controller, timed on the base
    /// campaign's first lane group
    pub simulation_s: f64,
    /// [s] estimated wall time of the search on this machine
    pub estimate_s: f64,
    pub threads: usize,
}

/// Validate `file` (with the overrides): a tune file (it has a `base` key) with its base
/// campaign, or a campaign. Resolve it and estimate its run time by timing the first lane
/// group (runs 0 to 3, flown as `run` flies them). Writes nothing.
pub fn check(file: &Path, runs: Option<u64>, seed: Option<u64>) -> Result<Checked, Error> {
    if config::tune::is_tune_file(file) {
        return check_tune(file, runs, seed).map(|t| Checked::Tune(Box::new(t)));
    }
    let mut loaded = config::load_file(file)?;
    loaded.override_with(runs, seed)?;
    let resolved_yaml =
        loaded.resolved_yaml().map_err(|e| Error::Internal(format!("cannot print the resolved campaign: {e}")))?;
    let campaign = loaded.campaign;
    let (run_s, timed_runs) = time_first_group(&campaign);
    let threads = rayon::current_num_threads();
    let estimate_s = run_s * campaign.runs as f64 / threads.min(campaign.runs as usize).max(1) as f64;
    Ok(Checked::Campaign(Box::new(CheckOutcome { campaign, resolved_yaml, run_s, timed_runs, estimate_s, threads })))
}

/// [s] wall time per run of `campaign`'s first lane group, and the runs in it.
fn time_first_group(campaign: &Campaign) -> (f64, u64) {
    let timed_runs = campaign.runs.clamp(1, crate::sim::lane_width().unwrap_or(LANE_GROUP) as u64);
    let t0 = Instant::now();
    let _ = fly_group(campaign, 0..timed_runs);
    (t0.elapsed().as_secs_f64() / timed_runs as f64, timed_runs)
}

fn check_tune(file: &Path, runs: Option<u64>, seed: Option<u64>) -> Result<TuneCheck, Error> {
    let mut tune = config::tune::load(file)?;
    tune.override_with(runs, seed)?;
    let resolved_yaml = serde_saphyr::to_string(&tune.resolved)
        .map_err(|e| Error::Internal(format!("cannot print the resolved tune file: {e}")))?;
    let list = candidates(&tune.tune);
    let skipped = list.iter().filter(|c| c.skipped.is_some()).count();
    // CMA-ES draws its candidates as it goes: the base and every generation's
    let candidates_count = match tune.tune.search {
        crate::tune::Search::Cmaes(c) => list.len() + c.population * c.generations as usize,
        _ => list.len(),
    };
    let simulations = planned_simulations(&tune.tune, &list);
    // One simulation is one controller on one scenario: time the base campaign with only
    // the tuned controller.
    let mut base = tune.tune.base.clone();
    base.controllers.retain(|c| c.kind() == tune.tune.controller);
    let (simulation_s, _) = time_first_group(&base);
    let threads = rayon::current_num_threads();
    let estimate_s = simulation_s * simulations as f64 / threads.max(1) as f64;
    Ok(TuneCheck {
        candidates: candidates_count,
        skipped,
        simulations,
        simulation_s,
        estimate_s,
        threads,
        resolved_yaml,
        tune,
    })
}

/// What `prox-mc check` prints.
pub fn report(c: &Checked) -> String {
    match c {
        Checked::Campaign(o) => report_campaign(o),
        Checked::Tune(t) => report_tune(t),
    }
}

/// The resolved tune file, the search's size and the estimate.
fn report_tune(t: &TuneCheck) -> String {
    let mut out = t.resolved_yaml.clone();
    out += &format!(
        "# base campaign {} is valid\n# valid. {} candidate(s), {} skipped (Theorem 1 or the RK4 step limit), {} simulations; estimated run time: {:.1} s ({:.1} ms per simulation, on {} thread(s))\n",
        t.tune.tune.base_path.display(),
        t.candidates,
        t.skipped,
        t.simulations,
        t.estimate_s,
        t.simulation_s * 1e3,
        t.threads
    );
    out
}

/// The resolved file, a note for a step coarser than the accuracy-matched default, and
/// the estimate.
fn report_campaign(o: &CheckOutcome) -> String {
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
        "# valid. estimated run time: {:.1} s ({} runs x {:.1} ms per run with {} controller(s), timed on {}, on {} thread(s); lane groups fly the {} loop)\n",
        o.estimate_s,
        o.campaign.runs,
        o.run_s * 1e3,
        o.campaign.controllers.len(),
        if o.timed_runs == 1 { "run 0".to_string() } else { format!("runs 0-{}", o.timed_runs - 1) },
        o.threads,
        if cfg!(all(target_arch = "x86_64", target_feature = "avx512f")) {
            "x86-64-v4" // a build for AVX-512: all of its code
        } else {
            match crate::sim::lane_width() {
                Ok(4) => crate::sim::instruction_set().map_or("x86-64-v3", |isa| isa.name()),
                _ => "x86-64-v3",
            }
        },
    );
    out += &planning(&o.campaign);
    out
}

/// Sample-size planning: for each gate with a confidence, the fewest runs with which it
/// can pass at all (every run within its limit: Wilks' rule at one look, more for the
/// confidence sequence of `until: decided`), and a note when the campaign has fewer.
pub fn planning(campaign: &Campaign) -> String {
    let method = campaign.method();
    let mut out = String::new();
    for (i, t) in campaign.thresholds.iter().enumerate() {
        let Some(form) = BinomialForm::of(t, method) else { continue };
        let fewest = form.gate.fewest_runs_to_pass(crate::confidence::MAX_RUNS);
        let one_look = match method {
            crate::confidence::Method::Sequential => {
                let exact = crate::confidence::BinomialGate { method: crate::confidence::Method::Exact, ..form.gate };
                exact
                    .fewest_runs_to_pass(crate::confidence::MAX_RUNS)
                    .map(|n| format!("; {n} at one look"))
                    .unwrap_or_default()
            }
            crate::confidence::Method::Exact => String::new(),
        };
        let needed = match fewest {
            Some(n) => format!("can pass from {n} runs{one_look}, if every run is within the limit"),
            None => "cannot pass within 1e9 runs".to_string(),
        };
        out += &format!(
            "# plan: thresholds[{i}] {}: {needed} (hit probability {} at {}%, {})\n",
            t.label(),
            form.gate.p0,
            (1.0 - form.gate.alpha) * 100.0,
            method.name()
        );
        if fewest.is_none_or(|n| n > campaign.runs) {
            out += &format!(
                "# note: runs{} = {} is below that: thresholds[{i}] cannot pass (it will be UNDECIDED or FAIL)\n",
                if campaign.until_decided { ".max" } else { "" },
                campaign.runs
            );
        }
    }
    out
}
