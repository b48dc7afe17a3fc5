//! Token counts and cost, per request and per run, against an optional budget. Prices come from a
//! TOML table users can edit (`prices.toml` is the built-in one).
use crate::error::LlmError;
use crate::provider::Usage;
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

/// One request as accounted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Model.
    pub model: String,
    /// Tokens.
    pub usage: Usage,
    /// Cost (USD); 0 for replays and models without a price.
    pub cost_usd: f64,
    /// Whether the answer came from the replay cache (nothing paid).
    pub replayed: bool,
    /// Whether the model had a price.
    pub priced: bool,
}

/// Everything a run asked.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Ledger {
    /// Requests in order.
    pub entries: Vec<Entry>,
}

impl Ledger {
    /// Adds a request.
    pub fn record(&mut self, prices: &Prices, model: &str, usage: Usage, replayed: bool) -> &Entry {
        let cost = prices.cost(model, usage);
        self.entries.push(Entry {
            model: model.to_string(),
            usage,
            cost_usd: if replayed { 0.0 } else { cost.unwrap_or(0.0) },
            replayed,
            priced: cost.is_some(),
        });
        self.entries.last().expect("just pushed")
    }

    /// USD paid so far (replays cost nothing).
    pub fn spent(&self) -> f64 {
        self.entries.iter().map(|e| e.cost_usd).sum()
    }

    /// Tokens of the requests actually sent.
    pub fn paid_usage(&self) -> Usage {
        self.entries
            .iter()
            .filter(|e| !e.replayed)
            .fold(Usage::default(), |a, e| Usage {
                prompt_tokens: a.prompt_tokens + e.usage.prompt_tokens,
                completion_tokens: a.completion_tokens + e.usage.completion_tokens,
            })
    }

    /// One line for logs and reports.
    pub fn summary(&self) -> String {
        let u = self.paid_usage();
        let replayed = self.entries.iter().filter(|e| e.replayed).count();
        let unpriced: Vec<&str> = self
            .entries
            .iter()
            .filter(|e| !e.priced)
            .map(|e| e.model.as_str())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let mut s = format!(
            "{} requests ({} replayed from the cache), {} prompt + {} completion tokens paid, ${:.4}",
            self.entries.len(),
            replayed,
            u.prompt_tokens,
            u.completion_tokens,
            self.spent()
        );
        if !unpriced.is_empty() {
            s.push_str(&format!(" (no price for {})", unpriced.join(", ")));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
