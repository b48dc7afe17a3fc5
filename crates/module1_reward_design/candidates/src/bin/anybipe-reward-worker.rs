//! A bare smoke-check worker (`anybipe-reward-worker <job.json>`), for this crate's tests and for
//! embedding; the `anybipe` binary has the same worker behind its hidden `worker` subcommand.
fn main() {
    let Some(job) = std::env::args_os().nth(1) else {
        eprintln!("usage: anybipe-reward-worker <job.json>");
        std::process::exit(64);
    };
    std::process::exit(anybipe_candidates::worker::main(std::path::Path::new(&job)));
}
