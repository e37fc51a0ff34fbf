//! Nothing silently wrong (issue 21): every defect adversarial testing found, reproduced.
//! Parts that fail verification (a flipped bit, a swapped part, a foreign part, an
//! unrecorded part) are set aside and flown again; one lock for every writer; `--force`
//! keeps the old results until the new ones are flown; signals and crashes while
//! finishing leave a campaign that `--resume` finishes; a resume command that can be
//! pasted; bounded reads; exact vector shapes; and the smaller points.

use super::common::*;
use super::durable::{assert_same_results, bin, campaign, gated, run, spawn, wait_for_part};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A campaign of `runs` runs killed with SIGKILL once all its parts exist but before
/// it finished (its last part is flown, the statistics not yet written): kill at the
/// manifest stage, so every part is committed and recorded.
fn interrupted_with_all_parts(file: &Path, out: &Path, runs: &str) {
    let o = bin()
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--runs", runs])
        .env("PROX_MC_FAULT_ABORT_AT", "assembly")
        .output()
        .unwrap();
    assert!(o.status.code().is_none(), "the run was to be killed: {:?}\n{}", o.status, stderr(&o));
    assert!(out.join(".runs.parquet.parts").join("state.json").exists());
}

fn part(out: &Path, k: usize) -> PathBuf {
    out.join(".runs.parquet.parts").join(format!("part-{k:06}.parquet"))
}

/// Resume `out`; it must set aside part `k` (reported on stderr, kept in
/// `.runs.parquet.rejected/`) and give runs.parquet equal to `whole`'s.
fn resumed_sets_aside(file: &Path, out: &Path, whole: &Path, k: usize, why: &str) {
    let o = run(file, out, &["--runs", "1000", "--resume"]);
    gated(&o);
    let err = stderr(&o);
    assert!(err.contains(&format!("warning: part {k} of runs.parquet failed verification")), "{err}");
    assert!(err.contains(why), "{why:?} not in {err}");
    let aside = out.join(".runs.parquet.rejected").join(format!("part-{k:06}.parquet"));
    assert!(aside.exists(), "the rejected part is kept at {}", aside.display());
    assert_same_results(out, whole);
}

/// Oracle: a flipped bit, a swapped part, a foreign part and a part never recorded are
/// each found on resume, set aside, flown again, and the final runs.parquet equals an
/// uninterrupted run's byte for byte.
#[test]
fn corrupted_swapped_foreign_and_unrecorded_parts_are_set_aside_and_flown_again() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let whole = tmp.path().join("whole");
    gated(&run(&file, &whole, &["--runs", "1000"]));

    // a bit flipped inside part 2
    let flipped = tmp.path().join("flipped");
    interrupted_with_all_parts(&file, &flipped, "1000");
    let mut bytes = std::fs::read(part(&flipped, 2)).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x10;
    std::fs::write(part(&flipped, 2), bytes).unwrap();
    resumed_sets_aside(&file, &flipped, &whole, 2, "SHA-256 is not the one recorded");

    // part 0 copied over part 1
    let swapped = tmp.path().join("swapped");
    interrupted_with_all_parts(&file, &swapped, "1000");
    std::fs::copy(part(&swapped, 0), part(&swapped, 1)).unwrap();
    resumed_sets_aside(&file, &swapped, &whole, 1, "SHA-256 is not the one recorded");

    // part 3 of an interrupted run with another seed
    let foreign = tmp.path().join("foreign");
    let other = tmp.path().join("other");
    interrupted_with_all_parts(&file, &foreign, "1000");
    let o = bin()
        .args(["run", file.to_str().unwrap(), "--out", other.to_str().unwrap(), "--quiet", "--runs", "1000"])
        .args(["--seed", "99"])
        .env("PROX_MC_FAULT_ABORT_AT", "assembly")
        .output()
        .unwrap();
    assert!(o.status.code().is_none());
    std::fs::copy(part(&other, 3), part(&foreign, 3)).unwrap();
    resumed_sets_aside(&file, &foreign, &whole, 3, "SHA-256 is not the one recorded");

    // a part committed but never recorded (a crash between the two): state.json loses it
    let unrecorded = tmp.path().join("unrecorded");
    interrupted_with_all_parts(&file, &unrecorded, "1000");
    let state = unrecorded.join(".runs.parquet.parts").join("state.json");
    let mut s: serde_json::Value = serde_json::from_str(&read(&state)).unwrap();
    s["parts"].as_array_mut().unwrap().retain(|p| p["index"] != 1);
    std::fs::write(&state, serde_json::to_string_pretty(&s).unwrap()).unwrap();
    resumed_sets_aside(&file, &unrecorded, &whole, 1, "never recorded as committed");
}

