//! Figures, sensitivity.parquet and report.html of `prox-mc run` and `prox-mc tune`:
//! every figure decodes at its size and is not blank, the legends agree with
//! summary.parquet, the Spearman correlations are recomputed from runs.parquet by another
//! algorithm, and the report is self-contained (only inline data, no script).

use super::common::*;
use base64::Engine as _;
use prox_mc::output::ParquetColumns;
use prox_mc::plots::{CAMPAIGN_FIGURES, FIGURE_PX, TUNE_FIGURES};
use prox_mc::scenario::PARAM_NAMES;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn prox_mc(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prox-mc")).args(args).current_dir(cwd).output().unwrap()
}

/// robustness.yaml at a 10 s horizon: 60 dispersed runs, both controllers, flown once for
/// every test of this file (`out`), and once more with `--no-plots` (`bare`).
struct Flown {
    _tmp: tempfile::TempDir,
    out: PathBuf,
    bare: PathBuf,
}

fn flown() -> &'static Flown {
    static FLOWN: OnceLock<Flown> = OnceLock::new();
    FLOWN.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let text = read(&repo().join("campaigns/robustness.yaml"));
        let text = edit(&text, "horizon_s: 40.0", "horizon_s: 10.0");
        let text = edit(&text, "final_window_s: 10.0", "final_window_s: 2.0");
        let file = tmp.path().join("rob.yaml");
        std::fs::write(&file, text).unwrap();
        let run = |dir: &Path, extra: &[&str]| {
            let mut args =
                vec!["run", file.to_str().unwrap(), "--runs", "60", "--quiet", "--out", dir.to_str().unwrap()];
            args.extend(extra);
            let o = prox_mc(&args, tmp.path());
            // the gates are for the 40 s horizon: some fail here (exit 1), which is fine
            assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
        };
        let (out, bare) = (tmp.path().join("out"), tmp.path().join("bare"));
        run(&out, &[]);
        run(&bare, &["--no-plots"]);
        Flown { _tmp: tmp, out, bare }
    })
}

/// A PNG decodes at the figure size and is not blank (grey-level variance above a floor).
fn assert_png(path: &Path) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_luma8();
    assert_eq!(img.dimensions(), FIGURE_PX, "{}", path.display());
    let px: Vec<f64> = img.pixels().map(|p| f64::from(p.0[0])).collect();
    let mean = px.iter().sum::<f64>() / px.len() as f64;
    let var = px.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / px.len() as f64;
    assert!(var > 100.0, "{} looks blank (variance {var})", path.display());
}

/// An SVG of the figure size, holding every `needle` (axis labels, legends).
fn assert_svg(path: &Path, needles: &[&str]) -> String {
    let svg = read(path);
    let (w, h) = FIGURE_PX;
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{}", path.display());
    assert!(svg.contains(&format!("width=\"{w}\"")) && svg.contains(&format!("height=\"{h}\"")), "{}", path.display());
    for n in needles {
        assert!(svg.contains(n), "{} lacks {n:?}", path.display());
    }
    svg
}

/// report.html holds only inline data: no URL, no script, every image a data: URI equal
/// to the PNG beside it; and it names the command, the seed and the version.
pub(super) fn assert_report(dir: &Path, stems: &[&str], needles: &[&str]) -> String {
    let html = read(&dir.join("report.html"));
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for bad in ["http://", "https://", "<script", "href=", "url("] {
        assert!(!html.contains(bad), "report.html contains {bad:?}");
    }
    let srcs: Vec<&str> = html.split("src=\"").skip(1).collect();
    assert_eq!(srcs.len(), stems.len(), "one inline image per figure");
    for src in &srcs {
        assert!(src.starts_with("data:image/png;base64,"), "{}", &src[..40.min(src.len())]);
    }
    for stem in stems {
        let at = html.find(&format!("<figure id=\"{stem}\">")).unwrap_or_else(|| panic!("no figure {stem}"));
        let data = html[at..].split("base64,").nth(1).unwrap().split('"').next().unwrap();
        let bytes = base64::engine::general_purpose::STANDARD.decode(data).unwrap();
        assert_eq!(bytes, std::fs::read(dir.join(format!("{stem}.png"))).unwrap(), "{stem}: inline != file");
    }
    for n in needles.iter().chain(&[env!("CARGO_PKG_VERSION"), "wall time"]) {
        assert!(html.contains(n), "report.html lacks {n:?}");
    }
    html
}

