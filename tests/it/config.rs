//! Campaign files: every dispersion form parses, draws from its own keyed stream, stays in
//! its support, and bad input is reported with its place and rule.

use super::common::{read, repo};
use prox_mc::campaign::Campaign;
use prox_mc::config::{self, CampaignFile, ParseError};
use prox_mc::sampling::{Scalar, stream};
use prox_mc::scenario::PARAM_NAMES;
use rand::RngExt;

fn smoke_text() -> String {
    read(&repo().join("campaigns/ci_smoke.yaml"))
}

fn parse(text: &str) -> Campaign {
    parse_file(text).campaign
}

/// The validated campaign with its resolved file.
fn parse_file(text: &str) -> CampaignFile {
    match config::parse_file(text) {
        Ok(c) => c,
        Err(ParseError::Yaml(m)) => panic!("{m}"),
        Err(ParseError::Invalid(e)) => panic!("{e:?}"),
    }
}

fn invalid(text: &str) -> Vec<String> {
    match config::parse(text) {
        Err(ParseError::Invalid(e)) => e.iter().map(ToString::to_string).collect(),
        Err(ParseError::Yaml(m)) => vec![m],
        Ok(_) => panic!("accepted an invalid campaign"),
    }
}

fn param(params: &[f64], name: &str) -> f64 {
    params[PARAM_NAMES.iter().position(|n| n == name).unwrap_or_else(|| panic!("no column {name}"))]
}

/// Oracle: the applied values equal draws made directly from the documented streams
/// (seed, run, YAML path), so the keying is what the docs say.
#[test]
fn each_parameter_draws_from_the_stream_of_its_yaml_path() {
    let c = parse(&smoke_text());
    for run in [0, 3, 7] {
        let p = c.spec.draw(c.seed, run).unwrap().params();
        let mass = Scalar::TruncatedNormal { mean: 200.0, std: 10.0, min: 170.0, max: 230.0 };
        assert_eq!(param(&p, "p_chaser_mass_kg"), mass.draw(c.seed, run, "chaser.mass_kg"));
        let vy = Scalar::Normal { mean: 0.0, std: 0.01 }.draw(c.seed, run, "chaser.velocity_m_s[1]");
        assert_eq!(param(&p, "p_chaser_velocity_m_s_2"), vy);
        let ax = Scalar::Uniform { min: 0.1, max: 0.3 }.draw(c.seed, run, "disturbance.force.amplitude_n[0]");
        assert_eq!(param(&p, "p_disturbance_force_amplitude_n_1"), ax);
        let u: f64 = stream(c.seed, run, "disturbance.force.phase_rad").random();
        assert_eq!(param(&p, "p_disturbance_force_phase_rad"), std::f64::consts::TAU * u);
        // fixed values are applied as written
        assert_eq!(param(&p, "p_target_position_m_1"), 3.0);
        assert_eq!(param(&p, "p_chaser_velocity_m_s_1"), 0.0);
    }
}

/// Invariants over many draws: every sample lies in its distribution's support.
#[test]
fn draws_stay_in_their_supports_and_bodies_stay_rigid() {
    let c = parse(&smoke_text());
    let about = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(-0.93, 0.2, 0.1, 0.3));
    for run in 0..2000 {
        let s = c.spec.draw(c.seed, run).unwrap();
        assert!((170.0..=230.0).contains(&s.chaser.mass_kg));
        assert!(s.target.mass_kg > 0.0);
        let w = s.target0.w_b.norm();
        assert!((0.2..=0.4).contains(&w), "tumble {w}");
        let f = s.disturbance.force.frequency_rad_s;
        assert!([0.5, 1.0, 2.0].contains(&f), "choice drew {f}");
        for q in [s.chaser0.q_bi, s.target0.q_bi] {
            assert!((q.norm() - 1.0).abs() < 1e-12);
        }
        let q = nalgebra::UnitQuaternion::from_quaternion(s.target0.q_bi);
        assert!(about.angle_to(&q).to_degrees() <= 30.0 + 1e-9, "run {run} outside max_angle_deg");
        for j in [s.chaser.inertia.matrix(), s.target.inertia.matrix()] {
            let mut p: Vec<f64> = j.symmetric_eigenvalues().iter().copied().collect();
            p.sort_by(f64::total_cmp);
            assert!(p[0] > 0.0 && p[0] + p[1] >= p[2] * (1.0 - 1e-12), "run {run}: {p:?}");
        }
    }
}

