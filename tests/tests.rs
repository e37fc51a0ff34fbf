//! Integration tests, one binary (linking polars once).

mod it;
