//! The commands, one file per verb: each reads its file, calls the engine, writes its
//! outputs and builds its report. What every command shares is here: the default output
//! directory, the record of the files written (and the removal of stale ones), the
//! report's "what ran" rows and the progress bar.

pub mod check;
pub mod error;
mod finish;
pub mod merge;
pub mod replay;
pub mod run;
pub mod schema;
pub mod sim;
pub mod tune;

use crate::output::{OutputDir, OutputError, sha256_file};
use crate::plots::Drawn;
use crate::report::pages::Ran;
use indicatif::{ProgressBar, ProgressStyle};
use polars::prelude::{DataFrame, PolarsResult};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a command produced, and the directory it wrote.
pub struct Done<T> {
    pub outcome: T,
    pub out_dir: PathBuf,
}

/// The default output directory of a file named `name`: `results/<name>/`.
pub fn default_out(name: &str) -> PathBuf {
    Path::new("results").join(name)
}

/// An output directory a command is writing, with the files it wrote, in order (what
/// manifest.json lists, and what stale-file removal keeps).
pub struct Outputs {
    dir: OutputDir,
    files: Vec<String>,
}

impl Outputs {
    /// Check and create the directory (`OutputDir::prepare`).
    pub fn prepare(path: &Path, force: bool) -> Result<Self, OutputError> {
        Ok(Self::of(OutputDir::prepare(path, force)?))
    }

    /// Outputs written into a directory already checked.
    pub fn of(dir: OutputDir) -> Self {
        Self { dir, files: Vec::new() }
    }

    pub fn dir(&self) -> &OutputDir {
        &self.dir
    }

    /// Remove every file an earlier command left (under `--force`) before the first new
    /// one is written, so that a failure never leaves old and new results mixed.
    pub fn clear_stale(&self) -> Result<(), OutputError> {
        self.dir.remove_stale(&[])
    }

    /// Record `name` as written (by another writer: runs.parquet, the Hive directory).
    pub fn written(&mut self, name: impl Into<String>) {
        self.files.push(name.into());
    }

    /// Write a Parquet file.
    pub fn frame(&mut self, name: &str, df: PolarsResult<DataFrame>) -> Result<(), OutputError> {
        self.dir.write_frame(name, df)?;
        self.written(name);
        Ok(())
    }

    /// Write a text file.
    pub fn text(&mut self, name: &str, text: &str) -> Result<(), OutputError> {
        self.dir.write_text(name, text)?;
        self.written(name);
        Ok(())
    }

    /// Record the files of the figures drawn.
    pub fn figures(&mut self, drawn: &[Drawn]) {
        for d in drawn {
            self.files.extend(d.files());
        }
    }

    /// Write manifest.json, built by `build` from the list of files written, which ends
    /// with manifest.json itself.
    pub fn manifest<M: serde::Serialize>(&mut self, build: impl FnOnce(Vec<String>) -> M) -> Result<(), OutputError> {
        self.written("manifest.json");
        let json = serde_json::to_string_pretty(&build(self.files.clone())).expect("a manifest serialises");
        self.dir.write_text("manifest.json", &json).map(drop)
    }

    /// Remove the files prox-mc writes that this command did not write (left by an
    /// earlier one under `--force`), keeping manifest.json, which the command writes last.
    pub fn remove_stale(&self) -> Result<(), OutputError> {
        let mut keep: Vec<&str> = self.files.iter().map(String::as_str).collect();
        keep.push("manifest.json");
        self.dir.remove_stale(&keep)
    }

    /// The SHA-256 of every regular file written so far (not the Hive directory).
    pub fn checksums(&self) -> Result<BTreeMap<String, String>, OutputError> {
        self.files
            .iter()
            .filter(|f| *f != crate::output::HIVE_DIR && *f != "manifest.json")
            .map(|f| {
                let path = self.dir.path().join(f);
                let sha = sha256_file(&path).map_err(|source| OutputError::Io { path, source })?;
                Ok((f.clone(), sha))
            })
            .collect()
    }

    /// The command is done: remove the files prox-mc writes that this command did not
    /// (left by an earlier one under `--force`).
    pub fn finish(self) -> Result<OutputDir, OutputError> {
        let written: Vec<&str> = self.files.iter().map(String::as_str).collect();
        self.dir.remove_stale(&written)?;
        Ok(self.dir)
    }
}

/// The "what ran" rows every report starts with: the command, its file, the seed, the
/// wall time since `t0`, the command's own rows, and why figures are missing.
/// The command line the binary was started with (`main.rs` records it), for report.html.
static INVOCATION: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// Record the command line: `prox-mc` and every argument after the program name,
/// shell-quoted (`run::shell_quote`), so report.html shows what was typed.
pub fn record_invocation(args: impl Iterator<Item = String>) {
    let rest: Vec<String> = args.skip(1).map(|a| run::shell_quote(&a)).collect();
    let _ = INVOCATION.set(std::iter::once("prox-mc".to_string()).chain(rest).collect::<Vec<_>>().join(" "));
}

/// The provenance manifest.json records: the command line recorded at start-up, the build
/// and the machine.
pub fn provenance() -> crate::output::manifest::Provenance {
    crate::output::manifest::Provenance::here(INVOCATION.get().cloned())
}

/// The report's "what ran" rows; `command` is the verb (`prox-mc run`), shown as the
/// recorded command line when there is one (not when the library is called directly).
pub fn ran(
    command: &'static str,
    file: String,
    seed: Option<u64>,
    t0: Instant,
    extra: Vec<(&'static str, String)>,
    no_plots: bool,
) -> Ran {
    Ran {
        command: INVOCATION.get().cloned().unwrap_or_else(|| command.to_string()),
        file,
        seed,
        wall_s: t0.elapsed().as_secs_f64(),
        extra,
        no_figures: no_plots.then_some("Figures were not drawn (--no-plots)."),
    }
}

/// A progress bar on stderr over `n` `unit`s: done, per second and ETA; hidden when
/// stderr is not a terminal or `quiet`.
pub fn progress_bar(n: u64, unit: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  ETA {{eta}}");
    let style = ProgressStyle::with_template(&template).expect("the template is valid");
    bar.set_style(style);
    bar
}