/// Identity: with zero spread, `scale_with_mass` gives exactly nominal * m / m_nominal.
#[test]
fn inertia_scales_with_the_drawn_mass() {
    let text = smoke_text()
        .replace("principal_std_pct: 5.0", "principal_std_pct: 0.0")
        .replace("axis_std_deg: 2.0", "axis_std_deg: 0.0");
    let c = parse(&text);
    let nominal = nalgebra::Matrix3::new(75.0, -28.1, -28.1, -28.1, 75.0, -28.1, -28.1, -28.1, 75.0);
    for run in 0..20 {
        let s = c.spec.draw(c.seed, run).unwrap();
        let expected = nominal * (s.chaser.mass_kg / 200.0);
        let err = (s.chaser.inertia.matrix() - expected).amax();
        assert!(err < 1e-10 * expected.amax(), "run {run}: {err}");
    }
}

/// A file without dispersions draws its nominal scenario in every run.
#[test]
fn a_fixed_campaign_draws_its_nominal_scenario() {
    let c = config::load(&repo().join("campaigns/paper_case1.yaml")).unwrap();
    let nominal = c.nominal().unwrap();
    for (seed, run) in [(0, 0), (5, 17), (u64::MAX, 123_456)] {
        assert_eq!(c.spec.draw(seed, run).unwrap(), nominal);
    }
}

#[test]
fn uniform_attitudes_and_directions_have_no_nominal() {
    let c = config::load(&repo().join("campaigns/robustness.yaml")).unwrap();
    let message = c.nominal().unwrap_err().to_string();
    assert!(message.contains("target.attitude_q") && message.contains("target.rate_rad_s"), "{message}");
}

#[test]
fn unknown_keys_and_wrong_shapes_give_line_and_column() {
    let cases = [
        ("median: 300.0, sigma: 0.1", "median: 300.0, sigmaa: 0.1", "unknown field `sigmaa`"),
        ("axis_std_deg: 5.0", "axis_std_dg: 5.0", "unknown field `axis_std_dg`"),
        ("position_m: [3.0, 3.0, 3.0]", "position_m: [3.0, 3.0]", "invalid length 2"),
        ("magnitude: {uniform", "magnitudes: {uniform", "unknown field `magnitudes`"),
        (
            "{log_normal: {median: 300.0, sigma: 0.1}}",
            "{log_normal: {median: 300.0, sigma: 0.1}, normal: {mean: 1, std: 1}}",
            "exactly one of",
        ),
        ("max_angle_deg: 30.0}", "max_angle_deg: 30.0, angle_std_deg: 1.0}", "not both"),
        ("seed: 20261213", "seed: -1", "seed"),
    ];
    for (from, to, expect) in cases {
        let text = smoke_text();
        assert!(text.contains(from), "fixture lacks {from}");
        let m = invalid(&text.replacen(from, to, 1)).join("\n");
        assert!(m.contains(expect), "{to}: {m}");
        assert!(m.contains("line ") && m.contains(" column "), "{to}: no location in {m}");
    }
}

