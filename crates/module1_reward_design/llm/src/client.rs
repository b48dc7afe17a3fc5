//! Asking for K answers: `n` in one request where the format has it, otherwise parallel requests
//! under a concurrency limit; retries with backoff on 429, 5xx, timeouts, dropped connections and
//! truncated or invalid bodies; every request and answer stored in the run folder and replayed from
//! there when the same request is made again (a resumed run pays nothing twice); tokens and cost
//! accounted, an optional budget respected.
use crate::config::LlmConfig;
use crate::error::LlmError;
use crate::ledger::Prices;
use crate::provider::{self, Message, ParsedAnswer, WireRequest};
use anybipe_candidates::pipeline::parallel_map;
use anybipe_runfiles::ledger::{LEDGER_FILE, Ledger, Usage};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

/// Longest wait between tries (s).
const MAX_BACKOFF_S: f64 = 30.0;
/// How much of an error body goes into a message.
const BODY_SNIPPET: usize = 300;

/// What one request gave: its answers and whether they were replayed.
type Asked = Result<(Vec<ParsedAnswer>, bool), LlmError>;

/// One answer of a sample.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Answer {
    /// Which of the K samples (0-based).
    pub sample: usize,
    /// The answer's text (reasoning fields of the provider dropped; `<think>` blocks are left to
    /// [`crate::extract`]).
    pub text: String,
    /// Whether the model stopped at the token limit.
    pub truncated: bool,
    /// Whether it came from the replay cache.
    pub replayed: bool,
}

/// The outcome of asking for K answers.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    /// The answers obtained, in sample order.
    pub answers: Vec<Answer>,
    /// Requests that failed for good (after their retries), in words.
    pub errors: Vec<String>,
    /// Whether the budget stopped the asking.
    pub budget_stopped: bool,
}

/// A cache file: the request as sent (without any key) and what came back.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CacheEntry {
    url: String,
    sample: usize,
    request: serde_json::Value,
    answers: Vec<ParsedAnswer>,
    usage: Usage,
}

enum Fault {
    Retry { message: String, after: Option<f64> },
    Fatal(LlmError),
}

/// A configured client for one run folder.
pub struct LlmClient {
    cfg: LlmConfig,
    key: Option<String>,
    prices: Prices,
    dir: PathBuf,
    agent: ureq::Agent,
    ledger: Mutex<Ledger>,
}

