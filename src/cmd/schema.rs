//! `prox-mc schema`: the JSON Schema of the campaign format, or with `--tune` of tune
//! files, for editors and validators (`config::schema`).

use crate::config::schema;

/// The schema text, with a final newline.
pub fn schema(tune: bool) -> String {
    schema::text(&if tune { schema::tune() } else { schema::campaign() })
}
