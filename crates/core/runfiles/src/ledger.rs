//! `design/llm/ledger.json` of a round: the tokens and cost of every request the design stage
//! made, as its LLM client writes them and the report sums them.
use serde::{Deserialize, Serialize};

/// The ledger's file in a round's `llm/` folder.
pub const LEDGER_FILE: &str = "ledger.json";

/// What a request of `usage` tokens on `model` cost (USD); `None`: the model has no price.
pub trait PriceList {
    fn cost(&self, model: &str, usage: Usage) -> Option<f64>;
}

/// Token counts of one response.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Usage {
    /// Prompt (input) tokens.
    pub prompt_tokens: u64,
    /// Completion (output) tokens, all answers together.
    pub completion_tokens: u64,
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
    pub fn record(
        &mut self,
        prices: &impl PriceList,
        model: &str,
        usage: Usage,
        replayed: bool,
    ) -> &Entry {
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
