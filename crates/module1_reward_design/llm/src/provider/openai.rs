//! OpenAI-compatible chat completions (`POST {base}/chat/completions`).
use super::{Message, Parsed, ParsedAnswer, Usage, WireRequest};
use crate::config::LlmConfig;
use serde::Deserialize;
use serde_json::json;

pub fn request(cfg: &LlmConfig, messages: &[Message], n: usize) -> WireRequest {
    let mut body = json!({
        "model": cfg.model,
        "messages": messages,
        "temperature": cfg.temperature,
        "max_tokens": cfg.max_tokens,
    });
    if n > 1 {
        body["n"] = json!(n);
    }
    WireRequest {
        url: format!("{}/chat/completions", cfg.base_url()),
        body: body.to_string(),
        headers: vec![("Content-Type".into(), "application/json".into())],
    }
}

#[derive(Deserialize)]
struct Response {
    choices: Vec<Choice>,
    #[serde(default)]
    usage: Option<WireUsage>,
}

#[derive(Deserialize)]
struct Choice {
    message: ChoiceMessage,
    #[serde(default)]
    finish_reason: Option<String>,
}

/// `reasoning_content` (DeepSeek, vLLM reasoning parsers) is deliberately not read.
#[derive(Deserialize)]
struct ChoiceMessage {
    #[serde(default)]
    content: Option<String>,
}

#[derive(Deserialize)]
struct WireUsage {
    #[serde(default)]
    prompt_tokens: u64,
    #[serde(default)]
    completion_tokens: u64,
}

pub fn parse(body: &str) -> Result<Parsed, String> {
    let r: Response =
        serde_json::from_str(body).map_err(|e| format!("not a chat completion: {e}"))?;
    if r.choices.is_empty() {
        return Err("a chat completion without choices".into());
    }
    Ok(Parsed {
        answers: r
            .choices
            .into_iter()
            .map(|c| ParsedAnswer {
                text: c.message.content.unwrap_or_default(),
                truncated: c.finish_reason.as_deref() == Some("length"),
            })
            .collect(),
        usage: r.usage.map_or(Usage::default(), |u| Usage {
            prompt_tokens: u.prompt_tokens,
            completion_tokens: u.completion_tokens,
        }),
    })
}
