//! `prox-mc schema`: the JSON Schema of the campaign format, for editors.

/// The schema text.
pub fn schema() -> String {
    crate::config::json_schema()
}
