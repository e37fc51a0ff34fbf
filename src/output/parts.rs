//! runs.parquet written as durable part files, chunk by chunk, and assembled at the end;
//! the Hive-partitioned copy; reading rows back.

use super::dir::{HIVE_DIR, OutputDir, OutputError, sync_dir, write_durably};
use super::frames::{RunsLayout, runs_frame};
use super::manifest::{PartRecord, ResumeState};
use crate::campaign::RunRow;
use polars::io::parquet::write::KeyValueMetadata;
use polars::io::parquet::write::{RowGroupIterColumns, StatisticsOptions, get_encodings};
use polars::prelude::*;
use polars_parquet::write::FallibleStreamingIterator;
use polars_parquet::write::KeyValue;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// Chunks of runs per row group of runs.parquet (16,384 runs with the campaign's chunks
/// of 256). One column of one row group is in memory at a time while the file is
/// assembled: about 256 kB of f64 for two controllers.
pub const PARTS_PER_ROW_GROUP: usize = 64;

/// runs.parquet, written as runs finish with memory that does not grow with the number of
/// runs, durable chunk by chunk, and assembled only from parts that prove what they hold.
///
/// Each chunk of rows is written at once to its own small part file in a hidden
/// directory next to the target (`.<name>.parts/part-NNNNNN.parquet`, N the chunk index),
/// atomically: a temporary file, fsync, rename, then fsync of the directory. The part
/// carries in its Parquet key-value metadata the campaign hash and the run range it holds,
/// and its SHA-256 is recorded in the writer's ledger when it is committed (for `run`,
/// durably in `state.json` beside the parts: [`PartRecord`]). So a part that exists is
/// complete, a crash loses at most the chunk in flight, and [`RunsWriter::resume`] keeps
/// only the parts an interrupted campaign left that verify: their checksum, campaign
/// hash, run range and rows are what was recorded and expected. A part that fails is set
/// aside (moved to `.<name>.rejected/`, never deleted) and flown again. The flight holds
/// one chunk whatever the number of runs.
///
/// [`RunsWriter::finish`] verifies every part's checksum again, then assembles
/// runs.parquet from the parts, [`PARTS_PER_ROW_GROUP`] parts per row group, one column
/// at a time: for each column it reads that column from each part of the group, encodes
/// and compresses it and writes the column chunk before reading the next. (polars' own
/// batched writer keeps about 3 kB of page and chunk metadata per column chunk until the
/// footer, so a row group per chunk of runs would grow by ~0.24 MB per chunk: 23 MB at
/// 100,000 runs.) The file is built under a hidden temporary name and renamed into place;
/// a campaign that stops early leaves no partial runs.parquet. The parts stay until
/// [`RunsWriter::remove_parts`], which a command calls once every output is written; a
/// failed or interrupted command leaves them for `--resume`.
pub struct RunsWriter {
    parts_dir: PathBuf,
    /// remove the parts when dropped (outputs that cannot be resumed: tune, merge)
    discard_on_drop: bool,
    /// the campaign hash every part carries
    identity: String,
    /// the committed parts, by chunk index
    parts: BTreeMap<u64, PartRecord>,
    /// the record kept durably in `state.json` (`run`), with `parts` in it
    state: Option<ResumeState>,
    parts_per_row_group: usize,
    schema: Schema,
    /// the campaign-dependent columns of [`RunsWriter::write`]'s frames
    layout: RunsLayout,
    tmp: PathBuf,
    target: PathBuf,
}

/// A part that [`RunsWriter::resume`] set aside, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// the part's chunk index
    pub index: u64,
    /// where it was moved
    pub moved_to: PathBuf,
    /// the check it failed
    pub reason: String,
}

/// Parquet key-value keys of a part file.
const KEY_HASH: &str = "prox_mc.campaign_hash";
const KEY_RUNS: &str = "prox_mc.runs";

impl RunsWriter {
    /// A runs.parquet writer for a campaign, its ledger kept durably in `state` (written
    /// now to `state.json`). Any parts left by an earlier command are discarded.
    pub fn create(dir: &OutputDir, name: &str, state: ResumeState, layout: &RunsLayout) -> Result<Self, OutputError> {
        let schema = runs_schema(dir, name, layout)?;
        let mut writer = Self::new(dir, name, schema, &state.campaign_hash);
        writer.layout = layout.clone();
        writer.fresh(dir)?;
        writer.state = Some(state);
        writer.save_state()?;
        Ok(writer)
    }