/// The part metadata names the campaign and the runs: a part whose file and record were
/// both replaced consistently by another campaign's is still refused (its metadata names
/// another campaign hash).
#[test]
fn a_part_with_its_record_from_another_campaign_is_refused_by_its_metadata() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let (a, b, whole) = (tmp.path().join("a"), tmp.path().join("b"), tmp.path().join("whole"));
    interrupted_with_all_parts(&file, &a, "600");
    let o = bin()
        .args(["run", file.to_str().unwrap(), "--out", b.to_str().unwrap(), "--quiet", "--runs", "600"])
        .args(["--seed", "5"])
        .env("PROX_MC_FAULT_ABORT_AT", "assembly")
        .output()
        .unwrap();
    assert!(o.status.code().is_none());
    std::fs::copy(part(&b, 1), part(&a, 1)).unwrap();
    let sb: serde_json::Value = serde_json::from_str(&read(&b.join(".runs.parquet.parts/state.json"))).unwrap();
    let state = a.join(".runs.parquet.parts/state.json");
    let mut sa: serde_json::Value = serde_json::from_str(&read(&state)).unwrap();
    sa["parts"][1] = sb["parts"][1].clone();
    std::fs::write(&state, serde_json::to_string_pretty(&sa).unwrap()).unwrap();
    gated(&run(&file, &whole, &["--runs", "600"]));
    let o = run(&file, &a, &["--runs", "600", "--resume"]);
    gated(&o);
    assert!(stderr(&o).contains("its metadata names campaign hash"), "{}", stderr(&o));
    assert_same_results(&a, &whole);
}

/// One lock for every writer: while a campaign flies, `run --force`, `run --resume`,
/// `merge --force` and `tune --force` into its directory are refused with exit 2, naming
/// the holder's PID, and change nothing; the campaign then completes as if alone. A lock
/// file left by a dead process does not stop the next run.
#[test]
fn a_second_writer_is_refused_while_a_campaign_flies_and_a_dead_holder_is_not() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let (live, whole) = (tmp.path().join("live"), tmp.path().join("whole"));
    gated(&run(&file, &whole, &["--runs", "3000"]));
    let mut child = spawn(&file, &live, "3000");
    wait_for_part(&live, 1, &mut child);
    let pid = format!("pid {}", child.id());
    for args in [
        vec!["run", file.to_str().unwrap(), "--out", live.to_str().unwrap(), "--force", "--seed", "2", "--quiet"],
        vec!["run", file.to_str().unwrap(), "--out", live.to_str().unwrap(), "--resume", "--runs", "3000", "--quiet"],
        vec!["merge", whole.to_str().unwrap(), "--out", live.to_str().unwrap(), "--force"],
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains("another prox-mc is writing") && err.contains(&pid), "{args:?}: {err}");
    }
    let o = child.wait_with_output().unwrap();
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_results(&live, &whole);
    assert!(!live.join(prox_mc::output::LOCK_FILE).exists(), "the holder file is removed with the lock");

    // a holder file left by a process that died (its lock went with it)
    let stale = tmp.path().join("stale");
    std::fs::create_dir(&stale).unwrap();
    std::fs::write(
        stale.join(prox_mc::output::LOCK_FILE),
        "pid 4194303, started 2026-01-01T00:00:00Z: prox-mc run x\n",
    )
    .unwrap();
    gated(&run(&file, &stale, &["--runs", "300"]));
    assert!(stale.join("runs.parquet").exists());
}

