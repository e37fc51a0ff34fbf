//! The safety of the approach (issue 22): closest approach, keep-out sphere and corridor,
//! checked against the inertial geometry, a dense trace of the same run, step halving, a
//! change of inertial frame, the `safety:` section's columns and the gates on them.

use super::common::*;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use prox_mc::campaign::{Campaign, fly_run};
use prox_mc::config;
use prox_mc::dynamics::quat::rot_body_to_inertial;
use prox_mc::metrics::SafetySummary;
use prox_mc::scenario::Scenario;
use prox_mc::sim::{Trace, TraceRow, fly, fly_observed};
use std::process::Command;

fn parse(text: &str) -> Campaign {
    config::parse(text).unwrap_or_else(|e| panic!("{e:?}"))
}

/// robustness.yaml with its `sim:` step replaced by `step_s` and a trace at every step.
fn robustness(step_s: f64) -> Campaign {
    let text = read(&repo().join("campaigns/robustness.yaml"));
    let start = text.find("\nsim:").unwrap();
    let end = start + 1 + text[start + 1..].find("\n\n").unwrap();
    let mut text = text;
    text.replace_range(
        start..end,
        &format!("\nsim:\n  horizon_s: 40.0\n  step_s: {step_s}\n  final_window_s: 10.0\n  trace_step_s: {step_s}\n"),
    );
    parse(&text)
}

fn safety_of(c: &Campaign, s: &Scenario, controller: usize) -> SafetySummary {
    fly(0, s, &c.controllers[controller], &c.sim).metrics.expect("the run completed").safety
}

fn dense_trace(c: &Campaign, s: &Scenario, controller: usize) -> Vec<TraceRow> {
    let mut t = Trace::new(1);
    fly_observed(0, s, &c.controllers[controller], &c.sim, &mut t);
    t.rows
}

/// The first run of robustness.yaml whose AFT flight enters the keep-out sphere (the
/// default one, 0.9 |p_t|).
fn entering_run(c: &Campaign) -> (u64, Scenario) {
    (0..64)
        .find_map(|run| {
            let rows = fly_run(c, run);
            let m = rows[0].record.metrics.as_ref()?;
            (m.safety.keep_out_time_s > 0.0).then(|| (run, c.spec.draw(c.seed, run).unwrap()))
        })
        .expect("some of the first 64 runs enter the keep-out sphere")
}

/// At t = 0 the separation, its angle from the docking axis and the closing speed are the
/// inertial geometry of the two drawn states, computed here in the inertial frame.
#[test]
fn the_initial_geometry_is_the_inertial_geometry_of_the_two_states() {
    let c = robustness(0.001);
    for run in 0..8 {
        let s = c.spec.draw(c.seed, run).unwrap();
        let (rc, rt) = (rot_body_to_inertial(&s.chaser0.q_bi), rot_body_to_inertial(&s.target0.q_bi));
        let d = rc * s.chaser0.r_b - rt * s.target0.r_b;
        let d_dot = rc * s.chaser0.v_b - rt * s.target0.v_b;
        let axis = rt * s.docking_offset_t_m.normalize();
        let row = &dense_trace(&c, &s, 1)[0];
        let g = &row.geometry;
        assert!((g.separation_m - d.norm()).abs() < 1e-12 * d.norm(), "run {run}: {g:?} against |d| {}", d.norm());
        let angle = (d.dot(&axis) / d.norm()).acos().to_degrees();
        assert!((g.off_axis_deg - angle).abs() < 1e-9, "run {run}: {} against {angle}", g.off_axis_deg);
        let closing = -d.dot(&d_dot) / d.norm();
        assert!((g.closing_speed_m_s - closing).abs() < 1e-12, "run {run}");
        assert!((g.relative_speed_m_s - d_dot.norm()).abs() < 1e-12, "run {run}");
    }
}

/// The closing speed is the rate of the separation: -d|d|/dt by central differences of
/// the dense trace, to O(h^2).
#[test]
fn the_closing_speed_is_the_rate_at_which_the_separation_shrinks() {
    let c = robustness(0.001);
    let (_, s) = entering_run(&c);
    for controller in 0..2 {
        let rows = dense_trace(&c, &s, controller);
        let h = rows[1].t_s - rows[0].t_s;
        let mut worst = 0.0f64;
        for k in 1..rows.len() - 1 {
            let fd = -(rows[k + 1].geometry.separation_m - rows[k - 1].geometry.separation_m) / (2.0 * h);
            worst = worst.max((fd - rows[k].geometry.closing_speed_m_s).abs());
        }
        assert!(worst < 1e-3, "controller {controller}: central difference differs by {worst} m/s");
    }
}

