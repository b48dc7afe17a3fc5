//! The wire formats, as pure functions: a request body from messages, answers and token counts
//! from a response body. HTTP, retries and caching live in [`crate::client`].
mod anthropic;
mod openai;

use crate::config::{LlmConfig, ProviderKind};
use serde::{Deserialize, Serialize};

/// Who speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Instructions.
    System,
    /// The prompt.
    User,
    /// A model's earlier answer.
    Assistant,
}

/// One message of a conversation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    /// Who speaks.
    pub role: Role,
    /// What is said.
    pub content: String,
}

impl Message {
    /// A message from `role`.
    pub fn new(role: Role, content: impl Into<String>) -> Self {
        Self {
            role,
            content: content.into(),
        }
    }
}

/// One answer of a response.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParsedAnswer {
    /// The answer's text; reasoning fields the provider returns apart are dropped.
    pub text: String,
    /// Whether the model stopped at the token limit.
    pub truncated: bool,
}

use anybipe_runfiles::ledger::Usage;

/// A response body, understood.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Parsed {
    /// The answers (one per `n`).
    pub answers: Vec<ParsedAnswer>,
    /// Token counts.
    pub usage: Usage,
}

/// A request ready to send (the key goes into `auth`, which is never stored).
#[derive(Debug, Clone)]
pub struct WireRequest {
    /// Endpoint.
    pub url: String,
    /// JSON body (no key in it).
    pub body: String,
    /// Headers other than the key's.
    pub headers: Vec<(String, String)>,
}

/// The request for `messages` asking for `n` answers (n > 1 only where the format has it).
pub fn request(cfg: &LlmConfig, messages: &[Message], n: usize) -> WireRequest {
    match cfg.provider {
        ProviderKind::Openai => openai::request(cfg, messages, n),
        ProviderKind::Anthropic => anthropic::request(cfg, messages),
    }
}

/// The header that carries the key.
pub fn auth_header(kind: ProviderKind, key: &str) -> (String, String) {
    match kind {
        ProviderKind::Openai => ("Authorization".into(), format!("Bearer {key}")),
        ProviderKind::Anthropic => ("x-api-key".into(), key.to_string()),
    }
}

/// Parses a response body; an error says why it is not a valid response (retryable: a body can
/// arrive truncated).
pub fn parse(kind: ProviderKind, body: &str) -> Result<Parsed, String> {
    match kind {
        ProviderKind::Openai => openai::parse(body),
        ProviderKind::Anthropic => anthropic::parse(body),
    }
}

/// Whether the format can return several answers to one request.
pub fn supports_n(kind: ProviderKind) -> bool {
    kind == ProviderKind::Openai
}
