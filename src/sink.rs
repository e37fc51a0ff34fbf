//! Parquet and JSON output and the output directory. Every file is written atomically
//! (temporary file, fsync, rename), so a reader never sees a partial file.

use crate::control::N_ESTIMATES;
use crate::scenario::{N_PARAMS, PARAM_NAMES};
use crate::sim::{METRIC_NAMES, N_METRICS, RunRecord, RunStatus, TraceRow};
use polars::io::parquet::write::{RowGroupIterColumns, StatisticsOptions, get_encodings};
use polars::prelude::*;
use polars_parquet::write::FallibleStreamingIterator;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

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
    #[error("another prox-mc is writing {0} (its lock is held); wait for it or choose another --out")]
    Busy(PathBuf),
    #[error("output path {0} exists and is not a directory")]
    NotADirectory(PathBuf),
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot encode {path}: {source}")]
    Parquet { path: PathBuf, source: PolarsError },
}

/// Every file name prox-mc writes into an output directory.
pub const OUTPUT_FILES: [&str; 40] = [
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
    "fig_tune_objective.png",
    "fig_tune_objective.svg",
    "fig_tune_pareto.png",
    "fig_tune_pareto.svg",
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
    "trace.parquet",
    "summary.parquet",
    "paired.parquet",
    "manifest.json",
    "thresholds.json",
    "junit.xml",
];

/// An output directory that has passed the overwrite check and exists.
#[derive(Debug, Clone)]
pub struct OutputDir {
    path: PathBuf,
}

impl OutputDir {
    /// Refuse a non-empty directory unless `force`; then create it.
    pub fn prepare(path: &Path, force: bool) -> Result<Self, OutputError> {
        let io = |source| OutputError::Io { path: path.to_path_buf(), source };
        if path.exists() {
            if !path.is_dir() {
                return Err(OutputError::NotADirectory(path.to_path_buf()));
            }
            let non_empty = fs::read_dir(path).map_err(io)?.next().is_some();
            if non_empty && !force {
                if path.join(".runs.parquet.parts").join("state.json").exists() {
                    return Err(OutputError::Interrupted(path.to_path_buf()));
                }
                return Err(OutputError::NotEmpty(path.to_path_buf()));
            }
        }
        fs::create_dir_all(path).map_err(io)?;
        Ok(Self { path: path.to_path_buf() })
    }