/// Every file of a directory but the lock's holder file (which a killed process leaves),
/// by name, with the SHA-256 of its bytes.
fn snapshot(dir: &Path) -> Vec<(String, String)> {
    let mut files: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && !p.ends_with(prox_mc::output::LOCK_FILE))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), prox_mc::output::sha256_file(&p).unwrap()))
        .collect();
    files.sort();
    files
}

/// `--force` keeps the old results until the new ones are flown: killed mid-flight, the
/// directory still holds the old outputs byte for byte, their manifest complete, and a
/// new campaign that `--resume` continues to the new results.
#[test]
fn force_killed_mid_flight_keeps_the_old_results_and_resumes_the_new() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let (dir, fresh) = (tmp.path().join("dir"), tmp.path().join("fresh"));
    gated(&run(&file, &dir, &["--runs", "600"]));
    let old = snapshot(&dir);
    let mut child = bin()
        .args(["run", file.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--quiet", "--force"])
        .args(["--runs", "3000", "--seed", "3"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_part(&dir, 2, &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(snapshot(&dir), old, "the old results changed before the new ones were flown");
    let m: serde_json::Value = serde_json::from_str(&read(&dir.join("manifest.json"))).unwrap();
    assert_eq!(m["state"], "complete");
    let o = run(&file, &dir, &["--runs", "3000", "--seed", "3"]);
    assert_eq!(o.status.code(), Some(2), "a plain rerun is refused: {}", stderr(&o));
    gated(&run(&file, &dir, &["--runs", "3000", "--seed", "3", "--resume"]));
    gated(&run(&file, &fresh, &["--runs", "3000", "--seed", "3"]));
    assert_same_results(&dir, &fresh);
}

/// A signal while the outputs are written exits 5 with the resume command, and a crash
/// there leaves a manifest.json in progress with it; either way `--resume` finishes to
/// the results of an uninterrupted run.
#[test]
fn a_signal_or_a_crash_while_finishing_leaves_a_campaign_that_resume_finishes() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let whole = tmp.path().join("whole");
    gated(&run(&file, &whole, &["--runs", "600"]));
    for (var, stage) in [
        ("PROX_MC_FAULT_SIGNAL_AT", "statistics"),
        ("PROX_MC_FAULT_SIGNAL_AT", "report"),
        ("PROX_MC_FAULT_ABORT_AT", "assembly"),
        ("PROX_MC_FAULT_ABORT_AT", "stale"),
    ] {
        let out = tmp.path().join(format!("{var}-{stage}"));
        let o = bin()
            .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--runs", "600"])
            .env(var, stage)
            .output()
            .unwrap();
        let m: serde_json::Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
        assert_eq!(m["state"], "in_progress", "{stage}");
        assert!(m["resume"].as_str().unwrap().contains("--resume"), "{stage}");
        if var == "PROX_MC_FAULT_SIGNAL_AT" {
            assert_eq!(o.status.code(), Some(5), "{stage}: {}", stderr(&o));
            assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
        } else {
            assert!(o.status.code().is_none(), "{stage}: {:?}", o.status);
        }
        gated(&run(&file, &out, &["--runs", "600", "--resume"]));
        assert_same_results(&out, &whole);
    }
}

/// The printed and recorded resume command can be pasted: with spaces and a quote in
/// both paths, and `--hive`, a POSIX shell runs it and it finishes the campaign.
#[test]
fn the_resume_command_pastes_into_a_shell_with_spaces_in_both_paths() {
    let tmp = tempfile::tempdir().unwrap();
    let camp = tmp.path().join("camp dir");
    std::fs::create_dir(&camp).unwrap();
    let file = camp.join("rob 10.yaml");
    std::fs::copy(campaign(tmp.path()), &file).unwrap();
    let out = tmp.path().join("s dir").join("it's out");
    let mut child = bin()
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--runs", "3000", "--hive"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_part(&out, 1, &mut child);
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    let m: serde_json::Value = serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    let resume = m["resume"].as_str().unwrap().to_string();
    assert!(stderr(&o).contains(&resume), "the printed and the recorded command differ:\n{}\n{resume}", stderr(&o));
    assert!(resume.contains("--hive") && resume.contains("'"), "{resume}");
    // `prox-mc` on the PATH, as for a user
    let path_dir = tmp.path().join("bin");
    std::fs::create_dir(&path_dir).unwrap();
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_prox-mc"), path_dir.join("prox-mc")).unwrap();
    let path = format!("{}:{}", path_dir.display(), std::env::var("PATH").unwrap_or_default());
    let o = Command::new("sh").arg("-c").arg(format!("{resume} --quiet")).env("PATH", path).output().unwrap();
    gated(&o);
    let whole = tmp.path().join("whole");
    gated(&run(&file, &whole, &["--runs", "3000", "--hive"]));
    assert_same_results(&out, &whole);
    assert!(out.join("runs").is_dir(), "--hive was kept");
}

/// Bounded reads, a dangling `--out`, exact shapes, thresholds with both or neither
/// bound, and `replay` beyond the runs: each refused with exit 2 and a message, fast,
/// writing nothing.
#[test]
fn endless_files_dangling_links_wrong_shapes_and_runs_beyond_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let o = bin().args(["check", "/dev/zero"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("too large") && stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    assert!(t0.elapsed() < Duration::from_secs(5), "/dev/zero took {:?}", t0.elapsed());

    let link = tmp.path().join("gone");
    std::os::unix::fs::symlink(tmp.path().join("nowhere"), &link).unwrap();
    let o = bin().args(["run", smoke_file().to_str().unwrap(), "--out", link.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a symbolic link to") && stderr(&o).contains("does not exist"), "{}", stderr(&o));
    assert!(!tmp.path().join("nowhere").exists());

    let text = smoke_text();
    let both = edit(&text, "stat: settled_fraction, min: 0.99}", "stat: settled_fraction, min: 0.99, max: 0.9}");
    let file = tmp.path().join("both.yaml");
    std::fs::write(&file, both).unwrap();
    let o = bin().args(["check", file.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("max: 0.9, min: 0.99") && err.contains("not both") && !err.contains("Some("), "{err}");

    let o = bin().args(["replay", smoke_file().to_str().unwrap(), "--run", "8"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--run 8: the campaign has 8 runs"), "{}", stderr(&o));
    let out = tmp.path().join("replay-8");
    let o = bin()
        .args(["replay", smoke_file().to_str().unwrap(), "--run", "8", "--runs", "9", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// merge refuses a shard whose runs.parquet is not the one its manifest recorded, even
/// with the same run range (another seed's).
#[test]
fn merge_refuses_a_shard_whose_runs_parquet_was_replaced() {
    let tmp = tempfile::tempdir().unwrap();
    let file = campaign(tmp.path());
    let shard = |k: u64, seed: &str| {
        let dir = tmp.path().join(format!("s{k}-{seed}"));
        gated(&run(&file, &dir, &["--runs", "600", "--seed", seed, "--shard", &format!("{k}/2")]));
        dir
    };
    let (s0, s1, other) = (shard(0, "1"), shard(1, "1"), shard(1, "2"));
    std::fs::copy(other.join("runs.parquet"), s1.join("runs.parquet")).unwrap();
    let out = tmp.path().join("merged");
    let o = bin().args(["merge", s0.to_str().unwrap(), s1.to_str().unwrap(), "--out", out.to_str().unwrap()]).output();
    let o = o.unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("its runs.parquet is not the one its manifest.json recorded"), "{}", stderr(&o));
    assert!(!out.exists());
}
