//! Tune files (`prox-mc tune`): raw serde structs (`deny_unknown_fields`, so an unknown key
//! is an error with its line and column), then validation into a [`TuneSpec`] that names
//! every problem at once, as campaign files do.

use super::raw::{RawCampaign, RawControllerName};
use super::{CampaignFile, ConfigError, FieldError, MAX_RUNS};
use crate::control::ControllerKind;
use crate::gates::{Bound, Threshold};
use crate::summary::{StatRule, stat_rules};
use crate::tune::{CmaesSearch, GainSpace, Search, StatRef, TuneSpec, linspace, logspace};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Most candidates a search may hold.
pub const MAX_CANDIDATES: u64 = 100_000;

/// A tune file as written.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawTune {
    /// name of the search; the default output directory is `results/<name>/`
    pub name: String,
    /// one line on what the search is for (report.html and the manifest)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// campaign file (relative to this file) that supplies the scenario distributions,
    /// the seed, the sim options, the bands and the base gains
    pub base: PathBuf,
    /// scenarios per candidate [default: the base campaign's runs]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<u64>,
    /// scenario seed [default: the base campaign's seed]; a held-out check sets another
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// seed of the random and Latin-hypercube draws of candidates [default: the base
    /// campaign's seed], so that changing the scenarios (`seed`, `--seed`) keeps them
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search_seed: Option<u64>,
    /// the controller whose gains are searched
    pub controller: RawControllerName,
    /// `grid`, `{random: n}` or `{latin_hypercube: n}`
    pub search: RawSearch,
    /// the searched gains, by name; the others keep the base campaign's values
    pub gains: BTreeMap<String, RawGainSpace>,
    /// fly candidates that break the Theorem 1 conditions instead of skipping them
    #[serde(default)]
    pub allow_unproven: bool,
    /// add the base campaign's gains as a candidate (a reference on the same scenarios)
    #[serde(default = "yes")]
    pub include_base: bool,
    /// weighted sum of summary statistics to minimise, `metric.stat: weight`
    pub objective: BTreeMap<String, f64>,
    /// a candidate that breaks one is infeasible
    #[serde(default)]
    pub constraints: Vec<RawConstraint>,
    /// two `metric.stat` to minimise jointly: the Pareto front of each rung
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pareto: Option<[String; 2]>,
    /// successive halving
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub halving: Option<RawHalving>,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RawSearch {
    /// the cartesian product of every gain's values
    Grid,
    /// `n` candidates drawn independently
    Random(u64),
    /// `n` candidates, every gain's range cut into `n` strata each hit exactly once
    LatinHypercube(u64),
    /// the evolution strategy CMA-ES over the gains' ranges, generation after generation
    Cmaes(RawCmaes),
}

/// `search: {cmaes: {...}}`: CMA-ES in the gains' ranges normalised to [0, 1] (log-scaled
/// for `log_uniform` and `logspace`), every generation flown on the same scenarios.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawCmaes {
    /// candidates per generation (lambda, at least 2) [default: 4 + floor(3 ln d) for d gains]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<u64>,
    /// generations to fly (give generations or budget)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generations: Option<u64>,
    /// most simulations (one candidate on one scenario) of the generations; the search
    /// flies as many whole generations as fit (give generations or budget)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<u64>,
    /// initial step size in the normalised [0, 1] coordinates [default: 0.3]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma0: Option<f64>,
    /// re-score the best candidates on more scenarios before reporting
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rescore: Option<RawRescore>,
}

/// `rescore: {top: k, runs: N}`: the `k` best candidates fly runs up to `N` (a superset of
/// the search's scenarios), and best.yaml is the best on those.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawRescore {
    /// how many of the best candidates (at least 1)
    pub top: u64,
    /// scenarios they are re-scored on (more than the search's runs)
    pub runs: u64,
}

