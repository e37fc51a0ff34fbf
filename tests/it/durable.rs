//! Overnight-proof campaigns: `kill -9` then `--resume`, SIGTERM, a changed campaign
//! refused on resume, and `--shard K/N` with `merge`, each compared with an uninterrupted
//! single-machine run.

use super::common::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub(super) fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_prox-mc"))
}

/// ci_smoke with a 2 s horizon: about a millisecond per run, so a campaign of a few
/// thousand runs lasts seconds and has many chunks.
pub(super) fn campaign(dir: &Path) -> PathBuf {
    let text = edit(&smoke_text(), "horizon_s: 40.0", "horizon_s: 2.0");
    let text = edit(&text, "final_window_s: 10.0", "final_window_s: 0.5");
    let file = dir.join("c.yaml");
    std::fs::write(&file, text).unwrap();
    file
}

pub(super) fn run(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    bin().args(&args).output().unwrap()
}

pub(super) fn spawn(file: &Path, out: &Path, runs: &str) -> Child {
    bin()
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--runs", runs])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until part `k` of runs.parquet exists (the campaign is part-way through).
pub(super) fn wait_for_part(out: &Path, k: usize, child: &mut Child) {
    let part = out.join(".runs.parquet.parts").join(format!("part-{k:06}.parquet"));
    let t0 = Instant::now();
    while !part.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the campaign ended before part {k}");
        assert!(t0.elapsed() < Duration::from_secs(120), "part {k} never appeared");
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub(super) fn gated(o: &Output) {
    assert!(matches!(o.status.code(), Some(0 | 1)), "exit {:?}\n{}\n{}", o.status.code(), stdout(o), stderr(o));
}

/// The outputs that must not depend on how the campaign was flown: runs.parquet byte for
/// byte, summary.parquet and paired.parquet value for value, and the manifest's campaign
/// identity and counts.
pub(super) fn assert_same_results(a: &Path, b: &Path) {
    assert!(
        std::fs::read(a.join("runs.parquet")).unwrap() == std::fs::read(b.join("runs.parquet")).unwrap(),
        "runs.parquet differs"
    );
    for f in ["summary.parquet", "paired.parquet"] {
        let (x, y) = (read_parquet(&a.join(f)), read_parquet(&b.join(f)));
        assert!(x.equals_missing(&y), "{f} differs:\n{x}\n{y}");
    }
    let (ma, mb): (serde_json::Value, serde_json::Value) = (
        serde_json::from_str(&read(&a.join("manifest.json"))).unwrap(),
        serde_json::from_str(&read(&b.join("manifest.json"))).unwrap(),
    );
    for key in [
        "state",
        "campaign_hash",
        "campaign",
        "runs",
        "seed",
        "run_range",
        "complete_runs",
        "status_counts",
        "files",
        "gates_passed",
    ] {
        assert_eq!(ma[key], mb[key], "manifest {key}");
    }
    for dir in [a, b] {
        assert!(!dir.join(".runs.parquet.parts").exists(), "{}: parts left behind", dir.display());
    }
}

/// Oracle: a campaign killed with SIGKILL part-way through, then resumed, gives the
/// results of an uninterrupted run; it kept the complete chunks and flew only the rest.
#[test]
fn kill_9_then_resume_equals_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let (killed, whole) = (tmp.path().join("killed"), tmp.path().join("whole"));
    let mut child = spawn(&file, &killed, "3000");
    wait_for_part(&killed, 3, &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&read(&killed.join("manifest.json"))).unwrap();
    assert_eq!(manifest["state"], "in_progress");
    assert!(manifest["resume"].as_str().unwrap().contains("--resume"));
    assert!(!killed.join("runs.parquet").exists(), "no runs.parquet before the campaign is complete");

    let o = run(&file, &killed, &["--runs", "3000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("holds an interrupted campaign: continue it with --resume"), "{}", stderr(&o));
    let o = run(&file, &killed, &["--runs", "3000", "--resume"]);
    gated(&o);
    let m: serde_json::Value = serde_json::from_str(&read(&killed.join("manifest.json"))).unwrap();
    let resumed = m["resumed_runs"].as_u64().unwrap();
    // part 3 was on disk; a kill between its rename and the ledger's save leaves it
    // unrecorded, and the resume sets it aside and flies it again
    assert!(resumed >= 3 * 256 && resumed.is_multiple_of(256), "resumed {resumed} runs");
    gated(&run(&file, &whole, &["--runs", "3000"]));
    assert_same_results(&killed, &whole);
}

/// SIGTERM, twice: the campaign stops, keeps what is complete, says how to resume and
/// exits 5; a resume against a changed campaign is refused with both hashes; the right
/// resume is itself interrupted and resumed again; the result equals an uninterrupted run.
#[test]
fn sigterm_twice_with_resumes_equals_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let (stopped, whole) = (tmp.path().join("stopped"), tmp.path().join("whole"));
    let term = |child: Child| {
        let pid = child.id().to_string();
        assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
        child.wait_with_output().unwrap()
    };
    let mut child = spawn(&file, &stopped, "3000");
    wait_for_part(&stopped, 1, &mut child);
    let o = term(child);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("interrupted:") && err.contains("runs are complete and kept"), "{err}");
    assert!(err.contains(&format!("--resume --out {}", stopped.display())) && err.contains("--runs 3000"), "{err}");

    let o = run(&file, &stopped, &["--runs", "3000", "--seed", "7", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("the campaign changed: its hash is"), "{}", stderr(&o));

    // the resume is interrupted in turn, later on
    let mut child = bin()
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            stopped.to_str().unwrap(),
            "--quiet",
            "--runs",
            "3000",
            "--resume",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_part(&stopped, 5, &mut child);
    let o = term(child);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    gated(&run(&file, &stopped, &["--runs", "3000", "--resume"]));
    gated(&run(&file, &whole, &["--runs", "3000"]));
    assert_same_results(&stopped, &whole);

    // --resume of the complete campaign does nothing; of another campaign, refuses
    let before = std::fs::read(stopped.join("manifest.json")).unwrap();
    let o = run(&file, &stopped, &["--runs", "3000", "--resume"]);
    gated(&o);
    assert!(stdout(&o).contains("complete; nothing to resume"), "{}", stdout(&o));
    assert_eq!(std::fs::read(stopped.join("manifest.json")).unwrap(), before);
    let o = run(&file, &stopped, &["--runs", "3000", "--seed", "7", "--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("holds a finished campaign with hash"), "{}", stderr(&o));
}

/// `--resume` where nothing was started starts the campaign (a scheduler's first attempt
/// and its retries run one command); a shard count above the chunk count is refused.
#[test]
fn resume_of_nothing_starts_and_too_many_shards_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let out = tmp.path().join("new");
    gated(&run(&file, &out, &["--runs", "300", "--resume"]));
    assert!(out.join("runs.parquet").exists());
    let o = run(&file, &tmp.path().join("s"), &["--runs", "300", "--shard", "0/3"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--shard 0/3: the campaign has only 2 chunks of 256 runs, so N must be at most 2"),
        "{}",
        stderr(&o)
    );
    assert!(!tmp.path().join("s").exists());
}

/// Oracle: three shards merged equal a single-machine run. The shard arithmetic covers
/// every chunk once; merge refuses a missing, a repeated and a foreign shard.
#[test]
fn three_shards_merged_equal_a_single_run() {
    use prox_mc::campaign::{Shard, chunk_count, chunk_runs};
    // the arithmetic: contiguous, disjoint, covering, for many sizes
    for runs in [1u64, 255, 256, 257, 1000, 3000, 70_001] {
        for n in 1..=5 {
            let mut next = 0;
            for k in 0..n {
                let r = chunk_runs(&Shard { k, n }.chunks(chunk_count(runs)), runs);
                assert_eq!(r.start, next, "runs {runs}, shard {k}/{n}");
                next = r.end;
            }
            assert_eq!(next, runs);
        }
    }
    assert!(Shard::parse("3/3").is_err() && Shard::parse("1/0").is_err() && Shard::parse("x").is_err());

    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let shard = |k: u64| tmp.path().join(format!("s{k}"));
    for k in 0..3 {
        gated(&run(&file, &shard(k), &["--runs", "1000", "--shard", &format!("{k}/3")]));
        let m: serde_json::Value = serde_json::from_str(&read(&shard(k).join("manifest.json"))).unwrap();
        assert_eq!(m["shard"], serde_json::json!({"k": k, "n": 3}));
    }
    let merged = tmp.path().join("merged");
    let dirs: Vec<String> = [2, 0, 1].iter().map(|&k| shard(k).display().to_string()).collect();
    let merge = |dirs: &[&str], out: &Path| {
        let mut args = vec!["merge"];
        args.extend_from_slice(dirs);
        args.extend(["--out", out.to_str().unwrap()]);
        bin().args(&args).output().unwrap()
    };
    let d: Vec<&str> = dirs.iter().map(String::as_str).collect();
    gated(&merge(&d, &merged));
    let whole = tmp.path().join("whole");
    gated(&run(&file, &whole, &["--runs", "1000"]));
    assert_same_results(&merged, &whole);

    let refused = |dirs: &[&str], needle: &str| {
        let o = merge(dirs, &tmp.path().join("refused"));
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{needle:?} not in {}", stderr(&o));
        assert!(!tmp.path().join("refused").exists());
    };
    refused(&[d[1], d[2]], "are in no shard");
    refused(&[d[0], d[1], d[2], d[1]], "also in another shard");
    let other = tmp.path().join("other");
    gated(&run(&file, &other, &["--runs", "1000", "--seed", "9", "--shard", "2/3"]));
    refused(&[d[1], d[2], other.to_str().unwrap()], "comes from campaign hash");
    // a shard whose runs.parquet is not what its manifest says (swapped by hand)
    std::fs::copy(shard(1).join("runs.parquet"), shard(2).join("runs.parquet")).unwrap();
    refused(&[d[0], d[1], d[2]], "its runs.parquet is not the one its manifest.json recorded");
}

/// The Slurm array script, run locally as three array tasks (the environment Slurm
/// would set), then merged: equal to a single run. A second pass resumes nothing and
/// still exits 0. The Kubernetes Indexed Job parses and shards by its completion index.
#[test]
fn the_slurm_script_shards_and_merges_and_the_k8s_job_is_indexed() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let text = edit(&read(&file), "runs: 8 ", "runs: 700 ");
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("sharded");
    for k in 0..3 {
        let o = Command::new("bash")
            .arg(repo().join("deploy/slurm/campaign.sbatch"))
            .envs([
                ("SLURM_ARRAY_TASK_ID", k.to_string()),
                ("SLURM_ARRAY_TASK_COUNT", "3".to_string()),
                ("SLURM_CPUS_PER_TASK", "2".to_string()),
                ("CAMPAIGN", file.display().to_string()),
                ("OUT", out.display().to_string()),
                ("PROX_MC", env!("CARGO_BIN_EXE_prox-mc").to_string()),
            ])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "task {k}: {}", stderr(&o));
        assert!(out.join(format!("shard-{k}-of-3/runs.parquet")).exists());
    }
    // a requeued task whose shard is complete exits 0 at once
    let o = Command::new("bash")
        .arg(repo().join("deploy/slurm/campaign.sbatch"))
        .envs([
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("OUT", out.to_str().unwrap()),
            ("CAMPAIGN", file.to_str().unwrap()),
            ("PROX_MC", env!("CARGO_BIN_EXE_prox-mc")),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("complete; nothing to resume"), "{}", stdout(&o));
    let merged = tmp.path().join("merged");
    let shards: Vec<String> = (0..3).map(|k| out.join(format!("shard-{k}-of-3")).display().to_string()).collect();
    let mut args = vec!["merge".to_string()];
    args.extend(shards);
    args.extend(["--out".into(), merged.display().to_string()]);
    gated(&bin().args(&args).output().unwrap());
    let whole = tmp.path().join("whole");
    gated(&run(&file, &whole, &[]));
    assert_same_results(&merged, &whole);

    let job: serde_json::Value = serde_saphyr::from_str(&read(&repo().join("deploy/k8s/indexed-job.yaml"))).unwrap();
    assert_eq!(job["kind"], "Job");
    assert_eq!(job["spec"]["completionMode"], "Indexed");
    let script = job["spec"]["template"]["spec"]["containers"][0]["args"][0].as_str().unwrap();
    assert!(
        script.contains("JOB_COMPLETION_INDEX") && script.contains("--shard \"$k/$n\"") && script.contains("--resume")
    );
    assert!(script.contains(&format!("n={}", job["spec"]["completions"])), "n matches completions");
}

/// `--hive` writes runs/controller=*/part-*.parquet: per controller, the parts hold
/// exactly that controller's rows of runs.parquet, in order, without the `controller`
/// column. A later run without --hive under --force removes the stale copy.
#[test]
fn hive_partitioned_runs_hold_each_controllers_rows() {
    use polars::prelude::*;
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let out = tmp.path().join("out");
    gated(&run(&file, &out, &["--runs", "600", "--hive"]));
    let runs = read_parquet(&out.join("runs.parquet"));
    for controller in ["aft", "pd_hinf"] {
        let dir = out.join("runs").join(format!("controller={controller}"));
        let mut parts: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        parts.sort();
        assert_eq!(parts.len(), 3, "600 runs are 3 chunks");
        let mut all: Option<DataFrame> = None;
        for p in &parts {
            let df = read_parquet(p);
            all = Some(match all {
                None => df,
                Some(a) => a.vstack(&df).unwrap(),
            });
        }
        let mask = runs.column("controller").unwrap().str().unwrap().equal(controller);
        let want = runs.filter(&mask).unwrap().drop("controller").unwrap();
        assert!(all.unwrap().equals_missing(&want), "{controller}");
    }
    let manifest: serde_json::Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    assert!(manifest["files"].as_array().unwrap().contains(&serde_json::json!("runs")));
    gated(&run(&file, &out, &["--runs", "600", "--force"]));
    assert!(!out.join("runs").exists(), "the stale Hive copy is removed");
}

/// The manifest versioning rule: a directory whose manifest.json has another
/// `manifest_version` (or none, as an older prox-mc wrote it) is refused by `--resume` and
/// by `merge` with exit 2, a message naming the version, and nothing written; it is never
/// misread. An unknown field is refused too.
#[test]
fn a_manifest_of_another_version_is_refused_not_misread() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let done = tmp.path().join("done");
    gated(&run(&file, &done, &["--runs", "300"]));
    let manifest = read(&done.join("manifest.json"));
    let m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    assert_eq!(m["manifest_version"], prox_mc::output::manifest::MANIFEST_VERSION);
    type Edit<'a> = &'a dyn Fn(&mut serde_json::Map<String, serde_json::Value>);
    let rewrite = |edit: Edit| {
        let mut m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
        edit(m.as_object_mut().unwrap());
        std::fs::write(done.join("manifest.json"), serde_json::to_string_pretty(&m).unwrap()).unwrap();
    };
    let cases: [(&str, Edit); 3] = [
        ("has no manifest_version", &|m| {
            m.remove("manifest_version");
        }),
        ("has manifest version 1", &|m| {
            m.insert("manifest_version".into(), 1.into());
        }),
        ("unknown field `extra`", &|m| {
            m.insert("extra".into(), true.into());
        }),
    ];
    for (needle, edit) in cases {
        rewrite(edit);
        let o = run(&file, &done, &["--runs", "300", "--resume"]);
        assert_eq!(o.status.code(), Some(2), "{needle}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{needle:?} not in {}", stderr(&o));
        let merged = tmp.path().join("merged");
        let o = bin().args(["merge", done.to_str().unwrap(), "--out", merged.to_str().unwrap()]).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{needle}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{needle:?} not in {}", stderr(&o));
        assert!(!merged.exists(), "merge wrote into {}", merged.display());
    }
}
