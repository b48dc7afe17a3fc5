//! The `[llm]` section of a task file. Everything but the key: keys come from the environment
//! variable named here.
//!
//! ```toml
//! [llm]
//! provider = "openai"                 # or "anthropic"
//! model = "gpt-4o"
//! base_url = "https://api.openai.com/v1"
//! temperature = 0.4                   # the paper's
//! k = 16                              # candidates per iteration
//! ```
use crate::error::LlmError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which wire format the server speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProviderKind {
    /// OpenAI-compatible `/chat/completions` (OpenAI, DeepSeek, vLLM, llama.cpp, Ollama `/v1`).
    Openai,
    /// Anthropic's `/v1/messages`.
    Anthropic,
}

/// How the conversation of a later iteration is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConversationShape {
    /// Eureka's: system, task, the best answer (assistant), its feedback (user).
    Eureka,
    /// System, then one user message holding the task and the feedback (for models that handle
    /// assistant turns poorly).
    Single,
}

/// Model, endpoint, sampling, retries, budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LlmConfig {
    /// Wire format.
    pub provider: ProviderKind,
    /// Model name as the server knows it.
    pub model: String,
    /// Base URL; empty: the provider's public endpoint.
    pub base_url: String,
    /// Environment variable holding the key; empty: `OPENAI_API_KEY` or `ANTHROPIC_API_KEY`.
    /// A server on 127.0.0.1 or localhost may be used without a key.
    pub api_key_env: String,
    /// Sampling temperature (the paper's 0.4).
    pub temperature: f64,
    /// Most tokens per answer.
    pub max_tokens: u32,
    /// Seconds one request may take before it is retried.
    pub timeout_s: f64,
    /// Candidates per iteration.
    pub k: usize,
    /// Ask for all K answers in one request (`n`) where the wire format has it (OpenAI only).
    pub use_n: bool,
    /// Requests in flight at once when sampling without `n`.
    pub max_concurrency: usize,
    /// Tries per request (the first included).
    pub max_tries: usize,
    /// First backoff (s); doubled per retry, at most 30 s, or the server's `Retry-After`.
    pub backoff_s: f64,
    /// Stop asking once this much is spent (USD); none: no budget.
    pub budget_usd: Option<f64>,
    /// A prices file (TOML, `[models."name"] input_per_mtok, output_per_mtok`) replacing the
    /// built-in table; relative to the task file.
    pub prices: Option<PathBuf>,
    /// A folder whose `system.md`, `task.md` or `feedback.md` replace the built-in prompt templates
    /// (`prompts/` of the repository); relative to the task file.
    pub prompts: Option<PathBuf>,
    /// Layout of later iterations' conversations.
    pub conversation: ConversationShape,
}

impl Default for LlmConfig {
    fn default() -> Self {
        Self {
            provider: ProviderKind::Openai,
            model: "gpt-4o".into(),
            base_url: String::new(),
            api_key_env: String::new(),
            temperature: 0.4,
            max_tokens: 4096,
            timeout_s: 120.0,
            k: 16,
            use_n: true,
            max_concurrency: 4,
            max_tries: 5,
            backoff_s: 1.0,
            budget_usd: None,
            prices: None,
            prompts: None,
            conversation: ConversationShape::Eureka,
        }
    }
}

impl LlmConfig {
    /// Parses the `[llm]` table of the task file at `path` (absent: all defaults).
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, LlmError> {
        let cfg: LlmConfig = match table {
            None => LlmConfig::default(),
            Some(t) => toml::Value::Table(t.clone())
                .try_into()
                .map_err(|e: toml::de::Error| LlmError::Config {
                    path: path.to_path_buf(),
                    message: format!("[llm]: {}", e.message()),
                })?,
        };
        let bad = |key: &str, msg: &str| {
            Err(LlmError::Config {
                path: path.to_path_buf(),
                message: format!("`llm.{key}`: {msg}"),
            })
        };
        if cfg.k == 0 {
            return bad("k", "must be at least 1");
        }
        if cfg.max_tries == 0 || cfg.max_concurrency == 0 {
            return bad(
                "max_tries",
                "max_tries and max_concurrency must be at least 1",
            );
        }
        if !(cfg.timeout_s > 0.0) {
            return bad("timeout_s", "must be positive");
        }
        if !(0.0..=2.0).contains(&cfg.temperature) {
            return bad("temperature", "must lie in [0, 2]");
        }
        Ok(cfg)
    }

    /// The base URL, the provider's public one when unset, without a trailing slash.
    pub fn base_url(&self) -> String {
        let url = if self.base_url.is_empty() {
            match self.provider {
                ProviderKind::Openai => "https://api.openai.com/v1",
                ProviderKind::Anthropic => "https://api.anthropic.com",
            }
        } else {
            &self.base_url
        };
        url.trim_end_matches('/').to_string()
    }

    /// The environment variable the key is read from.
    pub fn key_var(&self) -> String {
        if !self.api_key_env.is_empty() {
            return self.api_key_env.clone();
        }
        match self.provider {
            ProviderKind::Openai => "OPENAI_API_KEY".into(),
            ProviderKind::Anthropic => "ANTHROPIC_API_KEY".into(),
        }
    }

    /// Whether the server is on this machine (a key is then optional).
    pub fn is_local(&self) -> bool {
        let url = self.base_url();
        let host = url.split("://").nth(1).unwrap_or(&url);
        ["127.0.0.1", "localhost", "[::1]"]
            .iter()
            .any(|h| host.starts_with(h))
    }

    /// The key from the environment: `None` for a local server without one.
    pub fn key(&self) -> Result<Option<String>, LlmError> {
        match std::env::var(self.key_var()) {
            Ok(k) if !k.is_empty() => Ok(Some(k)),
            _ if self.is_local() => Ok(None),
            _ => Err(LlmError::MissingKey {
                var: self.key_var(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_and_bad_values_name_the_file_and_key() {
        let t: toml::Table = "modle = \"gpt-4o\"\n".parse().unwrap();
        let e = LlmConfig::from_task(Path::new("task.toml"), Some(&t))
            .unwrap_err()
            .to_string();
        assert!(e.contains("task.toml") && e.contains("modle"), "{e}");
        let t: toml::Table = "k = 0\n".parse().unwrap();
        let e = LlmConfig::from_task(Path::new("task.toml"), Some(&t))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`llm.k`"), "{e}");
        let cfg = LlmConfig::from_task(Path::new("task.toml"), None).unwrap();
        assert_eq!((cfg.temperature, cfg.k), (0.4, 16));
        assert_eq!(cfg.base_url(), "https://api.openai.com/v1");
    }
}
