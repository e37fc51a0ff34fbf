//! The lane-batched loop (four scenarios in lockstep, one per SIMD lane) against the
//! scalar loop: bit for bit on drawn scenarios, and a diverging lane masked.

use super::common::{campaign, repo};
use prox_mc::campaign::Campaign;
use prox_mc::config;
use prox_mc::scenario::Scenario;
use prox_mc::sim::{LANE_GROUP, RunRecord, RunStatus, fly, fly_lanes};

/// Every metric of `a` and `b` has the same bits, and the status is the same.
fn assert_same(a: &RunRecord, b: &RunRecord, what: &str) {
    assert_eq!(a.run, b.run, "{what}");
    assert_eq!(a.controller, b.controller, "{what}");
    assert_eq!(a.status, b.status, "{what}");
    let bits = |r: &RunRecord| r.metrics.map(|m| m.values().map(|v| v.map(f64::to_bits)));
    assert_eq!(bits(a), bits(b), "{what}: the lane metrics differ from the scalar ones");
}

/// Fly `scenarios` as one lane group with every controller of `c`, and each on its own,
/// and require the same bits.
fn check_group(c: &Campaign, scenarios: &[(u64, Scenario)]) -> Vec<RunRecord> {
    let runs: Vec<(u64, &Scenario)> = scenarios.iter().map(|(r, s)| (*r, s)).collect();
    let mut out = Vec::new();
    for spec in &c.controllers {
        let lanes = fly_lanes(&runs, spec, &c.sim);
        assert_eq!(lanes.len(), runs.len());
        for ((run, s), lane) in runs.iter().zip(&lanes) {
            let scalar = fly(*run, s, spec, &c.sim);
            assert_same(lane, &scalar, &format!("run {run}, {}", spec.kind().name()));
        }
        out.extend(lanes);
    }
    out
}

fn robustness() -> Campaign {
    config::load(&repo().join("campaigns/robustness.yaml")).expect("shipped campaign is valid")
}

fn drawn(c: &Campaign, runs: std::ops::Range<u64>) -> Vec<(u64, Scenario)> {
    runs.map(|r| (r, c.spec.draw(c.seed, r).expect("robustness draws"))).collect()
}

#[test]
fn four_drawn_scenarios_in_lockstep_give_the_scalar_bits() {
    let c = robustness();
    for group in [0..4, 4..8, 8..12] {
        let records = check_group(&c, &drawn(&c, group));
        assert!(records.iter().all(|r| r.status == RunStatus::Ok), "these runs complete");
    }
}

#[test]
fn lanes_mixing_disturbance_models_and_a_partial_group_give_the_scalar_bits() {
    // paper case 2 (bounded disturbance) next to robustness draws (state-dependent): the
    // per-lane disturbance mask; and three scenarios, padded to four.
    let c = robustness();
    let case2 = campaign("paper_case2.yaml");
    let mut group = drawn(&c, 20..23);
    group.insert(1, (99, case2.scenario));
    assert_eq!(group.len(), LANE_GROUP);
    check_group(&c, &group);
    check_group(&c, &group[..3]);
    check_group(&c, &group[..1]);
}

#[test]
fn a_diverging_lane_is_masked_and_its_neighbours_keep_their_bits() {
    let c = robustness();
    let mut group = drawn(&c, 0..4);
    // lane 1: a NaN target rate (non-finite from the first step); lane 2: a chaser of 1 g,
    // which the gains throw past the velocity sanity bound after some steps.
    group[1].1.target0.w_b.x = f64::NAN;
    group[2].1.chaser.mass_kg = 1e-3;
    let records = check_group(&c, &group);
    for r in &records {
        match (r.run, &r.status) {
            (1, RunStatus::Diverged { at_s, reason }) => {
                assert!(*at_s == 0.0 && reason.contains("non-finite"), "{reason}")
            }
            (2, RunStatus::Diverged { at_s, .. }) => assert!(*at_s > 0.0, "run 2 diverges in flight: {at_s}"),
            (0 | 3, RunStatus::Ok) => {}
            other => panic!("unexpected {other:?}"),
        }
    }
}

/// A campaign whose chaser mass is log-normal with sigma 500, so that about a sixth of
/// the draws overflow to inf or underflow to 0 (`sample_failed`) and lane groups hold
/// failed runs between flown ones.
fn with_failed_draws() -> Campaign {
    let text = std::fs::read_to_string(repo().join("campaigns/robustness.yaml")).unwrap();
    let from = "mass_kg: {truncated_normal: {mean: 200.0, std: 10.0, min: 170.0, max: 230.0}}";
    assert!(text.contains(from), "robustness.yaml changed; update this test");
    let text = text.replacen(from, "mass_kg: {log_normal: {median: 200.0, sigma: 500.0}}", 1);
    let mut c = config::parse(&text).expect("still a valid campaign");
    c.sim.horizon_s = 4.0;
    c.sim.final_window_s = 1.0;
    c
}

#[test]
fn groups_with_failed_draws_give_the_rows_of_one_by_one_flights_in_run_order() {
    use prox_mc::campaign::{fly_group, fly_one, fly_one_group, fly_run};
    let c = with_failed_draws();
    let runs = 0..40u64;
    let one_by_one: Vec<_> = runs.clone().flat_map(|r| fly_run(&c, r)).collect();
    let failed = one_by_one.iter().filter(|r| r.record.status.name() == "sample_failed").count();
    assert!(failed > 0 && failed < one_by_one.len() / 2, "{failed} failed draws: the test needs some, not most");
    // groups of four as campaigns fly them
    let mut grouped = Vec::new();
    for start in runs.clone().step_by(4) {
        grouped.extend(fly_group(&c, start..start + 4));
    }
    let key = |r: &prox_mc::campaign::RunRow| {
        let m = r.record.metrics.map(|m| m.values().map(|v| v.map(f64::to_bits)));
        (r.record.run, r.record.controller, r.record.status.clone(), m, r.params.map(|p| p.map(f64::to_bits)))
    };
    assert_eq!(grouped.iter().map(key).collect::<Vec<_>>(), one_by_one.iter().map(key).collect::<Vec<_>>());
    let spec = &c.controllers[0];
    let failed_runs: Vec<u64> =
        one_by_one.iter().filter(|r| r.record.status.name() == "sample_failed").map(|r| r.record.run).collect();
    let picked = [0u64, 5, 6, 11, 17, 23, 31, 39];
    assert!(picked.iter().any(|r| failed_runs.contains(r)), "pick a failed run among {failed_runs:?}");
    assert!(picked.iter().any(|r| !failed_runs.contains(r)));
    for part in [&picked[..1], &picked[1..4], &picked[2..6], &picked[4..8]] {
        let rows = fly_one_group(&c, part, spec);
        let alone: Vec<_> = part.iter().map(|&r| fly_one(&c, r, spec)).collect();
        assert_eq!(rows.iter().map(key).collect::<Vec<_>>(), alone.iter().map(key).collect::<Vec<_>>());
    }
}
