//! Campaign tests (being written).