/// Every domain rule is checked, and all of a file's problems are reported at once.
#[test]
fn every_domain_rule_is_named_at_once() {
    let text = smoke_text()
        .replace("runs: 8 ", "runs: 0 ")
        .replace("std: 10.0, min: 170.0, max: 230.0", "std: -10.0, min: 270.0, max: 230.0")
        .replace("median: 300.0, sigma: 0.1", "median: -300.0, sigma: 0.1")
        .replace("std: [0.5, 0.5, 0.5]", "std: [0.5, -0.5, 0.5]")
        .replace("max_angle_deg: 30.0", "max_angle_deg: 200.0")
        .replace("principal_std_pct: 10.0", "principal_std_pct: -1.0")
        .replace("{choice: [0.5, 1.0, 2.0]}", "{choice: []}")
        .replace("min: 0.2, max: 0.4", "min: 0.4, max: 0.2")
        .replace("stat: p95, max: 30.0", "stat: p97, max: 30.0");
    let errors = invalid(&text);
    for expect in [
        "runs = 0",
        "chaser.mass_kg",
        "std = -10 must be >= 0",
        "min = 270 must be < max = 230",
        "target.mass_kg",
        "chaser.position_m.normal_vector.std",
        "target.attitude_q.max_angle_deg",
        "target.inertia_kgm2.principal_std_pct",
        "disturbance.force.frequency_rad_s",
        "target.rate_rad_s.magnitude",
        "thresholds[1].stat",
    ] {
        assert!(errors.iter().any(|e| e.contains(expect)), "no error mentions {expect}: {errors:#?}");
    }
}

#[test]
fn a_mass_must_be_positive_in_every_draw() {
    let text = smoke_text().replace(
        "{truncated_normal: {mean: 200.0, std: 10.0, min: 170.0, max: 230.0}}",
        "{normal: {mean: 200.0, std: 1.0}}",
    );
    let errors = invalid(&text).join("\n");
    assert!(errors.contains("chaser.mass_kg") && errors.contains("truncated_normal with min > 0"), "{errors}");
    let text = smoke_text().replace("min: 170.0, max: 230.0", "min: -1.0, max: 230.0");
    assert!(invalid(&text).join("\n").contains("smallest possible draw is -1"));
}

#[test]
fn thresholds_name_real_controllers_metrics_and_stats() {
    let gate = "  - {controller: aft, metric: q_e_settle_s, stat: p95, max: 30.0}";
    for (bad, expect) in [
        ("  - {controller: aft, metric: q_e_settle, stat: p95, max: 30.0}", "thresholds[1].metric"),
        ("  - {controller: aft, metric: force_peak_n, stat: settled_fraction, min: 0.9}", "apply only to *_settle_s"),
        ("  - {controller: aft, metric: q_e_settle_s, stat: p95}", "exactly one of max and min"),
        ("  - {controller: aft, metric: q_e_settle_s, stat: p95, max: .nan}", "thresholds[1].max"),
    ] {
        let errors = invalid(&smoke_text().replace(gate, bad)).join("\n");
        assert!(errors.contains(expect), "{bad}: {errors}");
    }
    let only_aft = smoke_text()
        .replace("  pd_hinf: {}", "")
        .replace(gate, "  - {controller: pd_hinf, metric: q_e_settle_s, stat: p95, max: 30.0}");
    assert!(invalid(&only_aft).join("\n").contains("does not fly"));
}

#[test]
fn magnitudes_angles_and_settle_means_are_checked() {
    let cases = [
        (
            "magnitude: {uniform: {min: 0.2, max: 0.4}}",
            "magnitude: {uniform: {min: -0.2, max: 0.4}}",
            "target.rate_rad_s.magnitude",
        ),
        (
            "magnitude: {uniform: {min: 0.2, max: 0.4}}",
            "magnitude: {normal: {mean: 0.3, std: 0.1}}",
            "min >= 0 or log_normal",
        ),
        ("angle_std_deg: 5.0", "angle_std_deg: 200.0", "chaser.attitude_q.angle_std_deg"),
        ("stat: p95, max: 30.0", "stat: mean, max: 30.0", "ignore the runs that never settled"),
    ];
    for (from, to, expect) in cases {
        let text = smoke_text();
        assert!(text.contains(from), "fixture lacks {from}");
        let errors = invalid(&text.replacen(from, to, 1)).join("\n");
        assert!(errors.contains(expect), "{to}: {errors}");
    }
    // a zero magnitude is allowed (no tumble), and a mean gate on a non-settling metric
    let ok = smoke_text().replace("{uniform: {min: 0.2, max: 0.4}}", "{uniform: {min: 0.0, max: 0.4}}").replace(
        "stat: p95, max: 30.0",
        "stat: p95, max: 30.0}\n  - {controller: aft, metric: force_peak_n, stat: mean, max: 1.0e5",
    );
    assert_eq!(parse(&ok).thresholds.len(), 3);
}

