//! runs.parquet as a [`RunColumns`] source: the sensitivities and figures read it a few
//! columns at a time.

use super::dir::OutputError;
use crate::sensitivity::{ColumnsError, RunColumns};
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

    /// The output error of a failed read of this file: an I/O failure or rows that are
    /// not the campaign's are `Io`, an undecodable file `Parquet`.
    pub fn error(&self, e: ColumnsError) -> OutputError {
        let path = self.path.clone();
        match e {
            ColumnsError::Io(source) => OutputError::Io { path, source },
            ColumnsError::Polars(source) => OutputError::Parquet { path, source },
            ColumnsError::Invalid(why) => OutputError::Io { path, source: std::io::Error::other(why) },
        }
    }

    fn reader(&self) -> Result<ParquetReader<std::fs::File>, ColumnsError> {
        Ok(ParquetReader::new(std::fs::File::open(&self.path)?))
    }
}

impl RunColumns for ParquetColumns {
    fn rows(&self) -> Result<usize, ColumnsError> {
        Ok(self.reader()?.num_rows()?)
    }

    fn read(&self, names: &[&str], rows: usize) -> Result<DataFrame, ColumnsError> {
        let columns = Some(names.iter().map(|s| s.to_string()).collect());
        Ok(self.reader()?.with_columns(columns).with_slice(Some((0, rows))).finish()?)
    }
}
