//! The client against scripted servers on 127.0.0.1 speaking both APIs: `n` sampling, parallel
//! sampling, retries (429, 5xx, truncated and invalid bodies, timeouts), refusals, the replay cache,
//! token and cost accounting, the budget, and that the key never reaches a file.
mod common;

use anybipe_llm::{LlmClient, LlmConfig, Message, ProviderKind, Role};
use common::*;
use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("llm")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A config for `server`, its key in a variable of its own (tests run in parallel).
fn config(server: &Server, kind: ProviderKind, var: &str, key: &str) -> LlmConfig {
    // SAFETY: each test sets a variable no other test reads or writes.
    unsafe { std::env::set_var(var, key) };
    LlmConfig {
        provider: kind,
        base_url: server.url.clone(),
        api_key_env: var.into(),
        k: 3,
        backoff_s: 0.01,
        max_tries: 3,
        timeout_s: 2.0,
        ..LlmConfig::default()
    }
}

fn messages() -> Vec<Message> {
    vec![
        Message::new(Role::System, "You write reward functions."),
        Message::new(Role::User, "Write a reward for walking."),
    ]
}

/// No file under `dir` contains `key`.
/// Fails if any file under `dir`, at any depth, holds `key` (as bytes: binary files too), or
/// cannot be read; returns how many files were read, so a caller can see it read some.
fn assert_key_absent(dir: &Path, key: &str) -> usize {
    let mut read = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            read += assert_key_absent(&p, key);
            continue;
        }
        let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(
            !bytes.windows(key.len()).any(|w| w == key.as_bytes()),
            "{} holds the API key",
            p.display()
        );
        read += 1;
    }
    read
}

#[test]
fn openai_n_sampling_drops_reasoning_and_accounts_tokens() {
    let server = Server::start(vec![Reply::ok(openai_body(
        &["one", "two", "three"],
        1000,
        3000,
    ))]);
    let key = "sk-test-openai-1234567890";
    let cfg = config(&server, ProviderKind::Openai, "ANYBIPE_TEST_KEY_N", key);
    let d = dir("n");
    let client = LlmClient::new(cfg, Path::new("."), &d).unwrap();
    let s = client.sample(&messages(), 3);
    assert!(s.errors.is_empty(), "{:?}", s.errors);
    let texts: Vec<&str> = s.answers.iter().map(|a| a.text.as_str()).collect();
    assert_eq!(texts, ["one", "two", "three"]);
    let reqs = server.recorded();
    assert_eq!(reqs.len(), 1, "one request with n = 3");
    assert_eq!(reqs[0].path, "/chat/completions");
    let body: serde_json::Value = serde_json::from_str(&reqs[0].body).unwrap();
    assert_eq!(
        (body["n"].as_u64(), body["temperature"].as_f64()),
        (Some(3), Some(0.4))
    );
    assert_eq!(body["messages"][0]["role"], "system");
    let auth = reqs[0]
        .headers
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case("authorization"))
        .unwrap();
    assert_eq!(auth.1, format!("Bearer {key}"));
    let ledger = client.ledger();
    assert_eq!(ledger.paid_usage().prompt_tokens, 1000);
    assert!((ledger.spent() - (1000.0 * 2.5 + 3000.0 * 10.0) / 1e6).abs() < 1e-12);
    assert!(
        assert_key_absent(&d, key) > 0,
        "nothing was written to {}",
        d.display()
    );
}