/// The trace spacing defaults to the multiple of the step nearest 0.01 s, so a step that
/// does not divide 0.01 s is accepted, and the resolved file states the default.
#[test]
fn the_trace_step_default_follows_the_step() {
    let f = parse_file(
        &smoke_text()
            .replace("step_s: 0.001 ", "step_s: 0.0015 ")
            .replace("horizon_s: 40.0", "horizon_s: 39.0")
            .replace("final_window_s: 10.0", "final_window_s: 9.0"),
    );
    let c = &f.campaign;
    assert_eq!(c.sim.step_s, 0.0015);
    assert!((c.trace_step_s - 0.0105).abs() < 1e-15, "{}", c.trace_step_s);
    assert_eq!(f.resolved.sim.trace_step_s, Some(c.trace_step_s));
    assert_eq!(parse(&smoke_text()).trace_step_s, 0.01);
}

/// A campaign without `sim.step_s` flies the accuracy-matched default, the resolved file
/// states it, and a horizon the default does not divide is refused with the default named.
#[test]
fn an_omitted_step_is_the_accuracy_matched_default() {
    let text = smoke_text();
    let line = text.lines().find(|l| l.trim_start().starts_with("step_s:")).expect("the smoke file sets step_s");
    let without = text.replace(&format!("{line}\n"), "");
    assert!(!without.contains("\n  step_s:"), "{without}");
    let f = parse_file(&without);
    let c = &f.campaign;
    assert_eq!(c.sim.step_s, config::DEFAULT_STEP_S);
    assert_eq!(f.resolved.sim.step_s, Some(config::DEFAULT_STEP_S));
    assert_eq!(c.sim.steps(), 80_000, "40 s at 0.5 ms");
    let printed = serde_saphyr::to_string(&f.resolved).unwrap();
    assert_eq!(parse(&printed).sim.step_s, config::DEFAULT_STEP_S, "{printed}");
    let errors = invalid(&without.replace("horizon_s: 40.0", "horizon_s: 40.0002"));
    assert!(
        errors
            .iter()
            .any(|e| e.contains("sim.step_s") && e.contains("whole number of steps") && e.contains("default 0.5 ms")),
        "{errors:?}"
    );
    // Every rule the defaulted step breaks names the default.
    let errors = invalid(&without.replace("final_window_s: 10.0", "final_window_s: 10.0002"));
    assert!(errors.iter().any(|e| e.contains("sim.final_window_s") && e.contains("default 0.5 ms")), "{errors:?}");
    // An explicit null is refused, not read as "not set".
    let errors = invalid(&text.replace(line, "  step_s: null"));
    assert!(errors.iter().any(|e| e.contains("step_s") && e.contains("null")), "{errors:?}");
    // The schema states the default, and it is the one the code uses.
    let schema: serde_json::Value = serde_json::from_str(&config::json_schema()).unwrap();
    let step = &schema["$defs"]["RawSim"]["properties"]["step_s"];
    assert_eq!(step["default"].as_f64(), Some(config::DEFAULT_STEP_S), "{step}");
    assert_eq!(step["type"], "number", "{step}");
    // A step the file states is used as written.
    assert_eq!(parse(&text).sim.step_s, 1e-3);
}

