//! Hardened input: every file of `tests/corpus/` (listed in `expected.tsv` with a
//! substring its error must contain) makes `run` and `check` exit 2 within a second, name
//! the problem, not panic, and write nothing.

use super::common::*;
use std::process::Command;
use std::time::{Duration, Instant};

fn prox_mc(args: &[&str]) -> (std::process::Output, Duration) {
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_prox-mc")).args(args).output().unwrap();
    (o, t0.elapsed())
}

/// The (file, substring of its error) pairs of a corpus's `expected.tsv`.
fn listed_cases(list: &str) -> Vec<(&str, &str)> {
    list.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()).map(|l| l.split_once('\t').unwrap()).collect()
}

/// `prox-mc args` (command first) refuses corpus file `name`: exit 2 within a second, with
/// `needle` in its error, no panic, and nothing at `out`.
fn assert_refused_fast(args: &[&str], name: &str, needle: &str, out: &std::path::Path) {
    let cmd = args[0];
    let (o, took) = prox_mc(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{cmd} {name}: exit {:?}\n{err}", o.status.code());
    assert!(err.contains(needle), "{cmd} {name}: {needle:?} not in\n{err}");
    assert!(!err.contains("panicked"), "{cmd} {name} panicked:\n{err}");
    assert!(took < Duration::from_secs(1), "{cmd} {name} took {took:?}");
    assert!(!out.exists(), "{cmd} {name} wrote {}", out.display());
}

#[test]
fn every_malformed_input_exits_2_fast_with_a_message_and_writes_nothing() {
    let corpus = repo().join("tests/corpus");
    let list = read(&corpus.join("expected.tsv"));
    let cases = listed_cases(&list);
    assert!(cases.len() >= 30, "the corpus has {} inputs", cases.len());
    let tmp = tempfile::tempdir().unwrap();
    for (name, needle) in cases {
        let file = corpus.join(name);
        assert!(file.exists(), "{name} is listed but missing");
        let out = tmp.path().join(name);
        for cmd in ["run", "check", "sim"] {
            let mut args = vec![cmd, file.to_str().unwrap()];
            if cmd != "check" {
                args.extend(["--out", out.to_str().unwrap()]);
            }
            if cmd == "run" {
                args.push("--quiet");
            }
            assert_refused_fast(&args, name, needle, &out);
        }
    }
}

#[test]
fn an_oversized_file_and_an_output_path_that_is_a_file_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.yaml");
    std::fs::write(&big, format!("# {}\n", "x".repeat(5 << 20))).unwrap();
    for cmd in ["run", "check", "sim"] {
        let (o, took) = prox_mc(&[cmd, big.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{cmd}");
        assert!(stderr(&o).contains("the limit is 4194304 bytes"), "{cmd}: {}", stderr(&o));
        assert!(took < Duration::from_secs(1));
    }

    let file_out = tmp.path().join("a-file");
    std::fs::write(&file_out, "keep me").unwrap();
    let smoke = smoke_file();
    let paper = repo().join("campaigns/paper_case1.yaml");
    for (cmd, f) in [("run", &smoke), ("sim", &paper)] {
        let (o, _) = prox_mc(&[cmd, f.to_str().unwrap(), "--out", file_out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", stderr(&o));
        assert!(stderr(&o).contains("exists and is not a directory"), "{cmd}: {}", stderr(&o));
        assert_eq!(read(&file_out), "keep me");
    }
}

/// Every tune file of `tests/corpus_tune/` (listed in its `expected.tsv` with a substring
/// its error must contain) makes `check` and `tune` exit 2 within a second, name the field
/// and the rule, not panic, and write nothing (issue 19: CMA-ES bounds inverted, a
/// population below 2, a budget of no generation).
#[test]
fn every_refused_tune_file_exits_2_fast_with_its_rule_and_writes_nothing() {
    let corpus = repo().join("tests/corpus_tune");
    let list = read(&corpus.join("expected.tsv"));
    let cases = listed_cases(&list);
    assert!(cases.len() >= 3, "the tune corpus has {} inputs", cases.len());
    let listed: Vec<String> = std::fs::read_dir(&corpus)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f != "expected.tsv")
        .collect();
    assert_eq!(listed.len(), cases.len(), "every file of tests/corpus_tune/ is listed in its expected.tsv");
    let tmp = tempfile::tempdir().unwrap();
    for (name, needle) in cases {
        let file = corpus.join(name);
        assert!(file.exists(), "{name} is listed but missing");
        let out = tmp.path().join(name);
        for cmd in ["check", "tune"] {
            let mut args = vec![cmd, file.to_str().unwrap()];
            if cmd == "tune" {
                args.extend(["--out", out.to_str().unwrap(), "--quiet"]);
            }
            assert_refused_fast(&args, name, needle, &out);
        }
    }
}