#[test]
fn anthropic_puts_the_system_prompt_apart_and_drops_thinking() {
    let server = Server::start(vec![Reply::ok(anthropic_body("the reward", 200, 800))]);
    let key = "sk-ant-test-abcdef";
    let mut cfg = config(
        &server,
        ProviderKind::Anthropic,
        "ANYBIPE_TEST_KEY_ANT",
        key,
    );
    cfg.model = "claude-3-5-sonnet-latest".into();
    cfg.max_concurrency = 2;
    let d = dir("anthropic");
    let client = LlmClient::new(cfg, Path::new("."), &d).unwrap();
    let s = client.sample(&messages(), 2);
    assert_eq!(s.answers.len(), 2);
    assert!(s.answers.iter().all(|a| a.text == "the reward"));
    let reqs = server.recorded();
    assert_eq!(reqs.len(), 2, "no n in this API: one request per sample");
    assert!(reqs.iter().all(|r| r.path == "/v1/messages"));
    let body: serde_json::Value = serde_json::from_str(&reqs[0].body).unwrap();
    assert_eq!(body["system"], "You write reward functions.");
    assert_eq!(body["messages"].as_array().unwrap().len(), 1);
    let header = |name: &str| {
        reqs[0]
            .headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.clone())
    };
    assert_eq!(header("x-api-key").as_deref(), Some(key));
    assert_eq!(header("anthropic-version").as_deref(), Some("2023-06-01"));
    assert_eq!(client.ledger().paid_usage().completion_tokens, 1600);
    assert!(
        assert_key_absent(&d, key) > 0,
        "nothing was written to {}",
        d.display()
    );
}

#[test]
fn retries_429_5xx_truncated_invalid_and_slow_answers() {
    let good = openai_body(&["finally"], 10, 20);
    let mut slow = Reply::ok(good.clone());
    slow.delay_ms = 1500;
    let mut limited = Reply::status(429, "{\"error\": \"rate limited\"}");
    limited.headers.push(("Retry-After".into(), "0".into()));
    let mut truncated = Reply::ok(good.clone());
    truncated.truncate = true;
    let server = Server::start(vec![
        limited,
        Reply::status(503, "overloaded"),
        truncated,
        Reply::ok("{\"choices\": [ not json"),
        slow,
        Reply::ok(good),
    ]);
    let mut cfg = config(
        &server,
        ProviderKind::Openai,
        "ANYBIPE_TEST_KEY_RETRY",
        "sk-retry",
    );
    cfg.max_tries = 6;
    cfg.timeout_s = 0.5;
    cfg.use_n = false;
    let client = LlmClient::new(cfg, Path::new("."), &dir("retry")).unwrap();
    let s = client.sample(&messages(), 1);
    assert!(s.errors.is_empty(), "{:?}", s.errors);
    assert_eq!(s.answers[0].text, "finally");
    assert_eq!(server.recorded().len(), 6, "five faults, then the answer");
}

#[test]
fn gives_up_with_the_last_fault_and_refuses_client_errors_at_once() {
    let server = Server::start(vec![Reply::status(500, "boom")]);
    let mut cfg = config(
        &server,
        ProviderKind::Openai,
        "ANYBIPE_TEST_KEY_GIVEUP",
        "sk-giveup-key",
    );
    cfg.use_n = false;
    let client = LlmClient::new(cfg.clone(), Path::new("."), &dir("giveup")).unwrap();
    let s = client.sample(&messages(), 1);
    assert!(s.answers.is_empty());
    assert!(
        s.errors[0].contains("gave up after 3 tries") && s.errors[0].contains("HTTP 500: boom"),
        "{:?}",
        s.errors
    );
    assert!(!s.errors[0].contains("sk-giveup-key"));
    let refusing = Server::start(vec![Reply::status(400, "{\"error\": \"unknown model\"}")]);
    let cfg = LlmConfig {
        base_url: refusing.url.clone(),
        ..cfg
    };
    let client = LlmClient::new(cfg, Path::new("."), &dir("refused")).unwrap();
    let s = client.sample(&messages(), 1);
    assert!(
        s.errors[0].contains("HTTP 400") && s.errors[0].contains("unknown model"),
        "{:?}",
        s.errors
    );
    assert_eq!(refusing.recorded().len(), 1, "a 400 is not retried");
}