#[test]
fn run_draws_every_campaign_figure_and_a_self_contained_report() {
    let f = flown();
    for stem in CAMPAIGN_FIGURES {
        assert_png(&f.out.join(format!("{stem}.png")));
    }
    assert_svg(
        &f.out.join("fig_settle_ecdf.svg"),
        &["q_e settling time [s]", "fraction of runs settled", "AFT", "PD-H∞"],
    );
    assert_svg(&f.out.join("fig_steady_peak.svg"), &["r_e steady peak", "[m]", "band"]);
    assert_svg(
        &f.out.join("fig_paired_settle.svg"),
        &["PD-H∞ q_e settling time [s]", "AFT q_e settling time [s]", "diagonal"],
    );
    assert_svg(&f.out.join("fig_paired_peak.svg"), &["AFT r_e steady peak [m]"]);
    assert_svg(&f.out.join("fig_sensitivity.svg"), &["Spearman", "target_rate_norm_rad_s", "q settle"]);
    assert_svg(&f.out.join("fig_sensitivity_top.svg"), &["rho AFT"]);
    // robustness.yaml keeps ensemble traces: their figures follow the campaign's
    let stems: Vec<&str> = CAMPAIGN_FIGURES.iter().chain(&prox_mc::plots::ENSEMBLE_FIGURES).copied().collect();
    for stem in prox_mc::plots::ENSEMBLE_FIGURES {
        assert_png(&f.out.join(format!("{stem}.png")));
    }
    assert_svg(
        &f.out.join("fig_ensemble_r_e.svg"),
        &["max_i |r_e_i| [m]", "p05-p95 band", "median (p50)", "deterministic sample", "settling band"],
    );
    let html = assert_report(&f.out, &stems, &["prox-mc run", "rob.yaml", "<th>seed</th><td>1</td>"]);
    assert!(html.contains("Threshold verdicts") && html.contains("Paired comparison") && html.contains("Sensitivity"));

    let manifest: serde_json::Value = serde_json::from_str(&read(&f.out.join("manifest.json"))).unwrap();
    let files: Vec<&str> = manifest["files"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    for stem in CAMPAIGN_FIGURES {
        assert!(files.contains(&format!("{stem}.png").as_str()) && files.contains(&format!("{stem}.svg").as_str()));
    }
    assert!(files.contains(&"report.html") && files.contains(&"sensitivity.parquet"));
    assert!(manifest["figures_wall_s"].as_f64().unwrap() > 0.0);
    let leftovers: Vec<String> = std::fs::read_dir(&f.out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn no_plots_draws_nothing_but_keeps_the_report_and_sensitivity() {
    let f = flown();
    let names: Vec<String> =
        std::fs::read_dir(&f.bare).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(names.iter().all(|n| !n.starts_with("fig_")), "{names:?}");
    assert!(names.contains(&"sensitivity.parquet".to_string()));
    let html = assert_report(&f.bare, &[], &["--no-plots"]);
    assert!(html.contains("Summary"));
    // the data do not depend on the figures
    assert_eq!(std::fs::read(f.bare.join("runs.parquet")).unwrap(), std::fs::read(f.out.join("runs.parquet")).unwrap());
    assert_eq!(
        std::fs::read(f.bare.join("sensitivity.parquet")).unwrap(),
        std::fs::read(f.out.join("sensitivity.parquet")).unwrap()
    );
}

/// The ECDF legends state the settled fraction of summary.parquet, and the missing mass.
#[test]
fn ecdf_legends_state_the_settled_fraction_of_the_summary() {
    let f = flown();
    let svg = read(&f.out.join("fig_settle_ecdf.svg"));
    let summary = read_parquet(&f.out.join("summary.parquet"));
    let (ctrl, metric, frac) =
        (texts(&summary, "controller"), texts(&summary, "metric"), f64s(&summary, "settled_fraction"));
    let mut checked = 0;
    for i in 0..summary.height() {
        if let Some(sf) = frac[i] {
            let label = if ctrl[i] == "aft" { "AFT" } else { "PD-H∞" };
            let text = format!("{label}: {:.1}% settled; missing {:.1}%", 100.0 * sf, 100.0 * (1.0 - sf));
            assert!(svg.contains(&text), "{} {}: no {text:?}", ctrl[i], metric[i]);
            checked += 1;
        }
    }
    assert_eq!(checked, 8, "four settling times of two controllers");
}

/// Average ranks by counting, O(n^2): rank_i = 1 + #{x_j < x_i} + (#{x_j = x_i} - 1) / 2.
fn count_ranks(x: &[f64]) -> Vec<f64> {
    x.iter()
        .map(|a| {
            let less = x.iter().filter(|b| *b < a).count() as f64;
            let equal = x.iter().filter(|b| *b == a).count() as f64;
            1.0 + less + (equal - 1.0) / 2.0
        })
        .collect()
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let cov: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

/// Oracle: every correlation of sensitivity.parquet recomputed from runs.parquet, ranks by
/// counting instead of sorting, a never-settled or missing metric as +inf; the parameter
/// set is exactly the varying columns plus the derived ones; rows sorted by importance.
#[test]
fn sensitivity_matches_a_recomputation_from_runs_parquet() {
    let f = flown();
    let runs = read_parquet(&f.out.join("runs.parquet"));
    let sens = read_parquet(&f.out.join("sensitivity.parquet"));
    let ctrl = texts(&runs, "controller");
    let rows_of = |c: &str| -> Vec<usize> { (0..runs.height()).filter(|&i| ctrl[i] == c).collect() };
    let column = |name: &str, rows: &[usize]| -> Vec<f64> {
        let v = f64s(&runs, name);
        rows.iter().map(|&i| v[i].unwrap_or(f64::INFINITY)).collect()
    };
    let aft_rows = rows_of("aft");
    // the derived parameters from their definitions: norms of the drawn vectors, and the
    // rotation angle between the two drawn attitudes
    let vector = |name: &str, k: usize| -> Vec<Vec<f64>> {
        (1..=k).map(|i| column(&format!("p_{name}_{i}"), &aft_rows)).collect()
    };
    let norm = |v: &[Vec<f64>], w: Option<&[Vec<f64>]>| -> Vec<f64> {
        (0..aft_rows.len())
            .map(|i| (0..3).map(|k| (v[k][i] - w.map_or(0.0, |w| w[k][i])).powi(2)).sum::<f64>().sqrt())
            .collect()
    };
    let param = |name: &str| -> Vec<f64> {
        match name {
            "target_rate_norm_rad_s" => norm(&vector("target_rate_rad_s", 3), None),
            "chaser_rate_norm_rad_s" => norm(&vector("chaser_rate_rad_s", 3), None),
            "separation0_m" => norm(&vector("chaser_position_m", 3), Some(&vector("target_position_m", 3))),
            "attitude_offset0_deg" => {
                let (qc, qt) = (vector("chaser_attitude_q", 4), vector("target_attitude_q", 4));
                (0..aft_rows.len())
                    .map(|i| {
                        let dot: f64 = (0..4).map(|k| qc[k][i] * qt[k][i]).sum();
                        2.0 * dot.abs().min(1.0).acos().to_degrees()
                    })
                    .collect()
            }
            _ => column(name, &aft_rows),
        }
    };
    let (p, c, m, rho) =
        (texts(&sens, "parameter"), texts(&sens, "controller"), texts(&sens, "metric"), f64s(&sens, "spearman"));
    let derived: Vec<Option<bool>> = sens.column("derived").unwrap().bool().unwrap().iter().collect();
    let mut checked = 0;
    for i in 0..sens.height() {
        let x = count_ranks(&param(&p[i]));
        let y = count_ranks(&column(&m[i], &rows_of(&c[i])));
        let expected = pearson(&x, &y);
        match rho[i] {
            Some(got) => assert!((got - expected).abs() < 1e-12, "{} {} {}: {got} vs {expected}", p[i], c[i], m[i]),
            None => assert!(expected.is_nan(), "{} {} {}: null, but rho = {expected}", p[i], c[i], m[i]),
        }
        checked += 1;
    }
    assert!(checked > 500, "{checked}");
    // exactly the varying columns (plus the derived ones)
    let listed: std::collections::BTreeSet<&str> =
        (0..sens.height()).filter(|&i| derived[i] == Some(false)).map(|i| p[i].as_str()).collect();
    for name in PARAM_NAMES.iter() {
        let v = param(name);
        let varies = v.windows(2).any(|w| w[0] != w[1]);
        assert_eq!(listed.contains(name.as_str()), varies, "{name}");
    }
    // sorted by importance: the largest |rho| of each parameter does not increase
    let rank: Vec<u32> = sens.column("importance_rank").unwrap().u32().unwrap().iter().map(Option::unwrap).collect();
    let mut best = std::collections::BTreeMap::new();
    for i in 0..sens.height() {
        let e = best.entry(rank[i]).or_insert(0.0f64);
        *e = e.max(rho[i].map_or(0.0, f64::abs));
    }
    let order: Vec<f64> = best.values().copied().collect();
    assert!(order.windows(2).all(|w| w[0] >= w[1]), "{order:?}");
    // the tumble rate leads, as the campaign findings say
    assert_eq!(p[0], "target_rate_norm_rad_s");
}

/// A temporary directory with a 1 s-horizon base and a tune file with `body`.
fn tune_in(body: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("base.yaml"), short_smoke(&smoke_text())).unwrap();
    let file = tmp.path().join("tune.yaml");
    std::fs::write(&file, format!("name: t\nbase: base.yaml\ncontroller: aft\nruns: 6\n{body}")).unwrap();
    let out = tmp.path().join("out");
    let o = prox_mc(&["tune", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], tmp.path());
    assert_eq!(o.status.code(), Some(0), "{}\n{}", stdout(&o), stderr(&o));
    (tmp, out)
}

const PARETO: &str = "objective: {r_e_steady_peak.p95: 1.0, force_impulse_ns.mean: 0.001}\npareto: [r_e_steady_peak.p95, force_impulse_ns.mean]\n";

#[test]
fn tune_draws_a_heatmap_for_two_grid_gains_and_the_pareto_front() {
    let (tmp, out) =
        tune_in(&format!("search: grid\ngains:\n  k2: [150.0, 300.0, 600.0]\n  alpha: [0.6, 0.7]\n{PARETO}"));
    // the grid's figures (the progress figure is CMA-ES's)
    let grid_figures = &TUNE_FIGURES[..2];
    for stem in grid_figures {
        assert_png(&out.join(format!("{stem}.png")));
    }
    assert!(!out.join("fig_tune_progress.png").exists(), "a grid draws no CMA-ES progress");
    // k2 = 300, alpha = 0.6 are the paper's: marked in both figures
    assert_svg(&out.join("fig_tune_objective.svg"), &["objective over k2 and alpha", "paper gains", "best"]);
    assert_svg(
        &out.join("fig_tune_pareto.svg"),
        &["Pareto front", "r_e_steady_peak.p95 [m]", "force_impulse_ns.mean [N s]", "paper gains"],
    );
    assert_report(&out, grid_figures, &["prox-mc tune", "tune.yaml", "Ranking"]);
    drop(tmp);
}

/// CMA-ES draws its progress: best and median objective per generation against the
/// simulations spent, with the base gains' line.
#[test]
fn tune_cmaes_draws_its_progress() {
    let (tmp, out) = tune_in(&format!(
        "search: {{cmaes: {{population: 4, generations: 3}}}}\ngains:\n  k2: {{log_uniform: {{min: 150.0, max: 600.0}}}}\n  alpha: {{uniform: {{min: 0.5, max: 0.7}}}}\n{PARETO}"
    ));
    assert_png(&out.join("fig_tune_progress.png"));
    assert_svg(
        &out.join("fig_tune_progress.svg"),
        &[
            "CMA-ES: objective against simulations",
            "best feasible so far",
            "generation median",
            "base gains, same scenarios",
        ],
    );
    assert_report(&out, &TUNE_FIGURES, &["prox-mc tune", "tune.yaml", "Ranking"]);
    drop(tmp);
}

#[test]
fn tune_draws_parallel_coordinates_for_more_gains_and_no_pareto_without_one() {
    let (tmp, out) = tune_in(
        "search: grid\ngains:\n  k1: [700.0, 1400.0]\n  k2: [150.0, 300.0]\n  alpha: [0.6, 0.7]\nobjective: {r_e_steady_peak.p95: 1.0}\n",
    );
    assert_png(&out.join("fig_tune_objective.png"));
    assert_svg(
        &out.join("fig_tune_objective.svg"),
        &["parallel coordinates", "k1", "alpha", "objective", "paper gains"],
    );
    assert!(!out.join("fig_tune_pareto.png").exists(), "no Pareto statistics, no Pareto figure");
    assert_report(&out, &["fig_tune_objective"], &["prox-mc tune"]);
    drop(tmp);
}

/// The paired legends state paired.parquet's `aft_better_fraction` over `n_compared`.
#[test]
fn paired_legends_state_the_fractions_of_paired_parquet() {
    let f = flown();
    let paired = read_parquet(&f.out.join("paired.parquet"));
    let (metric, frac) = (texts(&paired, "metric"), f64s(&paired, "aft_better_fraction"));
    let compared = u64s(&paired, "n_compared");
    for (svg, suffix) in [("fig_paired_settle.svg", "_settle_s"), ("fig_paired_peak.svg", "_steady_peak")] {
        let text = read(&f.out.join(svg));
        for e in prox_mc::sim::ERROR_NAMES {
            let i = metric.iter().position(|m| *m == format!("{e}{suffix}")).unwrap();
            let want = format!("AFT better: {:.1}% of {} pairs", 100.0 * frac[i].unwrap(), compared[i]);
            assert!(text.contains(&want), "{svg} lacks {want:?}");
        }
    }
}

/// Above `MAX_RUNS` runs the figures and sensitivity use the first ones, and say so: read
/// with a cap of 50 of the 60 runs, every correlation equals the one recomputed from the
/// first 50 runs alone.
#[test]
fn a_run_cap_uses_the_first_runs_and_says_so() {
    use prox_mc::control::ControllerKind::{Aft, PdHinf};
    use prox_mc::sensitivity::{CampaignData, KEY_METRICS, Sensitivity, spearman};
    let f = flown();
    let path = f.out.join("runs.parquet");
    let data = CampaignData::read_first(&ParquetColumns::new(&path), &[Aft, PdHinf], 50).unwrap();
    assert_eq!((data.n, data.total), (50, 60));
    assert_eq!(data.scope(), " (the first 50 of 60 runs)");
    let s = Sensitivity::compute(&ParquetColumns::new(&path), &data).unwrap();
    assert_eq!(s.n, 50);
    let runs = read_parquet(&path);
    let ctrl = texts(&runs, "controller");
    let first = |c: &str, name: &str| -> Vec<f64> {
        let v = f64s(&runs, name);
        (0..runs.height()).filter(|&i| ctrl[i] == c).take(50).map(|i| v[i].unwrap_or(f64::INFINITY)).collect()
    };
    let row = s.rows.iter().find(|r| r.name == "p_chaser_mass_kg").expect("the chaser mass varies");
    for (j, &(kind, k)) in s.columns.iter().enumerate() {
        let want = spearman(&first("aft", "p_chaser_mass_kg"), &first(kind.name(), KEY_METRICS[k]));
        match (row.rho[j], want) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-12, "{} {}: {a} vs {b}", kind.name(), KEY_METRICS[k]),
            (a, b) => assert_eq!(a, b),
        }
    }
    // the full read has every run and no scope note
    let all = CampaignData::read(&ParquetColumns::new(&path), &[Aft, PdHinf]).unwrap();
    assert_eq!((all.n, all.scope()), (60, String::new()));
}

/// A two-gain grid that does not hold the base gains (include_base adds them off the
/// grid) is still a heatmap, and states the off-grid candidate.
#[test]
fn a_grid_without_the_base_gains_is_still_a_heatmap() {
    let (tmp, out) = tune_in(&format!("search: grid\ngains:\n  k2: [150.0, 600.0]\n  alpha: [0.5, 0.7]\n{PARETO}"));
    assert_svg(&out.join("fig_tune_objective.svg"), &["objective over k2 and alpha", "off the grid: paper gains"]);
    drop(tmp);
}

/// Oracle: the bins `fig_success_vs_parameter` plots, recomputed from runs.parquet. The
/// parameter (the top row of sensitivity.parquet, the target's tumble rate) is computed
/// from its three drawn components; each bin's runs are found by its value range, their
/// settled counts by status and null settling times, per controller by name; the bounds
/// by the textbook Wilson score formula. The bins must be equal-count (the tumble rate
/// has no ties), ordered, disjoint and cover every drawn run.
#[test]
fn success_vs_parameter_bins_match_a_recomputation_from_runs_parquet() {
    use prox_mc::control::ControllerKind::{Aft, PdHinf};
    use prox_mc::plots::{Choice, SUCCESS_FIGURE, bin_count, success_bins, success_parameter};
    use prox_mc::sensitivity::{CampaignData, Sensitivity};
    let f = flown();
    let path = f.out.join("runs.parquet");
    let source = ParquetColumns::new(&path);
    let data = CampaignData::read(&source, &[Aft, PdHinf]).unwrap();
    let s = Sensitivity::compute(&source, &data).unwrap();
    let p = success_parameter(None, &s).unwrap();
    let sens = read_parquet(&f.out.join("sensitivity.parquet"));
    assert_eq!((p.name.as_str(), p.choice), (texts(&sens, "parameter")[0].as_str(), Choice::Strongest));
    assert_eq!(p.label(), "target_rate_norm_rad_s [rad/s]");

    let runs = read_parquet(&path);
    let (ctrl, status) = (texts(&runs, "controller"), texts(&runs, "status"));
    let rows_of = |c: &str| -> Vec<usize> { (0..runs.height()).filter(|&i| ctrl[i] == c).collect() };
    let (aft, pd) = (rows_of("aft"), rows_of("pd_hinf"));
    let w: Vec<Vec<Option<f64>>> = (1..=3).map(|k| f64s(&runs, &format!("p_target_rate_rad_s_{k}"))).collect();
    let rate = |row: usize| -> f64 { (0..3).map(|k| w[k][row].unwrap().powi(2)).sum::<f64>().sqrt() };
    // run r is aft[r] and pd[r]; its scenario was drawn unless sample_failed
    let drawn: Vec<usize> = (0..aft.len()).filter(|&r| status[aft[r]] != "sample_failed").collect();
    let m = drawn.len();
    assert!(m >= 50, "{m} drawn runs");

    let x = data.parameter(&source, &p.name).unwrap();
    let bins = success_bins(&data, &x, bin_count(m)).unwrap();
    assert_eq!(bins.len(), 10, "60 runs: ten bins");
    let sizes: Vec<usize> = bins.iter().map(|b| b.n).collect();
    assert_eq!(sizes.iter().sum::<usize>(), m, "every drawn run in one bin: {sizes:?}");
    assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1, "equal-count: {sizes:?}");
    assert!(bins.windows(2).all(|b| b[0].hi < b[1].lo), "ordered and disjoint");

    let z = 1.959_963_984_540_054f64;
    let wilson = |k: f64, n: f64| -> (f64, f64) {
        let p = k / n;
        let centre = p + z * z / (2.0 * n);
        let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
        ((centre - half) / (1.0 + z * z / n), (centre + half) / (1.0 + z * z / n))
    };
    let (mut below_one, mut above_zero, mut varies) = (0, 0, 0);
    for b in &bins {
        let inside: Vec<usize> = drawn.iter().copied().filter(|&r| (b.lo..=b.hi).contains(&rate(aft[r]))).collect();
        assert_eq!(inside.len(), b.n, "bin {}..{}", b.lo, b.hi);
        let mut v: Vec<f64> = inside.iter().map(|&r| rate(aft[r])).collect();
        v.sort_by(f64::total_cmp);
        let median = if v.len() % 2 == 1 { v[v.len() / 2] } else { (v[v.len() / 2 - 1] + v[v.len() / 2]) / 2.0 };
        assert!((b.median - median).abs() < 1e-15, "{} vs {median}", b.median);
        for (c, rows) in [&aft, &pd].into_iter().enumerate() {
            for (e, name) in prox_mc::sim::ERROR_NAMES.iter().enumerate() {
                let t = f64s(&runs, &format!("{name}_settle_s"));
                let k = inside.iter().filter(|&&r| status[rows[r]] == "ok" && t[rows[r]].is_some()).count();
                assert_eq!(b.settled[c][e], k, "controller {c} {name}, bin {}..{}", b.lo, b.hi);
                let (frac, lo, hi) = b.fraction(c, e);
                let (want_lo, want_hi) = wilson(k as f64, b.n as f64);
                assert_eq!(frac, k as f64 / b.n as f64);
                assert!((lo - want_lo).abs() < 1e-12 && (hi - want_hi).abs() < 1e-12, "{lo} {hi}");
                below_one += usize::from(k < b.n);
                above_zero += usize::from(k > 0);
            }
        }
    }
    // not a vacuous check: at the 10 s horizon some errors settle in some bins only
    for c in 0..2 {
        for e in 0..4 {
            varies += usize::from(bins.iter().any(|b| b.settled[c][e] * bins[0].n != bins[0].settled[c][e] * b.n));
        }
    }
    assert!(below_one > 0 && above_zero > 0 && varies > 0, "{below_one} {above_zero} {varies}");

    assert_png(&f.out.join(format!("{SUCCESS_FIGURE}.png")));
    let title = format!("Settled fraction against {}: {m} drawn runs in 10 equal-count bins", p.label());
    assert_svg(&f.out.join(format!("{SUCCESS_FIGURE}.svg")), &[&title, "fraction q_e settled", "AFT", "PD-H∞"]);
    let stems: Vec<&str> = CAMPAIGN_FIGURES.iter().chain(&prox_mc::plots::ENSEMBLE_FIGURES).copied().collect();
    let html = assert_report(&f.out, &stems, &[]);
    let at = html.find(&format!("<figure id=\"{SUCCESS_FIGURE}\">")).expect("the figure is in the report");
    let caption = html[at..].split("<figcaption>").nth(1).unwrap().split("</figcaption>").next().unwrap();
    assert!(caption.contains(&format!("<b>{SUCCESS_FIGURE}</b>")), "{caption}");
    assert!(caption.contains("Wilson 95%") && caption.contains("strongest rank correlation"), "{caption}");
}