/// The values a gain may take.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum RawGainSpace {
    One(f64),
    List(Vec<f64>),
    Form(RawGainForm),
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RawGainForm {
    /// `[min, max, n]`: n evenly spaced values
    Linspace(f64, f64, u64),
    /// `[min, max, n]`: n geometrically spaced values from min to max (numpy's geomspace;
    /// the ends are the values, not their exponents)
    Logspace(f64, f64, u64),
    /// a range for random and Latin-hypercube searches
    Uniform {
        /// lower end of the range
        min: f64,
        /// upper end, > min
        max: f64,
    },
    /// a range sampled uniformly in log(value)
    LogUniform {
        /// lower end of the range, > 0
        min: f64,
        /// upper end, > min
        max: f64,
    },
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawConstraint {
    /// a runs.parquet metric column, e.g. `q_e_settle_s`
    pub metric: String,
    /// a summary.parquet statistic, e.g. `settled_fraction`
    pub stat: String,
    /// the statistic must be at least this (give min or max)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// the statistic must be at most this (give min or max)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawHalving {
    /// scenarios of the first rung
    pub initial_runs: u64,
    /// the best 1/eta of a rung survive to eta times as many scenarios
    pub eta: u64,
}

/// Validate `search: {cmaes: ...}` over `dims` gains with `runs` scenarios per candidate.
fn cmaes_search(e: &mut Errors, c: &RawCmaes, dims: usize, runs: u64) -> CmaesSearch {
    let population = c.population.unwrap_or(crate::tune::CmaEs::default_population(dims.max(1)) as u64);
    if !(2..=10_000).contains(&population) {
        e.fail(
            "search.cmaes.population",
            population,
            "must be between 2 and 10000 (CMA-ES recombines the better half of at least two)",
        );
    }
    let generations = match (c.generations, c.budget) {
        (Some(g), None) => g,
        (None, Some(b)) => b / (population.max(1) * runs.max(1)),
        (Some(_), Some(_)) => {
            e.fail("search.cmaes", "generations and budget", "give one of generations and budget, not both");
            0
        }
        (None, None) => {
            e.fail("search.cmaes", "neither", "give generations or budget (simulations)");
            0
        }
    };
    if let Some(b) = c.budget
        && generations == 0
    {
        e.fail(
            "search.cmaes.budget",
            b,
            format!("holds no whole generation: one is population x runs = {} x {runs} simulations", population),
        );
    } else if c.generations.is_some() && !(1..=100_000).contains(&generations) {
        e.fail("search.cmaes.generations", generations, "must be between 1 and 100000");
    }
    let sigma0 = c.sigma0.unwrap_or(0.3);
    if !(sigma0 > 0.0 && sigma0 <= 1.0) {
        e.fail("search.cmaes.sigma0", sigma0, "must be in (0, 1]: a step in the gains' ranges normalised to [0, 1]");
    }
    let rescore = c.rescore.as_ref().map(|r| {
        if !(1..=population.max(1) * generations.max(1)).contains(&r.top) {
            e.fail("search.cmaes.rescore.top", r.top, "must be at least 1 and at most the candidates of the search");
        }
        if !(runs + 1..=MAX_RUNS).contains(&r.runs) {
            e.fail(
                "search.cmaes.rescore.runs",
                r.runs,
                format!("must be more than the search's runs = {runs} (and at most {MAX_RUNS})"),
            );
        }
        (r.top as usize, r.runs)
    });
    CmaesSearch { population: population as usize, generations, sigma0, rescore }
}

/// A tune file, validated: the engine's [`TuneSpec`], the file as parsed with every
/// default filled in, and its base campaign's resolved file (manifest.json records both).
#[derive(Debug, Clone)]
pub struct TuneFile {
    pub tune: TuneSpec,
    pub resolved: RawTune,
    /// the base campaign as flown (its `runs` and `seed` as the tune file sets them)
    pub base_resolved: RawCampaign,
}

impl TuneFile {
    /// Override the scenarios per candidate and the seed (`--runs`, `--seed`).
    pub fn override_with(&mut self, runs: Option<u64>, seed: Option<u64>) -> Result<(), ConfigError> {
        if let (Some(runs), Some((initial, _))) = (runs, self.tune.halving)
            && runs < initial
        {
            return Err(ConfigError::Override {
                flag: "--runs",
                value: runs.to_string(),
                rule: format!("must be at least halving.initial_runs = {initial}"),
            });
        }
        let mut base = CampaignFile { campaign: self.tune.base.clone(), resolved: self.base_resolved.clone() };
        base.override_with(runs, seed)?;
        (self.tune.base, self.base_resolved) = (base.campaign, base.resolved);
        if let Some(runs) = runs {
            self.resolved.runs = Some(runs);
        }
        if let Some(seed) = seed {
            self.resolved.seed = Some(seed);
        }
        Ok(())
    }
}

/// Whether the file at `path` is a tune file rather than a campaign: a YAML mapping with
/// the tune-only key `base`. Anything else (unreadable, not a mapping) is left to the
/// campaign parser, whose errors say what is wrong.
pub fn is_tune_file(path: &Path) -> bool {
    let Ok(text) = super::read_text(path) else { return false };
    let keys: Result<BTreeMap<String, serde::de::IgnoredAny>, _> = serde_saphyr::from_str(&text);
    keys.is_ok_and(|k| k.contains_key("base"))
}

/// Read, parse and validate a tune file and its base campaign.
pub fn load(path: &Path) -> Result<TuneFile, ConfigError> {
    let text = super::read_text(path)?;
    if text.trim().is_empty() {
        return Err(ConfigError::Parse {
            path: path.to_path_buf(),
            message: "the file is empty; a tune file needs name, base, controller, search, gains and objective".into(),
        });
    }
    let raw: RawTune =
        super::from_yaml(&text).map_err(|message| ConfigError::Parse { path: path.to_path_buf(), message })?;
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&raw.base);
    let base = super::load_file(&base_path)?;
    validate(raw, base_path, base).map_err(|errors| ConfigError::Invalid { path: path.to_path_buf(), errors })
}

