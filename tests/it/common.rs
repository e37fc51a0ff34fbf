use prox_mc::config::{self, Campaign};
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn campaign(name: &str) -> Campaign {
    config::load(&repo().join("campaigns").join(name)).expect("shipped campaign is valid")
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}
