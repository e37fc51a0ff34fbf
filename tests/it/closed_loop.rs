//! The closed loop: step halving, divergence handling, and the README's tables.

use super::common::{campaign, read, repo};
use prox_mc::campaign::fly_nominal;
use prox_mc::config::DEFAULT_STEP_S;
use prox_mc::control::{ControllerSpec, PdHinfGains};
use prox_mc::sim::{ERROR_NAMES, RunStatus, fly};

#[test]
fn halving_the_step_leaves_the_metrics_unchanged() {
    for file in ["paper_case1.yaml", "paper_case2.yaml"] {
        let c = campaign(file);
        let mut half = c.sim;
        half.step_s /= 2.0;
        for spec in &c.controllers {
            let a = fly(0, &c.scenario, spec, &c.sim);
            let b = fly(0, &c.scenario, spec, &half);
            let (ma, mb) = (a.metrics.unwrap(), b.metrics.unwrap());
            for (i, name) in ERROR_NAMES.iter().enumerate() {
                let (ea, eb) = (ma.errors[i], mb.errors[i]);
                let who = format!("{file} {} {name}", spec.kind().name());
                for (stat, x, y) in
                    [("steady_peak", ea.steady_peak, eb.steady_peak), ("steady_rms", ea.steady_rms, eb.steady_rms)]
                {
                    assert!((x - y).abs() <= 5e-3 * y.abs(), "{who} {stat}: {x:e} at 1 ms vs {y:e} at 0.5 ms");
                }
                match (ea.settle_s, eb.settle_s) {
                    (Some(x), Some(y)) => assert!((x - y).abs() < 0.05, "{who} settle_s: {x} vs {y}"),
                    (None, None) => {}
                    other => panic!("{who} settle_s differs in kind: {other:?}"),
                }
            }
            let (fa, fb) = (ma.effort, mb.effort);
            for (x, y) in [
                (fa.force_impulse_ns, fb.force_impulse_ns),
                (fa.torque_impulse_nms, fb.torque_impulse_nms),
                (fa.delta_v_m_s, fb.delta_v_m_s),
            ] {
                assert!((x - y).abs() <= 5e-3 * y.abs(), "{file} effort {x} vs {y}");
            }
        }
    }
}

/// Every metric of a run as (name, value), settling times included (None: not settled).
fn metric_values(r: &prox_mc::sim::RunRecord) -> Vec<(String, Option<f64>)> {
    let m = r.metrics.as_ref().expect("the run completes");
    prox_mc::sim::METRIC_NAMES.iter().cloned().zip(m.values()).collect()
}

/// The largest relative difference of any metric between two runs, and where; a
/// settled/not-settled disagreement is infinite.
fn worst(a: &prox_mc::sim::RunRecord, b: &prox_mc::sim::RunRecord) -> (f64, String) {
    let mut out = (0.0f64, String::new());
    for ((name, x), (_, y)) in metric_values(a).into_iter().zip(metric_values(b)) {
        let d = match (x, y) {
            (Some(x), Some(y)) => (x - y).abs() / y.abs().max(1e-300),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        };
        if d > out.0 {
            out = (d, name);
        }
    }
    out
}

/// The step-size study's criterion (README, "Step size"): at the default step
/// ([`DEFAULT_STEP_S`], what a campaign without `sim.step_s` flies) every metric of both
/// controllers is within 0.1% of a 0.25 ms reference, on both paper cases and on eight
/// dispersed runs of robustness.yaml around run 167, the study's worst. The paper's own
/// 1 ms meets it on the paper cases too. (Optimised build: this test profile is the one
/// profile, crate at opt-level 2.)
#[test]
fn the_default_step_is_within_a_tenth_of_a_percent_of_a_quarter_millisecond() {
    assert_eq!(DEFAULT_STEP_S, 5e-4);
    for file in ["paper_case1.yaml", "paper_case2.yaml"] {
        let c = campaign(file);
        assert_eq!(c.sim.step_s, 1e-3, "the shipped step");
        let mut fine = c.sim;
        fine.step_s = 2.5e-4;
        let mut default = c.sim;
        default.step_s = DEFAULT_STEP_S;
        for spec in &c.controllers {
            let reference = fly(0, &c.scenario, spec, &fine);
            for opts in [&c.sim, &default] {
                let (d, name) = worst(&fly(0, &c.scenario, spec, opts), &reference);
                assert!(d <= 1e-3, "{file} {} {name} at {} ms: {d:e}", spec.kind().name(), opts.step_s * 1e3);
            }
        }
    }
    let c = prox_mc::config::load(&repo().join("campaigns/robustness.yaml")).unwrap();
    let at = |step_s: f64| {
        let mut c = c.clone();
        c.sim.step_s = step_s;
        c
    };
    let (default, fine) = (at(DEFAULT_STEP_S), at(2.5e-4));
    for run in 164..172 {
        for spec in &c.controllers {
            let a = prox_mc::campaign::fly_one(&default, run, spec).record;
            let b = prox_mc::campaign::fly_one(&fine, run, spec).record;
            assert!(a.metrics.is_some() && b.metrics.is_some(), "run {run} did not complete");
            let (d, name) = worst(&a, &b);
            assert!(d <= 1e-3, "robustness run {run} {} {name}: {d:e}", spec.kind().name());
        }
    }
}

