//! Errors of the LLM client. None of them carries an API key.
use std::path::PathBuf;

/// What can stop a request or the client.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    /// The `[llm]` section or a prices file is wrong.
    #[error("{path}: {message}")]
    Config {
        /// The file at fault.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The API key's environment variable is not set.
    #[error(
        "no API key: set the environment variable {var} (keys are only read from the environment)"
    )]
    MissingKey {
        /// The variable the config names.
        var: String,
    },
    /// The server refused the request in a way retrying cannot fix (4xx other than 429).
    #[error("{url}: HTTP {status}: {body}")]
    Refused {
        /// Endpoint.
        url: String,
        /// HTTP status.
        status: u16,
        /// Start of the response body.
        body: String,
    },
    /// Every try failed with a retryable fault.
    #[error("{url}: gave up after {tries} tries; last: {last}")]
    GaveUp {
        /// Endpoint.
        url: String,
        /// Tries made.
        tries: usize,
        /// The last fault.
        last: String,
    },
    /// The run's budget is spent.
    #[error("the LLM budget of ${budget:.2} is spent (${spent:.4}); no further requests")]
    Budget {
        /// The budget (USD).
        budget: f64,
        /// Spent so far (USD).
        spent: f64,
    },
    /// The cache folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The path at fault.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
}
