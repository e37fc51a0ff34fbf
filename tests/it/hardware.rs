//! The real-vehicle sections (issue 16): sampled-data flight software, actuators and
//! navigation, checked against the continuous loop, against their own definitions, and
//! against the campaign machinery's bit-for-bit guarantees.

use super::common::repo;
use prox_mc::campaign::{Campaign, fly_group, fly_run};
use prox_mc::config;
use prox_mc::sim::{RunRecord, Trace, TraceRow, fly_observed};
use statrs::distribution::{ChiSquared, ContinuousCDF};

fn shipped(name: &str) -> String {
    std::fs::read_to_string(repo().join("campaigns").join(name)).unwrap()
}

fn parse(text: &str) -> Campaign {
    config::parse(text).unwrap_or_else(|e| panic!("{e:?}"))
}

/// paper_case1.yaml with `extra` appended (and its `sim:` keys replaced by `sim`, if given).
fn case1(extra: &str, sim: Option<&str>) -> Campaign {
    let mut text = shipped("paper_case1.yaml");
    if let Some(sim) = sim {
        let start = text.find("\nsim:").unwrap();
        let end = start + 1 + text[start + 1..].find("\n\n").unwrap_or(text.len() - start - 1);
        text.replace_range(start..end, &format!("\nsim:\n{sim}"));
    }
    parse(&format!("{text}\n{extra}\n"))
}

fn trace_of(c: &Campaign, controller: usize) -> Vec<TraceRow> {
    trace_on(c, &c.nominal().unwrap(), controller)
}

fn trace_on(c: &Campaign, s: &prox_mc::scenario::Scenario, controller: usize) -> Vec<TraceRow> {
    let mut t = Trace::new(c.trace_every());
    fly_observed(0, s, &c.controllers[controller], &c.sim, &mut t);
    t.rows
}

fn metrics(r: &RunRecord) -> Vec<f64> {
    r.metrics.expect("the run completed").values().iter().map(|v| v.unwrap_or(f64::NAN)).collect()
}

fn fly_nominal(c: &Campaign) -> Vec<RunRecord> {
    let s = c.nominal().unwrap();
    c.controllers.iter().map(|spec| prox_mc::sim::fly(0, &s, spec, &c.sim)).collect()
}

/// The largest relative difference between two runs' metrics (settling times and steady
/// values, paper case 1 nominal).
fn worst(a: &[RunRecord], b: &[RunRecord]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| metrics(x).into_iter().zip(metrics(y)))
        .map(|(x, y)| if x == y { 0.0 } else { (x - y).abs() / x.abs().max(y.abs()) })
        .fold(0.0, f64::max)
}

/// With the control period equal to one step and no latency, the sampled-data loop is the
/// continuous loop with its controller held over each step: every metric converges to the
/// continuous loop's as the step shrinks (first order: halving the step about halves the
/// difference).
#[test]
fn one_step_periods_converge_to_the_continuous_loop() {
    let mut diffs = Vec::new();
    for (step, rate) in [(0.001, 1000.0), (0.0005, 2000.0)] {
        let sim = format!("  horizon_s: 40.0\n  step_s: {step}\n  final_window_s: 10.0\n");
        let ideal = fly_nominal(&case1("", Some(&sim)));
        let held = fly_nominal(&case1(&format!("flight_software: {{rate_hz: {rate}}}"), Some(&sim)));
        diffs.push(worst(&ideal, &held));
    }
    println!("largest relative metric difference, sampled vs continuous: {diffs:?}");
    assert!(diffs[0] < 0.03, "at 1 ms: {}", diffs[0]);
    assert!(diffs[1] < 0.65 * diffs[0], "halving the step must shrink the difference: {diffs:?}");
}

/// The command in the trace is constant within each control period and changes at each
/// control instant; the applied wrench follows it exactly without actuators.
#[test]
fn the_command_is_held_over_each_period() {
    let sim = "  horizon_s: 4.0\n  step_s: 0.001\n  final_window_s: 1.0\n  trace_step_s: 0.001\n";
    let c = case1("flight_software: {rate_hz: 20.0, latency_s: 0.05}", Some(sim));
    for controller in 0..2 {
        let rows = trace_of(&c, controller);
        assert_eq!(rows.len(), 4001);
        let cmd = |r: &TraceRow| r.hardware.as_ref().unwrap().f_cmd;
        for k in 1..rows.len() {
            let (a, b) = (cmd(&rows[k - 1]), cmd(&rows[k]));
            if k % 50 == 0 && k >= 100 {
                assert_ne!(a, b, "the command did not change at the control instant of step {k}");
            } else if k % 50 != 0 {
                assert_eq!(a, b, "the command changed inside a period, at step {k}");
            }
            assert_eq!(rows[k].f_b, cmd(&rows[k]), "without actuators the applied force is the command");
        }
        // one period of latency: nothing to act on during the first period
        assert!(rows[..50].iter().all(|r| cmd(r) == [0.0; 3]));
    }
}