/// A parameter named by the campaign is drawn with its unit; a name that is no parameter
/// draws nothing.
#[test]
fn success_vs_parameter_draws_the_named_parameter_or_nothing() {
    use prox_mc::control::ControllerKind::{Aft, PdHinf};
    use prox_mc::output::OutputDir;
    use prox_mc::plots::{SUCCESS_FIGURE, success_figure};
    use prox_mc::sensitivity::{CampaignData, Sensitivity};
    let f = flown();
    let source = ParquetColumns::new(&f.out.join("runs.parquet"));
    let data = CampaignData::read(&source, &[Aft, PdHinf]).unwrap();
    let s = Sensitivity::compute(&source, &data).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let dir = OutputDir::prepare(&tmp.path().join("out"), false).unwrap();
    let bands = [5e-3, 2e-3, 0.09, 0.05];
    let png = dir.path().join(format!("{SUCCESS_FIGURE}.png"));
    assert_eq!(success_figure(&dir, &data, &s, &source, Some("p_no_such_parameter"), bands).unwrap(), None);
    assert!(!png.exists());
    let drawn = success_figure(&dir, &data, &s, &source, Some("p_chaser_mass_kg"), bands).unwrap().unwrap();
    assert!(drawn.caption.contains("p_chaser_mass_kg [kg]") && drawn.caption.contains("success_parameter"));
    assert_png(&png);
    assert_svg(&dir.path().join(format!("{SUCCESS_FIGURE}.svg")), &["p_chaser_mass_kg [kg]", "v_e: settled"]);
    // a choice of three values: one bin per value, whatever the bin count
    let torque = "p_disturbance_torque_frequency_rad_s";
    let drawn = success_figure(&dir, &data, &s, &source, Some(torque), bands).unwrap().unwrap();
    assert!(drawn.caption.contains("in 3 quantile bins of"), "{}", drawn.caption);
}

