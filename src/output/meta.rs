//! Parquet footers every reader handles (issue 17).
//!
//! polars builds the Arrow schema it stores in a Parquet footer (`ARROW:schema`) at its
//! newest compat level, where strings are Arrow `string_view`, a type pyarrow cannot yet
//! filter, compare or join on. The data pages do not depend on it (a string is a Parquet
//! `BYTE_ARRAY` with the `String` logical type either way), so every file prox-mc writes
//! carries instead the schema at the oldest compat level, where strings are `large_string`,
//! which pyarrow, DuckDB, polars and pandas all handle. Each field of that schema also
//! carries two metadata entries: `unit` (SI, `-` for dimensionless, empty for text) and
//! `description` (one line), read in pyarrow as `schema.field(name).metadata`.

use polars::prelude::*;
use polars_parquet::write::{KeyValue, schema_to_metadata_key};

/// The `ARROW:schema` entry of a footer for a frame of `schema`: strings as
/// `large_string`, every field with its `unit` and `description` ([`describe`]).
pub fn arrow_schema_entry(schema: &Schema) -> KeyValue {
    let arrow = schema.to_arrow(CompatLevel::oldest());
    let fields = arrow.iter_values().map(|f| {
        let (unit, description) = describe(f.name.as_str());
        let metadata = [("unit".into(), unit.into()), ("description".into(), description.into())].into_iter().collect();
        (f.name.clone(), f.clone().with_metadata(metadata))
    });
    schema_to_metadata_key(&fields.collect())
}

/// `df` (summary.parquet or paired.parquet, with a `metric` column) with a `unit` column
/// after `metric`: the unit of the row's metric, in which its statistics are.
pub fn with_units(mut df: DataFrame) -> PolarsResult<DataFrame> {
    let units: Vec<&str> = df.column("metric")?.str()?.iter().map(|m| describe(m.unwrap_or_default()).0).collect();
    let at = df.get_column_index("metric").map_or(0, |i| i + 1);
    df.insert_column(at, Column::new("unit".into(), units))?;
    Ok(df)
}

/// The unit of a quantity named with a unit suffix (`mass_kg`, `rate_rad_s`, `p_chaser_inertia_kgm2`),
/// or `None`.
fn unit_of_suffix(name: &str) -> Option<&'static str> {
    const SUFFIXES: [(&str, &str); 16] = [
        ("_kgm2", "kg m^2"),
        ("_kg", "kg"),
        ("_rad_s", "rad/s"),
        ("_m_s", "m/s"),
        ("_nms", "N m s"),
        ("_ns", "N s"),
        ("_nm", "N m"),
        ("_n", "N"),
        ("_rad", "rad"),
        ("_deg", "deg"),
        ("_hz", "Hz"),
        ("_m", "m"),
        ("_s", "s"),
        ("_q", "-"),
        ("_error", "-"),
        ("_fraction", "-"),
    ];
    SUFFIXES.iter().find(|(s, _)| name.ends_with(s)).map(|(_, u)| *u)
}

/// `name` without a trailing component index (`_1`, `_23`).
fn strip_index(name: &str) -> &str {
    match name.rsplit_once('_') {
        Some((head, tail)) if !tail.is_empty() && tail.bytes().all(|b| b.is_ascii_digit()) => head,
        _ => name,
    }
}

