//! Parquet output and the output directory: runs.parquet and trace.parquet, each written
//! atomically (temporary file, fsync, rename) so a reader never sees a partial file.

use crate::control::N_ESTIMATES;
use crate::sim::{ERROR_NAMES, RunRecord, RunStatus, TraceRow};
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

/// The runs.parquet columns of the contract, one row per record, in the given order.
pub fn runs_frame(records: &[RunRecord]) -> PolarsResult<DataFrame> {
    let mut cols: Vec<Column> = vec![
        Column::new("run".into(), records.iter().map(|r| r.run).collect::<Vec<u64>>()),
        Column::new("controller".into(), records.iter().map(|r| r.controller.name()).collect::<Vec<_>>()),
        Column::new("status".into(), records.iter().map(|r| r.status.name()).collect::<Vec<_>>()),
        Column::new(
            "diverged_at_s".into(),
            records
                .iter()
                .map(|r| match r.status {
                    RunStatus::Diverged { at_s, .. } => Some(at_s),
                    RunStatus::Ok => None,
                })
                .collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "message".into(),
            records
                .iter()
                .map(|r| match &r.status {
                    RunStatus::Diverged { reason, .. } => Some(reason.as_str()),
                    RunStatus::Ok => None,
                })
                .collect::<Vec<Option<&str>>>(),
        ),
    ];
    for (i, e) in ERROR_NAMES.iter().enumerate() {
        let col = |suffix: &str, f: &dyn Fn(&crate::metrics::ErrorSummary) -> Option<f64>| {
            let v: Vec<Option<f64>> =
                records.iter().map(|r| r.metrics.as_ref().and_then(|m| f(&m.errors[i]))).collect();
            Column::new(format!("{e}_{suffix}").into(), v)
        };
        cols.push(col("settle_s", &|s| s.settle_s));
        cols.push(col("steady_peak", &|s| Some(s.steady_peak)));
        cols.push(col("steady_rms", &|s| Some(s.steady_rms)));
    }
    let effort = |name: &str, f: &dyn Fn(&crate::metrics::EffortSummary) -> f64| {
        let v: Vec<Option<f64>> = records.iter().map(|r| r.metrics.as_ref().map(|m| f(&m.effort))).collect();
        Column::new(name.into(), v)
    };
    cols.push(effort("force_impulse_ns", &|e| e.force_impulse_ns));
    cols.push(effort("torque_impulse_nms", &|e| e.torque_impulse_nms));
    cols.push(effort("force_peak_n", &|e| e.force_peak_n));
    cols.push(effort("torque_peak_nm", &|e| e.torque_peak_nm));
    cols.push(effort("delta_v_m_s", &|e| e.delta_v_m_s));
    DataFrame::new(records.len(), cols)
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