struct Errors(Vec<FieldError>);

impl Errors {
    fn fail(&mut self, field: impl Into<String>, value: impl fmt::Debug, rule: impl Into<String>) {
        self.0.push(FieldError { field: field.into(), value: format!("{value:?}"), rule: rule.into() });
    }

    /// `metric.stat` of the tuned controller, checked as a gate's would be.
    fn stat_ref(&mut self, field: &str, text: &str) -> Option<StatRef> {
        let Some((metric, stat)) = text.rsplit_once('.') else {
            self.fail(field, text, "must be metric.stat, e.g. q_e_settle_s.p95");
            return None;
        };
        let n = self.0.len();
        self.metric_stat(field, text, metric, stat);
        (self.0.len() == n).then(|| StatRef { metric: metric.into(), stat: stat.into() })
    }

    fn metric_stat(&mut self, field: &str, shown: &str, metric: &str, stat: &str) {
        // The value shown is `metric.stat`, so an unknown name is named in the rule.
        for rule in stat_rules(metric, stat) {
            let text = match rule {
                StatRule::UnknownMetric => format!("unknown metric {metric}; {}", rule.text()),
                StatRule::UnknownStatistic => format!("unknown statistic {stat}; {}", rule.text()),
                _ => rule.text(),
            };
            self.fail(field, shown, text);
        }
    }
}

