//! runs.parquet as a [`RunColumns`] source: the sensitivities and figures read it a few
//! columns at a time.

use super::dir::OutputError;
use crate::sensitivity::RunColumns;
use polars::prelude::*;
use std::path::{Path, PathBuf};

/// A runs.parquet file, read a few columns at a time.
pub struct ParquetColumns {
    path: PathBuf,
}

impl ParquetColumns {
    pub fn new(path: &Path) -> Self {
        Self { path: path.to_path_buf() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The output error of a failed read of this file.
    pub fn error(&self, source: PolarsError) -> OutputError {
        OutputError::Parquet { path: self.path.clone(), source }
    }
}

impl RunColumns for ParquetColumns {
    fn rows(&self) -> PolarsResult<usize> {
        let file =
            std::fs::File::open(&self.path).map_err(|e| polars_err!(ComputeError: "{}: {e}", self.path.display()))?;
        ParquetReader::new(file).num_rows()
    }

    fn read(&self, names: &[&str], rows: usize) -> PolarsResult<DataFrame> {
        let file =
            std::fs::File::open(&self.path).map_err(|e| polars_err!(ComputeError: "{}: {e}", self.path.display()))?;
        ParquetReader::new(file)
            .with_columns(Some(names.iter().map(|s| s.to_string()).collect()))
            .with_slice(Some((0, rows)))
            .finish()
    }
}