    /// A writer of frames with `schema` whose parts carry `identity`, fed by
    /// [`RunsWriter::append_frame`]; its ledger is in memory only (a command that cannot
    /// be resumed). Any parts left by an earlier command are discarded.
    pub fn create_with_schema(
        dir: &OutputDir,
        name: &str,
        schema: Schema,
        identity: &str,
    ) -> Result<Self, OutputError> {
        let mut writer = Self::new(dir, name, schema, identity);
        writer.fresh(dir)?;
        Ok(writer)
    }

    fn fresh(&mut self, dir: &OutputDir) -> Result<(), OutputError> {
        let parts_dir = self.parts_dir.clone();
        let io = |source| OutputError::Io { path: parts_dir.clone(), source };
        if self.parts_dir.exists() {
            fs::remove_dir_all(&self.parts_dir).map_err(io)?;
        }
        fs::create_dir(&self.parts_dir).map_err(io)?;
        sync_dir(&dir.path).map_err(io)
    }

    /// A runs.parquet writer that keeps the parts an interrupted campaign left, each
    /// verified against `state` (read from `state.json` and checked by the caller) and
    /// against `expected`, the chunk indices and run ranges of the campaign (or shard),
    /// with `controllers` rows per run. A part is kept when its file's SHA-256 is the one
    /// recorded when it was committed, its metadata names the campaign hash and its run
    /// range, and it holds exactly the rows of those runs in order; any other part file
    /// (corrupted, swapped, from another campaign, or never recorded) is set aside and
    /// reported. Temporary files are deleted.
    pub fn resume(
        dir: &OutputDir,
        name: &str,
        state: ResumeState,
        expected: &[(u64, std::ops::Range<u64>)],
        controllers: usize,
        layout: &RunsLayout,
    ) -> Result<(Self, Vec<Rejected>), OutputError> {
        let mut writer = Self::new(dir, name, runs_schema(dir, name, layout)?, &state.campaign_hash);
        writer.layout = layout.clone();
        let parts_dir = writer.parts_dir.clone();
        let io = |source| OutputError::Io { path: parts_dir.clone(), source };
        if !writer.parts_dir.is_dir() {
            fs::create_dir(&writer.parts_dir).map_err(io)?;
        }
        let recorded: BTreeMap<u64, PartRecord> = state.parts.iter().map(|p| (p.index, p.clone())).collect();
        let mut rejected = Vec::new();
        let mut entries: Vec<PathBuf> = fs::read_dir(&writer.parts_dir)
            .map_err(io)?
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()
            .map_err(io)?;
        entries.sort();
        for path in entries {
            let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if file == "state.json" {
                continue;
            }
            let Some(index) = part_index(&file) else {
                // a temporary file of a crash, or a lock file of an older prox-mc
                fs::remove_file(&path).map_err(io)?;
                continue;
            };
            let want = expected.iter().find(|(k, _)| *k == index).map(|(_, r)| r.clone());
            let verdict = match (want, recorded.get(&index)) {
                (None, _) => Err(format!("chunk {index} is not one of this campaign's")),
                (Some(_), None) => Err("it was never recorded as committed (a crash before its record)".to_string()),
                (Some(runs), Some(record)) => verify_part(&path, record, &state.campaign_hash, &runs, controllers),
            };
            match verdict {
                Ok(record) => {
                    writer.parts.insert(index, record);
                }
                Err(reason) => {
                    let moved_to = writer.set_aside(&path, &file)?;
                    rejected.push(Rejected { index, moved_to, reason });
                }
            }
        }
        let mut state = state;
        state.parts = writer.parts.values().cloned().collect();
        writer.state = Some(state);
        writer.save_state()?;
        Ok((writer, rejected))
    }

    /// Move a part that failed verification out of the parts directory, keeping it.
    fn set_aside(&self, path: &Path, file: &str) -> Result<PathBuf, OutputError> {
        let aside = self.parts_dir.with_extension("rejected");
        let io = |source| OutputError::Io { path: aside.clone(), source };
        fs::create_dir_all(&aside).map_err(io)?;
        let mut target = aside.join(file);
        let mut n = 1;
        while target.exists() {
            target = aside.join(format!("{file}.{n}"));
            n += 1;
        }
        fs::rename(path, &target).map_err(io)?;
        sync_dir(&aside).and_then(|()| sync_dir(&self.parts_dir)).map_err(io)?;
        Ok(target)
    }

    /// Remove the parts when the writer is dropped without `remove_parts` (a command
    /// whose output cannot be resumed).
    pub fn discard_on_drop(mut self) -> Self {
        self.discard_on_drop = true;
        self
    }