/// The unit and one-line description of an output column, by its name: the columns of
/// runs.parquet (and tune_runs.parquet), trace.parquet, summary.parquet, paired.parquet,
/// tune.parquet and sensitivity.parquet. A statistic of summary.parquet or paired.parquet
/// is in the unit of its row's metric (`unit` column of summary.parquet).
pub fn describe(name: &str) -> (&'static str, String) {
    let text = |d: &str| ("", d.to_string());
    let error_unit = |e: &str| match e {
        "q_e" => "-",
        "w_e" => "rad/s",
        "r_e" => "m",
        "v_e" => "m/s",
        _ => "",
    };
    match name {
        "run" => ("-", "scenario index (0 for sim)".into()),
        "candidate" => ("-", "candidate index of the gain search".into()),
        "controller" => text("aft (adaptive finite-time) or pd_hinf (PD-type H-infinity)"),
        "status" => text("ok, diverged, sample_failed or panicked"),
        "message" => text("why the run did not complete; null if it did"),
        "diverged_at_s" => ("s", "time of divergence; null unless diverged".into()),
        "metric" => text("the runs.parquet metric this row summarises"),
        "unit" => text("the unit of this row's metric and of its statistics"),
        "count" | "ok_count" | "n_compared" | "n_pairs" | "n_aft_only_failed" | "n_pd_only_failed" | "n" => {
            ("-", format!("{name}: a number of runs"))
        }
        "t_s" => ("s", "time".into()),
        "is_base" => ("", "the candidate is the base campaign's own gains".into()),
        "rung" => ("-", "successive-halving rung the row was scored at".into()),
        "generation" => ("-", "CMA-ES generation that drew the candidate (null: the base gains)".into()),
        "runs" => ("-", "scenarios the candidate was scored on".into()),
        "objective" => ("", "the weighted objective, minimised (units of its terms)".into()),
        "feasible" => ("", "every constraint held".into()),
        "violated" => text("the constraints that failed; null if none"),
        "pareto_optimal" => ("", "on the Pareto front of the objective terms".into()),
        "rank" => ("-", "rank by objective among the feasible candidates of the rung".into()),
        "promoted" => ("", "promoted to the next rung".into()),
        "skipped" => text("why the candidate was not flown (a Theorem 1 condition or the RK4 step limit)"),
        "parameter" => text("the sampled parameter (a p_* column or a derived one)"),
        "derived" => ("", "the parameter is derived (|w_t|, separation, ...), not a p_* column".into()),
        "importance_rank" => ("-", "rank of the parameter by its largest |spearman|".into()),
        "spearman" => ("-", "Spearman rank correlation of the parameter with the metric".into()),
        "chi" => ("-", "chi(t) = 1 + sigma1 - exp(-sigma2 t) of the AFT (eq. 23); null for PD-H-infinity".into()),
        "m_hat" => ("kg", "AFT mass estimate (eq. 26)".into()),
        "vartheta_hat" => ("kg m^2", "AFT estimate bounding |J| |J_t^-1| |J_t| (eq. 27)".into()),
        "eta_hat" => ("kg", "AFT estimate bounding m cond(J_t) (eq. 28)".into()),
        "c1_hat" => ("N m", "AFT torque-disturbance bound estimate (eq. 29)".into()),
        "c2_hat" => ("N", "AFT force-disturbance bound estimate (eq. 30)".into()),
        "separation_m" => ("m", "|d|, the chaser's mass centre from the target's (truth)".into()),
        "off_axis_deg" => ("deg", "angle of d from the docking axis N p_t".into()),
        "closing_speed_m_s" => ("m/s", "-d . d_dot / |d|, positive while closing".into()),
        "relative_speed_m_s" => ("m/s", "|d_dot|, the speed relative to the target's mass centre".into()),
        "min_separation_m" => ("m", "closest approach of the mass centres over the run".into()),
        "min_separation_t_s" => ("s", "time of the closest approach".into()),
        "keep_out_time_s" => ("s", "time inside the keep-out sphere".into()),
        "corridor_violation_time_s" => ("s", "time inside the keep-out sphere and outside the corridor".into()),
        "max_closing_speed_m_s" => {
            ("m/s", "largest closing speed inside the keep-out sphere; 0 if never inside".into())
        }
        "force_impulse_ns" => ("N s", "integral of |f| dt".into()),
        "torque_impulse_nms" => ("N m s", "integral of |tau| dt".into()),
        "force_peak_n" => ("N", "peak |f| over the steps".into()),
        "torque_peak_nm" => ("N m", "peak |tau| over the steps".into()),
        "delta_v_m_s" => ("m/s", "integral of |f|/m dt with the true mass".into()),
        "force_saturated_fraction" | "torque_saturated_fraction" => {
            ("-", "fraction of control periods with an axis or the norm at its limit".into())
        }
        "settled_fraction" | "clear_fraction" => ("-", format!("{name} over count")),
        "settled_lo95" | "settled_hi95" | "clear_lo95" | "clear_hi95" => {
            ("-", "Wilson 95% score interval bound".into())
        }
        "settled_cp_lo95" | "settled_cp_hi95" => {
            ("-", "Clopper-Pearson exact 95% interval bound of settled_fraction".into())
        }
        "p05_lo95" | "p05_hi95" | "p50_lo95" | "p50_hi95" | "p90_lo95" | "p90_hi95" | "p95_lo95" | "p95_hi95"
        | "p99_lo95" | "p99_hi95" => (
            "",
            format!(
                "bound of the exact distribution-free 95% interval of {} (an order statistic; +-inf when none reaches 95%), in the metric's unit",
                &name[..3]
            ),
        ),
        "aft_better_fraction" => ("-", "fraction of n_compared runs where the AFT value is better".into()),
        "aft_better_lo95" | "aft_better_hi95" => {
            ("-", "Clopper-Pearson exact 95% interval bound of aft_better_fraction".into())
        }
        "diff_p50_lo95" | "diff_p50_hi95" => (
            "",
            "bound of the exact distribution-free 95% interval of diff_p50 (an order statistic; +-inf when none reaches 95%), in the metric's unit".into(),
        ),
        "mean" | "std" | "min" | "max" | "p05" | "p50" | "p90" | "p95" | "p99" => {
            ("", format!("{name} of the row's metric, in its unit (column unit)"))
        }
        "diff_mean" | "diff_p50" | "diff_p95" => {
            ("", format!("{name} of AFT minus PD-H-infinity, in the metric's unit"))
        }
        _ => {
            if let Some(e) = ["q_e", "w_e", "r_e", "v_e"].into_iter().find(|e| name.starts_with(e)) {
                let unit = error_unit(e);
                return match &name[3..] {
                    "_settle_s" => ("s", format!("settling time of {e}; null if it never settles")),
                    "_steady_peak" => (unit, format!("largest max_i |{e}_i| over the final window")),
                    "_steady_rms" => (unit, format!("rms of the components of {e} over the final window")),
                    _ => (unit, format!("{e} component, chaser frame")),
                };
            }
            if let Some(rest) = name.strip_prefix("meas_") {
                let (u, d) = describe(rest);
                let u = if rest.starts_with('w') {
                    "rad/s"
                } else if rest.starts_with('v') {
                    "m/s"
                } else {
                    u
                };
                return (u, format!("measured (corrupted) value the controller used: {d}"));
            }
            let vector = strip_index(name);
            match vector {
                "f" | "f_cmd" => return ("N", format!("{vector}: force component, chaser frame")),
                "tau" | "tau_cmd" => return ("N m", format!("{vector}: torque component, chaser frame")),
                "theta_hat" => {
                    return ("kg m^2", "AFT inertia estimate [J11, J22, J33, J23, J13, J12] (eq. 25)".into());
                }
                _ => {}
            }
            if let Some((metric, stat)) = name.split_once('.') {
                // tune.parquet: `metric.stat`
                return (describe(metric).0, format!("{stat} of {metric} over the candidate's scenarios"));
            }
            if let Some(path) = name.strip_prefix("p_") {
                let base = strip_index(path);
                let base = base.strip_suffix("_noise_std").or_else(|| base.strip_suffix("_bias")).unwrap_or(base);
                let unit = unit_of_suffix(base).unwrap_or("-");
                return (
                    unit,
                    "the value this run applied of the campaign key the name spells (YAML path, . as _)".into(),
                );
            }
            match unit_of_suffix(name) {
                Some(unit) => (unit, name.to_string()),
                // tune.parquet's gain columns (`k1`, `rho1`, `alpha`, ...)
                None => ("", format!("controller gain {name} (its unit: README, Campaign files)")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_follow_the_names() {
        assert_eq!(describe("p_chaser_inertia_kgm2_11").0, "kg m^2");
        assert_eq!(describe("p_chaser_position_m_2").0, "m");
        assert_eq!(describe("p_target_rate_rad_s_3").0, "rad/s");
        assert_eq!(describe("p_navigation_relative_velocity_m_s_noise_std_1").0, "m/s");
        assert_eq!(describe("p_navigation_relative_attitude_deg_bias_2").0, "deg");
        assert_eq!(describe("p_actuators_torque_limit_nm_1").0, "N m");
        assert_eq!(describe("p_chaser_attitude_q_4").0, "-");
        assert_eq!(describe("w_e_steady_peak").0, "rad/s");
        assert_eq!(describe("r_e_2").0, "m");
        assert_eq!(describe("q_e_settle_s").0, "s");
        assert_eq!(describe("tau_3").0, "N m");
        assert_eq!(describe("meas_w_1").0, "rad/s");
        assert_eq!(describe("theta_hat_6").0, "kg m^2");
        assert_eq!(describe("controller").0, "");
    }

    /// Every column prox-mc writes has a description: runs.parquet with every optional
    /// section, a sampled-data trace, summary.parquet, paired.parquet, tune.parquet's fixed
    /// columns and sensitivity.parquet.
    #[test]
    fn every_output_column_is_described() {
        use crate::hardware::CHANNELS;
        let text = |n: &str| {
            ["controller", "status", "message", "metric", "unit", "violated", "skipped", "parameter"].contains(&n)
        };
        let mut names: Vec<String> =
            ["run", "controller", "status", "diverged_at_s", "message"].map(String::from).to_vec();
        names.extend(crate::sim::METRIC_NAMES.iter().cloned());
        names.extend(crate::sim::SATURATION_NAMES.map(String::from));
        names.extend(crate::scenario::PARAM_NAMES.iter().cloned());
        for (c, _) in CHANNELS {
            names.push(format!("p_navigation_{c}_noise_std_1"));
            names.push(format!("p_navigation_{c}_bias_3"));
        }
        names.extend(crate::safety::PARAM_NAMES.map(String::from));
        for k in
            ["f_cmd_1", "tau_cmd_2", "meas_r_e_1", "meas_v_e_2", "meas_q_e_3", "meas_w_e_1", "meas_w_2", "meas_v_3"]
        {
            names.push(k.into());
        }
        for k in
            ["t_s", "f_1", "tau_3", "chi", "separation_m", "off_axis_deg", "closing_speed_m_s", "relative_speed_m_s"]
        {
            names.push(k.into());
        }
        names.extend(crate::output::ESTIMATE_NAMES.map(String::from));
        names.extend(crate::summary::STAT_NAMES.map(String::from));
        for k in [
            "n_compared",
            "n_aft_only_failed",
            "n_pd_only_failed",
            "n_pairs",
            "diff_mean",
            "diff_p50",
            "diff_p95",
            "aft_better_fraction",
            "diff_p50_lo95",
            "diff_p50_hi95",
            "aft_better_lo95",
            "aft_better_hi95",
        ] {
            names.push(k.into());
        }
        for k in [
            "candidate",
            "is_base",
            "generation",
            "rung",
            "runs",
            "q_e_settle_s.p95",
            "objective",
            "feasible",
            "pareto_optimal",
            "rank",
            "promoted",
        ] {
            names.push(k.into());
        }
        for k in ["derived", "importance_rank", "spearman", "n"] {
            names.push(k.into());
        }
        for n in &names {
            let (unit, description) = describe(n);
            assert!(!description.is_empty(), "{n} has no description");
            if !text(n)
                && !["is_base", "feasible", "pareto_optimal", "promoted", "derived", "objective"].contains(&n.as_str())
                && !n.starts_with("mean")
            {
                let stat = crate::summary::STAT_NAMES.contains(&n.as_str()) || n.starts_with("diff_");
                assert!(stat || !unit.is_empty(), "{n} has no unit");
            }
        }
    }
}
