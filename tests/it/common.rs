use polars::prelude::*;
use prox_mc::campaign::Campaign;
use prox_mc::config;
use prox_mc::scenario::Scenario;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::process::Output;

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

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Replace `from` (which must occur) by `to` in `text`.
pub fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the campaign text lacks {from:?}");
    text.replacen(from, to, 1)
}

/// ci_smoke with a 1 s horizon: the same draws, for tests that need the scenarios, the
/// statuses or the file layout but not 40 s of flight.
pub fn short_smoke(text: &str) -> String {
    let text = edit(text, "horizon_s: 40.0", "horizon_s: 1.0");
    edit(&text, "final_window_s: 10.0", "final_window_s: 0.5")
}

pub fn read_parquet(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap()).finish().unwrap()
}

pub fn f64s(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
    let c = df.column(name).unwrap().cast(&DataType::Float64).unwrap();
    c.f64().unwrap().iter().collect()
}

pub fn strs(df: &DataFrame, name: &str) -> Vec<Option<String>> {
    df.column(name).unwrap().str().unwrap().iter().map(|s| s.map(String::from)).collect()
}

pub fn texts(df: &DataFrame, name: &str) -> Vec<String> {
    strs(df, name).into_iter().map(|s| s.unwrap_or_else(|| panic!("null in {name}"))).collect()
}

pub fn u64s(df: &DataFrame, name: &str) -> Vec<u64> {
    df.column(name).unwrap().u64().unwrap().iter().map(|v| v.unwrap()).collect()
}

pub fn smoke_text() -> String {
    read(&smoke_file())
}

pub fn smoke_file() -> PathBuf {
    repo().join("campaigns/ci_smoke.yaml")
}

/// Quantile `p` of sorted values by linear interpolation between order statistics at
/// `h = (n - 1) p` (numpy's default, type 7). A value next to `+inf` interpolates to `+inf`.
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let i = h.floor() as usize;
    let frac = h - i as f64;
    let lo = sorted[i];
    if frac == 0.0 || i + 1 == sorted.len() {
        return Some(lo);
    }
    let hi = sorted[i + 1];
    Some(if hi == lo { lo } else { lo + frac * (hi - lo) })
}

pub fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}