    fn new(dir: &OutputDir, name: &str, schema: Schema, identity: &str) -> Self {
        Self {
            discard_on_drop: false,
            parts_dir: dir.path.join(format!(".{name}.parts")),
            identity: identity.to_string(),
            parts: BTreeMap::new(),
            state: None,
            parts_per_row_group: PARTS_PER_ROW_GROUP,
            schema,
            layout: RunsLayout::default(),
            tmp: dir.path.join(format!(".{name}.tmp")),
            target: dir.path.join(name),
        }
    }

    /// Group `n` parts per row group instead of [`PARTS_PER_ROW_GROUP`].
    pub fn with_parts_per_row_group(mut self, n: usize) -> Self {
        self.parts_per_row_group = n.max(1);
        self
    }

    /// Number of committed parts.
    pub fn part_count(&self) -> usize {
        self.parts.len()
    }

    /// Whether chunk `index` is committed.
    pub fn has_part(&self, index: u64) -> bool {
        self.parts.contains_key(&index)
    }

    /// The committed parts' records, by chunk index.
    pub fn records(&self) -> impl Iterator<Item = &PartRecord> {
        self.parts.values()
    }

    /// The committed parts, by chunk index.
    pub fn part_paths(&self) -> Vec<PathBuf> {
        self.parts.keys().map(|&k| self.part(k)).collect()
    }

    /// The file of committed chunk `index`; `None` when it is not committed.
    pub fn part_path(&self, index: u64) -> Option<PathBuf> {
        self.has_part(index).then(|| self.part(index))
    }

    fn part(&self, k: u64) -> PathBuf {
        self.parts_dir.join(format!("part-{k:06}.parquet"))
    }

    /// Write chunk `index` (runs `runs`) as its part.
    pub fn write(&mut self, index: u64, runs: std::ops::Range<u64>, rows: &[RunRow]) -> Result<(), OutputError> {
        let parquet = |source| OutputError::Parquet { path: self.target.clone(), source };
        self.write_part(index, runs, runs_frame(rows, &self.layout).map_err(parquet)?)
    }

    /// Write a frame with the writer's schema as the next part; `runs` is what it holds
    /// (runs, or work-list items).
    pub fn append_frame(&mut self, df: DataFrame, runs: std::ops::Range<u64>) -> Result<(), OutputError> {
        let index = self.parts.keys().next_back().map_or(0, |k| k + 1);
        self.write_part(index, runs, df)
    }

    /// Write part `index` durably (temporary file, fsync, rename, directory fsync), with
    /// its identity in the metadata, and record its checksum in the ledger.
    fn write_part(&mut self, index: u64, runs: std::ops::Range<u64>, mut df: DataFrame) -> Result<(), OutputError> {
        if df.height() == 0 {
            return Ok(());
        }
        debug_assert_eq!(df.schema().as_ref(), &self.schema);
        let path = self.part(index);
        let tmp = self.parts_dir.join(".part.tmp");
        let rows = df.height() as u64;
        let io = |source| OutputError::Io { path: path.clone(), source };
        let mut file = fs::File::create(&tmp).map_err(io)?;
        let metadata = KeyValueMetadata::Static(vec![
            super::meta::arrow_schema_entry(&self.schema),
            KeyValue { key: KEY_HASH.into(), value: Some(self.identity.clone()) },
            KeyValue { key: KEY_RUNS.into(), value: Some(format!("{}..{}", runs.start, runs.end)) },
        ]);
        ParquetWriter::new(&mut file)
            .with_compression(ParquetCompression::Zstd(None))
            .with_key_value_metadata(Some(metadata))
            .finish(&mut df)
            .map_err(|source| OutputError::Parquet { path: path.clone(), source })?;
        file.sync_all().map_err(io)?;
        drop(file);
        let sha256 = sha256_file(&tmp).map_err(io)?;
        fs::rename(&tmp, &path).map_err(io)?;
        sync_dir(&self.parts_dir).map_err(io)?;
        self.parts.insert(index, PartRecord { index, runs: [runs.start, runs.end], rows, sha256 });
        self.save_state()
    }

    /// Write the ledger to `state.json` durably (a writer that has one).
    fn save_state(&mut self) -> Result<(), OutputError> {
        let Some(state) = &mut self.state else { return Ok(()) };
        state.parts = self.parts.values().cloned().collect();
        let json = serde_json::to_string_pretty(state).expect("a record serialises");
        write_durably(&self.parts_dir.join("state.json"), json.as_bytes())
    }