/// The online closest approach against the dense trace of the same run: never above the
/// smallest sampled separation (every sample is a point of the chords), and below it by at
/// most a chord's dip, L^2 / (8 D) for a chord of length L <= h max|d_dot| at distance D;
/// its time within a step of the sampled minimum's. Then step halving: the closest
/// approach converges as h shrinks.
#[test]
fn the_closest_approach_is_within_the_chord_bound_of_a_dense_trace_and_converges() {
    let c = robustness(0.001);
    let (run, s) = entering_run(&c);
    for controller in 0..2 {
        let online = safety_of(&c, &s, controller);
        let rows = dense_trace(&c, &s, controller);
        let (k, sampled) =
            rows.iter().map(|r| r.geometry.separation_m).enumerate().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        let h = c.sim.step_s;
        let v = rows.iter().map(|r| r.geometry.relative_speed_m_s).fold(0.0, f64::max);
        let dip = (h * v).powi(2) / (8.0 * (sampled - h * v).max(1e-3));
        println!(
            "run {run} controller {controller}: online {} sampled {sampled} dip bound {dip}",
            online.min_separation_m
        );
        assert!(online.min_separation_m <= sampled, "{} > {sampled}", online.min_separation_m);
        assert!(online.min_separation_m >= sampled - dip, "{} < {sampled} - {dip}", online.min_separation_m);
        assert!(
            (online.min_separation_t_s - rows[k].t_s).abs() <= h,
            "{} vs {}",
            online.min_separation_t_s,
            rows[k].t_s
        );
        assert!(online.keep_out_time_s > 0.0 || controller == 1);
    }
    // step halving, AFT: differences shrink at least like h (they are O(h^2) where the
    // minimum is smooth)
    let m: Vec<SafetySummary> = [0.002, 0.001, 0.0005].iter().map(|&h| safety_of(&robustness(h), &s, 0)).collect();
    let d1 = (m[0].min_separation_m - m[1].min_separation_m).abs();
    let d2 = (m[1].min_separation_m - m[2].min_separation_m).abs();
    println!("closest approach at 2, 1, 0.5 ms: {m:?}");
    assert!(d2 < 1e-6 || d2 < 0.6 * d1, "step halving: {d1} then {d2}");
    let t1 = (m[0].keep_out_time_s - m[1].keep_out_time_s).abs();
    let t2 = (m[1].keep_out_time_s - m[2].keep_out_time_s).abs();
    assert!(t2 < 1e-6 || t2 < 0.6 * t1, "keep-out time under step halving: {t1} then {t2}");
}

/// Rotating the inertial frame (both initial attitudes turned by one rotation; positions,
/// velocities and rates are body-frame components and do not change) changes no metric
/// beyond rounding: the geometry uses only relative quantities.
#[test]
fn a_change_of_inertial_frame_changes_no_safety_metric() {
    let c = robustness(0.001);
    let (_, s) = entering_run(&c);
    let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1.1)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -0.4);
    let mut rotated = s;
    let apply = |q: &Quaternion<f64>| turn.quaternion() * q;
    rotated.chaser0.q_bi = apply(&s.chaser0.q_bi);
    rotated.target0.q_bi = apply(&s.target0.q_bi);
    for controller in 0..2 {
        let (a, b) = (safety_of(&c, &s, controller), safety_of(&c, &rotated, controller));
        let pairs = [
            (a.min_separation_m, b.min_separation_m),
            (a.min_separation_t_s, b.min_separation_t_s),
            (a.keep_out_time_s, b.keep_out_time_s),
            (a.corridor_violation_time_s, b.corridor_violation_time_s),
            (a.max_closing_speed_m_s, b.max_closing_speed_m_s),
        ];
        for (x, y) in pairs {
            assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "controller {controller}: {a:?} against {b:?}");
        }
    }
}

