//! The lane-batched loop (four scenarios in lockstep, one per SIMD lane) against the
//! scalar loop: bit for bit on drawn scenarios, and a diverging lane masked.

use super::common::{campaign, repo};
use prox_mc::config::{self, Campaign};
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
