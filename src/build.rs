//! Build script: records the git commit prox-mc is built from, for the provenance of
//! manifest.json (`PROX_MC_GIT_COMMIT`; unset when not built from a git checkout or when
//! git is not installed, and manifest.json then says null).
//!
//! It reruns when HEAD moves: `.git/HEAD` changes on a checkout of another branch, and
//! the file of the branch HEAD names (or `.git/packed-refs`) changes on a commit.

use std::path::Path;
use std::process::Command;

fn main() {
    let git = Path::new(".git");
    if git.is_dir() {
        println!("cargo:rerun-if-changed=.git/HEAD");
        println!("cargo:rerun-if-changed=.git/packed-refs");
        if let Ok(head) = std::fs::read_to_string(git.join("HEAD"))
            && let Some(branch) = head.trim().strip_prefix("ref: ")
        {
            println!("cargo:rerun-if-changed=.git/{branch}");
        }
    } else {
        println!("cargo:rerun-if-changed=src/build.rs");
    }
    let commit = Command::new("git")
        .args(["rev-parse", "--verify", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| s.len() == 40 && s.chars().all(|c| c.is_ascii_hexdigit()));
    if let Some(commit) = commit {
        println!("cargo:rustc-env=PROX_MC_GIT_COMMIT={commit}");
    }
}
