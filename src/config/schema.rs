//! The JSON Schemas of `prox-mc schema` (campaign files) and `prox-mc schema --tune` (tune
//! files), for editors and for validators other than prox-mc.
//!
//! schemars derives each schema from the raw serde structs, so keys, types, defaults and
//! descriptions cannot drift from the parser. The derived schema knows only types; this
//! module then states the rules of `check` that a JSON Schema can state, each taken from
//! the code that enforces it rather than restated: the run limit [`MAX_RUNS`], the metric
//! and statistic names and which pairs may be gated ([`stat_rules`]), the gain names of each
//! controller, and the sign of every value that must be positive or non-negative (for a
//! dispersed value, the sign of a fixed number only: "> 0 in every draw" of a distribution
//! depends on its parameters together).
//!
//! What stays beyond a JSON Schema is listed with a reason for each refused example in
//! `tests/readers/schema_corpus.tsv`: relations between keys (min < max, a step dividing
//! the horizon, products of gains), the inertia's physical realisability, and the draws a
//! distribution can make.

use super::MAX_RUNS;
use super::raw::RawCampaign;
use super::tune::{MAX_CANDIDATES, RawTune};
use crate::control::{AftGains, PdHinfGains};
use crate::sim::METRIC_NAMES;
use crate::summary::{STAT_NAMES, stat_rules};
use serde_json::{Map, Value, json};

/// The campaign-file schema (`prox-mc schema`).
pub fn campaign() -> Value {
    let mut s = serde_json::to_value(schemars::schema_for!(RawCampaign)).expect("a schema serialises");
    tighten_campaign(&mut s);
    s
}

/// The tune-file schema (`prox-mc schema --tune`).
pub fn tune() -> Value {
    let mut s = serde_json::to_value(schemars::schema_for!(RawTune)).expect("a schema serialises");
    tighten_tune(&mut s);
    s
}

/// A schema as `prox-mc schema` prints it and `campaigns/*.schema.json` ships it.
pub fn text(schema: &Value) -> String {
    serde_json::to_string_pretty(schema).expect("a schema serialises") + "\n"
}

fn tighten_campaign(s: &mut Value) {
    add_signed_defs(s);
    def(s, "RawRuns")
        .pointer_mut("/anyOf/0")
        .expect("runs: a number or {max, until}")
        .merge(json!({"minimum": 1, "maximum": MAX_RUNS}));
    prop(s, "RawRunsUntil", "max").merge(json!({"minimum": crate::campaign::CHUNK_RUNS, "maximum": MAX_RUNS}));
    def(s, "RawRunsUntil").merge(json!({"required": ["max", "until"]}));
    // until: decided needs gates, each with a confidence
    s.merge(json!({"if": {"properties": {"runs": {"type": "object"}}, "required": ["runs"]},
                   "then": {"required": ["thresholds"],
                            "properties": {"thresholds": {"minItems": 1, "items": {"required": ["confidence"]}}}}}));
    root(s, "name").merge(json!({"pattern": "^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"}));
    s.merge(json!({"dependentRequired": {"actuators": ["flight_software"], "navigation": ["flight_software"]}}));

    for body in ["RawChaser", "RawTarget"] {
        retype(prop(s, body, "mass_kg"), "RawScalar", "PositiveScalar");
    }
    for key in ["horizon_s", "step_s", "final_window_s", "trace_step_s"] {
        prop(s, "RawSim", key).merge(json!({"exclusiveMinimum": 0}));
    }
    prop(s, "RawSim", "max_trace_rows").merge(json!({"minimum": 1}));
    prop(s, "RawTraces", "max_runs").merge(json!({"minimum": 1, "maximum": crate::campaign::MAX_TRACED_RUNS}));
    prop(s, "RawTraces", "step_s").merge(json!({"exclusiveMinimum": 0}));
    for key in ["r_e_m", "v_e_m_s", "w_e_rad_s"] {
        prop(s, "RawDivergence", key).merge(json!({"exclusiveMinimum": 0}));
    }
    for key in ["q_e", "w_e_rad_s", "r_e_m", "v_e_m_s"] {
        prop(s, "RawBands", key).merge(json!({"exclusiveMinimum": 0}));
    }
    for key in ["principal_std_pct", "axis_std_deg"] {
        prop(s, "RawInertiaDispersion", key).merge(json!({"minimum": 0}));
    }
    attitude_bounds(s);

    // Theorem 1's conditions on single gains (`AftGains::violations`); the products
    // b1*b2, delta1*delta2, beta1*beta3 and beta4*beta6 >= 1 are beyond a schema.
    for (name, _) in AftGains::default().named() {
        prop(s, "RawAftGains", name).merge(json!({"exclusiveMinimum": 0}));
    }
    for name in ["alpha", "sigma1"] {
        prop(s, "RawAftGains", name).merge(json!({"exclusiveMaximum": 1}));
    }
    for name in ["eps1", "eps5"] {
        let p = prop(s, "RawAftGains", name);
        p.as_object_mut().expect("a schema is an object").remove("exclusiveMinimum");
        p.merge(json!({"minimum": 1}));
    }
    for (name, _) in PdHinfGains::default().named() {
        let rule = if name == "kp3" { json!({"minimum": 0}) } else { json!({"exclusiveMinimum": 0}) };
        prop(s, "RawPdHinfGains", name).merge(rule);
    }

    retype(prop(s, "RawFlightSoftware", "rate_hz"), "RawScalar", "PositiveChoice");
    retype(prop(s, "RawFlightSoftware", "latency_s"), "RawScalar", "NonNegativeChoice");
    for key in ["force_limit_n", "torque_limit_nm"] {
        retype(prop(s, "RawActuators", key), "RawVec3", "PositiveVec3");
    }
    for key in ["force_norm_limit_n", "torque_norm_limit_nm"] {
        retype(prop(s, "RawActuators", key), "RawScalar", "PositiveScalar");
    }
    retype(prop(s, "RawActuators", "lag_s"), "RawScalar", "NonNegativeScalar");
    retype(prop(s, "RawChannel", "noise_std"), "RawVec3", "NonNegativeVec3");
    retype(prop(s, "RawSafety", "keep_out_radius_m"), "RawScalar", "PositiveScalar");
    retype(prop(s, "RawSafety", "corridor_half_angle_deg"), "RawScalar", "HalfAngleScalar");

    gate(def(s, "RawThreshold"));
    confidence_rules(def(s, "RawThreshold"));
}

