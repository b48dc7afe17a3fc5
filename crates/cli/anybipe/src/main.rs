//! The `anybipe` command line.
mod deploy;
mod design;
mod eval;
mod export;
mod init;
mod live;
mod loading;
mod render;
mod report;
mod reward;
mod run;
mod simulate;
mod train;
mod walk_check;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// anybipe: train and deploy bipedal locomotion policies with LLM-written rewards, on a plain CPU.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Onboard a robot from its vendor's MJCF or URDF: infer joints, limits, base, feet, default
    /// pose and upper-body locks, measure the standing height in MuJoCo, and write robot.toml and a
    /// flat starter task; prints every guess and what to confirm.
    Init(init::InitArgs),
    /// Simulate a task's robot under its PD stand controller (zero actions: hold the default pose),
    /// with the task's random pushes and domain randomisation, and print what happened.
    Sim(simulate::SimArgs),
    /// Train a policy with PPO (rsl_rl defaults) on a task and reward; writes checkpoints,
    /// TensorBoard logs and an ONNX policy to --out.
    Train(anybipe_stages::TrainArgs),
    /// Export a training checkpoint (model_<it>.ckpt) to the ONNX policy that `train` writes at
    /// its end (input `obs`, output `actions`, observation normaliser folded in).
    Export(export::ExportArgs),
    /// One round of LLM reward design on a task: prompts, K candidates from the LLM (or the offline
    /// designer without one), extraction, validation, compilation, smoke check, one repair, SR.
    Design(anybipe_stages::DesignArgs),
    /// Evaluate a policy outside training: run the ONNX policy in the sim-to-sim twin and read real
    /// robots' logs, re-measure every reward term there (the homomorphic estimator F), apply the
    /// safety criterion SA (red, yellow, green) and write Table 2 and the feedback for the LLM.
    Eval(anybipe_stages::EvalArgs),
    /// Run a policy on a robot (`--robot sim`: the twin's world in-process) under the safety
    /// supervisor: wait for state, damping, a bounded ramp to the default pose, the policy, and
    /// damping on any fault (stale state, NaN action, soft joint limit, tilt, operator stop);
    /// writes the state-tracker log that `anybipe eval --log` evaluates.
    Deploy(deploy::DeployArgs),
    /// Render a state-tracker log (a twin run, a deployment, a real robot's log) to a WebM video:
    /// the logged poses replayed in MuJoCo's offscreen renderer (software OpenGL is enough) and
    /// encoded by ffmpeg, with a record of what it shows beside it.
    Render(anybipe_stages::RenderArgs),
    /// The closed loop (paper Algorithm 1): N iterations of K candidates from the LLM (or the
    /// offline designer), trained in parallel worker processes under the supervisor, the top share
    /// evaluated in the twin with SA, the best safe policy as the next reference; resumable.
    Run(run::RunArgs),
    /// The report of a run folder: one self-contained HTML page (Table 5 of the run, SR, SA
    /// lights, the best policy's Table 2, training curves, the best reward's code, the cost of each
    /// stage) and a terminal summary. `anybipe run` writes it at its end too.
    Report(report::ReportArgs),
    /// Reward candidates: check a batch end to end (validate, compile, sandboxed smoke check),
    /// or print the reward form.
    #[command(subcommand)]
    Reward(reward::RewardCommand),
    /// Print the state catalog's variable reference table (Markdown): what a reward may read.
    Catalog,
    /// Load a task file and its robot, build the environment and print its resolved layout.
    Check {
        /// Task file (TOML).
        task: PathBuf,
    },
    /// Internal: the sandboxed smoke-check worker started by `reward check` (job file in, result file out).
    #[command(hide = true)]
    Worker {
        /// The job file.
        job: PathBuf,
    },
}

/// Heading of `docs/state_catalog.md`, which is exactly this command's output.
const CATALOG_HEADER: &str = "# State catalog: the variables a reward function reads

Generated from the doc comments of `crates/core/state/src/state.rs` by
`cargo run -p anybipe -- catalog > docs/state_catalog.md`; a test fails when this file is stale.
A reward term is `pub fn <term>(s: &State) -> f32` and reads these as `s.<name>`.
Joint-indexed vectors follow the robot file's `joints` order; foot-indexed ones its `feet` order.

";

/// Whether the command will load candidate code into this process (`train`/`eval` with a
/// reward file): such a process must not have a secret in its environment.
fn loads_candidate_code(command: &Command) -> bool {
    match command {
        Command::Train(a) => a.loads_candidate_code(),
        Command::Eval(a) => a.loads_candidate_code(),
        _ => false,
    }
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    if loads_candidate_code(&cli.command) {
        // Restarts with only the kept variables (an LLM key in the user's shell never reaches a
        // process that runs a reward); returns only when there was nothing to drop.
        anybipe_candidates::environment::restart_with_kept_env(&[]).map_err(|e| {
            anyhow::anyhow!("restarting with a cleared environment before loading a reward: {e}")
        })?;
    }
    match cli.command {
        Command::Init(args) => init::run(args),
        Command::Sim(args) => simulate::run(args),
        Command::Train(args) => train::run(args),
        Command::Export(args) => export::run(args),
        Command::Catalog => {
            print!("{CATALOG_HEADER}{}", anybipe_state::reference_table());
            Ok(())
        }
        Command::Check { task } => simulate::check(&task),
        Command::Reward(cmd) => reward::run(cmd),
        Command::Design(args) => design::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Deploy(args) => deploy::run(args),
        Command::Render(args) => render::run(args),
        Command::Run(args) => run::run(args),
        Command::Report(args) => report::run(args),
        Command::Worker { job } => std::process::exit(anybipe_candidates::worker::main(&job)),
    }
}