/// The shipped hardware campaign's run 0: no applied component ever exceeds its
/// limit, and the limits are reached (the test would see a missing saturation).
#[test]
fn the_applied_wrench_never_exceeds_the_limits() {
    let c = parse(&shipped("flight_hardware.yaml"));
    let s = c.spec.draw(c.seed, 0).unwrap();
    let hw = s.hardware.actuators.unwrap();
    for controller in 0..2 {
        let rows = trace_on(&c, &s, controller);
        let mut at_limit = 0;
        for r in &rows {
            for i in 0..3 {
                assert!(r.f_b[i].abs() <= hw.force_limit_n[i], "{} N over {} N", r.f_b[i], hw.force_limit_n[i]);
                assert!(r.tau_b[i].abs() <= hw.torque_limit_nm[i]);
                at_limit += usize::from(r.f_b[i].abs() == hw.force_limit_n[i]);
            }
        }
        assert!(at_limit > 0, "the nominal approach saturates its thrusters");
    }
}

/// Fly runs 0..8 of `c` with every controller, on the lane-group path.
fn records(c: &Campaign) -> Vec<RunRecord> {
    fly_group(c, 0..4).into_iter().chain(fly_group(c, 4..8)).map(|r| r.record).collect()
}

fn same_metrics(a: &[RunRecord], b: &[RunRecord], what: &str) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.status, y.status, "{what}");
        let bits = |r: &RunRecord| r.metrics.map(|m| m.values().map(|v| v.map(f64::to_bits)));
        assert_eq!(bits(x), bits(y), "{what}: run {}", x.run);
    }
}

const FS: &str = "flight_software: {rate_hz: 20.0, latency_s: 0.05}";

fn robustness_with(extra: &str) -> Campaign {
    let text = shipped("robustness.yaml")
        .replace("horizon_s: 40.0", "horizon_s: 6.0")
        .replace("final_window_s: 10.0", "final_window_s: 2.0");
    parse(&format!("{text}\n{extra}\n"))
}

/// Limits at (practically) infinity, no lag, no scale and no misalignment deliver the
/// command bit for bit: the metrics are those of no `actuators:` section.
#[test]
fn unlimited_actuators_are_bit_identical_to_none() {
    let none = records(&robustness_with(FS));
    let unlimited = records(&robustness_with(&format!(
        "{FS}\nactuators: {{force_limit_n: [1.0e300, 1.0e300, 1.0e300], torque_limit_nm: [1.0e300, 1.0e300, 1.0e300]}}"
    )));
    same_metrics(&none, &unlimited, "infinite limits");
    assert!(unlimited.iter().filter_map(|r| r.metrics).all(|m| m.saturation == Some([0.0, 0.0])));
    assert!(none.iter().filter_map(|r| r.metrics).all(|m| m.saturation.is_none()));
    assert!(none.iter().filter(|r| r.metrics.is_some()).count() >= 12);
}

/// Zero noise and zero bias on every channel are bit for bit no `navigation:` section.
#[test]
fn zero_noise_is_bit_identical_to_no_navigation() {
    let none = records(&robustness_with(FS));
    let channels = ["relative_position_m", "relative_velocity_m_s", "relative_attitude_deg", "relative_rate_rad_s"]
        .iter()
        .chain(&["chaser_rate_rad_s", "chaser_velocity_m_s"])
        .map(|c| format!("  {c}: {{noise_std: [0.0, 0.0, 0.0], bias: [0.0, 0.0, 0.0]}}"))
        .collect::<Vec<_>>()
        .join("\n");
    let zero = records(&robustness_with(&format!("{FS}\nnavigation:\n{channels}")));
    same_metrics(&none, &zero, "zero noise");
    // and noise changes the flight (the comparison can fail)
    let noisy = records(&robustness_with(&format!(
        "{FS}\nnavigation:\n  relative_position_m: {{noise_std: [0.01, 0.01, 0.01]}}"
    )));
    assert!(none.iter().zip(&noisy).any(|(a, b)| a.metrics != b.metrics));
}

