//! Flying runs: a run's scenario drawn from its keyed streams and flown with one or every
//! controller, alone or in a lane group of up to eight consecutive runs.

use super::isolate::{QuietPanics, fault_panic_group, fault_panic_run, isolated, panic_message};
use super::spec::Campaign;
use crate::control::ControllerSpec;
use crate::scenario::{N_PARAMS, SampleError, Scenario};
use crate::sim::{LaneTraces, RunRecord, RunStatus, Trace, fly, fly_lanes, fly_lanes_observed, fly_observed};

/// One row of runs.parquet: a run's record and the scenario values it applied (`None`
/// when its scenario could not be drawn).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub record: RunRecord,
    pub params: Option<[f64; N_PARAMS]>,
    /// the optional sections' applied values (`ScenarioSpec::section_values`); empty
    /// without them or when the scenario could not be drawn
    pub sections: Vec<f64>,
}

impl RunRow {
    /// The row of a flown run of `campaign` on `scenario`.
    pub fn flown(campaign: &Campaign, record: RunRecord, scenario: &Scenario) -> Self {
        Self { record, params: Some(scenario.params()), sections: campaign.spec.section_values(scenario) }
    }
}

/// Fly run `run` of `campaign` with every controller on the same drawn scenario.
pub fn fly_run(campaign: &Campaign, run: u64) -> Vec<RunRow> {
    let drawn = draw(campaign, run);
    campaign.controllers.iter().map(|spec| fly_drawn(campaign, run, &drawn, spec)).collect()
}

/// Fly runs `runs` (at most `sim::MAX_LANE_GROUP`) of `campaign` with every controller, the
/// scenarios of each controller in one lane group (`sim::fly_lanes`): the rows of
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

/// Fly runs `runs` (at most `sim::MAX_LANE_GROUP`) of `campaign` with controller `spec` alone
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

/// Whether the drawn scenarios `ok` fly as one lane group: more than [`SCALAR_UP_TO`] of
/// them, on one control schedule (lanes fly one; a group whose drawn schedules differ
/// flies one by one, the same bits either way).
fn flies_as_lanes(campaign: &Campaign, ok: &[(u64, &Scenario)]) -> bool {
    let schedule = |s: &Scenario| s.hardware.flight_software.map(|f| f.schedule(campaign.sim.step_s));
    ok.len() > SCALAR_UP_TO && ok.iter().all(|(_, s)| schedule(s) == schedule(ok[0].1))
}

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
            if !flies_as_lanes(campaign, &ok) {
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
            Ok(scenario) => RunRow::flown(campaign, records.next().expect("one record per drawn scenario"), scenario),
            Err(e) => sample_failed(*run, spec, e),
        })
        .collect()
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
            RunRow::flown(campaign, record, scenario)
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
        sections: Vec::new(),
    }
}

/// Fly the nominal scenario with every controller of `campaign`, with a trace (`prox-mc
/// sim`).
pub fn fly_nominal(campaign: &Campaign, scenario: &Scenario) -> (Vec<RunRecord>, Trace) {
    let mut trace = Trace::new(campaign.trace_every());
    let records =
        campaign.controllers.iter().map(|spec| fly_observed(0, scenario, spec, &campaign.sim, &mut trace)).collect();
    (records, trace)
}

/// Fly run `run` of `campaign` with each of `specs`, drawn from the same keyed streams as
/// [`fly_run`] draws it and flown by the same code with a trace observer attached, so its
/// rows are [`fly_run`]'s bit for bit (`prox-mc replay`).
pub fn fly_replay(campaign: &Campaign, run: u64, specs: &[ControllerSpec]) -> (Vec<RunRow>, Trace) {
    fly_replay_every(campaign, run, specs, campaign.trace_every())
}

/// The traces of runs `runs` of `campaign` with every controller in `specs`, a row every
/// `every` steps, flown as one lane group (`sim::fly_lanes_observed`): the traces of
/// [`fly_replay_every`] run by run, bit for bit (one by one where a campaign's group
/// would fly one by one, and again one by one if the group panics, so that the panic
/// is pinned on its run). A run whose draw fails has an empty trace, as there.
pub fn fly_replay_group(campaign: &Campaign, runs: &[u64], specs: &[ControllerSpec], every: usize) -> Vec<Trace> {
    let alone = || runs.iter().map(|&run| fly_replay_every(campaign, run, specs, every).1).collect();
    let drawn: Vec<(u64, Option<Scenario>)> =
        runs.iter().map(|&run| (run, campaign.spec.draw(campaign.seed, run).ok())).collect();
    let ok: Vec<(u64, &Scenario)> = drawn.iter().filter_map(|(run, d)| Some((*run, d.as_ref()?))).collect();
    if !flies_as_lanes(campaign, &ok) {
        return alone();
    }
    let _quiet = QuietPanics::new();
    let flown = std::panic::catch_unwind(|| {
        let mut traces: Vec<Trace> = ok.iter().map(|_| Trace::new(every)).collect();
        for spec in specs {
            let mut lanes = LaneTraces::new(every, ok.len());
            fly_lanes_observed(&ok, spec, &campaign.sim, &mut lanes);
            for (trace, lane) in traces.iter_mut().zip(lanes.traces) {
                trace.rows.extend(lane.rows);
            }
        }
        traces
    });
    drop(_quiet);
    let flown = match flown {
        Ok(flown) => flown,
        Err(payload) => {
            let runs: Vec<String> = ok.iter().map(|(run, _)| run.to_string()).collect();
            eprintln!(
                "warning: the lane group re-flying the traces of runs {} panicked; they are flown one by one: {}",
                runs.join(", "),
                panic_message(payload.as_ref())
            );
            return alone();
        }
    };
    let mut flown = flown.into_iter();
    drawn
        .iter()
        .map(|(_, d)| match d {
            Some(_) => flown.next().expect("one trace per drawn scenario"),
            None => Trace::new(every),
        })
        .collect()
}

/// [`fly_replay`] with a trace row every `every` steps (the ensemble traces of
/// `sim.traces`).
pub fn fly_replay_every(campaign: &Campaign, run: u64, specs: &[ControllerSpec], every: usize) -> (Vec<RunRow>, Trace) {
    let mut trace = Trace::new(every);
    let rows = match campaign.spec.draw(campaign.seed, run) {
        Ok(scenario) => specs
            .iter()
            .map(|spec| {
                let record = isolated(run, spec, || fly_observed(run, &scenario, spec, &campaign.sim, &mut trace));
                RunRow::flown(campaign, record, &scenario)
            })
            .collect(),
        Err(e) => specs.iter().map(|spec| sample_failed(run, spec, &e)).collect(),
    };
    (rows, trace)
}
