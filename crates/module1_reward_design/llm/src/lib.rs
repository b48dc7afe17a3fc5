//! Module 1, the language-model side: ask a model for K reward candidates and get code back.
//!
//! - [`provider`]: the two wire formats (OpenAI-compatible chat completions, which covers OpenAI,
//!   DeepSeek, vLLM, llama.cpp's server and Ollama's `/v1`; Anthropic's Messages API).
//! - [`client`]: K samples per iteration (`n` where the server supports it, else parallel requests
//!   under a concurrency limit), retries with backoff, the replay cache in the run folder, the
//!   token and cost ledger and the budget.
//! - [`prompts`]: the system, task and feedback stages from templates (`prompts/*.md`).
//! - [`designer`]: the offline designer (no LLM): mutations of the best candidate.
//! - [`round`]: one round: K candidates, extraction, the checked batch, one repair, SR.
//! - [`extract`]: reasoning stripped, the reward's code taken out of the answer.
//!
//! API keys are read from the environment variable the config names and only ever placed in an
//! HTTP header: no log, cache file or error message contains them.
pub mod client;
pub mod config;
pub mod designer;
mod error;
pub mod extract;
pub mod ledger;
pub mod prompts;
pub mod provider;
pub mod round;

pub use client::{Answer, LlmClient, Samples};
pub use config::{ConversationShape, LlmConfig, ProviderKind};
pub use error::LlmError;
pub use provider::{Message, Role};
