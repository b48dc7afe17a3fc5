//! Anthropic's Messages API (`POST {base}/v1/messages`): the system prompt is a field of its own,
//! the other messages must alternate user and assistant.
use super::{Message, Parsed, ParsedAnswer, Role, Usage, WireRequest};
use crate::config::LlmConfig;
use serde::Deserialize;
use serde_json::json;

/// The API version header value these shapes follow.
const VERSION: &str = "2023-06-01";

pub fn request(cfg: &LlmConfig, messages: &[Message]) -> WireRequest {
    let system: Vec<&str> = messages
        .iter()
        .filter(|m| m.role == Role::System)
        .map(|m| m.content.as_str())
        .collect();
    // Consecutive messages of one role are merged: the API refuses two user turns in a row.
    let mut turns: Vec<(Role, String)> = Vec::new();
    for m in messages.iter().filter(|m| m.role != Role::System) {
        match turns.last_mut() {
            Some((role, text)) if *role == m.role => {
                text.push_str("\n\n");
                text.push_str(&m.content);
            }
            _ => turns.push((m.role, m.content.clone())),
        }
    }
    let turns: Vec<serde_json::Value> = turns
        .into_iter()
        .map(|(role, content)| {
            json!({"role": if role == Role::User { "user" } else { "assistant" }, "content": content})
        })
        .collect();
    let mut body = json!({
        "model": cfg.model,
        "max_tokens": cfg.max_tokens,
        "temperature": cfg.temperature,
        "messages": turns,
    });
    if !system.is_empty() {
        body["system"] = json!(system.join("\n\n"));
    }
    WireRequest {
        url: format!("{}/v1/messages", cfg.base_url()),
        body: body.to_string(),
        headers: vec![
            ("Content-Type".into(), "application/json".into()),
            ("anthropic-version".into(), VERSION.into()),
        ],
    }
}

#[derive(Deserialize)]
struct Response {
    content: Vec<Block>,
    #[serde(default)]
    stop_reason: Option<String>,
    #[serde(default)]
    usage: Option<WireUsage>,
}

/// Only `text` blocks count; `thinking` and `redacted_thinking` blocks are dropped.
#[derive(Deserialize)]
struct Block {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    text: Option<String>,
}

#[derive(Deserialize)]
struct WireUsage {
    #[serde(default)]
    input_tokens: u64,
    #[serde(default)]
    output_tokens: u64,
}

pub fn parse(body: &str) -> Result<Parsed, String> {
    let r: Response =
        serde_json::from_str(body).map_err(|e| format!("not a Messages response: {e}"))?;
    let text: String = r
        .content
        .iter()
        .filter(|b| b.kind == "text")
        .filter_map(|b| b.text.as_deref())
        .collect::<Vec<_>>()
        .join("\n");
    Ok(Parsed {
        answers: vec![ParsedAnswer {
            text,
            truncated: r.stop_reason.as_deref() == Some("max_tokens"),
        }],
        usage: r.usage.map_or(Usage::default(), |u| Usage {
            prompt_tokens: u.input_tokens,
            completion_tokens: u.output_tokens,
        }),
    })
}