/// The study's exception, kept true by this test: in dispersed run 167 of robustness.yaml
/// the AFT's steady-state w_e peak (6e-5 rad/s, reached as two components of w_e cross
/// zero, where the slope of the sig^alpha terms is unbounded) moves by more than 0.1% from
/// 0.25 ms to 1 ms, and by less than 0.1% at 0.5 ms, the default.
#[test]
fn the_aft_steady_rate_peak_of_run_167_needs_half_a_millisecond_for_a_tenth_of_a_percent() {
    let c = prox_mc::config::load(&repo().join("campaigns/robustness.yaml")).unwrap();
    let aft = c.controllers.iter().find(|s| matches!(s, ControllerSpec::Aft { .. })).unwrap();
    let row = |step_s: f64| {
        let mut c = c.clone();
        c.sim.step_s = step_s;
        prox_mc::campaign::fly_one(&c, 167, aft).record
    };
    let (reference, half, default) = (row(2.5e-4), row(5e-4), row(1e-3));
    let (d1, name1) = worst(&default, &reference);
    let (d05, _) = worst(&half, &reference);
    assert_eq!(name1, "w_e_steady_peak");
    assert!(d1 > 1e-3 && d1 < 1e-2, "1 ms: {d1:e}");
    assert!(d05 < 1e-3, "0.5 ms: {d05:e}");
}

#[test]
fn a_wrong_sign_gain_diverges_without_panicking() {
    let c = campaign("paper_case1.yaml");
    let spec = ControllerSpec::PdHinf { gains: PdHinfGains { kp1: -500.0, ..Default::default() } };
    assert!(!spec.violations().is_empty(), "validation would have refused it");
    let r = fly(7, &c.scenario, &spec, &c.sim);
    assert_eq!(r.run, 7);
    match &r.status {
        RunStatus::Diverged { at_s, reason } => {
            assert!(*at_s > 0.0 && *at_s < c.sim.horizon_s, "{at_s}");
            assert!(reason.contains("exceeds the sanity bound"), "{reason}");
        }
        other => panic!("a destabilising gain did not diverge: {other:?}"),
    }
    assert!(r.metrics.is_none());
    // A non-finite state (here a NaN gain) is caught too.
    let spec = ControllerSpec::PdHinf { gains: PdHinfGains { kd2: f64::NAN, ..Default::default() } };
    let r = fly(0, &c.scenario, &spec, &c.sim);
    assert!(
        matches!(r.status, RunStatus::Diverged { at_s, ref reason } if at_s < 0.01 && reason.contains("non-finite")),
        "{:?}",
        r.status
    );
}

#[test]
fn the_aft_controller_does_not_use_the_true_parameters() {
    // Changing the true inertia, target inertia and mass changes the flight, but the AFT
    // command at t = 0 depends only on the measurement: the two runs start identically.
    use prox_mc::control::{Aft, Controller};
    use prox_mc::dynamics::{Inertia, relative_errors};
    use prox_mc::sim::ClosedLoop;
    let c = campaign("paper_case1.yaml");
    let mut other = c.scenario;
    other.chaser.mass_kg *= 3.0;
    other.chaser.inertia = Inertia::new(c.scenario.chaser.inertia.matrix() * 2.0).unwrap();
    other.target.inertia = Inertia::new(c.scenario.target.inertia.matrix() * 0.5).unwrap();
    let aft = Aft::new(Default::default(), Default::default(), c.scenario.docking_offset_t_m);
    let e = relative_errors(&c.scenario.chaser0, &c.scenario.target0, &c.scenario.docking_offset_t_m);
    let m = ClosedLoop::<Aft>::measure(0.0, &c.scenario.chaser0, &e);
    let a = aft.initial();
    let w1 = aft.command(&m, &a);
    let e2 = relative_errors(&other.chaser0, &other.target0, &other.docking_offset_t_m);
    let w2 = aft.command(&ClosedLoop::<Aft>::measure(0.0, &other.chaser0, &e2), &a);
    assert_eq!(w1, w2);
    let spec = c.controllers[0];
    assert_ne!(fly(0, &c.scenario, &spec, &c.sim), fly(0, &other, &spec, &c.sim));
}

/// The README carries each paper case's table between markers; it must be what the
/// binary prints today.
#[test]
fn readme_tables_match_what_sim_prints() {
    let readme = read(&repo().join("README.md"));
    for name in ["paper_case1", "paper_case2"] {
        let c = campaign(&format!("{name}.yaml"));
        let (records, trace) = fly_nominal(&c, &c.scenario);
        let table = prox_mc::report::sim_table(&c, &c.scenario, &records, &trace.rows);
        let start = format!("<!-- sim:{name} -->\n");
        let begin = readme.find(&start).unwrap_or_else(|| panic!("README lacks the {name} table marker")) + start.len();
        let end = begin + readme[begin..].find("<!-- /sim -->").expect("closing marker");
        let body = readme[begin..end].trim().trim_start_matches("```text").trim_end_matches("```").trim();
        assert_eq!(body, table.trim(), "README table for {name} is stale: rerun `prox-mc sim campaigns/{name}.yaml`");
        // It fits a terminal (issue 17: it was 205-280 characters wide).
        let widest = table.lines().map(|l| l.chars().count()).max().unwrap();
        assert!(widest <= prox_mc::report::SIM_TABLE_WIDTH, "{widest} characters:\n{table}");
    }
}

#[test]
fn flying_a_run_does_not_allocate() {
    // The whole 40 s run, 40,000 RK4 steps with the metrics, for both controllers.
    let c = campaign("paper_case1.yaml");
    for spec in &c.controllers {
        let (record, allocations) = crate::alloc_counter::count(|| fly(0, &c.scenario, spec, &c.sim));
        assert_eq!(record.status, RunStatus::Ok);
        assert_eq!(allocations, 0, "{} allocated {allocations} times", spec.kind().name());
    }
    // The counter does count: a trace stores rows.
    let (_, allocations) = crate::alloc_counter::count(|| fly_nominal(&c, &c.scenario));
    assert!(allocations > 0);
}
