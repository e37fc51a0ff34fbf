use prox_mc::config::{self, Campaign};
use prox_mc::scenario::Scenario;
use std::ops::Deref;
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A shipped campaign with its nominal scenario.
pub struct Loaded {
    pub campaign: Campaign,
    pub scenario: Scenario,
}

impl Deref for Loaded {
    type Target = Campaign;
    fn deref(&self) -> &Campaign {
        &self.campaign
    }
}

pub fn campaign(name: &str) -> Loaded {
    let campaign = config::load(&repo().join("campaigns").join(name)).expect("shipped campaign is valid");
    let scenario = campaign.nominal().expect("the campaign has a nominal scenario");
    Loaded { campaign, scenario }
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}
