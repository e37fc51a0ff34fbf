//! The `prox-mc` binary: outputs, overwrite protection, invalid input and exit codes.

use super::common::{campaign, read, repo, stderr};
use polars::prelude::*;
use std::path::Path;
use std::process::{Command, Output};

fn prox_mc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prox-mc")).args(args).current_dir(repo()).output().unwrap()
}

fn read_parquet(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap()).finish().unwrap()
}

#[test]
fn sim_writes_the_contract_columns_and_refuses_to_overwrite() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("case1");
    let o = out.to_str().unwrap();
    let run = prox_mc(&["sim", "campaigns/paper_case1.yaml", "--out", o]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("| q_e [-] | AFT |") && stdout.contains("paper [s, prec.]"), "{stdout}");

    let runs = read_parquet(&out.join("runs.parquet"));
    assert_eq!(runs.height(), 2);
    let mut expected = vec!["run", "controller", "status", "diverged_at_s"];
    let per_error: Vec<String> = ["q_e", "w_e", "r_e", "v_e"]
        .iter()
        .flat_map(|e| ["settle_s", "steady_peak", "steady_rms"].map(|s| format!("{e}_{s}")))
        .collect();
    expected.extend(per_error.iter().map(String::as_str));
    expected.extend(["force_impulse_ns", "torque_impulse_nms", "force_peak_n", "torque_peak_nm", "delta_v_m_s"]);
    let names: Vec<&str> = runs.get_column_names().iter().map(|s| s.as_str()).collect();
    for col in &expected {
        assert!(names.contains(col), "runs.parquet lacks {col}: {names:?}");
    }
    assert_eq!(runs.column("run").unwrap().dtype(), &DataType::UInt64);
    assert_eq!(runs.column("controller").unwrap().dtype(), &DataType::String);
    assert_eq!(runs.column("q_e_settle_s").unwrap().dtype(), &DataType::Float64);
    let ctrl_col = runs.column("controller").unwrap().str().unwrap().clone();
    let ctrl: Vec<_> = (0..ctrl_col.len()).map(|i| ctrl_col.get(i).unwrap()).collect();
    assert_eq!(ctrl, ["aft", "pd_hinf"]);

    // The file holds exactly what the library computes.
    let c = campaign("paper_case1.yaml");
    let (records, trace) = prox_mc::campaign::fly_nominal(&c, &c.scenario);
    let peaks: Vec<f64> = runs.column("r_e_steady_peak").unwrap().f64().unwrap().into_no_null_iter().collect();
    assert_eq!(peaks, records.iter().map(|r| r.metrics.unwrap().errors[2].steady_peak).collect::<Vec<_>>());

    let tr = read_parquet(&out.join("trace.parquet"));
    assert_eq!(tr.height(), trace.rows.len());
    assert_eq!(tr.height(), 2 * 4001);
    for col in [
        "t_s",
        "controller",
        "q_e_1",
        "w_e_3",
        "r_e_2",
        "v_e_1",
        "f_3",
        "tau_1",
        "chi",
        "theta_hat_6",
        "m_hat",
        "c2_hat",
    ] {
        assert!(tr.column(col).is_ok(), "trace.parquet lacks {col}");
    }
    assert_eq!(tr.column("chi").unwrap().null_count(), 4001, "chi is null for PD-H-infinity only");

    // A second run into the same directory is refused, and changes nothing.
    let before = std::fs::read(out.join("runs.parquet")).unwrap();
    let again = prox_mc(&["sim", "campaigns/paper_case1.yaml", "--out", o]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert_eq!(std::fs::read(out.join("runs.parquet")).unwrap(), before);
    let forced = prox_mc(&["sim", "campaigns/paper_case1.yaml", "--out", o, "--force"]);
    assert!(forced.status.success());
    let leftovers: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(
        leftovers.len(),
        17,
        "two parquet files, fourteen figure files and report.html, no temporaries: {leftovers:?}"
    );
    assert!(leftovers.iter().all(|n| !n.starts_with('.')), "{leftovers:?}");
}