fn fnv(parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain([0xff]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), LlmError> {
    let io = |e| LlmError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    anybipe_runfiles::write_atomic(path, bytes).map_err(io)
}

impl LlmClient {
    /// A client whose requests, answers and ledger live in `dir` (created); the key is read from
    /// the environment now. `task_dir` resolves a relative prices file.
    pub fn new(cfg: LlmConfig, task_dir: &Path, dir: &Path) -> Result<Self, LlmError> {
        let key = cfg.key()?;
        let prices = match &cfg.prices {
            Some(p) => Prices::load(&task_dir.join(p))?,
            None => Prices::builtin(),
        };
        std::fs::create_dir_all(dir).map_err(|e| LlmError::Io {
            path: dir.to_path_buf(),
            source: e,
        })?;
        let agent = ureq::AgentBuilder::new()
            .timeout(Duration::from_secs_f64(cfg.timeout_s))
            .build();
        Ok(Self {
            cfg,
            key,
            prices,
            dir: dir.to_path_buf(),
            agent,
            ledger: Mutex::new(Ledger::default()),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LlmConfig {
        &self.cfg
    }

    /// What has been asked so far.
    pub fn ledger(&self) -> Ledger {
        self.ledger.lock().map(|l| l.clone()).unwrap_or_default()
    }

    /// Asks for `k` answers to `messages`.
    pub fn sample(&self, messages: &[Message], k: usize) -> Samples {
        let mut out = Samples::default();
        let mut have = 0;
        if self.cfg.use_n && provider::supports_n(self.cfg.provider) && k > 1 {
            match self.ask(messages, k, 0) {
                Ok((answers, replayed)) => {
                    for a in answers.into_iter().take(k) {
                        out.answers.push(Answer {
                            sample: have,
                            text: a.text,
                            truncated: a.truncated,
                            replayed,
                        });
                        have += 1;
                    }
                }
                Err(LlmError::Budget { .. }) => {
                    out.budget_stopped = true;
                    return out;
                }
                Err(e) => out.errors.push(e.to_string()),
            }
        }
        // Without `n`, or when the server gave fewer answers: one request per missing sample.
        let missing: Vec<usize> = (have..k).collect();
        let results = parallel_map(&missing, self.cfg.max_concurrency, |&sample| {
            (sample, self.ask(messages, 1, sample))
        });
        for (sample, r) in results {
            match r {
                Ok((answers, replayed)) => {
                    if let Some(a) = answers.into_iter().next() {
                        out.answers.push(Answer {
                            sample,
                            text: a.text,
                            truncated: a.truncated,
                            replayed,
                        });
                    }
                }
                Err(LlmError::Budget { .. }) => out.budget_stopped = true,
                Err(e) => out.errors.push(format!("sample {sample}: {e}")),
            }
        }
        out
    }

    fn cache_path(&self, wire: &WireRequest, sample: usize) -> PathBuf {
        let kind = format!("{:?}", self.cfg.provider);
        let h = fnv(&[&kind, &wire.url, &wire.body, &sample.to_string()]);
        self.dir.join(format!("{h:016x}.json"))
    }

    fn record(&self, usage: Usage, replayed: bool) -> Result<(), LlmError> {
        let mut ledger = self.ledger.lock().expect("no panics hold the lock");
        ledger.record(&self.prices, &self.cfg.model, usage, replayed);
        let json = serde_json::to_vec_pretty(&*ledger).expect("ledger serialises");
        write_atomic(&self.dir.join(LEDGER_FILE), &json)
    }

    /// One request for `n` answers (sample index `sample` keys the cache), replayed when cached.
    fn ask(&self, messages: &[Message], n: usize, sample: usize) -> Asked {
        let wire = provider::request(&self.cfg, messages, n);
        let path = self.cache_path(&wire, sample);
        let request: serde_json::Value = serde_json::from_str(&wire.body).expect("our own JSON");
        if let Ok(bytes) = std::fs::read(&path)
            && let Ok(entry) = serde_json::from_slice::<CacheEntry>(&bytes)
            && entry.request == request
            && entry.url == wire.url
        {
            self.record(entry.usage, true)?;
            return Ok((entry.answers, true));
        }
        if let Some(budget) = self.cfg.budget_usd {
            let spent = self.ledger().spent();
            if spent >= budget {
                return Err(LlmError::Budget { budget, spent });
            }
        }
        let mut last = String::new();
        for attempt in 0..self.cfg.max_tries {
            let wait = match self.send(&wire) {
                Ok(body) => match provider::parse(self.cfg.provider, &body) {
                    Ok(parsed) => {
                        let entry = CacheEntry {
                            url: wire.url.clone(),
                            sample,
                            request,
                            answers: parsed.answers,
                            usage: parsed.usage,
                        };
                        let json = serde_json::to_vec_pretty(&entry).expect("entry serialises");
                        write_atomic(&path, &json)?;
                        self.record(entry.usage, false)?;
                        return Ok((entry.answers, false));
                    }
                    Err(why) => {
                        last = format!("invalid response body ({why})");
                        None
                    }
                },
                Err(Fault::Fatal(e)) => return Err(e),
                Err(Fault::Retry { message, after }) => {
                    last = message;
                    after
                }
            };
            if attempt + 1 < self.cfg.max_tries {
                let backoff = (self.cfg.backoff_s * 2f64.powi(attempt as i32)).min(MAX_BACKOFF_S);
                let secs = wait.map_or(backoff, |w| w.min(2.0 * MAX_BACKOFF_S));
                std::thread::sleep(Duration::from_secs_f64(secs.max(0.0)));
            }
        }
        Err(LlmError::GaveUp {
            url: wire.url,
            tries: self.cfg.max_tries,
            last,
        })
    }

    fn send(&self, wire: &WireRequest) -> Result<String, Fault> {
        let mut req = self.agent.post(&wire.url);
        for (h, v) in &wire.headers {
            req = req.set(h, v);
        }
        if let Some(key) = &self.key {
            let (h, v) = provider::auth_header(self.cfg.provider, key);
            req = req.set(&h, &v);
        }
        match req.send_string(&wire.body) {
            Ok(resp) => resp.into_string().map_err(|e| Fault::Retry {
                message: format!("the response body broke off: {e}"),
                after: None,
            }),
            Err(ureq::Error::Status(status, resp)) => {
                let after = resp
                    .header("retry-after")
                    .and_then(|v| v.trim().parse::<f64>().ok());
                let body: String = resp
                    .into_string()
                    .unwrap_or_default()
                    .chars()
                    .take(BODY_SNIPPET)
                    .collect();
                if status == 429 || status >= 500 {
                    Err(Fault::Retry {
                        message: format!("HTTP {status}: {body}"),
                        after,
                    })
                } else {
                    Err(Fault::Fatal(LlmError::Refused {
                        url: wire.url.clone(),
                        status,
                        body,
                    }))
                }
            }
            Err(ureq::Error::Transport(t)) => Err(Fault::Retry {
                message: format!("transport: {t}"),
                after: None,
            }),
        }
    }
}
