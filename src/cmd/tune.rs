//! `prox-mc tune`: validate the tune file and its base campaign, run the search, and write
//! tune.parquet, tune_runs.parquet, best.yaml, the figures, report.html and manifest.json.

use super::error::Error;
use super::{Done, Outputs, progress_bar};
use crate::config;
use crate::config::tune::RawSearch;
use crate::output::manifest::{self, MANIFEST_VERSION, Rung, TuneManifest};
use crate::output::tune::{best_on, best_yaml, tune_frame, tune_runs_frame, tune_runs_schema};
use crate::output::{OutputError, RunsLayout, RunsWriter, sha256_file};
use crate::tune::{Reference, Search, TuneOutcome, candidates, planned_simulations, search, search_cmaes};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The command-line choices of `prox-mc tune`.
#[derive(Debug, Clone, Default)]
pub struct TuneOptions {
    /// scenarios per candidate [default: the tune file's or its base campaign's `runs`]
    pub runs: Option<u64>,
    pub seed: Option<u64>,
    pub out: Option<PathBuf>,
    pub quiet: bool,
    pub force: bool,
    /// draw no figures (report.html is still written)
    pub no_plots: bool,
    /// another search's output directory whose best, on the same scenarios, the CMA-ES
    /// progress figure draws as a line
    pub compare: Option<PathBuf>,
}

/// Validate, fly every candidate (with halving, rung by rung), score, rank, and write the
/// outputs. Nothing is written when the files or the options are invalid.
pub fn tune(file: &Path, opts: &TuneOptions) -> Result<Done<TuneOutcome>, Error> {
    let mut loaded = config::tune::load(file)?;
    loaded.override_with(opts.runs, opts.seed)?;
    let tune = &loaded.tune;
    let out_dir = opts.out.clone().unwrap_or_else(|| super::default_out(&tune.name));
    let reference = opts.compare.as_deref().map(|dir| reference(dir, &loaded, &out_dir)).transpose()?;
    let mut out = Outputs::prepare(&out_dir, opts.force)?;
    let t0 = Instant::now();
    let started = chrono::Utc::now();

    let candidates = candidates(tune);
    let progress = progress_bar(planned_simulations(tune, &candidates), "simulations", opts.quiet);
    let runs_path = out.dir().path().join("tune_runs.parquet");
    let parquet = |source| OutputError::Parquet { path: runs_path.clone(), source };
    let layout = RunsLayout::of(&tune.base);
    let schema = tune_runs_schema(&layout).map_err(parquet)?;
    let identity = format!("tune {}", tune.name);
    let mut writer =
        RunsWriter::create_with_schema(out.dir(), "tune_runs.parquet", schema, &identity)?.discard_on_drop();
    let mut items = 0;
    let sink = |rows: &[(u32, crate::campaign::RunRow)]| {
        let (start, end) = (items, items + rows.len() as u64);
        items = end;
        writer.append_frame(tune_runs_frame(rows, &layout).map_err(parquet)?, start..end)
    };
    let (candidates, searched) = match tune.search {
        Search::Cmaes(cm) => search_cmaes(tune, cm, candidates, &|n| progress.inc(n), sink)?,
        _ => {
            let searched = search(tune, &candidates, &|n| progress.inc(n), sink)?;
            (candidates, searched)
        }
    };
    progress.finish_and_clear();
    let wall_s = t0.elapsed().as_secs_f64();
    out.clear_stale()?;
    writer.finish()?;
    out.written("tune_runs.parquet");

    let outcome = TuneOutcome {
        tune: tune.clone(),
        candidates,
        entries: searched.entries,
        rungs: searched.rungs,
        simulations: searched.simulations,
        redraws: searched.redraws,
        wall_s,
        reference,
    };
    out.frame("tune.parquet", tune_frame(&outcome))?;
    if let Some(best) = outcome.best() {
        out.text("best.yaml", &best_yaml(&outcome, best))?;
    }
    let drawn = if opts.no_plots { Vec::new() } else { crate::plots::tune_figures(out.dir(), &outcome)? };
    out.figures(&drawn);
    let t = &outcome.tune;
    let ran = super::ran(
        "prox-mc tune",
        file.display().to_string(),
        Some(t.base.seed),
        t0,
        vec![
            ("description", t.description.clone().unwrap_or_default()),
            ("base campaign", t.base_path.display().to_string()),
            ("controller", t.controller.label().to_string()),
            ("scenarios per candidate", t.base.runs.to_string()),
            ("simulations", outcome.simulations.to_string()),
            ("threads", rayon::current_num_threads().to_string()),
            ("flight wall time", format!("{:.2} s", outcome.wall_s)),
        ],
        opts.no_plots,
    );
    crate::report::pages::tune(
        out.dir(),
        &ran,
        &t.name,
        &crate::report::tune_outcome(&outcome, out.dir().path()),
        &drawn,
    )?;
    out.written(crate::report::html::REPORT);
    let flyable = outcome.candidates.iter().filter(|c| c.skipped.is_none()).count() as u64;
    let sha256 = out.checksums()?;
    out.manifest(|files| TuneManifest {
        manifest_version: MANIFEST_VERSION,
        prox_mc_version: env!("CARGO_PKG_VERSION").into(),
        tune_file: file.display().to_string(),
        tune: loaded.resolved.clone(),
        base_file: t.base_path.display().to_string(),
        base_campaign: loaded.base_resolved.clone(),
        seed: t.base.seed,
        runs_per_candidate: t.base.runs,
        controller: t.controller.name().into(),
        candidates: outcome.candidates.len(),
        skipped: outcome.candidates.iter().filter(|c| c.skipped.is_some()).count(),
        rungs: outcome.rungs.iter().map(|&(runs, candidates)| Rung { runs, candidates }).collect(),
        simulations: outcome.simulations,
        simulations_without_halving: flyable * t.base.runs,
        best_candidate: outcome.best().map(|b| b.candidate),
        started_utc: started.to_rfc3339_opts(chrono::SecondsFormat::Millis, true),
        wall_s: outcome.wall_s,
        threads: rayon::current_num_threads(),
        files,
        sha256,
        provenance: super::provenance(),
    })?;
    let dir = out.finish()?;
    writer.remove_parts()?;
    Ok(Done { outcome, out_dir: dir.path().to_path_buf() })
}