fn tighten_tune(s: &mut Value) {
    root(s, "runs").merge(json!({"minimum": 1, "maximum": MAX_RUNS}));
    root(s, "name").merge(json!({"pattern": "^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"}));
    // The searched gains are the controller's: the key names, by controller.
    let names = |g: &[(&'static str, f64)]| g.iter().map(|(n, _)| *n).collect::<Vec<_>>();
    s.merge(json!({"allOf": [
        {"if": {"properties": {"controller": {"const": "aft"}}},
         "then": {"properties": {"gains": {"propertyNames": {"enum": names(&AftGains::default().named())}}}}},
        {"if": {"properties": {"controller": {"const": "pd_hinf"}}},
         "then": {"properties": {"gains": {"propertyNames": {"enum": names(&PdHinfGains::default().named())}}}}},
    ]}));
    root(s, "gains").merge(json!({"minProperties": 1}));
    let pairs: Vec<String> = METRIC_NAMES
        .iter()
        .flat_map(|m| STAT_NAMES.iter().filter(|st| stat_rules(m, st).is_empty()).map(move |st| format!("{m}.{st}")))
        .collect();
    root(s, "objective").merge(json!({
        "minProperties": 1,
        "propertyNames": {"enum": pairs},
        "additionalProperties": {"type": "number", "not": {"const": 0}},
    }));
    root(s, "pareto").merge(json!({"items": {"enum": pairs}}));
    gate(def(s, "RawConstraint"));
    let halving = def(s, "RawHalving");
    prop_of(halving, "initial_runs").merge(json!({"minimum": 1}));
    prop_of(halving, "eta").merge(json!({"minimum": 2}));
    // A candidate count in 1..MAX_CANDIDATES; a linspace/logspace count in 1..1000.
    let search = serde_json::to_string(&*def(s, "RawSearch")).expect("a schema serialises");
    let mut search: Value = serde_json::from_str(&search).expect("a schema parses");
    for v in ["random", "latin_hypercube"] {
        walk_key(&mut search, v, &mut |p| p.merge(json!({"minimum": 1, "maximum": MAX_CANDIDATES})));
    }
    *def(s, "RawSearch") = search;
    // CMA-ES: a population of at least 2, one of generations and budget, a step in (0, 1].
    let cmaes = def(s, "RawCmaes");
    prop_of(cmaes, "population").merge(json!({"minimum": 2, "maximum": 10_000}));
    prop_of(cmaes, "generations").merge(json!({"minimum": 1, "maximum": 100_000}));
    prop_of(cmaes, "budget").merge(json!({"minimum": 1}));
    prop_of(cmaes, "sigma0").merge(json!({"exclusiveMinimum": 0, "maximum": 1}));
    cmaes.merge(json!({"oneOf": [{"required": ["generations"]}, {"required": ["budget"]}]}));
    prop_of(def(s, "RawRescore"), "top").merge(json!({"minimum": 1}));
    prop_of(def(s, "RawRescore"), "runs").merge(json!({"minimum": 2, "maximum": MAX_RUNS}));
}

/// A gate or a constraint: `metric` and `stat` are names of runs.parquet and
/// summary.parquet, the pair must be one `stat_rules` allows, and exactly one of `max` and
/// `min` is given.
fn gate(t: &mut Value) {
    prop_of(t, "metric").merge(json!({"enum": *METRIC_NAMES}));
    prop_of(t, "stat").merge(json!({"enum": STAT_NAMES}));
    for key in ["max", "min"] {
        prop_of(t, key).merge(json!({"type": "number"}));
    }
    // Each statistic that only some metrics take lists them.
    let conditions: Vec<Value> = STAT_NAMES
        .iter()
        .filter_map(|st| {
            let allowed: Vec<&String> = METRIC_NAMES.iter().filter(|m| stat_rules(m, st).is_empty()).collect();
            (allowed.len() < METRIC_NAMES.len()).then(|| {
                json!({"if": {"properties": {"stat": {"const": st}}, "required": ["stat"]},
                       "then": {"properties": {"metric": {"enum": allowed}}}})
            })
        })
        .collect();
    t.merge(json!({"allOf": conditions, "oneOf": [{"required": ["max"]}, {"required": ["min"]}]}));
}

/// A gate's `confidence`, `coverage` and `undecided`: levels strictly inside (0, 1), the
/// statistics a confidence applies to (`gates::confidence_rule`), `coverage` only for
/// `max` and `min`, and neither `coverage` nor `undecided` without a confidence.
fn confidence_rules(t: &mut Value) {
    for key in ["confidence", "coverage"] {
        prop_of(t, key).merge(json!({"exclusiveMinimum": 0, "exclusiveMaximum": 1}));
    }
    let stats: Vec<&str> = crate::gates::CONFIDENCE_STATS.to_vec();
    let rules = json!([
        {"if": {"required": ["confidence"]}, "then": {"properties": {"stat": {"enum": stats}}}},
        {"if": {"required": ["confidence"], "properties": {"stat": {"const": "max"}}}, "then": {"required": ["max"]}},
        {"if": {"required": ["confidence"], "properties": {"stat": {"const": "min"}}}, "then": {"required": ["min"]}},
        {"if": {"required": ["coverage"]}, "then": {"properties": {"stat": {"enum": ["max", "min"]}}}},
    ]);
    let all = t.get_mut("allOf").and_then(Value::as_array_mut).expect("gate() wrote allOf");
    all.extend(rules.as_array().expect("an array").iter().cloned());
    t.merge(json!({"dependentRequired": {"coverage": ["confidence"], "undecided": ["confidence"]}}));
}

/// The attitude forms' angles: `angle_std_deg` in [0, 180], `max_angle_deg` in (0, 180],
/// `uniform_so3` true.
fn attitude_bounds(s: &mut Value) {
    let Some(branches) = def(s, "RawAttitude").get_mut("anyOf").and_then(Value::as_array_mut) else {
        panic!("RawAttitude is an anyOf");
    };
    for b in branches {
        if let Some(p) = b.pointer_mut("/properties/angle_std_deg") {
            p.merge(json!({"minimum": 0, "maximum": 180}));
        }
        if let Some(p) = b.pointer_mut("/properties/max_angle_deg") {
            p.merge(json!({"exclusiveMinimum": 0, "maximum": 180}));
        }
        if let Some(p) = b.pointer_mut("/properties/uniform_so3") {
            p.merge(json!({"const": true}));
        }
    }
}

/// Definitions of scalars and vectors whose fixed numbers carry a sign rule: a number
/// with the rule, or any distribution (`PositiveScalar`, ...); for the flight-software
/// timings, a number or a `choice` of numbers, each with the rule (`PositiveChoice`, ...).
fn add_signed_defs(s: &mut Value) {
    let vec3 = def(s, "RawVec3").clone();
    let defs = s.get_mut("$defs").and_then(Value::as_object_mut).expect("the schema has $defs");
    let signed = |rule: Value| {
        let mut n = json!({"type": "number"});
        n.merge(rule);
        n
    };
    for (name, rule) in [
        ("Positive", json!({"exclusiveMinimum": 0})),
        ("NonNegative", json!({"minimum": 0})),
        ("HalfAngle", json!({"exclusiveMinimum": 0, "maximum": 90})),
    ] {
        defs.insert(
            format!("{name}Scalar"),
            json!({"description": format!("a number ({}), or a distribution", describe(&rule)),
                   "anyOf": [signed(rule.clone()), {"$ref": "#/$defs/RawDist"}]}),
        );
        defs.insert(
            format!("{name}Choice"),
            json!({"description": format!("a number ({}), or a choice of such numbers", describe(&rule)),
                   "anyOf": [signed(rule.clone()),
                             {"type": "object", "additionalProperties": false, "required": ["choice"],
                              "properties": {"choice": {"description": "the values, each equally likely; the first is the nominal",
                                                        "type": "array", "minItems": 1, "items": signed(rule.clone())}}}]}),
        );
        let mut v = vec3.clone();
        walk_ref(&mut v, "RawScalar", &format!("{name}Scalar"), true);
        defs.insert(format!("{name}Vec3"), v);
    }
}

fn describe(rule: &Value) -> String {
    let mut parts = Vec::new();
    if let Some(x) = rule.get("exclusiveMinimum") {
        parts.push(format!("> {x}"));
    }
    if let Some(x) = rule.get("minimum") {
        parts.push(format!(">= {x}"));
    }
    if let Some(x) = rule.get("maximum") {
        parts.push(format!("<= {x}"));
    }
    parts.join(", ")
}

/// Replace `$ref: #/$defs/<from>` by `<to>` in a property's schema (directly or in its
/// `anyOf` with null).
fn retype(p: &mut Value, from: &str, to: &str) {
    assert!(walk_ref(p, from, to, false), "the property refers to {from}");
}

/// Replace references to `from` by references to `to`; with `items_only`, only in an
/// array's `items` (the per-element form of a vector).
fn walk_ref(v: &mut Value, from: &str, to: &str, items_only: bool) -> bool {
    let target = format!("#/$defs/{from}");
    let mut found = false;
    match v {
        Value::Object(m) => {
            if !items_only && m.get("$ref").and_then(Value::as_str) == Some(target.as_str()) {
                m.insert("$ref".into(), json!(format!("#/$defs/{to}")));
                return true;
            }
            for (k, child) in m.iter_mut() {
                if items_only && k == "items" {
                    found |= walk_ref(child, from, to, false);
                } else if k != "properties" || !items_only {
                    found |= walk_ref(child, from, to, items_only);
                }
            }
        }
        Value::Array(a) => {
            for child in a {
                found |= walk_ref(child, from, to, items_only);
            }
        }
        _ => {}
    }
    found
}

/// Apply `f` to the schema of every property named `key`, anywhere below `v`.
fn walk_key(v: &mut Value, key: &str, f: &mut impl FnMut(&mut Map<String, Value>)) {
    match v {
        Value::Object(m) => {
            if let Some(Value::Object(p)) = m.get_mut("properties").and_then(|p| p.get_mut(key)) {
                f(p);
            }
            for child in m.values_mut() {
                walk_key(child, key, f);
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|c| walk_key(c, key, f)),
        _ => {}
    }
}

fn def<'a>(s: &'a mut Value, name: &str) -> &'a mut Value {
    if s.get("title").and_then(Value::as_str) == Some(name) {
        return s;
    }
    s.pointer_mut(&format!("/$defs/{name}")).unwrap_or_else(|| panic!("the schema defines {name}"))
}

fn root<'a>(s: &'a mut Value, key: &str) -> &'a mut Value {
    prop_of(s, key)
}

fn prop<'a>(s: &'a mut Value, def_name: &str, key: &str) -> &'a mut Value {
    prop_of(def(s, def_name), key)
}

fn prop_of<'a>(d: &'a mut Value, key: &str) -> &'a mut Value {
    d.pointer_mut(&format!("/properties/{key}"))
        .filter(|p| p.is_object())
        .unwrap_or_else(|| panic!("the schema has a property {key}"))
}

/// Merge a JSON object's keys into a schema.
trait Merge {
    fn merge(&mut self, rule: Value);
}

impl Merge for Map<String, Value> {
    fn merge(&mut self, rule: Value) {
        let Value::Object(rule) = rule else { panic!("a rule is an object") };
        self.extend(rule);
    }
}

impl Merge for Value {
    fn merge(&mut self, rule: Value) {
        self.as_object_mut().expect("a schema is an object").merge(rule);
    }
}
