//! The output directory: what prox-mc writes there, the overwrite check, stale-file
//! removal and atomic writes (temporary file, fsync, rename, directory fsync), so a reader
//! never sees a partial file.

use polars::prelude::*;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(
        "output directory {0} is not empty; pass --force to overwrite the files prox-mc writes there, or --out to choose another directory"
    )]
    NotEmpty(PathBuf),
    #[error(
        "output directory {0} holds an interrupted campaign: continue it with --resume (same file, --runs, --seed and --shard), or pass --force to start again"
    )]
    Interrupted(PathBuf),
    #[error(
        "another prox-mc is writing {} (it holds the directory's lock: {}); wait for it to finish or choose another --out",
        .dir.display(), .holder
    )]
    Busy { dir: PathBuf, holder: String },
    #[error("output path {0} exists and is not a directory")]
    NotADirectory(PathBuf),
    #[error("output path {} is a symbolic link to {}, which does not exist; remove the link or choose another --out", .link.display(), .target.display())]
    DanglingLink { link: PathBuf, target: PathBuf },
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot encode {path}: {source}")]
    Parquet { path: PathBuf, source: PolarsError },
    #[error("cannot encode {path}: {message}")]
    Encode { path: PathBuf, message: String },
    /// a file is not what was recorded when it was written
    #[error("{} {}", .path.display(), .why)]
    Corrupt { path: PathBuf, why: String },
}

/// How a scenario.yaml written by `prox-mc replay --as-yaml` starts (to its second line).
pub const SCENARIO_YAML_HEADER: &str = "# yaml-language-server: $schema=campaign.schema.json\n# Run ";

/// Every file name prox-mc writes into an output directory.
pub const OUTPUT_FILES: [&str; 58] = [
    "runs.parquet",
    "report.html",
    "sensitivity.parquet",
    "fig_settle_ecdf.png",
    "fig_settle_ecdf.svg",
    "fig_steady_peak.png",
    "fig_steady_peak.svg",
    "fig_paired_settle.png",
    "fig_paired_settle.svg",
    "fig_paired_peak.png",
    "fig_paired_peak.svg",
    "fig_sensitivity.png",
    "fig_sensitivity.svg",
    "fig_sensitivity_top.png",
    "fig_sensitivity_top.svg",
    "fig_success_vs_parameter.png",
    "fig_success_vs_parameter.svg",
    "fig_closest_approach.png",
    "fig_closest_approach.svg",
    "fig_separation.png",
    "fig_separation.svg",
    "fig_tune_objective.png",
    "fig_tune_objective.svg",
    "fig_tune_pareto.png",
    "fig_tune_pareto.svg",
    "fig_tune_progress.png",
    "fig_tune_progress.svg",
    "fig_effort.png",
    "fig_effort.svg",
    "fig_estimates.png",
    "fig_estimates.svg",
    "fig_q_e.png",
    "fig_q_e.svg",
    "fig_w_e.png",
    "fig_w_e.svg",
    "fig_r_e.png",
    "fig_r_e.svg",
    "fig_v_e.png",
    "fig_v_e.svg",
    "tune.parquet",
    "tune_runs.parquet",
    "best.yaml",
    "scenario.yaml",
    "trace.parquet",
    "traces.parquet",
    "fig_ensemble_q_e.png",
    "fig_ensemble_q_e.svg",
    "fig_ensemble_w_e.png",
    "fig_ensemble_w_e.svg",
    "fig_ensemble_r_e.png",
    "fig_ensemble_r_e.svg",
    "fig_ensemble_v_e.png",
    "fig_ensemble_v_e.svg",
    "summary.parquet",
    "paired.parquet",
    "manifest.json",
    "thresholds.json",
    "junit.xml",
];

/// The Hive-partitioned copy of runs.parquet: `runs/controller=<name>/part-NNNNNN.parquet`,
/// one file per controller per part, without the `controller` column (its value is in the
/// path, as Hive partitioning has it). DuckDB, Spark and polars scan `runs/` as one table.
pub const HIVE_DIR: &str = "runs";

/// The holder file of a locked output directory: the PID, start time and command line of
/// the process that holds the directory's lock, so that a refusal can name it. It is
/// written once the lock is taken and removed when it is released; one left by a process
/// that died is overwritten by the next holder.
pub const LOCK_FILE: &str = ".prox-mc.lock";