/// With a `safety:` section its values are `p_safety_*` columns of runs.parquet and the
/// metrics follow them: a larger sphere holds each run at least as long, and the corridor
/// violation never exceeds the time inside; a gate on the keep-out time and on the clear
/// fraction is decided as recomputed from runs.parquet.
#[test]
fn the_safety_section_is_recorded_scored_and_gated() {
    let tmp = tempfile::tempdir().unwrap();
    let base = read(&repo().join("campaigns/robustness.yaml"));
    let base = edit(&base, "horizon_s: 40.0", "horizon_s: 10.0");
    let base = base[..base.find("\nthresholds:").unwrap_or(base.len())].to_string();
    let gates = "\nthresholds:\n  - {controller: aft, metric: keep_out_time_s, stat: max, max: 0.0}\n  - {controller: pd_hinf, metric: corridor_violation_time_s, stat: clear_fraction, min: 0.5}\n";
    let mut frames = Vec::new();
    for (tag, safety) in [
        ("small", "safety: {keep_out_radius_m: 3.0, corridor_half_angle_deg: 30.0}"),
        ("large", "safety: {keep_out_radius_m: {uniform: {min: 4.6, max: 4.8}}, corridor_half_angle_deg: 30.0}"),
    ] {
        let file = tmp.path().join(format!("{tag}.yaml"));
        std::fs::write(&file, format!("{base}\n{safety}\n{gates}")).unwrap();
        let out = tmp.path().join(tag);
        let o = Command::new(env!("CARGO_BIN_EXE_prox-mc"))
            .args(["run", file.to_str().unwrap(), "--runs", "24", "--quiet", "--no-plots", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
        let runs = read_parquet(&out.join("runs.parquet"));
        let r = f64s(&runs, "p_safety_keep_out_radius_m");
        let ctrl = texts(&runs, "controller");
        let (keep, corridor) = (f64s(&runs, "keep_out_time_s"), f64s(&runs, "corridor_violation_time_s"));
        for i in 0..runs.height() {
            let r = r[i].unwrap();
            assert!(if tag == "small" { r == 3.0 } else { (4.6..=4.8).contains(&r) }, "{tag}: radius {r}");
            assert_eq!(f64s(&runs, "p_safety_corridor_half_angle_deg")[i], Some(30.0));
            assert!(corridor[i].unwrap() <= keep[i].unwrap() + 1e-12, "row {i}: violation beyond the time inside");
        }
        // the verdicts, recomputed
        let aft_max = (0..runs.height()).filter(|&i| ctrl[i] == "aft").map(|i| keep[i].unwrap()).fold(0.0, f64::max);
        let pd: Vec<f64> = (0..runs.height()).filter(|&i| ctrl[i] == "pd_hinf").map(|i| corridor[i].unwrap()).collect();
        let clear = pd.iter().filter(|v| **v == 0.0).count() as f64 / pd.len() as f64;
        let verdicts: serde_json::Value = serde_json::from_str(&read(&out.join("thresholds.json"))).unwrap();
        let passed: Vec<bool> =
            verdicts["gates"].as_array().unwrap().iter().map(|g| g["passed"].as_bool().unwrap()).collect();
        assert_eq!(passed, [aft_max <= 0.0, clear >= 0.5], "{tag}: aft max {aft_max}, pd clear {clear}");
        frames.push((keep, corridor));
    }
    // the same scenarios: a sphere of 4.6-4.8 m holds every run at least as long as 3 m
    let (small, large) = (&frames[0], &frames[1]);
    for i in 0..small.0.len() {
        assert!(large.0[i].unwrap() >= small.0[i].unwrap(), "row {i}");
    }
    assert!(large.0.iter().any(|v| v.unwrap() > 0.0), "some run enters a 4.6 m sphere");
}

/// Without a `safety:` section the metrics use the defaults (0.9 |p_t|, 10 degrees) and
/// runs.parquet has no `p_safety_*` column.
#[test]
fn without_the_section_the_defaults_apply_and_no_column_is_added() {
    let c = robustness(0.001);
    let s = c.spec.draw(c.seed, 3).unwrap();
    assert_eq!(s.safety.keep_out_radius_m, 0.9 * s.docking_offset_t_m.norm());
    assert_eq!(s.safety.corridor_half_angle_deg, 10.0);
    assert!(c.spec.section_param_names().is_empty());
}