    /// An existing directory, for `--resume` (no emptiness check).
    pub fn existing(path: &Path) -> Result<Self, OutputError> {
        if !path.is_dir() {
            return Err(OutputError::NotADirectory(path.to_path_buf()));
        }
        Ok(Self { path: path.to_path_buf() })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// After a command has written `written`, remove the other files prox-mc writes
    /// ([`OUTPUT_FILES`]) left by an earlier command under `--force`, so that the
    /// directory never mixes results (a stale junit.xml, say). Files prox-mc does not
    /// write are never touched; a `best.yaml` is removed only if it starts with the
    /// header `prox-mc tune` writes.
    pub fn remove_stale(&self, written: &[&str]) -> Result<(), OutputError> {
        for name in OUTPUT_FILES.iter().filter(|n| !written.contains(n)) {
            let path = self.path.join(name);
            // best.yaml is a common name: only one that `prox-mc tune` wrote is removed
            if *name == "best.yaml"
                && !fs::read_to_string(&path).is_ok_and(|t| t.starts_with(crate::tune::BEST_YAML_HEADER))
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
        // The Hive-partitioned copy, if it is one (only `controller=*` directories).
        let hive = self.path.join(HIVE_DIR);
        if !written.contains(&HIVE_DIR) && hive.is_dir() {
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

    /// Write a freshly built DataFrame as zstd-compressed Parquet, atomically.
    pub fn write_frame(&self, name: &str, df: PolarsResult<DataFrame>) -> Result<PathBuf, OutputError> {
        let path = self.path.join(name);
        let mut df = df.map_err(|source| OutputError::Parquet { path: path.clone(), source })?;
        self.write_atomic(name, |file| {
            ParquetWriter::new(file)
                .with_compression(ParquetCompression::Zstd(None))
                .finish(&mut df)
                .map(|_| ())
                .map_err(|source| OutputError::Parquet { path: path.clone(), source })
        })
    }
}

/// One row of runs.parquet: a run's record and the scenario values it applied (`None`
/// when its scenario could not be drawn).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub record: RunRecord,
    pub params: Option<[f64; N_PARAMS]>,
}

/// The runs.parquet columns, one row per record, in the given order: `run`, `controller`,
/// `status`, `diverged_at_s` [s], `message`, the metrics of [`METRIC_NAMES`], then the
/// applied scenario values of [`PARAM_NAMES`] (`p_*`).
pub fn runs_frame(rows: &[RunRow]) -> PolarsResult<DataFrame> {
    let mut cols: Vec<Column> = vec![
        Column::new("run".into(), rows.iter().map(|r| r.record.run).collect::<Vec<u64>>()),
        Column::new("controller".into(), rows.iter().map(|r| r.record.controller.name()).collect::<Vec<_>>()),
        Column::new("status".into(), rows.iter().map(|r| r.record.status.name()).collect::<Vec<_>>()),
        Column::new(
            "diverged_at_s".into(),
            rows.iter()
                .map(|r| match r.record.status {
                    RunStatus::Diverged { at_s, .. } => Some(at_s),
                    _ => None,
                })
                .collect::<Vec<Option<f64>>>(),
        ),
        Column::new("message".into(), rows.iter().map(|r| r.record.status.message()).collect::<Vec<Option<&str>>>()),
    ];
    let metrics: Vec<Option<[Option<f64>; N_METRICS]>> =
        rows.iter().map(|r| r.record.metrics.as_ref().map(|m| m.values())).collect();
    for (k, name) in METRIC_NAMES.iter().enumerate() {
        let v: Vec<Option<f64>> = metrics.iter().map(|m| m.and_then(|m| m[k])).collect();
        cols.push(Column::new(name.as_str().into(), v));
    }
    for (k, name) in PARAM_NAMES.iter().enumerate() {
        let v: Vec<Option<f64>> = rows.iter().map(|r| r.params.map(|p| p[k])).collect();
        cols.push(Column::new(name.as_str().into(), v));
    }
    DataFrame::new(rows.len(), cols)
}

/// Chunks of runs per row group of runs.parquet (16,384 runs with the campaign's chunks
/// of 256). One column of one row group is in memory at a time while the file is
/// assembled: about 256 kB of f64 for two controllers.
pub const PARTS_PER_ROW_GROUP: usize = 64;

/// runs.parquet, written as runs finish with memory that does not grow with the number of
/// runs, and durable chunk by chunk.
///
/// Each chunk of rows is written at once to its own small part file in a hidden
/// directory next to the target (`.<name>.parts/part-NNNNNN.parquet`), atomically: a
/// temporary file, fsync, rename, then fsync of the directory. So a part that exists is
/// complete, a crash loses at most the chunk in flight, and [`RunsWriter::resume`] picks
/// up the parts an interrupted campaign left. The flight holds one chunk whatever the
/// number of runs.
///
/// [`RunsWriter::finish`] then assembles runs.parquet from the parts,
/// [`PARTS_PER_ROW_GROUP`] parts per row group, one column at a time: for each column it
/// reads that column from each part of the group, encodes and compresses it and writes
/// the column chunk before reading the next. (polars' own batched writer keeps about 3 kB
/// of page and chunk metadata per column chunk until the footer, so a row group per chunk
/// of runs would grow by ~0.24 MB per chunk: 23 MB at 100,000 runs.) The file is built
/// under a hidden temporary name and renamed into place; a campaign that stops early
/// leaves no partial runs.parquet. The parts stay until [`RunsWriter::remove_parts`],
/// which a command calls once every output is written; a failed or interrupted command
/// leaves them for `--resume`.
pub struct RunsWriter {
    parts_dir: PathBuf,
    /// held open with an exclusive lock while the writer lives: a second prox-mc writing
    /// the same directory is refused
    _lock: Option<fs::File>,
    /// remove the parts when dropped (outputs that cannot be resumed: tune, merge)
    discard_on_drop: bool,
    /// rows of each part, in order
    parts: Vec<usize>,
    parts_per_row_group: usize,
    schema: Schema,
    tmp: PathBuf,
    target: PathBuf,
}

impl RunsWriter {
    /// A runs.parquet writer: rows by [`runs_frame`].
    pub fn create(dir: &OutputDir, name: &str) -> Result<Self, OutputError> {
        Self::create_with_schema(dir, name, runs_schema(dir, name)?)
    }

    /// A writer of frames with `schema`, fed by [`RunsWriter::write_frame`]. Any parts
    /// left by an earlier command are discarded.
    pub fn create_with_schema(dir: &OutputDir, name: &str, schema: Schema) -> Result<Self, OutputError> {
        let mut writer = Self::new(dir, name, schema);
        let parts_dir = writer.parts_dir.clone();
        let io = |source| OutputError::Io { path: parts_dir.clone(), source };
        if writer.parts_dir.exists() {
            fs::remove_dir_all(&writer.parts_dir).map_err(io)?;
        }
        fs::create_dir(&writer.parts_dir).map_err(io)?;
        sync_dir(&dir.path).map_err(io)?;
        writer.lock()?;
        Ok(writer)
    }

    /// A runs.parquet writer that keeps the complete parts an interrupted command left:
    /// parts 0, 1, .. up to the first missing one (a later part, or a temporary file,
    /// is deleted). Returns the writer; [`RunsWriter::part_count`] says how many parts it
    /// kept.
    pub fn resume(dir: &OutputDir, name: &str) -> Result<Self, OutputError> {
        let mut writer = Self::new(dir, name, runs_schema(dir, name)?);
        let parts_dir = writer.parts_dir.clone();
        let io = |source| OutputError::Io { path: parts_dir.clone(), source };
        if !writer.parts_dir.is_dir() {
            fs::create_dir(&writer.parts_dir).map_err(io)?;
        }
        writer.lock()?;
        loop {
            let path = writer.part(writer.parts.len());
            if !path.exists() {
                break;
            }
            let rows = ParquetReader::new(fs::File::open(&path).map_err(io)?)
                .num_rows()
                .map_err(|source| OutputError::Parquet { path: path.clone(), source })?;
            writer.parts.push(rows);
        }
        for entry in fs::read_dir(&writer.parts_dir).map_err(io)? {
            let path = entry.map_err(io)?.path();
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let kept =
                (0..writer.parts.len()).any(|k| writer.part(k) == path) || KEEP_IN_PARTS.contains(&name.as_str());
            if !kept {
                fs::remove_file(&path).map_err(io)?;
            }
        }
        Ok(writer)
    }

    /// Take the exclusive lock of the parts directory, or refuse.
    fn lock(&mut self) -> Result<(), OutputError> {
        let path = self.parts_dir.join("lock");
        let io = |source| OutputError::Io { path: path.clone(), source };
        let file = fs::OpenOptions::new().create(true).truncate(false).write(true).open(&path).map_err(io)?;
        match file.try_lock() {
            Ok(()) => {
                self._lock = Some(file);
                Ok(())
            }
            Err(fs::TryLockError::WouldBlock) => Err(OutputError::Busy(self.parts_dir.clone())),
            Err(fs::TryLockError::Error(e)) => Err(io(e)),
        }
    }

    /// Remove the parts when the writer is dropped without `remove_parts` (a command
    /// whose output cannot be resumed).
    pub fn discard_on_drop(mut self) -> Self {
        self.discard_on_drop = true;
        self
    }

    fn new(dir: &OutputDir, name: &str, schema: Schema) -> Self {
        Self {
            _lock: None,
            discard_on_drop: false,
            parts_dir: dir.path.join(format!(".{name}.parts")),
            parts: Vec::new(),
            parts_per_row_group: PARTS_PER_ROW_GROUP,
            schema,
            tmp: dir.path.join(format!(".{name}.tmp")),
            target: dir.path.join(name),
        }
    }

    /// Group `n` parts per row group instead of [`PARTS_PER_ROW_GROUP`].
    pub fn with_parts_per_row_group(mut self, n: usize) -> Self {
        self.parts_per_row_group = n.max(1);
        self
    }

    /// Number of complete parts.
    pub fn part_count(&self) -> usize {
        self.parts.len()
    }

    /// The complete parts, in order.
    pub fn part_paths(&self) -> Vec<PathBuf> {
        (0..self.parts.len()).map(|k| self.part(k)).collect()
    }

    fn part(&self, k: usize) -> PathBuf {
        self.parts_dir.join(format!("part-{k:06}.parquet"))
    }

    /// Write one chunk of rows as the next part.
    pub fn write(&mut self, rows: &[RunRow]) -> Result<(), OutputError> {
        let parquet = |source| OutputError::Parquet { path: self.target.clone(), source };
        self.write_frame(runs_frame(rows).map_err(parquet)?)
    }

    /// Write one chunk, a frame with the writer's schema, as the next part: durably
    /// (temporary file, fsync, rename, directory fsync).
    pub fn write_frame(&mut self, mut df: DataFrame) -> Result<(), OutputError> {
        if df.height() == 0 {
            return Ok(());
        }
        debug_assert_eq!(df.schema().as_ref(), &self.schema);
        let path = self.part(self.parts.len());
        let tmp = self.parts_dir.join(".part.tmp");
        let rows = df.height();
        let io = |source| OutputError::Io { path: path.clone(), source };
        let mut file = fs::File::create(&tmp).map_err(io)?;
        ParquetWriter::new(&mut file)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(&mut df)
            .map_err(|source| OutputError::Parquet { path: path.clone(), source })?;
        file.sync_all().map_err(io)?;
        fs::rename(&tmp, &path).map_err(io)?;
        sync_dir(&self.parts_dir).map_err(io)?;
        self.parts.push(rows);
        Ok(())
    }

    /// Remove the parts, once every output of the command is written.
    pub fn remove_parts(self) -> Result<(), OutputError> {
        fs::remove_dir_all(&self.parts_dir).map_err(|source| OutputError::Io { path: self.parts_dir.clone(), source })
    }

    /// Assemble runs.parquet from the parts, fsync and rename it into place.
    pub fn finish(&self) -> Result<PathBuf, OutputError> {
        let io = |source| OutputError::Io { path: self.target.clone(), source };
        let parquet = |source| OutputError::Parquet { path: self.target.clone(), source };
        let file = fs::File::create(&self.tmp).map_err(io)?;
        let schema = &self.schema;
        let compression = ParquetCompression::Zstd(None);
        let mut writer = ParquetWriter::new(file.try_clone().map_err(io)?)
            .with_compression(compression)
            .batched(schema)
            .map_err(parquet)?;
        let fields = writer.parquet_schema().fields().to_vec();
        let encodings: Vec<Vec<_>> = get_encodings(&schema.to_arrow(CompatLevel::newest())).iter().cloned().collect();
        let options = polars_parquet::write::WriteOptions {
            statistics: StatisticsOptions::default(),
            version: polars_parquet::write::Version::V1,
            compression: compression.into(),
            data_page_size: None,
        };
        let names: Vec<PlSmallStr> = schema.iter_names().cloned().collect();
        let mut first = 0;
        for group in self.parts.chunks(self.parts_per_row_group) {
            let parts: Vec<PathBuf> = (first..first + group.len()).map(|k| self.part(k)).collect();
            first += group.len();
            let rows: usize = group.iter().sum();
            let columns = names.clone().into_iter().zip(fields.clone()).zip(encodings.clone()).map(
                move |((name, field), encoding)| -> PolarsResult<_> {
                    let array = read_column(&parts, &name, rows)?;
                    let mut pages = polars_parquet::write::array_to_columns(array, field, options, &encoding)?;
                    let pages = pages.pop().expect("a flat column has one leaf");
                    let pages = pages.map(|p| {
                        p.map_err(|e| polars_parquet::parquet::error::ParquetError::FeatureNotSupported(e.to_string()))
                    });
                    let compressed =
                        polars_parquet::write::Compressor::new_from_vec(pages, options.compression, vec![]);
                    Ok(polars_parquet::write::DynStreamingIterator::new(compressed.map_err(PolarsError::from)))
                },
            );
            let columns: RowGroupIterColumns<'static, PolarsError> = polars_parquet::write::DynIter::new(columns);
            writer.get_writer().lock().expect("not poisoned").write(rows as u64, columns).map_err(parquet)?;
        }
        writer.finish().map_err(parquet)?;
        file.sync_all().map_err(io)?;
        fs::rename(&self.tmp, &self.target).map_err(io)?;
        sync_dir(self.target.parent().unwrap_or(Path::new("."))).map_err(io)?;
        Ok(self.target.clone())
    }
}

/// Column `name` of the part files `parts` (`rows` rows in all), as one Arrow array.
fn read_column(parts: &[PathBuf], name: &PlSmallStr, rows: usize) -> PolarsResult<ArrayRef> {
    let mut column: Option<Series> = None;
    for part in parts {
        let file = fs::File::open(part).map_err(|e| polars_err!(ComputeError: "{}: {e}", part.display()))?;
        let df = ParquetReader::new(file).with_columns(Some(vec![name.to_string()])).finish()?;
        let s = df.column(name)?.as_materialized_series().clone();
        match &mut column {
            None => column = Some(s),
            Some(c) => {
                c.append(&s)?;
            }
        }
    }
    let column = column.expect("a row group has parts").rechunk();
    debug_assert_eq!(column.len(), rows);
    Ok(column.to_arrow(0, CompatLevel::newest()))
}

impl Drop for RunsWriter {
    fn drop(&mut self) {
        // After `finish` the temporary name no longer exists; otherwise discard it. The
        // parts stay for `--resume` unless `remove_parts` took them.
        let _ = fs::remove_file(&self.tmp);
        let _ = fs::remove_file(self.parts_dir.join(".part.tmp"));
        if self.discard_on_drop {
            let _ = fs::remove_dir_all(&self.parts_dir);
        }
    }
}

/// Files of a parts directory that are not parts and that `RunsWriter::resume` keeps.
const KEEP_IN_PARTS: [&str; 2] = ["state.json", "lock"];

/// The Hive-partitioned copy of runs.parquet: `runs/controller=<name>/part-NNNNNN.parquet`,
/// one file per controller per part, without the `controller` column (its value is in the
/// path, as Hive partitioning has it). DuckDB, Spark and polars scan `runs/` as one table.
pub const HIVE_DIR: &str = "runs";

/// Write part `k` (a runs.parquet part file) into the Hive-partitioned copy under `dir`.
pub fn write_hive_part(dir: &OutputDir, part: &Path, k: usize) -> Result<(), OutputError> {
    let parquet = |source| OutputError::Parquet { path: part.to_path_buf(), source };
    let file = fs::File::open(part).map_err(|source| OutputError::Io { path: part.to_path_buf(), source })?;
    let df = ParquetReader::new(file).finish().map_err(parquet)?;
    let names: Vec<String> = df
        .column("controller")
        .and_then(|c| Ok(c.str()?.unique()?.sort(Default::default())))
        .map_err(parquet)?
        .iter()
        .flatten()
        .map(String::from)
        .collect();
    for name in names {
        let mask = df.column("controller").and_then(|c| Ok(c.str()?.equal(name.as_str()))).map_err(parquet)?;
        let rows = df.filter(&mask).and_then(|d| d.drop("controller")).map_err(parquet)?;
        let sub = OutputDir { path: dir.path.join(HIVE_DIR).join(format!("controller={name}")) };
        fs::create_dir_all(&sub.path).map_err(|source| OutputError::Io { path: sub.path.clone(), source })?;
        sub.write_frame(&format!("part-{k:06}.parquet"), Ok(rows))?;
    }
    Ok(())
}

/// Rows `offset..offset + len` of a Parquet file (`prox-mc merge` reads shards by chunk).
pub fn read_rows(path: &Path, offset: usize, len: usize) -> Result<DataFrame, OutputError> {
    let file = fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
    ParquetReader::new(file)
        .with_slice(Some((offset, len)))
        .finish()
        .map_err(|source| OutputError::Parquet { path: path.to_path_buf(), source })
}

/// The `run` of a frame's first row (`None` for an empty frame).
pub fn first_run(df: &DataFrame) -> Option<u64> {
    df.column("run").ok()?.u64().ok()?.iter().next()?
}

/// Rows of a Parquet file, from its footer.
pub fn row_count(path: &Path) -> Result<usize, OutputError> {
    let file = fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
    ParquetReader::new(file).num_rows().map_err(|source| OutputError::Parquet { path: path.to_path_buf(), source })
}

/// The runs.parquet schema.
fn runs_schema(dir: &OutputDir, name: &str) -> Result<Schema, OutputError> {
    let df = runs_frame(&[]).map_err(|source| OutputError::Parquet { path: dir.path.join(name), source })?;
    Ok(df.schema().as_ref().clone())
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

/// Names of the adaptive-estimate columns of trace.parquet.
pub const ESTIMATE_NAMES: [&str; N_ESTIMATES] = [
    "theta_hat_1",
    "theta_hat_2",
    "theta_hat_3",
    "theta_hat_4",
    "theta_hat_5",
    "theta_hat_6",
    "m_hat",
    "vartheta_hat",
    "eta_hat",
    "c1_hat",
    "c2_hat",
];

/// trace.parquet: `t_s`, `controller`, the 12 error components, `f_1..3` [N] and
/// `tau_1..3` [N m] (chaser frame), `chi` and the AFT estimates (null for PD-H-infinity).
pub fn trace_frame(rows: &[TraceRow]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("t_s".into(), rows.iter().map(|r| r.t_s).collect::<Vec<_>>()),
        Column::new("controller".into(), rows.iter().map(|r| r.controller.name()).collect::<Vec<_>>()),
    ];
    type Field = (&'static str, fn(&TraceRow) -> [f64; 3]);
    let vectors: [Field; 6] = [
        ("q_e", |r| r.q_e),
        ("w_e", |r| r.w_e),
        ("r_e", |r| r.r_e),
        ("v_e", |r| r.v_e),
        ("f", |r| r.f_b),
        ("tau", |r| r.tau_b),
    ];
    for (name, get) in vectors {
        for k in 0..3 {
            cols.push(Column::new(
                format!("{name}_{}", k + 1).into(),
                rows.iter().map(|r| get(r)[k]).collect::<Vec<_>>(),
            ));
        }
    }
    cols.push(Column::new("chi".into(), rows.iter().map(|r| r.chi).collect::<Vec<_>>()));
    for (k, name) in ESTIMATE_NAMES.iter().enumerate() {
        cols.push(Column::new((*name).into(), rows.iter().map(|r| r.estimates.map(|e| e[k])).collect::<Vec<_>>()));
    }
    DataFrame::new(rows.len(), cols)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerKind;

    /// Synthetic rows: every column kind (integers, strings with nulls, floats with
    /// nulls), distinct per row.
    fn rows(runs: std::ops::Range<u64>) -> Vec<RunRow> {
        runs.flat_map(|run| {
            [ControllerKind::Aft, ControllerKind::PdHinf].map(|controller| {
                let failed = run % 3 == 0;
                let status = if failed {
                    RunStatus::Diverged { at_s: run as f64 * 0.5, reason: format!("run {run} diverged") }
                } else {
                    RunStatus::Ok
                };
                let params = (run % 5 != 0).then(|| std::array::from_fn(|k| run as f64 + k as f64 * 1e-3));
                RunRow { record: RunRecord { run, controller, status, metrics: None }, params }
            })
        })
        .collect()
    }

    /// Oracle: runs.parquet assembled from parts, several row groups, equals the frame of
    /// all rows at once, with the row groups the grouping implies; nothing else is left.
    #[test]
    fn assembled_runs_parquet_equals_the_whole_frame_across_row_groups() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = OutputDir::prepare(tmp.path(), false).unwrap();
        let mut writer = RunsWriter::create(&dir, "runs.parquet").unwrap().with_parts_per_row_group(2);
        let chunks = [0..3, 3..10, 10..11, 11..20, 20..26];
        for c in chunks.clone() {
            writer.write(&rows(c)).unwrap();
        }
        let path = writer.finish().unwrap();
        writer.remove_parts().unwrap();
        let mut file = fs::File::open(&path).unwrap();
        let metadata = ParquetReader::new(&mut file).get_metadata().unwrap().clone();
        let groups: Vec<usize> = metadata.row_groups.iter().map(|g| g.num_rows()).collect();
        assert_eq!(groups, [2 * 10, 2 * 10, 2 * 6]);
        let got = ParquetReader::new(fs::File::open(&path).unwrap()).finish().unwrap();
        let want = runs_frame(&rows(0..26)).unwrap();
        assert!(got.equals_missing(&want), "{got}\n{want}");
        let left: Vec<_> = fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["runs.parquet"]);
    }

    /// A writer dropped before `finish` (a failed or interrupted campaign) leaves its
    /// complete parts for `--resume`, and no temporary file; resuming keeps parts 0..k up
    /// to the first gap and assembles the same file as an uninterrupted writer.
    #[test]
    fn an_unfinished_writer_leaves_complete_parts_that_resume_keeps() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = OutputDir::prepare(tmp.path(), false).unwrap();
        let mut writer = RunsWriter::create(&dir, "runs.parquet").unwrap();
        writer.write(&rows(0..4)).unwrap();
        writer.write(&rows(4..9)).unwrap();
        drop(writer);
        let parts = tmp.path().join(".runs.parquet.parts");
        let left: Vec<_> = fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, [".runs.parquet.parts"]);
        // a crash mid-write leaves a temporary file, and a stray later part
        fs::write(parts.join(".part.tmp"), b"half").unwrap();
        fs::write(parts.join("part-000005.parquet"), b"stray").unwrap();
        fs::write(parts.join("state.json"), b"{}").unwrap();
        let mut resumed = RunsWriter::resume(&dir, "runs.parquet").unwrap();
        assert_eq!(resumed.part_count(), 2);
        let mut left: Vec<String> =
            fs::read_dir(&parts).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        left.sort();
        assert_eq!(
            left,
            ["lock", "part-000000.parquet", "part-000001.parquet", "state.json"],
            "the temporary and the stray part are gone"
        );
        assert!(matches!(RunsWriter::resume(&dir, "runs.parquet"), Err(OutputError::Busy(_))), "one writer at a time");
        resumed.write(&rows(9..12)).unwrap();
        let path = resumed.finish().unwrap();
        let got = ParquetReader::new(fs::File::open(&path).unwrap()).finish().unwrap();
        assert!(got.equals_missing(&runs_frame(&rows(0..12)).unwrap()));
        resumed.remove_parts().unwrap();
        assert!(!parts.exists());
    }
}