/// The exclusive lock of an output directory, held while it lives: a `flock` on the
/// directory itself. Every command that writes into a directory takes it before its
/// first change and keeps it to the end, so a second writer is refused. The kernel
/// releases a `flock` when its process dies, however it dies, so a lock left by a dead
/// process is free for the next command.
#[derive(Debug)]
pub struct DirLock {
    _dir: fs::File,
    holder: PathBuf,
}

impl DirLock {
    /// Take the lock of directory `dir` (which exists), or say who holds it.
    fn take(dir: &Path) -> Result<Self, OutputError> {
        let io = |source| OutputError::Io { path: dir.to_path_buf(), source };
        let handle = fs::File::open(dir).map_err(io)?;
        let holder = dir.join(LOCK_FILE);
        match handle.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => {
                let text = fs::read_to_string(&holder).unwrap_or_default();
                let text = text.trim();
                let holder =
                    if text.is_empty() { "its holder did not say who it is".to_string() } else { text.to_string() };
                return Err(OutputError::Busy { dir: dir.to_path_buf(), holder });
            }
            Err(fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        let args: Vec<String> = std::env::args().collect();
        let text = format!(
            "pid {}, started {}: {}\n",
            std::process::id(),
            chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true),
            args.join(" ")
        );
        fs::write(&holder, text).map_err(|source| OutputError::Io { path: holder.clone(), source })?;
        Ok(Self { _dir: handle, holder })
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Still locked here: the lock is released when the handle closes, after this.
        let _ = fs::remove_file(&self.holder);
    }
}

/// An output directory that has passed the overwrite check, exists, and whose lock this
/// process holds (shared by clones and sub-directories).
#[derive(Debug, Clone)]
pub struct OutputDir {
    pub(super) path: PathBuf,
    lock: Arc<DirLock>,
}