fn validate(raw: RawTune, base_path: PathBuf, base: CampaignFile) -> Result<TuneFile, Vec<FieldError>> {
    let CampaignFile { campaign: mut base, resolved: mut base_resolved } = base;
    let mut e = Errors(Vec::new());
    if raw.name.trim().is_empty() || raw.name.contains(['/', '\\']) || raw.name.starts_with('.') {
        e.fail("name", &raw.name, "must be a non-empty directory name (no slashes, not starting with '.')");
    }
    let controller = match raw.controller {
        RawControllerName::Aft => ControllerKind::Aft,
        RawControllerName::PdHinf => ControllerKind::PdHinf,
    };
    let spec = base.controllers.iter().find(|c| c.kind() == controller).copied();
    if spec.is_none() {
        e.fail("controller", controller.name(), format!("the base campaign {} does not fly it", base_path.display()));
    }
    let search_seed = raw.search_seed.unwrap_or(base.seed);
    if let Some(seed) = raw.seed {
        base.seed = seed;
        base_resolved.seed = seed;
    }
    if let Some(runs) = raw.runs {
        if !(1..=MAX_RUNS).contains(&runs) {
            e.fail("runs", runs, format!("must be between 1 and {MAX_RUNS}"));
        } else {
            base.runs = runs;
            base_resolved.runs = super::raw::RawRuns::Fixed(runs);
        }
    }
    if base.until_decided && raw.runs.is_none() {
        e.fail(
            "runs",
            "missing",
            format!(
                "the base campaign {} has runs: {{until: decided}}; a search scores every candidate on the same runs, so give runs here",
                base_path.display()
            ),
        );
    }
    base.until_decided = false;

    // The searched gains, in the controller's declaration order.
    let names: Vec<&str> = match spec {
        Some(spec) => spec.named_gains().iter().map(|(n, _)| *n).collect(),
        None => raw.gains.keys().map(String::as_str).collect(), // checked once the controller is
    };
    for name in raw.gains.keys() {
        if !names.contains(&name.as_str()) {
            e.fail(
                format!("gains.{name}"),
                name,
                format!("is not a {} gain; must be one of {}", controller.name(), names.join(", ")),
            );
        }
    }
    if raw.gains.is_empty() {
        e.fail("gains", "{}", "name at least one gain to search");
    }
    let grid = matches!(raw.search, RawSearch::Grid);
    let cmaes = matches!(raw.search, RawSearch::Cmaes(_));
    let mut space = Vec::new();
    for name in names.iter().filter(|n| raw.gains.contains_key(**n)) {
        let field = format!("gains.{name}");
        let n = e.0.len();
        let s = match &raw.gains[*name] {
            RawGainSpace::One(v) if cmaes => {
                e.fail(&field, v, "a cmaes search takes a range: {uniform: {min, max}}, {log_uniform: {min, max}}, linspace, logspace or a list (its least and largest values)");
                GainSpace::Values(vec![*v])
            }
            RawGainSpace::List(v) if cmaes => {
                let (min, max) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
                GainSpace::Uniform { min, max }
            }
            RawGainSpace::One(v) => GainSpace::Values(vec![*v]),
            RawGainSpace::List(v) => {
                if v.is_empty() {
                    e.fail(&field, v, "must list at least one value");
                }
                if v.iter().enumerate().any(|(i, x)| v[..i].contains(x)) {
                    e.fail(&field, v, "lists a value twice (each candidate is flown once)");
                }
                GainSpace::Values(v.clone())
            }
            RawGainSpace::Form(RawGainForm::Linspace(min, max, _)) if cmaes => {
                GainSpace::Uniform { min: *min, max: *max }
            }
            RawGainSpace::Form(RawGainForm::Logspace(min, max, _)) if cmaes => {
                GainSpace::LogUniform { min: *min, max: *max }
            }
            RawGainSpace::Form(RawGainForm::Linspace(min, max, n))
            | RawGainSpace::Form(RawGainForm::Logspace(min, max, n)) => {
                let log = matches!(raw.gains[*name], RawGainSpace::Form(RawGainForm::Logspace(..)));
                if !(min.is_finite() && max.is_finite() && min < max) && *n > 1 {
                    e.fail(&field, (min, max), "needs finite min < max");
                }
                if log && (min.is_nan() || *min <= 0.0) {
                    e.fail(&field, min, "logspace needs min > 0");
                }
                if !(1..=1000).contains(n) {
                    e.fail(&field, n, "the count must be between 1 and 1000");
                }
                GainSpace::Values(if log { logspace(*min, *max, *n) } else { linspace(*min, *max, *n) })
            }
            RawGainSpace::Form(RawGainForm::Uniform { min, max }) => GainSpace::Uniform { min: *min, max: *max },
            RawGainSpace::Form(RawGainForm::LogUniform { min, max }) => GainSpace::LogUniform { min: *min, max: *max },
        };
        match &s {
            GainSpace::Values(v) => {
                for x in v.iter().filter(|x| !x.is_finite()) {
                    e.fail(&field, x, "every value must be finite");
                }
            }
            GainSpace::Uniform { min, max } | GainSpace::LogUniform { min, max } => {
                if grid {
                    e.fail(&field, (min, max), "a grid search takes lists, linspace or logspace; a range needs search {random: n} or {latin_hypercube: n}");
                }
                if !(min.is_finite() && max.is_finite() && min < max) {
                    e.fail(&field, (min, max), "needs finite min < max");
                }
                if matches!(s, GainSpace::LogUniform { .. }) && (min.is_nan() || *min <= 0.0) {
                    e.fail(&field, min, "log_uniform needs min > 0");
                }
            }
        }
        if e.0.len() == n {
            space.push((name.to_string(), s));
        }
    }
    let search = match raw.search {
        RawSearch::Grid => {
            let count: f64 =
                space.iter().map(|(_, s)| if let GainSpace::Values(v) = s { v.len() as f64 } else { 1.0 }).product();
            if count > MAX_CANDIDATES as f64 {
                e.fail("search", "grid", format!("the grid has {count} candidates; the limit is {MAX_CANDIDATES}"));
            }
            Search::Grid
        }
        RawSearch::Random(n) | RawSearch::LatinHypercube(n) => {
            if !(1..=MAX_CANDIDATES).contains(&n) {
                e.fail("search", n, format!("the number of candidates must be between 1 and {MAX_CANDIDATES}"));
            }
            if matches!(raw.search, RawSearch::Random(_)) { Search::Random(n) } else { Search::LatinHypercube(n) }
        }
        RawSearch::Cmaes(ref c) => Search::Cmaes(cmaes_search(&mut e, c, space.len(), base.runs)),
    };

    let mut objective = Vec::new();
    for (key, w) in &raw.objective {
        let field = format!("objective.{key}");
        if !(w.is_finite() && *w != 0.0) {
            e.fail(&field, w, "the weight must be finite and non-zero");
        }
        if let Some(s) = e.stat_ref(&field, key) {
            objective.push((s, *w));
        }
    }
    if raw.objective.is_empty() {
        e.fail("objective", "{}", "name at least one metric.stat with its weight");
    }
    let mut constraints = Vec::new();
    for (i, c) in raw.constraints.iter().enumerate() {
        let field = format!("constraints[{i}]");
        let n = e.0.len();
        e.metric_stat(&format!("{field}.stat"), &format!("{}.{}", c.metric, c.stat), &c.metric, &c.stat);
        let bound = match (c.max, c.min) {
            (Some(max), None) if max.is_finite() => Some(Bound::Max(max)),
            (None, Some(min)) if min.is_finite() => Some(Bound::Min(min)),
            _ => {
                e.fail(&field, (c.max, c.min), "give exactly one finite max or min");
                None
            }
        };
        if let (Some(bound), true) = (bound, e.0.len() == n) {
            constraints.push(Threshold {
                controller,
                metric: c.metric.clone(),
                stat: c.stat.clone(),
                bound,
                confidence: None,
            });
        }
    }
    let pareto = raw.pareto.as_ref().and_then(|[a, b]| {
        let a = e.stat_ref("pareto[0]", a);
        let b = e.stat_ref("pareto[1]", b);
        match (a, b) {
            (Some(a), Some(b)) if a == b => {
                e.fail("pareto", a.to_string(), "needs two different statistics");
                None
            }
            (Some(a), Some(b)) => Some([a, b]),
            _ => None,
        }
    });
    if cmaes && raw.halving.is_some() {
        e.fail("halving", "given", "a cmaes search takes no halving: it scores every generation on the same runs (use search.cmaes.rescore to re-score the best on more)");
    }
    let halving = raw.halving.as_ref().map(|h| {
        if !(1..=base.runs).contains(&h.initial_runs) {
            e.fail("halving.initial_runs", h.initial_runs, format!("must be between 1 and runs = {}", base.runs));
        }
        if h.eta < 2 {
            e.fail("halving.eta", h.eta, "must be at least 2");
        }
        (h.initial_runs, h.eta)
    });
    if !e.0.is_empty() {
        return Err(e.0);
    }
    let tune = TuneSpec {
        name: raw.name.clone(),
        description: raw.description.clone(),
        base_path,
        base,
        controller,
        search,
        search_seed,
        space,
        allow_unproven: raw.allow_unproven,
        include_base: raw.include_base,
        objective,
        constraints,
        pareto,
        halving,
    };
    Ok(TuneFile { tune, resolved: raw, base_resolved })
}