/// The lane groups of a hardware campaign give the bits of one-by-one flights, with one
/// schedule per group and with schedules that differ inside a group (flown one by one).
#[test]
fn hardware_lane_groups_equal_one_by_one_flights() {
    let fixed = parse(
        &shipped("flight_hardware.yaml")
            .replace("horizon_s: 40.0", "horizon_s: 5.0")
            .replace("final_window_s: 10.0", "final_window_s: 1.0"),
    );
    let mixed = parse(
        &shipped("flight_hardware.yaml")
            .replace("horizon_s: 40.0", "horizon_s: 5.0")
            .replace("final_window_s: 10.0", "final_window_s: 1.0")
            .replace("rate_hz: 20.0 ", "rate_hz: {choice: [10.0, 20.0]} "),
    );
    for c in [&fixed, &mixed] {
        let group: Vec<_> = fly_group(c, 0..4);
        let alone: Vec<_> = (0..4).flat_map(|run| fly_run(c, run)).collect();
        assert_eq!(group, alone);
        assert!(group.iter().all(|r| r.sections.len() == c.spec.hardware.param_names().len()));
    }
    let rates: Vec<f64> = (0..8).map(|run| fly_run(&mixed, run)[0].sections[0]).collect();
    assert!(rates.contains(&10.0) && rates.contains(&20.0), "the choice draws both rates: {rates:?}");
}

/// The noise the controller saw, recovered from a zero-bias trace as measured minus true
/// (latency 0, a row at every control instant), has the configured standard deviation
/// (chi-squared test of the variance, alpha = 0.001, two-sided) and no correlation between
/// consecutive samples (|r1| < 3.29 / sqrt(n)). The same test refuses a 10% wrong sigma.
#[test]
fn navigation_noise_has_its_standard_deviation_and_no_correlation() {
    let sim = "  horizon_s: 40.0\n  step_s: 0.001\n  final_window_s: 10.0\n  trace_step_s: 0.01\n";
    let c = case1(
        "flight_software: {rate_hz: 100.0}\nnavigation:\n  relative_position_m: {noise_std: [0.01, 0.02, 0.03]}\n  chaser_rate_rad_s: {noise_std: [1.0e-4, 2.0e-4, 3.0e-4]}",
        Some(sim),
    );
    let rows = trace_of(&c, 1);
    // from the second row on: the measurement of each control instant is in its row
    let samples = |q: usize, k: usize, truth: &dyn Fn(&TraceRow) -> f64| -> Vec<f64> {
        rows[1..].iter().map(|r| r.hardware.as_ref().unwrap().measured[q][k] - truth(r)).collect()
    };
    let chi2_accepts = |x: &[f64], sigma: f64| {
        let n = x.len() as f64;
        let stat = x.iter().map(|v| v * v).sum::<f64>() / (sigma * sigma);
        let p = ChiSquared::new(n).unwrap().cdf(stat);
        (0.0005..=0.9995).contains(&p)
    };
    for k in 0..3 {
        let sigma = 0.01 * (k + 1) as f64;
        let x = samples(0, k, &|r| r.r_e[k]);
        assert!(x.len() >= 3900, "{} samples", x.len());
        assert!(chi2_accepts(&x, sigma), "r_e[{k}] noise std is not {sigma}");
        assert!(!chi2_accepts(&x, 0.9 * sigma) && !chi2_accepts(&x, 1.1 * sigma), "the test has power");
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
        let r1 = x.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>() / var;
        assert!(r1.abs() < 3.29 / (x.len() as f64).sqrt(), "r_e[{k}] lag-1 correlation {r1}");
    }
    // the chaser's own rate: measured w minus the true w, recovered as w_e's truth plus
    // the target's rate seen from the chaser is not in the trace, so compare against the
    // same channel flown without noise
    let quiet = case1("flight_software: {rate_hz: 100.0}", Some(sim));
    let quiet_rows = trace_of(&quiet, 1);
    let first = |rows: &[TraceRow]| rows[1].hardware.as_ref().unwrap().measured[4];
    let d = [0, 1, 2].map(|k| first(&rows)[k] - first(&quiet_rows)[k]);
    assert!(d.iter().all(|v| *v != 0.0 && v.abs() < 5e-3), "the first chaser-rate sample is corrupted: {d:?}");
}
