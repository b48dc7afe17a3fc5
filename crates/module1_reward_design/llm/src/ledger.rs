//! Token counts and cost, per request and per run, against an optional budget. Prices come from a
//! TOML table users can edit (`prices.toml` is the built-in one).
use crate::error::LlmError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in price table.
pub const DEFAULT_PRICES: &str = include_str!("../prices.toml");

/// Price of one model (USD per million tokens).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Price {
    /// Input (prompt) tokens.
    pub input_per_mtok: f64,
    /// Output (completion) tokens.
    pub output_per_mtok: f64,
}

/// Prices by model name.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prices {
    /// The table.
    pub models: BTreeMap<String, Price>,
}

impl Prices {
    /// The built-in table.
    pub fn builtin() -> Self {
        toml::from_str(DEFAULT_PRICES).expect("the built-in price table parses")
    }

    /// A table from a file.
    pub fn load(path: &Path) -> Result<Self, LlmError> {
        let text = std::fs::read_to_string(path).map_err(|e| LlmError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        toml::from_str(&text).map_err(|e| LlmError::Config {
            path: path.to_path_buf(),
            message: e.message().to_string(),
        })
    }

    /// Cost of `usage` on `model`; `None` when the model has no price.
    pub fn cost(&self, model: &str, usage: Usage) -> Option<f64> {
        self.models.get(model).map(|p| {
            (usage.prompt_tokens as f64 * p.input_per_mtok
                + usage.completion_tokens as f64 * p.output_per_mtok)
                / 1e6
        })
    }
}

use anybipe_runfiles::ledger::{PriceList, Usage};

impl PriceList for Prices {
    fn cost(&self, model: &str, usage: Usage) -> Option<f64> {
        Prices::cost(self, model, usage)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anybipe_runfiles::ledger::Ledger;

    #[test]
    fn builtin_prices_cost_tokens_and_replays_are_free() {
        let p = Prices::builtin();
        let u = Usage {
            prompt_tokens: 1_000_000,
            completion_tokens: 500_000,
        };
        assert_eq!(p.cost("gpt-4o", u), Some(2.5 + 5.0));
        assert_eq!(p.cost("my-local-model", u), None);
        let mut l = Ledger::default();
        l.record(&p, "gpt-4o", u, false);
        l.record(&p, "gpt-4o", u, true);
        l.record(&p, "my-local-model", u, false);
        assert_eq!(l.spent(), 7.5);
        assert_eq!(l.paid_usage().prompt_tokens, 2_000_000);
        let s = l.summary();
        assert!(
            s.contains("3 requests (1 replayed") && s.contains("no price for my-local-model"),
            "{s}"
        );
    }
}
