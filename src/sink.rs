//! Parquet and JSON output and the output directory. Every file is written atomically
//! (temporary file, fsync, rename), so a reader never sees a partial file.

use crate::control::N_ESTIMATES;
use crate::scenario::{N_PARAMS, PARAM_NAMES};
use crate::sim::{METRIC_NAMES, N_METRICS, RunRecord, RunStatus, TraceRow};
use polars::prelude::*;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(
        "output directory {0} is not empty; pass --force to overwrite the files prox-mc writes there, or --out to choose another directory"
    )]
    NotEmpty(PathBuf),
    #[error("output path {0} exists and is not a directory")]
    NotADirectory(PathBuf),
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot encode {path}: {source}")]
    Parquet { path: PathBuf, source: PolarsError },
}

/// Every file name prox-mc writes into an output directory.
pub const OUTPUT_FILES: [&str; 7] = [
    "runs.parquet",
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
                return Err(OutputError::NotEmpty(path.to_path_buf()));
            }
        }
        fs::create_dir_all(path).map_err(io)?;
        Ok(Self { path: path.to_path_buf() })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// After a command has written `written`, remove the other files prox-mc writes
    /// ([`OUTPUT_FILES`]) left by an earlier command under `--force`, so that the
    /// directory never mixes results (a stale junit.xml, say). Files prox-mc does not
    /// write are never touched.
    pub fn remove_stale(&self, written: &[&str]) -> Result<(), OutputError> {
        for name in OUTPUT_FILES.iter().filter(|n| !written.contains(n)) {
            let path = self.path.join(name);
            match fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(OutputError::Io { path, source: e });
                }
                _ => {}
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
            fs::rename(&tmp, &target).map_err(io)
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

/// runs.parquet written in row groups as chunks of runs finish, so memory stays bounded
/// by one chunk whatever the number of runs. The file is built under a hidden temporary
/// name and renamed into place by [`RunsWriter::finish`]; a campaign that stops early
/// leaves no partial runs.parquet.
pub struct RunsWriter {
    writer: polars::io::parquet::write::BatchedWriter<fs::File>,
    file: fs::File,
    tmp: PathBuf,
    target: PathBuf,
}

impl RunsWriter {
    pub fn create(dir: &OutputDir, name: &str) -> Result<Self, OutputError> {
        let target = dir.path.join(name);
        let tmp = dir.path.join(format!(".{name}.tmp"));
        let io = |source| OutputError::Io { path: target.clone(), source };
        let file = fs::File::create(&tmp).map_err(io)?;
        let opened = (|| {
            let clone = file.try_clone().map_err(io)?;
            let schema = runs_frame(&[]).map(|df| df.schema().as_ref().clone());
            schema
                .and_then(|schema| {
                    ParquetWriter::new(clone).with_compression(ParquetCompression::Zstd(None)).batched(&schema)
                })
                .map_err(|source| OutputError::Parquet { path: target.clone(), source })
        })();
        match opened {
            Ok(writer) => Ok(Self { writer, file, tmp, target }),
            Err(e) => {
                let _ = fs::remove_file(&tmp);
                Err(e)
            }
        }
    }

    /// Append one chunk of rows as a row group.
    pub fn write(&mut self, rows: &[RunRow]) -> Result<(), OutputError> {
        let parquet = |source| OutputError::Parquet { path: self.target.clone(), source };
        let df = runs_frame(rows).map_err(parquet)?;
        self.writer.write_batch(&df).map_err(|source| OutputError::Parquet { path: self.target.clone(), source })
    }

    /// Write the footer, fsync and rename into place.
    pub fn finish(self) -> Result<PathBuf, OutputError> {
        let io = |source| OutputError::Io { path: self.target.clone(), source };
        self.writer.finish().map_err(|source| OutputError::Parquet { path: self.target.clone(), source })?;
        self.file.sync_all().map_err(io)?;
        fs::rename(&self.tmp, &self.target).map_err(io)?;
        Ok(self.target.clone())
    }
}

impl Drop for RunsWriter {
    fn drop(&mut self) {
        // After `finish` the temporary name no longer exists; otherwise discard it.
        let _ = fs::remove_file(&self.tmp);
    }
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
