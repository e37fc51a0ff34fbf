//! The lane-batched loop (four or eight scenarios in lockstep, one per SIMD lane; eight as
//! two interleaved four-lane groups) against the scalar loop: bit for bit on drawn
//! scenarios, and a diverging lane masked.

use super::common::{campaign, repo};
use prox_mc::campaign::Campaign;
use prox_mc::config;
use prox_mc::scenario::Scenario;
use prox_mc::sim::{MAX_LANE_GROUP, RunRecord, RunStatus, fly, fly_lanes};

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
fn four_and_eight_drawn_scenarios_in_lockstep_give_the_scalar_bits() {
    let c = robustness();
    for group in [0..4, 4..8, 8..16, 16..24] {
        let records = check_group(&c, &drawn(&c, group));
        assert!(records.iter().all(|r| r.status == RunStatus::Ok), "these runs complete");
    }
}

#[test]
fn lanes_mixing_disturbance_models_and_a_partial_group_give_the_scalar_bits() {
    // paper case 2 (bounded disturbance) next to robustness draws (state-dependent), in
    // both halves of an eight-lane group: the per-lane disturbance mask; and partial
    // groups, padded to eight (seven, five) or four (four, three) lanes.
    let c = robustness();
    let case2 = campaign("paper_case2.yaml");
    let mut group = drawn(&c, 20..26);
    group.insert(1, (99, case2.scenario));
    group.insert(6, (98, case2.scenario));
    assert_eq!(group.len(), MAX_LANE_GROUP);
    check_group(&c, &group);
    for n in [7, 5, 4, 3, 1] {
        check_group(&c, &group[..n]);
    }
}

