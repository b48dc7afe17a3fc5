//! A scripted HTTP/1.1 server on 127.0.0.1 for tests that talk to an LLM API: each connection
//! gets the next reply of the script (the last one repeats), every request is recorded with its
//! headers. Loopback only.
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// One scripted reply.
#[derive(Clone)]
pub struct Reply {
    pub status: u16,
    pub body: String,
    pub delay_ms: u64,
    /// Announce the full length but send only half the body, then close.
    pub truncate: bool,
    pub headers: Vec<(String, String)>,
}

impl Reply {
    pub fn ok(body: impl Into<String>) -> Self {
        Self {
            status: 200,
            body: body.into(),
            delay_ms: 0,
            truncate: false,
            headers: vec![],
        }
    }
    pub fn status(status: u16, body: &str) -> Self {
        Self {
            status,
            ..Self::ok(body)
        }
    }
}

/// A recorded request.
#[derive(Clone, Debug)]
pub struct Recorded {
    pub path: String,
    pub headers: Vec<(String, String)>,
    pub body: String,
}

pub struct Server {
    pub url: String,
    pub requests: Arc<Mutex<Vec<Recorded>>>,
}

impl Server {
    pub fn start(script: Vec<Reply>) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let requests = Arc::new(Mutex::new(Vec::new()));
        let next = Arc::new(AtomicUsize::new(0));
        let script = Arc::new(script);
        let recorded = requests.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let Ok(mut stream) = stream else { continue };
                let (script, next, recorded) = (script.clone(), next.clone(), recorded.clone());
                std::thread::spawn(move || {
                    let mut reader = BufReader::new(stream.try_clone().unwrap());
                    let mut line = String::new();
                    if reader.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let path = line.split_whitespace().nth(1).unwrap_or("").to_string();
                    let mut headers = Vec::new();
                    let mut length = 0usize;
                    loop {
                        let mut h = String::new();
                        reader.read_line(&mut h).unwrap();
                        let h = h.trim_end();
                        if h.is_empty() {
                            break;
                        }
                        if let Some((k, v)) = h.split_once(':') {
                            if k.eq_ignore_ascii_case("content-length") {
                                length = v.trim().parse().unwrap();
                            }
                            headers.push((k.trim().to_string(), v.trim().to_string()));
                        }
                    }
                    let mut body = vec![0u8; length];
                    reader.read_exact(&mut body).unwrap();
                    recorded.lock().unwrap().push(Recorded {
                        path,
                        headers,
                        body: String::from_utf8_lossy(&body).into_owned(),
                    });
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let reply = script[i.min(script.len() - 1)].clone();
                    std::thread::sleep(Duration::from_millis(reply.delay_ms));
                    let mut head = format!(
                        "HTTP/1.1 {} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n",
                        reply.status,
                        reply.body.len()
                    );
                    for (k, v) in &reply.headers {
                        head.push_str(&format!("{k}: {v}\r\n"));
                    }
                    head.push_str("\r\n");
                    let body = if reply.truncate {
                        &reply.body[..reply.body.len() / 2]
                    } else {
                        &reply.body[..]
                    };
                    let _ = stream.write_all(head.as_bytes());
                    let _ = stream.write_all(body.as_bytes());
                    let _ = stream.flush();
                });
            }
        });
        Self { url, requests }
    }

    pub fn recorded(&self) -> Vec<Recorded> {
        self.requests.lock().unwrap().clone()
    }
}

/// An OpenAI chat completion with these answers.
pub fn openai_body(answers: &[&str], prompt_tokens: u64, completion_tokens: u64) -> String {
    let choices: Vec<serde_json::Value> = answers
        .iter()
        .enumerate()
        .map(|(i, a)| serde_json::json!({"index": i, "message": {"role": "assistant", "content": a, "reasoning_content": "hidden chain of thought"}, "finish_reason": "stop"}))
        .collect();
    serde_json::json!({"id": "x", "object": "chat.completion", "choices": choices, "usage": {"prompt_tokens": prompt_tokens, "completion_tokens": completion_tokens}}).to_string()
}

/// An Anthropic Messages response with a thinking block and a text block.
pub fn anthropic_body(text: &str, input: u64, output: u64) -> String {
    serde_json::json!({"id": "m", "type": "message", "role": "assistant", "content": [{"type": "thinking", "thinking": "secret"}, {"type": "text", "text": text}], "stop_reason": "end_turn", "usage": {"input_tokens": input, "output_tokens": output}}).to_string()
}
