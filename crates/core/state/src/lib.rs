//! The state catalog: [`State`] is everything a reward term may read.
//!
//! This crate has no dependencies on purpose: machine-written reward candidates are compiled against
//! it alone, so it must stay small, stable and safe to link. [`reference_table`] turns the field
//! docs into the Markdown variable reference table that the LLM prompts quote.

mod layout;
mod reward;
mod state;
mod table;

pub use layout::{field_offsets, layout_fingerprint};

pub use reward::RewardFn;
pub use state::State;
pub use table::{CatalogField, catalog_fields, reference_table};