#[test]
fn a_diverging_lane_is_masked_and_its_neighbours_keep_their_bits() {
    let c = robustness();
    for lanes in [4, 8] {
        let mut group = drawn(&c, 0..lanes);
        // lane 1: a NaN target rate (non-finite from the first step); lane 2: a chaser of
        // 1 g, which the gains throw past the velocity sanity bound after some steps; in
        // an eight-lane group the same in the high half (lanes 6 and 5)
        group[1].1.target0.w_b.x = f64::NAN;
        group[2].1.chaser.mass_kg = 1e-3;
        if lanes == 8 {
            group[6].1.target0.w_b.x = f64::NAN;
            group[5].1.chaser.mass_kg = 1e-3;
        }
        let records = check_group(&c, &group);
        for r in &records {
            match (r.run, &r.status) {
                (1 | 6, RunStatus::Diverged { at_s, reason }) => {
                    assert!(*at_s == 0.0 && reason.contains("non-finite"), "{reason}")
                }
                (2 | 5, RunStatus::Diverged { at_s, .. }) => {
                    assert!(*at_s > 0.0, "run {} diverges in flight: {at_s}", r.run)
                }
                (0 | 3 | 4 | 7, RunStatus::Ok) => {}
                other => panic!("{lanes} lanes: unexpected {other:?}"),
            }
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
    // groups of eight as campaigns fly them, and of four
    let mut grouped = Vec::new();
    for start in runs.clone().step_by(8) {
        grouped.extend(fly_group(&c, start..start + 8));
    }
    let mut by_four = Vec::new();
    for start in runs.clone().step_by(4) {
        by_four.extend(fly_group(&c, start..start + 4));
    }
    let key = |r: &prox_mc::campaign::RunRow| {
        let m = r.record.metrics.map(|m| m.values().map(|v| v.map(f64::to_bits)));
        (r.record.run, r.record.controller, r.record.status.clone(), m, r.params.map(|p| p.map(f64::to_bits)))
    };
    assert_eq!(grouped.iter().map(key).collect::<Vec<_>>(), one_by_one.iter().map(key).collect::<Vec<_>>());
    assert_eq!(by_four.iter().map(key).collect::<Vec<_>>(), one_by_one.iter().map(key).collect::<Vec<_>>());
    let spec = &c.controllers[0];
    let failed_runs: Vec<u64> =
        one_by_one.iter().filter(|r| r.record.status.name() == "sample_failed").map(|r| r.record.run).collect();
    let picked = [0u64, 5, 6, 11, 17, 23, 31, 39];
    assert!(picked.iter().any(|r| failed_runs.contains(r)), "pick a failed run among {failed_runs:?}");
    assert!(picked.iter().any(|r| !failed_runs.contains(r)));
    for part in [&picked[..1], &picked[1..4], &picked[2..6], &picked[4..8], &picked[..], &picked[1..7]] {
        let rows = fly_one_group(&c, part, spec);
        let alone: Vec<_> = part.iter().map(|&r| fly_one(&c, r, spec)).collect();
        assert_eq!(rows.iter().map(key).collect::<Vec<_>>(), alone.iter().map(key).collect::<Vec<_>>());
    }
}

/// The ensemble traces re-flown in lane groups equal the traces of one-by-one replays,
/// bit for bit: drawn runs (four- and eight-lane groups, a partial one), failed draws
/// between them (an empty trace), and the sampled-data loop of flight_hardware.yaml.
#[test]
fn traces_flown_in_lane_groups_are_the_one_by_one_traces() {
    use prox_mc::campaign::{fly_replay_every, fly_replay_group};
    use prox_mc::sim::Trace;
    let key = |t: &Trace| format!("{:?}", t.rows);
    let check = |c: &Campaign, runs: &[u64], every: usize| {
        let grouped = fly_replay_group(c, runs, &c.controllers, every);
        assert_eq!(grouped.len(), runs.len());
        let mut rows = 0;
        for (&run, g) in runs.iter().zip(&grouped) {
            let (_, alone) = fly_replay_every(c, run, &c.controllers, every);
            assert_eq!(key(g), key(&alone), "run {run}: the lane group's trace differs from the replay's");
            rows += g.rows.len();
        }
        rows
    };
    let mut c = robustness();
    c.sim.horizon_s = 3.0;
    c.sim.final_window_s = 1.0;
    assert!(check(&c, &[0, 1, 2, 3], 50) > 0);
    assert!(check(&c, &[3, 9, 17, 20, 41, 42, 60, 99], 50) > 0);
    assert!(check(&c, &[5, 6, 7], 100) > 0);
    let failing = with_failed_draws();
    let runs: Vec<u64> = (0..8).collect();
    let traces = fly_replay_group(&failing, &runs, &failing.controllers, 200);
    assert!(
        traces.iter().any(|t| t.rows.is_empty()) && traces.iter().any(|t| !t.rows.is_empty()),
        "failed and flown draws"
    );
    check(&failing, &runs, 200);
    let mut hw = config::load(&repo().join("campaigns/flight_hardware.yaml")).expect("shipped campaign is valid");
    hw.sim.horizon_s = 2.0;
    hw.sim.final_window_s = 0.5;
    assert!(check(&hw, &[0, 1, 2, 3, 4], 100) > 0);
}

/// `prox-mc run` with every lane-group width (`PROX_MC_LANE_WIDTH` 1: one by one, 4, and
/// 8: two interleaved groups of four) writes the same runs.parquet, traces.parquet,
/// summary.parquet and paired.parquet, byte for byte; any other width is refused with
/// exit 2, naming the variable and the rule, before anything is written.
#[test]
fn every_lane_width_writes_the_same_bytes() {
    use super::common::{edit, short_smoke, smoke_text, stderr};
    let tmp = tempfile::tempdir().unwrap();
    let text =
        edit(&short_smoke(&smoke_text()), "\nsim:\n", "\nsim:\n  traces: {keep: failed, max_runs: 5, step_s: 0.1}\n");
    let file = tmp.path().join("widths.yaml");
    std::fs::write(&file, text).unwrap();
    let run = |width: &str, out: &std::path::Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_prox-mc"))
            .args([
                "run",
                file.to_str().unwrap(),
                "--runs",
                "29",
                "--out",
                out.to_str().unwrap(),
                "--quiet",
                "--no-plots",
            ])
            .env("PROX_MC_LANE_WIDTH", width)
            .output()
            .unwrap()
    };
    let files = ["runs.parquet", "traces.parquet", "summary.parquet", "paired.parquet"];
    let mut first: Option<Vec<Vec<u8>>> = None;
    for width in ["1", "4", "8"] {
        let out = tmp.path().join(format!("w{width}"));
        let o = run(width, &out);
        assert!(matches!(o.status.code(), Some(0 | 1)), "width {width}: {}", stderr(&o));
        let bytes: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(out.join(f)).unwrap()).collect();
        match &first {
            None => first = Some(bytes),
            Some(one) => {
                for ((f, a), b) in files.iter().zip(one).zip(&bytes) {
                    assert!(a == b, "{f} differs at lane width {width} from one by one");
                }
            }
        }
    }
    let out = tmp.path().join("w3");
    let o = run("3", &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("PROX_MC_LANE_WIDTH") && e.contains("1, 4 or 8"), "{e}");
    assert!(!out.exists(), "nothing is written");
}