/// Whether `path` holds anything but the lock file.
fn has_content(path: &Path) -> std::io::Result<bool> {
    for entry in fs::read_dir(path)? {
        if entry?.file_name() != LOCK_FILE {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Refuse `path` if it is there but is no directory (a file, a dangling link).
fn check_kind(path: &Path) -> Result<(), OutputError> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() && !path.exists() => {
            Err(OutputError::DanglingLink { link: path.to_path_buf(), target: fs::read_link(path).unwrap_or_default() })
        }
        Ok(_) if !path.is_dir() => Err(OutputError::NotADirectory(path.to_path_buf())),
        _ => Ok(()),
    }
}

impl OutputDir {
    /// Refuse a non-empty directory unless `force`; then create it and take its lock.
    /// Nothing is changed before the lock is held, and nothing at all when refused (the
    /// emptiness is checked again under the lock).
    pub fn prepare(path: &Path, force: bool) -> Result<Self, OutputError> {
        let io = |source| OutputError::Io { path: path.to_path_buf(), source };
        check_kind(path)?;
        let refuse = |path: &Path| -> Result<(), OutputError> {
            if path.is_dir() && has_content(path).map_err(io)? && !force {
                if path.join(".runs.parquet.parts").join("state.json").exists() {
                    return Err(OutputError::Interrupted(path.to_path_buf()));
                }
                return Err(OutputError::NotEmpty(path.to_path_buf()));
            }
            Ok(())
        };
        refuse(path)?;
        fs::create_dir_all(path).map_err(io)?;
        let lock = Arc::new(DirLock::take(path)?);
        refuse(path)?;
        Ok(Self { path: path.to_path_buf(), lock })
    }

    /// An existing directory, for `--resume` (no emptiness check), with its lock taken.
    pub fn existing(path: &Path) -> Result<Self, OutputError> {
        check_kind(path)?;
        if !path.is_dir() {
            return Err(OutputError::NotADirectory(path.to_path_buf()));
        }
        let lock = Arc::new(DirLock::take(path)?);
        Ok(Self { path: path.to_path_buf(), lock })
    }

    /// Sub-directory `name` (created), under the same lock.
    pub fn sub(&self, name: impl AsRef<Path>) -> Result<Self, OutputError> {
        let path = self.path.join(name);
        fs::create_dir_all(&path).map_err(|source| OutputError::Io { path: path.clone(), source })?;
        Ok(Self { path, lock: Arc::clone(&self.lock) })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// After a command has written `written`, remove the other files prox-mc writes
    /// ([`OUTPUT_FILES`]) left by an earlier command under `--force`, so that the
    /// directory never mixes results (a stale junit.xml, say). Files prox-mc does not
    /// write are never touched; a `best.yaml` is removed only if it starts with the
    /// header `prox-mc tune` writes, a `scenario.yaml` only if it starts with the header
    /// `prox-mc replay --as-yaml` writes.
    pub fn remove_stale(&self, written: &[&str]) -> Result<(), OutputError> {
        for name in OUTPUT_FILES.iter().filter(|n| !written.contains(n)) {
            let path = self.path.join(name);
            // best.yaml is a common name: only one that `prox-mc tune` wrote is removed
            if *name == "best.yaml"
                && !fs::read_to_string(&path).is_ok_and(|t| t.starts_with(super::tune::BEST_YAML_HEADER))
            {
                continue;
            }
            // so is scenario.yaml: only one that `prox-mc replay --as-yaml` wrote
            if *name == "scenario.yaml" && !fs::read_to_string(&path).is_ok_and(|t| t.starts_with(SCENARIO_YAML_HEADER))
            {
                continue;
            }
            match fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(OutputError::Io { path, source: e });
                }
                _ => {}
            }
        }
        if !written.contains(&HIVE_DIR) {
            self.remove_stale_hive()?;
        }
        Ok(())
    }

    /// Remove the Hive-partitioned copy an earlier command left, if it is one (only
    /// `controller=*` directories).
    pub fn remove_stale_hive(&self) -> Result<(), OutputError> {
        let hive = self.path.join(HIVE_DIR);
        if hive.is_dir() {
            let io = |source| OutputError::Io { path: hive.clone(), source };
            let ours = fs::read_dir(&hive).map_err(io)?.all(|e| {
                e.is_ok_and(|e| e.path().is_dir() && e.file_name().to_string_lossy().starts_with("controller="))
            });
            if ours {
                fs::remove_dir_all(&hive).map_err(io)?;
            }
        }
        Ok(())
    }

    /// Write `name` atomically: into a hidden temporary file in the same directory, fsync,
    /// then rename over the target.
    pub fn write_atomic(
        &self,
        name: &str,
        write: impl FnOnce(&mut fs::File) -> Result<(), OutputError>,
    ) -> Result<PathBuf, OutputError> {
        let target = self.path.join(name);
        let tmp = self.path.join(format!(".{name}.tmp"));
        let io = |source| OutputError::Io { path: target.clone(), source };
        let result = (|| {
            let mut file = fs::File::create(&tmp).map_err(io)?;
            write(&mut file)?;
            file.flush().map_err(io)?;
            file.sync_all().map_err(io)?;
            fs::rename(&tmp, &target).map_err(io)?;
            sync_dir(&self.path).map_err(io)
        })();
        if result.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        result.map(|()| target)
    }

    /// Write a text file (JSON, XML) atomically.
    pub fn write_text(&self, name: &str, text: &str) -> Result<PathBuf, OutputError> {
        let target = self.path.join(name);
        self.write_atomic(name, |file| {
            file.write_all(text.as_bytes()).map_err(|source| OutputError::Io { path: target.clone(), source })
        })
    }

    /// Write a freshly built DataFrame as zstd-compressed Parquet, atomically, with the
    /// footer of `meta` (strings as `large_string`, units and descriptions).
    pub fn write_frame(&self, name: &str, df: PolarsResult<DataFrame>) -> Result<PathBuf, OutputError> {
        let path = self.path.join(name);
        let mut df = df.map_err(|source| OutputError::Parquet { path: path.clone(), source })?;
        let footer =
            polars::io::parquet::write::KeyValueMetadata::Static(vec![super::meta::arrow_schema_entry(df.schema())]);
        self.write_atomic(name, |file| {
            ParquetWriter::new(file)
                .with_compression(ParquetCompression::Zstd(None))
                .with_key_value_metadata(Some(footer))
                .finish(&mut df)
                .map(|_| ())
                .map_err(|source| OutputError::Parquet { path: path.clone(), source })
        })
    }
}

/// Write `bytes` to `path` durably and atomically: a temporary file beside it, fsync,
/// rename, fsync of the directory.
pub fn write_durably(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let io = |source| OutputError::Io { path: path.to_path_buf(), source };
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{}.tmp", path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()));
    let mut file = fs::File::create(&tmp).map_err(io)?;
    file.write_all(bytes).map_err(io)?;
    file.sync_all().map_err(io)?;
    fs::rename(&tmp, path).map_err(io)?;
    sync_dir(dir).map_err(io)
}

/// fsync a directory, so that the renames in it survive a crash.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    fs::File::open(dir)?.sync_all()
}
