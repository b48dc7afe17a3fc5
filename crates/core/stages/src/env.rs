//! The environment of stage processes. A reward term can read its process's environment
//! (`std::env::var` needs no system call), so every process that may run candidate code starts
//! from a cleared environment plus [`KEPT`]: names that configure the toolchain, the terminal and
//! the thread count, never credentials. Only the design stage sees an LLM key, by the names
//! [`design_env_vars`] gives.
use std::ffi::OsString;
use std::path::Path;

/// Variables a training or evaluation process may keep: the compiler's location (rustup needs
/// `HOME` or `RUSTUP_HOME`), locale and terminal, thread and device counts, anybipe's own
/// settings. Nothing here holds a secret; a key, a token or a proxy password is never in it.
pub const KEPT: &[&str] = &[
    "PATH",
    "HOME",
    "RUSTUP_HOME",
    "RUSTUP_TOOLCHAIN",
    "CARGO_HOME",
    "ANYBIPE_RUSTC",
    "ANYBIPE_THREADS",
    "ANYBIPE_GPUS",
    "RAYON_NUM_THREADS",
    "CUDA_VISIBLE_DEVICES",
    "TMPDIR",
    "LANG",
    "LC_ALL",
    "LC_CTYPE",
    "TZ",
    "TERM",
    "COLUMNS",
    "NO_COLOR",
    "RUST_BACKTRACE",
    "RUST_MIN_STACK",
];

/// The variables of this process that [`KEPT`] (or `extra`) names, in [`KEPT`]'s order.
pub fn kept(extra: &[&str]) -> Vec<(OsString, OsString)> {
    KEPT.iter()
        .chain(extra)
        .filter_map(|k| std::env::var_os(k).map(|v| (OsString::from(k), v)))
        .collect()
}

/// The variables a design stage of the task at `task` may need beyond the kept ones: the key
/// of either provider (`--llm` can switch it) and the task's own `[llm] api_key_env`. Only the
/// design stage is given them; training and evaluation, which run candidates' code, never are.
pub fn design_env_vars(task: &Path) -> Vec<String> {
    let mut vars = vec![
        "OPENAI_API_KEY".to_string(),
        "ANTHROPIC_API_KEY".to_string(),
    ];
    let own = std::fs::read_to_string(task)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| t.get("llm")?.get("api_key_env")?.as_str().map(String::from));
    vars.extend(own.filter(|v| !v.is_empty()));
    vars
}