/// The sim figures: for each error a PNG that decodes at the stated size and is not blank
/// (pixel variance above a floor), and an SVG with the axis labels; report.html with the
/// figures inline; `--no-plots` draws none.
#[test]
fn sim_draws_nonblank_figures_unless_no_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let o = prox_mc(&["sim", "campaigns/paper_case1.yaml", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in prox_mc::plots::SIM_FIGURES {
        let img = image::open(out.join(format!("{name}.png"))).unwrap().to_luma8();
        assert_eq!(img.dimensions(), prox_mc::plots::FIGURE_PX, "{name}");
        let px: Vec<f64> = img.pixels().map(|p| f64::from(p.0[0])).collect();
        let mean = px.iter().sum::<f64>() / px.len() as f64;
        let var = px.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / px.len() as f64;
        assert!(var > 100.0, "{name}.png looks blank (variance {var})");
        let svg = read(&out.join(format!("{name}.svg")));
        assert!(svg.starts_with("<svg") && svg.contains("t [s]") && svg.contains("AFT"), "{name}.svg");
    }
    // report.html: the Table 2 comparison and every figure inline, nothing external
    let html = super::figures::assert_report(
        &out,
        &prox_mc::plots::SIM_FIGURES,
        &["prox-mc sim", "Comparison with the paper", "Table 2, Case 1", "paper_case1.yaml"],
    );
    assert!(html.contains("<th>settle [s]</th>"), "the comparison is an HTML table");
    let bare = tmp.path().join("bare");
    let o = prox_mc(&["sim", "campaigns/paper_case1.yaml", "--out", bare.to_str().unwrap(), "--no-plots"]);
    assert!(o.status.success());
    let mut names: Vec<String> =
        std::fs::read_dir(&bare).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["report.html", "runs.parquet", "trace.parquet"]);
}

/// Apply `edit` to paper case 1, run `sim` on it, and expect exit code 2, a message
/// containing every `needle`, and no output directory.
fn rejects(edit: impl Fn(String) -> String, needles: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let text = read(&repo().join("campaigns/paper_case1.yaml"));
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit did not apply");
    let file = tmp.path().join("bad.yaml");
    std::fs::write(&file, edited).unwrap();
    let out = tmp.path().join("out");
    let o = prox_mc(&["sim", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "message lacks {needle:?}:\n{stderr}");
    }
    assert!(!out.exists(), "an invalid file must write nothing");
}

#[test]
fn invalid_files_are_rejected_with_exit_code_2_and_nothing_written() {
    // A wrong-typed key, with its position.
    rejects(|t| t.replacen("mass_kg: 200.0", "mass_kg: heavy", 1), &["mass_kg", "line 8"]);
    // An unknown key, with its position.
    rejects(
        |t| t.replacen("  rate_rad_s: [0.0, 0.0, 0.0]", "  rate_rad_s: [0.0, 0.0, 0.0]\n  colour: red", 1),
        &["colour", "line 17 column 3"],
    );
    rejects(|t| t.replacen("  horizon_s: 40.0", "  horizon_s: 40.0\n  horizon: 40.0", 1), &["horizon"]);
    // A negative mass.
    rejects(|t| t.replacen("mass_kg: 200.0", "mass_kg: -200.0", 1), &["chaser.mass_kg", "-200", "> 0"]);
    // A non-positive-definite inertia.
    rejects(
        |t| t.replacen("[75.0, -28.1, -28.1]", "[-75.0, -28.1, -28.1]", 1),
        &["chaser.inertia_kgm2", "not positive definite"],
    );
    rejects(
        |t| t.replacen("[75.0, -28.1, -28.1]", "[75.0, -20.0, -28.1]", 1),
        &["chaser.inertia_kgm2", "not symmetric"],
    );
    rejects(
        |t| {
            t.replace(
                "    - [75.0, -28.1, -28.1]\n    - [-28.1, 75.0, -28.1]\n    - [-28.1, -28.1, 75.0]",
                "    - [10.0, 20.0, 0.0]\n    - [20.0, 10.0, 0.0]\n    - [0.0, 0.0, 10.0]",
            )
        },
        &["chaser.inertia_kgm2", "not positive definite"],
    );
    rejects(
        |t| t.replacen("[50.0, 0.0, 0.0]", "[600.0, 0.0, 0.0]", 1),
        &["target.inertia_kgm2", "triangle inequality"],
    );
    // Theorem 1 conditions.
    rejects(|t| t.replacen("alpha: 0.6", "alpha: 1.2", 1), &["controllers.aft.gains.alpha", "1.2", "< 1"]);
    rejects(|t| t.replacen("b1: 1.0", "b1: 0.5", 1), &["controllers.aft.gains.b1*b2", "0.5", ">= 1"]);
    // A step beyond the RK4 stability limit of the stiffest adaptive law.
    rejects(|t| t.replacen("step_s: 0.001", "step_s: 0.004", 1), &["sim.step_s", "stability limit", "eps1"]);
    // Several problems are all reported at once.
    rejects(
        |t| t.replacen("mass_kg: 200.0", "mass_kg: 0.0", 1).replacen("q_e: 5.0e-3", "q_e: -1.0", 1),
        &["chaser.mass_kg", "bands.q_e"],
    );
    // The empty file and a missing section.
    rejects(|_| String::from("\n"), &["empty"]);
    rejects(|t| t.replacen("bands:", "bandz:", 1), &["bandz"]);
}

