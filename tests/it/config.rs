//! Campaign-file tests (being written).
