//! The environment of processes that run candidate code. A reward term can read its process's
//! environment (`std::env::var` needs no system call), so every such process starts from a
//! cleared environment plus [`KEPT`]: names that configure the toolchain, the terminal and the
//! thread count, never credentials. Only the design stage sees an LLM key (the loop passes it by
//! name); the smoke worker gets nothing at all.

use anybipe_stages::env::{KEPT, kept};

/// The names of this process's variables that a candidate's process would not get.
pub fn dropped(extra: &[&str]) -> Vec<String> {
    std::env::vars_os()
        .map(|(k, _)| k.to_string_lossy().into_owned())
        .filter(|k| !KEPT.contains(&k.as_str()) && !extra.contains(&k.as_str()))
        .collect()
}

/// Restarts this program (same arguments) with only the kept variables when its environment
/// holds any other: the process that will load candidate code then never had a secret, not even
/// in the memory of its initial environment (`/proc/self/environ`). Returns `Ok` at once when
/// nothing has to be dropped; otherwise it does not return, or returns why the restart failed.
#[cfg(unix)]
pub fn restart_with_kept_env(extra: &[&str]) -> std::io::Result<()> {
    use std::os::unix::process::CommandExt;
    if dropped(extra).is_empty() {
        return Ok(());
    }
    let exe = std::env::current_exe()?;
    let mut args = std::env::args_os();
    let arg0 = args.next().unwrap_or_else(|| exe.clone().into_os_string());
    Err(std::process::Command::new(&exe)
        .arg0(arg0)
        .args(args)
        .env_clear()
        .envs(kept(extra))
        .exec())
}

/// Removes every variable from this process's environment ([`crate::sandbox::enter`] does it,
/// right before candidate code is loaded, when the compiler no longer needs `PATH`).
///
/// # Safety
/// No other thread may read or write the environment meanwhile (`remove_var`'s contract).
pub unsafe fn clear_all() {
    for (k, _) in std::env::vars_os().collect::<Vec<_>>() {
        // SAFETY: forwarded to the caller.
        unsafe { std::env::remove_var(&k) };
    }
}