#[test]
fn usage_errors_exit_2_and_help_documents_the_exit_codes() {
    assert_eq!(prox_mc(&["sim"]).status.code(), Some(2));
    assert_eq!(prox_mc(&["fly", "x.yaml"]).status.code(), Some(2));
    let missing = prox_mc(&["sim", "no/such/file.yaml", "--out", "/nonexistent/never"]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no/such/file.yaml"));
    let help = String::from_utf8_lossy(&prox_mc(&["--help"]).stdout).to_string();
    for code in ["0  done", "1  a threshold gate failed", "2  invalid input", "3  I/O failure"] {
        assert!(help.contains(code), "--help lacks exit code line {code:?}");
    }
}

/// The README block `<!-- run:NAME -->` is what `prox-mc run campaigns/NAME.yaml` prints
/// (everything but the wall-time header and the output path), with exit code `exit`.
fn assert_readme_block_matches_run(name: &str, exit: i32) {
    let readme = read(&repo().join("README.md"));
    let start = format!("<!-- run:{name} -->\n");
    let begin = readme.find(&start).unwrap_or_else(|| panic!("README lacks the {name} marker")) + start.len();
    let end = begin + readme[begin..].find("<!-- /run -->").expect("closing marker");
    let body = readme[begin..end].trim().trim_start_matches("```text").trim_end_matches("```").trim();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join(name);
    let file = format!("campaigns/{name}.yaml");
    let run = prox_mc(&["run", &file, "--quiet", "--out", out.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(run.status.code(), Some(exit), "{name}: {stdout}{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains(body), "README {name} results are stale: rerun `prox-mc run {file}`\n{stdout}");
}

/// The README's robustness results are what `prox-mc run campaigns/robustness.yaml`
/// prints, and the shipped gates pass: this is also the end-to-end run of the main job.
#[test]
fn readme_robustness_results_match_what_run_prints() {
    assert_readme_block_matches_run("robustness", 0);
}

/// The README's confidence-gate results (issue 18): the campaign that stops when its
/// gates are decided passes, and the one with a gate at its boundary is UNDECIDED and
/// fails.
#[test]
fn readme_confidence_results_match_what_run_prints() {
    assert_readme_block_matches_run("robustness_decided", 0);
    assert_readme_block_matches_run("robustness_near_boundary", 1);
}

#[test]
fn sim_refuses_a_campaign_without_a_nominal_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rob");
    let run = prox_mc(&["sim", "campaigns/robustness.yaml", "--out", out.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("target.attitude_q") && stderr.contains("prox-mc run"), "{stderr}");
    assert!(!out.exists(), "nothing is written");
}

/// The start-up CPU check (src/cpu_guard.rs), on emulated CPUs: a build for
/// x86-64-v3 started on a CPU without AVX (Nehalem), without AVX2 and BMI (Sandy Bridge)
/// or without BMI2 and MOVBE (AMD Piledriver, `Opteron_G5`) exits 4 with the message and
/// nothing on stdout, and runs on a Haswell; a baseline build runs on all four, and a build
/// for AVX-512 on none (exit 4, its own message). Needs
/// `qemu-x86_64` (Debian package qemu-user); without it the test says so and checks
/// only the native CPU.
#[test]
fn a_cpu_without_the_build_s_instructions_is_told_so_and_exits_4() {
    let bin = env!("CARGO_BIN_EXE_prox-mc");
    let native = Command::new(bin).arg("--version").output().unwrap();
    assert_eq!(native.status.code(), Some(0), "{}", stderr(&native));
    if !cfg!(all(target_os = "linux", target_arch = "x86_64")) {
        return;
    }
    let Ok(probe) = Command::new("qemu-x86_64").arg("--version").output() else {
        eprintln!("qemu-x86_64 not installed (Debian: qemu-user): CPU check tested on this CPU only");
        return;
    };
    assert!(probe.status.success());
    let v3 = cfg!(target_feature = "avx2");
    // a build for AVX-512 runs on none of them (qemu's CPUs have no AVX-512)
    let v4 = cfg!(target_feature = "avx512f");
    for (cpu, has_v3) in [("Nehalem", false), ("SandyBridge", false), ("Opteron_G5", false), ("Haswell", true)] {
        let o = Command::new("qemu-x86_64").args(["-cpu", cpu, bin, "--version"]).output().unwrap();
        if v4 {
            assert_eq!(o.status.code(), Some(4), "{cpu}: {}", stderr(&o));
            assert!(o.stdout.is_empty(), "{cpu}");
            assert!(stderr(&o).contains("built for AVX-512"), "{cpu}: {}", stderr(&o));
        } else if has_v3 || !v3 {
            assert_eq!(o.status.code(), Some(0), "{cpu}: {}", stderr(&o));
            assert!(String::from_utf8_lossy(&o.stdout).starts_with("prox-mc "), "{cpu}");
        } else {
            assert_eq!(o.status.code(), Some(4), "{cpu}: {}", stderr(&o));
            assert!(o.stdout.is_empty(), "{cpu}");
            let err = stderr(&o);
            assert!(
                err.contains("built for x86-64-v3") && err.contains("RUSTFLAGS=\"-C target-cpu=x86-64\""),
                "{cpu}: {err}"
            );
        }
    }
}

/// report.html's "command" row is the command line as typed, arguments included, and the
/// paired steady-peak figure's caption does not describe the settling figure's "never
/// settled" line, which it does not have (issue 17).
#[test]
fn the_report_shows_the_command_line_and_each_figure_its_own_caption_and_the_manifest_its_provenance() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("smoke");
    let run = prox_mc(&["run", "campaigns/ci_smoke.yaml", "--runs", "3", "--quiet", "--out", out.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
    let html = read(&out.join("report.html"));
    let want = format!("prox-mc run campaigns/ci_smoke.yaml --runs 3 --quiet --out {}", out.display());
    assert!(html.contains(&want), "the command row lacks {want:?}");
    let peak = html.find("Steady-state peaks (log-log).").expect("the paired peak caption");
    let caption = &html[peak..peak + html[peak..].find("</").unwrap()];
    assert!(!caption.contains("never settled"), "{caption}");
    let settle = html.find("Settling times. Paired").expect("the paired settle caption");
    assert!(html[settle..settle + 600].contains("never settled"));

    // manifest.json's provenance (issue 17): the command line, the commit this binary was
    // built from (git, when the repository is a checkout), the CPU (/proc/cpuinfo), and a
    // SHA-256 of every file, recomputed here with sha256sum.
    let m: serde_json::Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    let p = &m["provenance"];
    assert_eq!(p["command_line"], want.as_str(), "{p}");
    let head = Command::new("git").args(["rev-parse", "HEAD"]).current_dir(repo()).output();
    if let Some(h) = head.ok().filter(|h| h.status.success()) {
        // The binary was built from this checkout's HEAD (cargo reruns the build script
        // when HEAD moves).
        assert_eq!(p["git_commit"], String::from_utf8_lossy(&h.stdout).trim(), "{p}");
    }
    if let Ok(info) = std::fs::read_to_string("/proc/cpuinfo") {
        let model = info.lines().find(|l| l.starts_with("model name")).map(|l| l.split_once(':').unwrap().1.trim());
        assert_eq!(p["cpu_model"].as_str(), model, "{p}");
    }
    let files: Vec<&str> = m["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    let sums = m["sha256"].as_object().unwrap();
    assert_eq!(sums.len(), files.len() - 1, "every file but manifest.json");
    for (file, sum) in sums {
        let o = Command::new("sha256sum").arg(out.join(file)).output().expect("sha256sum (coreutils)");
        assert_eq!(String::from_utf8_lossy(&o.stdout).split_whitespace().next(), sum.as_str(), "{file}");
    }
}
