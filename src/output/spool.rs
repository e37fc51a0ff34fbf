//! The metric spool: every run's metric values, appended in run order to a hidden
//! fixed-width file in the output directory, so that `summary::statistics` can stream
//! the campaign as often as it needs without holding it in memory.

use super::dir::{OutputDir, OutputError};
use crate::confidence::Method;
use crate::gates::{BinomialForm, Tallies, Threshold};
use crate::sim::{METRIC_NAMES, N_METRICS};
use crate::summary::{Side, Statistics};
use polars::prelude::*;
use std::fs;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// Call `each` with every run of a part of runs.parquet (rows in (run, controller) order,
/// one per controller): its index, its sides in controller order and their statuses.
pub fn read_part_runs(
    part: &Path,
    controllers: usize,
    each: impl FnMut(u64, &[Side], &[&str]),
) -> Result<(), OutputError> {
    let parquet = |source| OutputError::Parquet { path: part.to_path_buf(), source };
    let file = fs::File::open(part).map_err(|source| OutputError::Io { path: part.to_path_buf(), source })?;
    let mut columns = vec!["run".to_string(), "status".to_string()];
    columns.extend(METRIC_NAMES.iter().cloned());
    let df = ParquetReader::new(file).with_columns(Some(columns)).finish().map_err(parquet)?;
    frame_runs(&df, part, controllers, each)
}

/// [`read_part_runs`] of rows already read (`path` names them in errors).
pub fn frame_runs(
    df: &DataFrame,
    path: &Path,
    nc: usize,
    mut each: impl FnMut(u64, &[Side], &[&str]),
) -> Result<(), OutputError> {
    let parquet = |source| OutputError::Parquet { path: path.to_path_buf(), source };
    let runs: Vec<Option<u64>> = df.column("run").and_then(|c| Ok(c.u64()?.iter().collect())).map_err(parquet)?;
    let statuses: Vec<String> = df
        .column("status")
        .and_then(|c| Ok(c.str()?.iter().map(|s| s.unwrap_or_default().to_string()).collect()))
        .map_err(parquet)?;
    let mut metrics = Vec::with_capacity(N_METRICS);
    for m in METRIC_NAMES.iter() {
        let c = df.column(m).and_then(|c| Ok(c.f64()?.iter().collect::<Vec<_>>())).map_err(parquet)?;
        metrics.push(c);
    }
    if !runs.len().is_multiple_of(nc) {
        return Err(OutputError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(format!(
                "{} rows is not a whole number of runs of {nc} controllers",
                runs.len()
            )),
        });
    }
    let mut sides = vec![Side::default(); nc];
    let mut status: Vec<&str> = vec![""; nc];
    for first in (0..runs.len()).step_by(nc) {
        for (c, side) in sides.iter_mut().enumerate() {
            let i = first + c;
            debug_assert_eq!(runs[i], runs[first]);
            status[c] = &statuses[i];
            *side = Side { ok: statuses[i] == "ok", values: std::array::from_fn(|k| metrics[k][i]) };
        }
        each(runs[first].unwrap_or_default(), &sides, &status);
    }
    Ok(())
}

/// Bytes of one controller's side of a spooled run: ok flag, presence mask, metrics.
const SIDE_BYTES: usize = 1 + 4 + 8 * N_METRICS;
// The presence mask is a u32.
const _: () = assert!(N_METRICS <= 32);

/// The metric values of every run, appended in run order to a hidden file in the output
/// directory. The file is removed when the spool is dropped.
pub struct Spool {
    writer: BufWriter<fs::File>,
    path: PathBuf,
    controllers: usize,
    buf: Vec<u8>,
}

impl Spool {
    /// Start a spool for runs flown with `controllers` controllers each.
    pub fn create(dir: &OutputDir, controllers: usize) -> Result<Self, OutputError> {
        let path = dir.path().join(".runs.metrics.tmp");
        let file = fs::File::create(&path).map_err(|source| OutputError::Io { path: path.clone(), source })?;
        Ok(Self { writer: BufWriter::new(file), path, controllers, buf: Vec::new() })
    }

