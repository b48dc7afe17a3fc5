//! The policy file's export and inference live in `anybipe-policy` (below training and
//! evaluation); this module keeps their paths for training's callers.
pub use anybipe_policy::*;