/// Below twenty drawn runs there is no figure and no report entry, and the rest of the
/// campaign is written as usual; at twenty it is drawn, but not for a parameter the
/// campaign does not disperse.
#[test]
fn success_vs_parameter_is_skipped_below_twenty_runs_or_for_a_fixed_parameter() {
    use prox_mc::control::ControllerKind::{Aft, PdHinf};
    use prox_mc::output::OutputDir;
    use prox_mc::plots::success_figure;
    use prox_mc::sensitivity::{CampaignData, Sensitivity};
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("smoke.yaml");
    std::fs::write(&file, short_smoke(&smoke_text())).unwrap();
    for (runs, drawn) in [("8", false), ("20", true)] {
        let out = tmp.path().join(format!("out{runs}"));
        let o = prox_mc(
            &["run", file.to_str().unwrap(), "--runs", runs, "--quiet", "--out", out.to_str().unwrap()],
            tmp.path(),
        );
        // the gates are for the 40 s horizon: they fail at 1 s (exit 1), which is fine
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
        assert!(out.join("fig_settle_ecdf.png").exists());
        for ext in ["png", "svg"] {
            assert_eq!(out.join(format!("fig_success_vs_parameter.{ext}")).exists(), drawn, "{runs} runs, .{ext}");
        }
        let html = read(&out.join("report.html"));
        assert_eq!(html.contains("<figure id=\"fig_success_vs_parameter\">"), drawn, "{runs} runs");
    }
    // ci_smoke fixes the target's position
    let source = ParquetColumns::new(&tmp.path().join("out20/runs.parquet"));
    let data = CampaignData::read(&source, &[Aft, PdHinf]).unwrap();
    let s = Sensitivity::compute(&source, &data).unwrap();
    let fixed = "p_target_position_m_1";
    assert!(PARAM_NAMES.iter().any(|p| p == fixed) && s.rows.iter().all(|r| r.name != fixed));
    let dir = OutputDir::prepare(&tmp.path().join("fixed"), false).unwrap();
    assert_eq!(success_figure(&dir, &data, &s, &source, Some(fixed), [1.0; 4]).unwrap(), None);
    assert!(!dir.path().join("fig_success_vs_parameter.png").exists());
    assert!(success_figure(&dir, &data, &s, &source, Some("p_chaser_mass_kg"), [1.0; 4]).unwrap().is_some());
}