    fn io(&self) -> impl Fn(std::io::Error) -> OutputError + '_ {
        |source| OutputError::Io { path: self.path.clone(), source }
    }

    /// Append the runs of one part of runs.parquet (`output::RunsWriter`): its rows are in
    /// (run, controller) order, one per controller per run. `status` is called with each
    /// row's controller index and status name.
    pub fn write_part(&mut self, part: &Path, mut status: impl FnMut(usize, &str)) -> Result<(), OutputError> {
        let mut failed = None;
        read_part_runs(part, self.controllers, |run, sides, statuses| {
            for (c, s) in statuses.iter().enumerate() {
                status(c, s);
            }
            if failed.is_none()
                && let Err(e) = self.write_run(run, sides)
            {
                failed = Some(e);
            }
        })?;
        failed.map_or(Ok(()), Err)
    }

    /// Append one run: its sides in controller order.
    fn write_run(&mut self, run: u64, sides: &[Side]) -> Result<(), OutputError> {
        self.buf.clear();
        self.buf.extend_from_slice(&run.to_le_bytes());
        for side in sides {
            let mask = side.values.iter().enumerate().fold(0u32, |m, (k, v)| m | (u32::from(v.is_some()) << k));
            self.buf.push(u8::from(side.ok));
            self.buf.extend_from_slice(&mask.to_le_bytes());
            for v in side.values {
                self.buf.extend_from_slice(&v.unwrap_or(0.0).to_le_bytes());
            }
        }
        let io = |source| OutputError::Io { path: self.path.clone(), source };
        self.writer.write_all(&self.buf).map_err(io)
    }

    /// Stream the spooled runs once, calling `f` with each run's sides in controller order.
    fn scan(&self, sides: &mut [Side], mut f: impl FnMut(&[Side])) -> Result<(), OutputError> {
        let file = fs::File::open(&self.path).map_err(self.io())?;
        let mut reader = BufReader::with_capacity(1 << 16, file);
        let mut record = vec![0u8; 8 + SIDE_BYTES * self.controllers];
        loop {
            match reader.read_exact(&mut record) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    // read_exact leaves the buffer unspecified on EOF: check the file ended
                    // on a record boundary
                    let len = fs::metadata(&self.path).map_err(self.io())?.len();
                    if len % record.len() as u64 != 0 {
                        return Err(self.io()(std::io::Error::other("the spool ends inside a record")));
                    }
                    return Ok(());
                }
                Err(e) => return Err(self.io()(e)),
            }
            for (side, bytes) in sides.iter_mut().zip(record[8..].chunks_exact(SIDE_BYTES)) {
                side.ok = bytes[0] == 1;
                let mask = u32::from_le_bytes(bytes[1..5].try_into().expect("4 bytes"));
                for (k, v) in side.values.iter_mut().enumerate() {
                    let at = 5 + 8 * k;
                    let x = f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
                    *v = (mask >> k & 1 == 1).then_some(x);
                }
            }
            f(sides);
        }
    }

    /// The evidence of the confidence gates among `thresholds`: their tallies over the
    /// spooled runs, and for a quantile gate the order statistic that is its bound
    /// (`gates::BinomialForm::bound_rank`, selected exactly by `summary::order_statistics`).
    pub fn gate_evidence(
        &mut self,
        controllers: &[&str],
        thresholds: &[Threshold],
        method: Method,
    ) -> Result<(Tallies, Vec<Option<f64>>), OutputError> {
        self.writer.flush().map_err(self.io())?;
        let mut sides = vec![Side::default(); self.controllers];
        let mut tallies = Tallies::new(thresholds, controllers, method);
        let mut bounds = vec![None; thresholds.len()];
        if thresholds.iter().all(|t| t.confidence.is_none()) {
            return Ok((tallies, bounds));
        }
        self.scan(&mut sides, |s| tallies.add(s))?;
        let mut requests = Vec::new();
        let mut wanted = Vec::new();
        for (i, t) in thresholds.iter().enumerate() {
            let Some(form) = BinomialForm::of(t, method) else { continue };
            if let (Some(rank), Some(column)) = (form.bound_rank(tallies.tallies[i].n), form.column(t, controllers)) {
                requests.push((column, rank));
                wanted.push(i);
            }
        }
        if !requests.is_empty() {
            let values = crate::summary::order_statistics(&requests, &mut |f: &mut dyn FnMut(&[Side])| {
                self.scan(&mut sides, f)
            })?;
            for (i, v) in wanted.into_iter().zip(values) {
                bounds[i] = Some(v);
            }
        }
        Ok((tallies, bounds))
    }

    /// summary.parquet and (when both controllers flew) paired.parquet, from the spooled
    /// runs; `controllers` names the controllers in campaign order. Removes the spool.
    pub fn statistics(mut self, controllers: &[&str]) -> Result<Statistics, OutputError> {
        assert_eq!(controllers.len(), self.controllers);
        self.writer.flush().map_err(self.io())?;
        let mut sides = vec![Side::default(); self.controllers];
        let path = self.path.clone();
        let scanned = crate::summary::statistics(controllers, &mut |f: &mut dyn FnMut(&[Side])| {
            self.scan(&mut sides, f).map_err(SpoolFailure::Output)
        });
        scanned.map_err(|e| match e {
            SpoolFailure::Output(e) => e,
            SpoolFailure::Polars(source) => OutputError::Parquet { path, source },
        })
    }
}

/// What a spooled statistics pass can fail with.
enum SpoolFailure {
    Output(OutputError),
    Polars(PolarsError),
}

impl From<PolarsError> for SpoolFailure {
    fn from(e: PolarsError) -> Self {
        Self::Polars(e)
    }
}

impl Drop for Spool {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}