/// A tiny restricted-Haar cone keeps its precision (series form of t - sin t).
#[test]
fn a_tiny_attitude_cone_is_not_collapsed() {
    let text = smoke_text().replace("max_angle_deg: 30.0", "max_angle_deg: 1.0e-6");
    let c = parse(&text);
    let about = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(-0.93, 0.2, 0.1, 0.3));
    let angles: Vec<f64> = (0..200)
        .map(|run| {
            let q = nalgebra::UnitQuaternion::from_quaternion(c.spec.draw(c.seed, run).unwrap().target0.q_bi);
            about.angle_to(&q).to_degrees()
        })
        .collect();
    assert!(angles.iter().all(|a| *a <= 1.0e-6 * (1.0 + 1e-6)), "{angles:?}");
    // The Haar angle law within a cone of m: P(angle <= m/2) ~ 1/8 for small m.
    let below = angles.iter().filter(|a| **a <= 0.5e-6).count() as f64 / angles.len() as f64;
    assert!((0.02..0.30).contains(&below), "{below}");
}

/// Oracle: the resolved campaign that manifest.json records reads back to the same
/// campaign, to the bit: its hash (which `merge` checks) is unchanged. The numbers include
/// ones whose shortest decimal form a fast float parser rounds to the neighbouring double.
#[test]
fn the_resolved_campaign_round_trips_through_manifest_json_to_the_bit() {
    let values =
        ["19.576321841024058", "0.30000000000000004", "-1.81996730402717e-179", "1.0715660391465826e-75", "1e23"];
    for x in values {
        let text = smoke_text().replace("    phase_rad: 0.0\n", &format!("    phase_rad: {x}\n"));
        assert_ne!(text, smoke_text(), "the edit applied");
        let file = parse_file(&text);
        let json = serde_json::to_string_pretty(&file.resolved).unwrap();
        let raw: prox_mc::config::raw::RawCampaign = serde_json::from_str(&json).unwrap();
        let back = config::from_resolved(&raw).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(back.hash(), file.hash(), "{x}: the campaign read back from its JSON is another campaign");
    }
}

/// Every key of the campaign and tune schemas says what it is (issue 17): each property
/// has a description, or, for the keys of a distribution's form (`normal`, `uniform`, ...),
/// the form it opens has one. The AFT and PD-H-infinity gains included.
#[test]
fn every_key_of_the_schema_has_a_description() {
    use prox_mc::config::schema;
    for schema in [schema::campaign(), schema::tune()] {
        every_key_described(&schema);
    }
    let schema = schema::campaign();
    for gain in ["k1", "k2", "rho1", "alpha", "eps8"] {
        assert!(schema["$defs"]["RawAftGains"]["properties"][gain]["description"].is_string(), "{gain}");
    }
}

fn every_key_described(schema: &serde_json::Value) {
    let mut missing = Vec::new();
    fn walk(node: &serde_json::Value, path: &str, described: bool, missing: &mut Vec<String>) {
        let Some(obj) = node.as_object() else { return };
        let here = described || obj.contains_key("description");
        if let Some(props) = obj.get("properties").and_then(|p| p.as_object()) {
            for (k, v) in props {
                let one_key = props.len() == 1 && here;
                if v.get("description").is_none() && !one_key {
                    missing.push(format!("{path}.{k}"));
                }
                walk(v, &format!("{path}.{k}"), false, missing);
            }
        }
        for key in ["oneOf", "anyOf", "allOf"] {
            for v in obj.get(key).and_then(|v| v.as_array()).into_iter().flatten() {
                walk(v, path, false, missing);
            }
        }
        for (k, v) in obj.get("$defs").and_then(|d| d.as_object()).into_iter().flatten() {
            walk(v, k, false, missing);
        }
    }
    walk(schema, "", false, &mut missing);
    assert!(missing.is_empty(), "keys without a description in {}: {missing:?}", schema["title"]);
}

/// The schema files shipped for editors (`# yaml-language-server: $schema=...` in every
/// shipped campaign) are the schemas `prox-mc schema` prints: regenerate them with
/// `prox-mc schema > campaigns/campaign.schema.json` and
/// `prox-mc schema --tune > campaigns/tune.schema.json`.
#[test]
fn the_shipped_schema_files_are_current() {
    use prox_mc::config::schema;
    let dir = repo().join("campaigns");
    for (file, schema) in [("campaign.schema.json", schema::campaign()), ("tune.schema.json", schema::tune())] {
        let shipped = std::fs::read_to_string(dir.join(file)).unwrap();
        assert!(shipped == schema::text(&schema), "campaigns/{file} is stale: regenerate it with prox-mc schema");
    }
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "yaml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let kind = if text.lines().any(|l| l.starts_with("base:")) { "tune" } else { "campaign" };
            let line = format!("# yaml-language-server: $schema={kind}.schema.json");
            assert_eq!(text.lines().next(), Some(line.as_str()), "{}", path.display());
        }
    }
}