/// The four-lane loop compiled with AVX-512 (`PROX_MC_ISA=x86-64-v4`, chosen by default
/// where the CPU has it) and the build's own x86-64-v3 loop write the same runs.parquet,
/// summary.parquet, paired.parquet and traces.parquet, byte for byte, on the ideal loop
/// (ci_smoke with ensemble traces) and the sampled-data one (flight_hardware); a value
/// that names no instruction set is refused with exit 2 before anything is written, and
/// so is `x86-64-v4` on a CPU without AVX-512 (where there is nothing to compare).
#[test]
fn both_instruction_sets_write_the_same_bytes() {
    use super::common::{edit, read, short_smoke, smoke_text, stderr};
    let tmp = tempfile::tempdir().unwrap();
    let smoke = tmp.path().join("smoke.yaml");
    let text =
        edit(&short_smoke(&smoke_text()), "\nsim:\n", "\nsim:\n  traces: {keep: all, max_runs: 6, step_s: 0.1}\n");
    std::fs::write(&smoke, text).unwrap();
    let hardware = tmp.path().join("hardware.yaml");
    let text = read(&repo().join("campaigns/flight_hardware.yaml"));
    let text = edit(&text, "  horizon_s: 40.0", "  horizon_s: 2.0");
    std::fs::write(&hardware, edit(&text, "  final_window_s: 10.0", "  final_window_s: 0.5")).unwrap();
    let run = |file: &std::path::Path, isa: &str, out: &std::path::Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_prox-mc"))
            .args(["run", file.to_str().unwrap(), "--runs", "13", "--out", out.to_str().unwrap()])
            .args(["--quiet", "--no-plots"])
            .env("PROX_MC_ISA", isa)
            .output()
            .unwrap()
    };
    let has_v4 = prox_mc::sim::cpu_has_x86_64_v4();
    if !has_v4 {
        eprintln!("this CPU has no AVX-512: only the x86-64-v3 loop is compared with itself");
    }
    for (name, file) in [("ci_smoke", &smoke), ("flight_hardware", &hardware)] {
        let mut first: Option<Vec<(String, Vec<u8>)>> = None;
        for isa in ["x86-64-v3", "auto", "x86-64-v4"] {
            let out = tmp.path().join(format!("{name}-{isa}"));
            let o = run(file, isa, &out);
            if isa == "x86-64-v4" && !has_v4 {
                assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
                assert!(stderr(&o).contains("PROX_MC_ISA") && stderr(&o).contains("AVX-512"), "{}", stderr(&o));
                assert!(!out.exists(), "nothing is written");
                continue;
            }
            assert!(matches!(o.status.code(), Some(0 | 1)), "{name} {isa}: {}", stderr(&o));
            let files = ["runs.parquet", "summary.parquet", "paired.parquet", "traces.parquet"];
            let bytes: Vec<(String, Vec<u8>)> = files
                .iter()
                .filter(|f| out.join(f).exists())
                .map(|f| (f.to_string(), std::fs::read(out.join(f)).unwrap()))
                .collect();
            assert!(bytes.len() >= 3, "{name} {isa}: {:?}", bytes.iter().map(|b| &b.0).collect::<Vec<_>>());
            match &first {
                None => first = Some(bytes),
                Some(v3) => {
                    assert_eq!(v3.len(), bytes.len(), "{name}: the same files under {isa}");
                    for ((f, a), (_, b)) in v3.iter().zip(&bytes) {
                        assert!(a == b, "{name}: {f} differs under PROX_MC_ISA={isa} from x86-64-v3");
                    }
                }
            }
        }
    }
    assert!(tmp.path().join("ci_smoke-auto/traces.parquet").exists(), "the smoke re-flies traces");
    let out = tmp.path().join("bad");
    let o = run(&smoke, "avx9000", &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("PROX_MC_ISA") && e.contains("x86-64-v3, x86-64-v4 or auto"), "{e}");
    assert!(!out.exists(), "nothing is written");
}