/// The best of the tune directory `dir` on this search's first-rung scenarios, refused
/// (exit 2) unless `dir` holds a complete tune whose tune.parquet is the one its manifest
/// recorded and which scored the same controller, base campaign (runs aside), seed,
/// objective and constraints: only then are its objectives on the same scenarios.
fn reference(dir: &Path, loaded: &config::tune::TuneFile, out_dir: &Path) -> Result<Reference, Error> {
    let t = &loaded.tune;
    let refuse = |rule: String| Error::refused("--compare", dir.display(), rule);
    if !matches!(t.search, Search::Cmaes(_)) {
        return Err(refuse("only a cmaes search draws the progress figure a reference is drawn in".into()));
    }
    if std::fs::canonicalize(dir).ok().is_some_and(|d| std::fs::canonicalize(out_dir).ok() == Some(d)) {
        return Err(refuse("is also the output directory: compare with another search's directory".into()));
    }
    let m = manifest::read_tune(dir)
        .map_err(refuse)?
        .ok_or_else(|| refuse("holds no manifest.json: give the output directory of a finished prox-mc tune".into()))?;
    let path = dir.join("tune.parquet");
    let sha = sha256_file(&path).map_err(|e| refuse(format!("its tune.parquet cannot be read ({e})")))?;
    let recorded = m.sha256.get("tune.parquet");
    if recorded != Some(&sha) {
        return Err(refuse(format!(
            "its tune.parquet is not the one its manifest.json recorded (SHA-256 {sha}, recorded {}): it was changed or replaced after the search",
            recorded.map_or("none", String::as_str)
        )));
    }
    let runs = t.base.runs;
    let same = |what: &str, theirs: String, ours: String| {
        if theirs == ours {
            Ok(())
        } else {
            Err(refuse(format!(
                "it tuned another {what} ({theirs}; this search: {ours}), so its objectives do not compare with this search's"
            )))
        }
    };
    if m.prox_mc_version != env!("CARGO_PKG_VERSION") {
        return Err(refuse(format!(
            "it was written by prox-mc {}; this is prox-mc {}: tune the reference again with this build",
            m.prox_mc_version,
            env!("CARGO_PKG_VERSION")
        )));
    }
    same("controller", m.controller.clone(), t.controller.name().to_string())?;
    same("seed", m.seed.to_string(), t.base.seed.to_string())?;
    same("objective", json(&m.tune.objective)?, json(&loaded.resolved.objective)?)?;
    // constraints in any order
    let sorted = |c: &[crate::config::tune::RawConstraint]| -> Result<String, Error> {
        let mut each = c.iter().map(json).collect::<Result<Vec<_>, _>>()?;
        each.sort();
        Ok(each.join(","))
    };
    same("set of constraints", sorted(&m.tune.constraints)?, sorted(&loaded.resolved.constraints)?)?;
    // the base campaign as the candidates fly it: its runs, name, description, gates and
    // figure parameter do not change a candidate's scenarios or score
    let scored = |c: &crate::config::raw::RawCampaign| {
        let mut c = c.clone();
        c.runs = crate::config::raw::RawRuns::Fixed(runs);
        (c.name, c.description, c.thresholds, c.success_parameter) = (String::new(), None, Vec::new(), None);
        json(&c)
    };
    if scored(&m.base_campaign)? != scored(&loaded.base_resolved)? {
        return Err(refuse(format!(
            "its base campaign ({}) is not this search's ({}) as resolved (runs, name, description, thresholds and success_parameter aside), so its scenarios are not the same",
            m.base_file,
            t.base_path.display()
        )));
    }
    // its gains in this search's order, then any others by name
    let mut gains: Vec<String> = m.tune.gains.keys().cloned().collect();
    gains.sort_by_key(|g| t.space.iter().position(|(n, _)| n == g).unwrap_or(usize::MAX));
    let best = best_on(&path, runs, &gains).map_err(|e| refuse(format!("its tune.parquet cannot be read ({e})")))?;
    let (candidate, objective, values) = best.ok_or_else(|| {
        let scored: Vec<String> = m.rungs.iter().map(|r| r.runs.to_string()).collect();
        refuse(format!(
            "it has no feasible candidate with a finite objective on {runs} scenarios, this search's first rung (its rungs: {} scenarios)",
            scored.join(", ")
        ))
    })?;
    let search = match m.tune.search {
        RawSearch::Grid => "grid",
        RawSearch::Random(_) => "random",
        RawSearch::LatinHypercube(_) => "latin_hypercube",
        RawSearch::Cmaes(_) => "cmaes",
    };
    Ok(Reference {
        dir: dir.to_path_buf(),
        search: search.into(),
        candidate,
        gains: gains.into_iter().zip(values).collect(),
        objective,
        runs,
        simulations: m.simulations,
    })
}

/// `v` as JSON text, to compare resolved records field by field.
fn json<T: serde::Serialize>(v: &T) -> Result<String, Error> {
    serde_json::to_string(v).map_err(|e| Error::Internal(format!("a resolved record does not serialise: {e}")))
}

/// What `prox-mc tune` prints: the ranking, the Pareto front, the best gains and where
/// the files are.
pub fn report(d: &Done<TuneOutcome>) -> String {
    crate::report::tune_outcome(&d.outcome, &d.out_dir)
}
