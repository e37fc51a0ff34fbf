//! runs.parquet written as durable part files, chunk by chunk, and assembled at the end;
//! the Hive-partitioned copy; reading rows back.

use super::dir::{HIVE_DIR, OutputDir, OutputError, sync_dir};
use super::frames::runs_frame;
use crate::campaign::RunRow;
use polars::io::parquet::write::{RowGroupIterColumns, StatisticsOptions, get_encodings};
use polars::prelude::*;
use polars_parquet::write::FallibleStreamingIterator;
use std::fs;
use std::path::{Path, PathBuf};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerKind;
    use crate::sim::{RunRecord, RunStatus};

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