/// The schema states the rules of `check` it can (issue 17), each from the code that
/// enforces it: a gate's metric and statistic are enumerated and their pairing follows
/// `stat_rules`, a gate needs exactly one of max and min, and runs and the gains carry
/// their bounds. The Python check (tests/readers/schema_check.py) runs an outside
/// validator over the shipped files and the corpus; this one pins the rules themselves.
#[test]
fn the_schema_states_the_rules_of_check() {
    let schema = prox_mc::config::schema::campaign();
    let fixed_runs = &schema["$defs"]["RawRuns"]["anyOf"][0];
    assert_eq!(
        (&fixed_runs["minimum"], &fixed_runs["maximum"]),
        (&serde_json::json!(1), &serde_json::json!(config::MAX_RUNS))
    );
    // runs: {max, until}: max holds at least one chunk, and both keys are required
    let until = &schema["$defs"]["RawRunsUntil"];
    assert_eq!(until["properties"]["max"]["minimum"], prox_mc::campaign::CHUNK_RUNS);
    assert_eq!(until["required"], serde_json::json!(["max", "until"]));
    let gate = &schema["$defs"]["RawThreshold"];
    let metrics: Vec<&str> =
        gate["properties"]["metric"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(metrics, prox_mc::sim::METRIC_NAMES.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(gate["properties"]["stat"]["enum"].as_array().unwrap().len(), prox_mc::summary::STAT_NAMES.len());
    assert_eq!(gate["oneOf"], serde_json::json!([{"required": ["max"]}, {"required": ["min"]}]));
    // a confidence level strictly inside (0, 1), only on the statistics it applies to
    for key in ["confidence", "coverage"] {
        assert_eq!(gate["properties"][key]["exclusiveMinimum"], 0, "{key}");
        assert_eq!(gate["properties"][key]["exclusiveMaximum"], 1, "{key}");
    }
    let on_confidence =
        gate["allOf"].as_array().unwrap().iter().find(|c| c["if"] == serde_json::json!({"required": ["confidence"]}));
    assert_eq!(
        on_confidence.unwrap()["then"]["properties"]["stat"]["enum"],
        serde_json::json!(prox_mc::gates::CONFIDENCE_STATS)
    );
    // settled_* only of the settling times, clear_* only of the violation times.
    let only = |stat: &str| -> Vec<String> {
        let rule = gate["allOf"].as_array().unwrap().iter().find(|c| c["if"]["properties"]["stat"]["const"] == stat);
        rule.map(|r| {
            r["then"]["properties"]["metric"]["enum"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect()
        })
        .unwrap_or_default()
    };
    assert_eq!(only("settled_fraction"), ["q_e_settle_s", "w_e_settle_s", "r_e_settle_s", "v_e_settle_s"]);
    assert_eq!(only("clear_lo95"), ["keep_out_time_s", "corridor_violation_time_s"]);
    assert!(only("p95").is_empty(), "p95 applies to every metric");
    let aft = &schema["$defs"]["RawAftGains"]["properties"];
    assert_eq!(aft["alpha"]["exclusiveMaximum"], 1);
    assert_eq!(aft["eps1"]["minimum"], 1);
    assert_eq!(aft["k1"]["exclusiveMinimum"], 0);
    let tune = prox_mc::config::schema::tune();
    let pd = &tune["allOf"][1]["then"]["properties"]["gains"]["propertyNames"]["enum"];
    assert_eq!(pd.as_array().unwrap().len(), 7, "{pd}");
}
