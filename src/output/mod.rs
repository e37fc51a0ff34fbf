//! Output files: the output directory and its atomic writes, the Parquet tables
//! (runs.parquet as durable parts, trace.parquet, tune.parquet), the metric spool, the
//! gate files and the manifests that resume and merge trust. Everything here reads the
//! engine's results; the engine never calls it.

mod columns;
mod dir;
mod frames;
pub mod gates;
pub mod manifest;
pub mod meta;
mod parts;
mod spool;
pub mod tune;

pub use columns::ParquetColumns;
pub use dir::{
    HIVE_DIR, LOCK_FILE, OUTPUT_FILES, OutputDir, OutputError, SCENARIO_YAML_HEADER, sync_dir, write_durably,
};
pub use frames::{ESTIMATE_NAMES, RunsLayout, runs_frame, trace_frame, traces_frame};
pub use parts::{
    PARTS_PER_ROW_GROUP, Rejected, RunsWriter, failed_runs, first_run, read_rows, row_count, sha256_file,
    write_hive_part,
};
pub use spool::{Spool, frame_runs, read_part_runs};