    /// Remove the parts, once every output of the command is written.
    pub fn remove_parts(self) -> Result<(), OutputError> {
        fs::remove_dir_all(&self.parts_dir).map_err(|source| OutputError::Io { path: self.parts_dir.clone(), source })
    }

    /// Check every committed part's file against the checksum recorded when it was
    /// committed; the first that differs is named.
    pub fn verify(&self) -> Result<(), OutputError> {
        for record in self.parts.values() {
            let path = self.part(record.index);
            let sha = sha256_file(&path).map_err(|source| OutputError::Io { path: path.clone(), source })?;
            if sha != record.sha256 {
                return Err(OutputError::Corrupt {
                    path,
                    why: format!(
                        "its SHA-256 {sha} is not the {} recorded when it was committed; `--resume` sets it aside and flies it again",
                        record.sha256
                    ),
                });
            }
        }
        Ok(())
    }

    /// Assemble runs.parquet from the parts (consecutive chunks with no gap, each verified
    /// first), fsync and rename it into place.
    pub fn finish(&self) -> Result<PathBuf, OutputError> {
        let first = self.parts.keys().next().copied().unwrap_or(0);
        if let Some((k, _)) = self.parts.keys().enumerate().find(|(i, k)| first + *i as u64 != **k) {
            return Err(OutputError::Corrupt {
                path: self.part(first + k as u64),
                why: "is missing: the parts to assemble have a gap".into(),
            });
        }
        self.verify()?;
        let io = |source| OutputError::Io { path: self.target.clone(), source };
        let parquet = |source| OutputError::Parquet { path: self.target.clone(), source };
        let file = fs::File::create(&self.tmp).map_err(io)?;
        let schema = &self.schema;
        let compression = ParquetCompression::Zstd(None);
        let footer = KeyValueMetadata::Static(vec![super::meta::arrow_schema_entry(schema)]);
        let mut writer = ParquetWriter::new(file.try_clone().map_err(io)?)
            .with_compression(compression)
            .with_key_value_metadata(Some(footer))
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
        let records: Vec<&PartRecord> = self.parts.values().collect();
        for group in records.chunks(self.parts_per_row_group) {
            let parts: Vec<PathBuf> = group.iter().map(|r| self.part(r.index)).collect();
            let rows: usize = group.iter().map(|r| r.rows as usize).sum();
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

/// The chunk index of a part file name `part-NNNNNN.parquet`.
fn part_index(file: &str) -> Option<u64> {
    file.strip_prefix("part-")?.strip_suffix(".parquet")?.parse().ok()
}

/// The SHA-256 of a file, as 64 lower-case hex digits.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    use sha2::Digest;
    use std::io::Read;
    let mut file = fs::File::open(path)?;
    let mut hasher = sha2::Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Verify part file `path` against its `record`, the campaign `hash` and the `runs` it
/// must hold (`controllers` rows per run, in run order): the record, with the rows
/// counted, or the check it fails.
fn verify_part(
    path: &Path,
    record: &PartRecord,
    hash: &str,
    runs: &std::ops::Range<u64>,
    controllers: usize,
) -> Result<PartRecord, String> {
    let sha = sha256_file(path).map_err(|e| format!("it cannot be read ({e})"))?;
    if sha != record.sha256 {
        return Err(format!(
            "its SHA-256 is not the one recorded when it was committed ({sha}, recorded {})",
            record.sha256
        ));
    }
    if record.runs != [runs.start, runs.end] {
        return Err(format!(
            "it was recorded as runs {}..{}, but chunk {} holds runs {}..{}",
            record.runs[0], record.runs[1], record.index, runs.start, runs.end
        ));
    }
    let open = || fs::File::open(path).map_err(|e| format!("it cannot be read ({e})"));
    let mut reader = ParquetReader::new(open()?);
    let metadata = reader.get_metadata().map_err(|e| format!("it is not Parquet ({e})"))?;
    let kv: Vec<(String, String)> = metadata
        .key_value_metadata()
        .iter()
        .flatten()
        .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
        .collect();
    let get = |key: &str| kv.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
    if get(KEY_HASH) != Some(hash) {
        return Err(format!("its metadata names campaign hash {:?}, not this campaign's {hash}", get(KEY_HASH)));
    }
    let want = format!("{}..{}", runs.start, runs.end);
    if get(KEY_RUNS) != Some(want.as_str()) {
        return Err(format!("its metadata names runs {:?}, not {want}", get(KEY_RUNS)));
    }
    let df = ParquetReader::new(open()?)
        .with_columns(Some(vec!["run".into()]))
        .finish()
        .map_err(|e| format!("its rows cannot be read ({e})"))?;
    let got: Vec<Option<u64>> = df
        .column("run")
        .and_then(|c| Ok(c.u64()?.iter().collect()))
        .map_err(|e| format!("its run column cannot be read ({e})"))?;
    let ok = got.len() as u64 == (runs.end - runs.start) * controllers as u64
        && got.iter().enumerate().all(|(i, r)| *r == Some(runs.start + (i / controllers) as u64));
    if !ok {
        return Err(format!("it does not hold runs {want} in order, {controllers} rows each"));
    }
    Ok(PartRecord { rows: got.len() as u64, ..record.clone() })
}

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
        let sub = dir.sub(Path::new(HIVE_DIR).join(format!("controller={name}")))?;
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

/// For each run of the parts (in order), whether each controller failed in it (in row
/// order, the campaign's controller order): a status other than `ok`, or an error whose
/// settling time is null (not settled by the end of the horizon). One part is read at a
/// time, six columns of it.
pub fn failed_runs(parts: &[PathBuf]) -> Result<Vec<Vec<bool>>, OutputError> {
    let settle: Vec<String> = crate::sim::ERROR_NAMES.iter().map(|e| format!("{e}_settle_s")).collect();
    let mut names = vec!["run".to_string(), "status".to_string()];
    names.extend(settle.iter().cloned());
    let mut out: Vec<Vec<bool>> = Vec::new();
    let mut last: Option<u64> = None;
    for path in parts {
        let bad = |source| OutputError::Parquet { path: path.clone(), source };
        let file = fs::File::open(path).map_err(|source| OutputError::Io { path: path.clone(), source })?;
        let df = ParquetReader::new(file).with_columns(Some(names.clone())).finish().map_err(bad)?;
        let run = df.column("run").and_then(|c| c.u64().cloned()).map_err(bad)?;
        let status = df.column("status").and_then(|c| c.str().cloned()).map_err(bad)?;
        let settled: Vec<Float64Chunked> = settle
            .iter()
            .map(|n| df.column(n).and_then(|c| c.f64().cloned()))
            .collect::<Result<_, _>>()
            .map_err(bad)?;
        for i in 0..df.height() {
            let failed = status.get(i) != Some("ok") || settled.iter().any(|s| s.get(i).is_none());
            let r = run.get(i);
            if r != last {
                out.push(vec![failed]);
                last = r;
            } else {
                out.last_mut().expect("a run was pushed").push(failed);
            }
        }
    }
    Ok(out)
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
fn runs_schema(dir: &OutputDir, name: &str, layout: &RunsLayout) -> Result<Schema, OutputError> {
    let df = runs_frame(&[], layout).map_err(|source| OutputError::Parquet { path: dir.path.join(name), source })?;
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
                RunRow { record: RunRecord { run, controller, status, metrics: None }, params, sections: Vec::new() }
            })
        })
        .collect()
    }

    fn state() -> ResumeState {
        ResumeState::new("0123456789abcdef0123456789abcdef", None)
    }

    /// Oracle: runs.parquet assembled from parts, several row groups, equals the frame of
    /// all rows at once, with the row groups the grouping implies; nothing else is left
    /// once the command ends.
    #[test]
    fn assembled_runs_parquet_equals_the_whole_frame_across_row_groups() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = OutputDir::prepare(tmp.path(), false).unwrap();
        let mut writer = RunsWriter::create(&dir, "runs.parquet", state(), &RunsLayout::default())
            .unwrap()
            .with_parts_per_row_group(2);
        let chunks = [0..3, 3..10, 10..11, 11..20, 20..26];
        for (k, c) in chunks.iter().enumerate() {
            writer.write(k as u64, c.clone(), &rows(c.clone())).unwrap();
        }
        let path = writer.finish().unwrap();
        writer.remove_parts().unwrap();
        drop(dir);
        let mut file = fs::File::open(&path).unwrap();
        let metadata = ParquetReader::new(&mut file).get_metadata().unwrap().clone();
        let groups: Vec<usize> = metadata.row_groups.iter().map(|g| g.num_rows()).collect();
        assert_eq!(groups, [2 * 10, 2 * 10, 2 * 6]);
        let got = ParquetReader::new(fs::File::open(&path).unwrap()).finish().unwrap();
        let want = runs_frame(&rows(0..26), &RunsLayout::default()).unwrap();
        assert!(got.equals_missing(&want), "{got}\n{want}");
        let left: Vec<_> = fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["runs.parquet"]);
    }

    /// A writer dropped before `finish` (a failed or interrupted campaign) leaves its
    /// committed parts and their ledger for `--resume`, and no temporary file; resuming
    /// keeps every part that verifies, sets aside the others (a stray part, a part of a
    /// chunk out of range, a corrupted part), and assembles the same file as an
    /// uninterrupted writer once the missing chunks are written. One writer at a time.
    #[test]
    fn an_unfinished_writer_leaves_verified_parts_that_resume_keeps() {
        let tmp = tempfile::tempdir().unwrap();
        let expected: Vec<(u64, std::ops::Range<u64>)> = vec![(0, 0..4), (1, 4..9), (2, 9..12), (3, 12..14)];
        {
            let dir = OutputDir::prepare(tmp.path(), false).unwrap();
            let mut writer = RunsWriter::create(&dir, "runs.parquet", state(), &RunsLayout::default()).unwrap();
            for (k, r) in &expected[..3] {
                writer.write(*k, r.clone(), &rows(r.clone())).unwrap();
            }
        }
        let parts = tmp.path().join(".runs.parquet.parts");
        let left: Vec<_> = fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, [".runs.parquet.parts"]);
        // a crash mid-write leaves a temporary file; part 2 is corrupted; a stray part
        fs::write(parts.join(".part.tmp"), b"half").unwrap();
        fs::write(parts.join("part-000007.parquet"), b"stray").unwrap();
        let mut bytes = fs::read(parts.join("part-000002.parquet")).unwrap();
        let at = bytes.len() / 2;
        bytes[at] ^= 1;
        fs::write(parts.join("part-000002.parquet"), bytes).unwrap();
        let dir = OutputDir::existing(tmp.path()).unwrap();
        assert!(matches!(OutputDir::existing(tmp.path()), Err(OutputError::Busy { .. })), "one writer at a time");
        let recorded: ResumeState =
            serde_json::from_str(&fs::read_to_string(parts.join("state.json")).unwrap()).unwrap();
        assert_eq!(recorded.parts.len(), 3);
        let (mut resumed, rejected) =
            RunsWriter::resume(&dir, "runs.parquet", recorded, &expected, 2, &RunsLayout::default()).unwrap();
        let kept: Vec<u64> = resumed.records().map(|r| r.index).collect();
        assert_eq!(kept, [0, 1]);
        let mut why: Vec<(u64, bool)> =
            rejected.iter().map(|r| (r.index, r.moved_to.exists() && !r.reason.is_empty())).collect();
        why.sort();
        assert_eq!(why, [(2, true), (7, true)], "{rejected:?}");
        let mut left: Vec<String> =
            fs::read_dir(&parts).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        left.sort();
        assert_eq!(left, ["part-000000.parquet", "part-000001.parquet", "state.json"]);
        for (k, r) in &expected[2..] {
            resumed.write(*k, r.clone(), &rows(r.clone())).unwrap();
        }
        let path = resumed.finish().unwrap();
        let got = ParquetReader::new(fs::File::open(&path).unwrap()).finish().unwrap();
        assert!(got.equals_missing(&runs_frame(&rows(0..14), &RunsLayout::default()).unwrap()));
        resumed.remove_parts().unwrap();
        assert!(!parts.exists());
        assert!(tmp.path().join(".runs.parquet.rejected").join("part-000002.parquet").exists(), "kept, not deleted");
    }

    /// A part changed after it was committed is refused at assembly, named.
    #[test]
    fn assembly_refuses_a_part_changed_after_it_was_committed() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = OutputDir::prepare(tmp.path(), false).unwrap();
        let mut writer = RunsWriter::create(&dir, "runs.parquet", state(), &RunsLayout::default()).unwrap();
        writer.write(0, 0..3, &rows(0..3)).unwrap();
        writer.write(1, 3..6, &rows(3..6)).unwrap();
        let p = tmp.path().join(".runs.parquet.parts/part-000001.parquet");
        let mut bytes = fs::read(&p).unwrap();
        bytes[10] ^= 4;
        fs::write(&p, bytes).unwrap();
        let e = writer.finish().unwrap_err();
        assert!(matches!(&e, OutputError::Corrupt { path, .. } if path == &p), "{e}");
        assert!(!tmp.path().join("runs.parquet").exists());
    }
}