#[test]
fn a_rerun_replays_from_the_run_folder_and_pays_nothing() {
    let server = Server::start(vec![Reply::ok(openai_body(&["a"], 100, 100))]);
    let mut cfg = config(
        &server,
        ProviderKind::Openai,
        "ANYBIPE_TEST_KEY_CACHE",
        "sk-cache",
    );
    cfg.use_n = false;
    let d = dir("cache");
    let first = LlmClient::new(cfg.clone(), Path::new("."), &d)
        .unwrap()
        .sample(&messages(), 3);
    assert_eq!(server.recorded().len(), 3);
    assert!(first.answers.iter().all(|a| !a.replayed));
    let again = LlmClient::new(cfg.clone(), Path::new("."), &d).unwrap();
    let second = again.sample(&messages(), 3);
    assert_eq!(server.recorded().len(), 3, "nothing asked again");
    assert!(second.answers.iter().all(|a| a.replayed));
    assert_eq!(again.ledger().spent(), 0.0);
    // Another prompt is a new request.
    let mut other = messages();
    other[1].content.push_str(" Faster.");
    again.sample(&other, 1);
    assert_eq!(server.recorded().len(), 4);
}

#[test]
fn the_budget_stops_asking_once_spent() {
    let server = Server::start(vec![Reply::ok(openai_body(&["a"], 100_000, 100_000))]);
    let mut cfg = config(
        &server,
        ProviderKind::Openai,
        "ANYBIPE_TEST_KEY_BUDGET",
        "sk-budget",
    );
    cfg.use_n = false;
    cfg.max_concurrency = 1;
    cfg.budget_usd = Some(0.5);
    let client = LlmClient::new(cfg, Path::new("."), &dir("budget")).unwrap();
    let s = client.sample(&messages(), 4);
    // One request costs $1.25: the first is paid, then the budget is spent.
    assert_eq!(s.answers.len(), 1);
    assert!(s.budget_stopped);
    assert_eq!(server.recorded().len(), 1);
}

#[test]
fn a_missing_key_names_its_variable_unless_the_server_is_local() {
    let cfg = LlmConfig {
        api_key_env: "ANYBIPE_TEST_KEY_NEVER_SET".into(),
        base_url: "https://api.example.com/v1".into(),
        ..LlmConfig::default()
    };
    let err = LlmClient::new(cfg.clone(), Path::new("."), &dir("nokey"))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("ANYBIPE_TEST_KEY_NEVER_SET"), "{err}");
    let local = LlmConfig {
        base_url: "http://127.0.0.1:9/v1".into(),
        ..cfg
    };
    assert!(LlmClient::new(local, Path::new("."), &dir("nokey_local")).is_ok());
}

#[test]
fn answers_in_real_model_styles_come_out_as_code() {
    let split = "First the tracking term:\n```rust\nuse anybipe_state::State;\n\npub fn tracking(s: &State) -> f32 {\n    s.base_lin_vel[0]\n}\n```\nThen the penalty:\n```\nuse anybipe_state::State;\n\npub fn upright(s: &State) -> f32 {\n    -s.projected_gravity[0].abs()\n}\n```\n";
    let cut = "<think>long reasoning</think>\n```rust\nuse anybipe_state::State;\n\npub fn tracking(s: &State) -> f32 {\n    s.base_lin_vel[0]";
    let body = serde_json::json!({
        "choices": [
            {"message": {"content": split}, "finish_reason": "stop"},
            {"message": {"content": cut}, "finish_reason": "length"},
        ],
        "usage": {"prompt_tokens": 10, "completion_tokens": 20},
    });
    let server = Server::start(vec![Reply::ok(body.to_string())]);
    let cfg = config(
        &server,
        ProviderKind::Openai,
        "ANYBIPE_TEST_KEY_STYLES",
        "sk-styles",
    );
    let client = LlmClient::new(cfg, Path::new("."), &dir("styles")).unwrap();
    let s = client.sample(&messages(), 2);
    assert_eq!(s.answers.len(), 2);
    let joined = anybipe_llm::extract::extract(&s.answers[0].text).unwrap();
    assert_eq!(joined.blocks, 2);
    assert!(joined.code.contains("pub fn tracking(") && joined.code.contains("pub fn upright("));
    assert_eq!(joined.code.matches("use anybipe_state::State;").count(), 1);
    assert!(
        s.answers[1].truncated,
        "finish_reason length marks a cut-off answer"
    );
    let cut = anybipe_llm::extract::extract(&s.answers[1].text).unwrap();
    assert!(cut.unclosed && !cut.code.contains("long reasoning"));
}
