//! Generates the variable reference table from the doc comments of `state.rs` itself, so the table
//! can never drift from the struct.

/// The source the table is generated from.
const STATE_SOURCE: &str = include_str!("state.rs");

/// One field of [`crate::State`] as documented in its source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CatalogField {
    /// Field name, as a reward reads it: `s.<name>`.
    pub name: String,
    /// Rust type of the field.
    pub ty: String,
    /// What the field means.
    pub meaning: String,
    /// Physical unit.
    pub unit: String,
    /// Coordinate frame.
    pub frame: String,
    /// Shape, e.g. `scalar`, `[3]`, `[num_dof]`.
    pub shape: String,
}

/// Parses the fields of `State` with their docs. Panics only if `state.rs` breaks its own doc format,
/// which the crate's tests catch.
pub fn catalog_fields() -> Vec<CatalogField> {
    let body = STATE_SOURCE
        .split_once("pub struct State {")
        .map(|(_, rest)| rest.split_once("\n}").map_or(rest, |(b, _)| b))
        .unwrap_or("");
    let mut fields = Vec::new();
    let mut docs: Vec<&str> = Vec::new();
    for line in body.lines().map(str::trim) {
        if let Some(doc) = line.strip_prefix("///") {
            docs.push(doc.trim());
        } else if let Some(decl) = line.strip_prefix("pub ") {
            let (name, ty) = decl.split_once(':').expect("field declaration has a type");
            let meta_line = docs
                .iter()
                .rev()
                .find(|d| d.starts_with("unit:"))
                .copied()
                .unwrap_or("");
            let meaning: Vec<&str> = docs
                .iter()
                .copied()
                .filter(|d| !d.starts_with("unit:"))
                .collect();
            let meta = |key: &str| {
                meta_line
                    .split('|')
                    .find_map(|part| part.trim().strip_prefix(key).map(|v| v.trim().to_string()))
                    .unwrap_or_default()
            };
            fields.push(CatalogField {
                name: name.trim().to_string(),
                ty: ty.trim().trim_end_matches(',').to_string(),
                meaning: meaning.join(" "),
                unit: meta("unit:"),
                frame: meta("frame:"),
                shape: meta("shape:"),
            });
            docs.clear();
        }
    }
    fields
}

/// The Markdown variable reference table: one row per field of `State`.
pub fn reference_table() -> String {
    let mut out = String::from(
        "| variable | type | shape | unit | frame | meaning |\n|---|---|---|---|---|---|\n",
    );
    for f in catalog_fields() {
        out.push_str(&format!(
            "| `s.{}` | `{}` | {} | {} | {} | {} |\n",
            f.name, f.ty, f.shape, f.unit, f.frame, f.meaning
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_documented_with_unit_frame_and_shape() {
        let fields = catalog_fields();
        assert!(fields.len() >= 40, "parsed only {} fields", fields.len());
        for f in &fields {
            assert!(!f.meaning.is_empty(), "{} has no meaning", f.name);
            assert!(!f.unit.is_empty(), "{} has no unit", f.name);
            assert!(!f.frame.is_empty(), "{} has no frame", f.name);
            assert!(!f.shape.is_empty(), "{} has no shape", f.name);
        }
    }

    #[test]
    fn every_field_of_the_struct_appears_in_the_table() {
        // Debug output of a default State lists every field name the compiler knows; each must
        // have a row, so a field added without docs fails here.
        let debug = format!("{:?}", crate::State::default());
        let inner = debug.trim_start_matches("State {").trim_end_matches('}');
        let table = reference_table();
        let mut count = 0;
        for part in inner.split(", ") {
            if let Some((name, _)) = part.split_once(": ") {
                let name = name.trim();
                if name.chars().all(|c| c.is_ascii_lowercase() || c == '_') && !name.is_empty() {
                    count += 1;
                    assert!(
                        table.contains(&format!("`s.{name}`")),
                        "field {name} is missing from the table"
                    );
                }
            }
        }
        assert_eq!(
            count,
            catalog_fields().len(),
            "struct fields and parsed fields differ"
        );
    }

    #[test]
    fn checked_in_reference_table_is_current() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../docs/state_catalog.md"
        );
        let text = std::fs::read_to_string(path).expect("docs/state_catalog.md exists");
        assert!(
            text.contains(&reference_table()),
            "docs/state_catalog.md is stale: regenerate it with `cargo run -p anybipe -- catalog > docs/state_catalog.md`"
        );
    }
}
